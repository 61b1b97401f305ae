//! Relaxing folds: a fitted head must not turn any triangle over, neutral or in a mouth
//! shape. The shape space can fold the skin where its targets do (the outer eye corners'
//! tiny triangles under a strong ancestry target, the skin in front of the ear), and a
//! generic mouth shape can fold where the fit moved its region. Where a triangle turned over,
//! its vertices' displacements are replaced by the mean of their neighbours' (a few local
//! Laplacian steps), which flattens the fold and leaves the rest of the head alone.

use omokage_generic_model::{GenericModel, triangle_normal};

/// Most relaxation steps; each smooths the vertices of the triangles still turned over and
/// their neighbours.
pub const MAX_RELAX_STEPS: usize = 40;

/// Every this many steps with a fold left, the smoothed ring around it grows by one edge.
const RING_GROWTH_STEPS: usize = 8;

/// The welded vertex graph of the model: vertices at the same position (UV seams) share one
/// node, so a seam never opens.
pub(crate) struct Graph {
    /// Node of each vertex.
    node: Vec<usize>,
    /// Vertices of each node.
    members: Vec<Vec<usize>>,
    /// Neighbouring nodes of each node.
    neighbours: Vec<Vec<usize>>,
}

impl Graph {
    pub(crate) fn new(model: &GenericModel) -> Graph {
        let mut index = std::collections::HashMap::new();
        let mut node = Vec::with_capacity(model.positions.len());
        let mut members: Vec<Vec<usize>> = Vec::new();
        for (v, p) in model.positions.iter().enumerate() {
            let key = p.map(f32::to_bits);
            let n = *index.entry(key).or_insert_with(|| {
                members.push(Vec::new());
                members.len() - 1
            });
            members[n].push(v);
            node.push(n);
        }
        let mut neighbours = vec![Vec::new(); members.len()];
        for t in &model.triangles {
            for k in 0..3 {
                let (a, b) = (node[t[k] as usize], node[t[(k + 1) % 3] as usize]);
                if a != b {
                    for (x, y) in [(a, b), (b, a)] {
                        if !neighbours[x].contains(&y) {
                            neighbours[x].push(y);
                        }
                    }
                }
            }
        }
        Graph {
            node,
            members,
            neighbours,
        }
    }
}

/// A triangle that a generic mouth shape itself shrinks below this share of its neutral area
/// (the skin of a closing lid tucked in, a lip pressed flat) has no orientation worth
/// keeping there.
pub const COLLAPSED_AREA: f32 = 0.25;

/// A triangle of the generic head whose area is under this share of its longest edge's
/// square is a sliver (its vertices nearly in a line; an equilateral triangle has 0.43):
/// its orientation means nothing. The generic head has two, in front of the ears.
pub const SLIVER_AREA: f32 = 0.01;

/// Whether triangle `t`'s normal in `fitted` turned against (or square to) its normal in
/// `generic` (the generic head in the same state), unless `generic` collapses it (against
/// the generic neutral positions `neutral`, see [`COLLAPSED_AREA`]) or it is a sliver of
/// `neutral` ([`SLIVER_AREA`]).
fn turned(neutral: &[[f32; 3]], generic: &[[f32; 3]], fitted: &[[f32; 3]], t: [u32; 3]) -> bool {
    let (a, b) = (triangle_normal(generic, t), triangle_normal(fitted, t));
    let len = |n: [f32; 3]| (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if a[0] * b[0] + a[1] * b[1] + a[2] * b[2] > 0.0 {
        return false;
    }
    let n = len(triangle_normal(neutral, t));
    let [p, q, r] = t.map(|v| neutral[v as usize]);
    let edge = |u: [f32; 3], w: [f32; 3]| (0..3).map(|k| (u[k] - w[k]).powi(2)).sum::<f32>();
    let longest = edge(p, q).max(edge(q, r)).max(edge(r, p));
    // the normal's length is twice the area
    len(a) >= COLLAPSED_AREA * n && 0.5 * n >= SLIVER_AREA * longest
}

/// The triangles of `head` turned over against the generic head's, neutral and under each
/// mouth shape at full weight (one count per triangle and state). A fit leaves none; see
/// [`COLLAPSED_AREA`] and [`SLIVER_AREA`] for the triangles that do not count.
pub fn turned_triangles(model: &GenericModel, head: &crate::FittedHead) -> usize {
    let count = |generic: &[[f32; 3]], fitted: &[[f32; 3]]| {
        model
            .triangles
            .iter()
            .filter(|&&t| turned(&model.positions, generic, fitted, t))
            .count()
    };
    let mut n = count(&model.positions, &head.positions);
    for (fitted, generic) in head.mouth_shapes.iter().zip(&model.mouth_shapes) {
        n += count(
            &shaped(&model.positions, &generic.deltas),
            &shaped(&head.positions, &fitted.deltas),
        );
    }
    n
}

/// The fitted neutral positions for the displacements `fields` (metres).
fn fitted(model: &GenericModel, fields: &[[f64; 3]]) -> Vec<[f32; 3]> {
    model
        .positions
        .iter()
        .zip(fields)
        .map(|(p, u)| std::array::from_fn(|k| (f64::from(p[k]) + u[k]) as f32))
        .collect()
}

/// Flags the vertices of the triangles `which` (indices) that turned over between `generic`
/// and `fitted`.
fn mark(
    model: &GenericModel,
    which: &[usize],
    generic: &[[f32; 3]],
    fitted: &[[f32; 3]],
    folded: &mut [bool],
) {
    for &i in which {
        let t = model.triangles[i];
        if turned(&model.positions, generic, fitted, t) {
            for v in t {
                folded[v as usize] = true;
            }
        }
    }
}

/// `positions` moved by the sparse `deltas`.
fn shaped(positions: &[[f32; 3]], deltas: &[(u32, [f32; 3])]) -> Vec<[f32; 3]> {
    let mut out = positions.to_vec();
    for &(v, d) in deltas {
        for k in 0..3 {
            out[v as usize][k] += d[k];
        }
    }
    out
}

/// A mouth shape as the relaxation sees it: the generic deltas and the fitted ones (a fitted
/// shape's vertex sits at the fitted neutral position plus its delta), metres.
pub(crate) type ShapeDeltas = (Vec<(u32, [f32; 3])>, Vec<(u32, [f32; 3])>);

/// Which vertices each of `nodes` (flags per node) grows to after `rings` rings.
fn grow(graph: &Graph, mut chosen: Vec<bool>, rings: usize) -> Vec<bool> {
    for _ in 0..rings {
        let ring: Vec<usize> = (0..chosen.len()).filter(|&n| chosen[n]).collect();
        for n in ring {
            for &m in &graph.neighbours[n] {
                chosen[m] = true;
            }
        }
    }
    chosen
}

/// The chosen nodes of the folded vertices, `1 + step / RING_GROWTH_STEPS` rings wide.
fn around(graph: &Graph, folded: &[bool], step: usize) -> Vec<bool> {
    let mut chosen = vec![false; graph.members.len()];
    for (v, &f) in folded.iter().enumerate() {
        if f {
            chosen[graph.node[v]] = true;
        }
    }
    grow(graph, chosen, 1 + step / RING_GROWTH_STEPS)
}

/// One Laplacian step of the per-vertex `values` at the chosen nodes (all of a node's
/// vertices get the mean of its neighbours' first vertices), skipping `fixed` vertices and
/// the vertices `keep` says no to.
fn smooth(
    graph: &Graph,
    values: &mut [[f64; 3]],
    chosen: &[bool],
    fixed: &[bool],
    keep: impl Fn(usize) -> bool,
) {
    let updates: Vec<(usize, [f64; 3])> = (0..graph.members.len())
        .filter(|&n| chosen[n] && !graph.neighbours[n].is_empty())
        .filter(|&n| !graph.members[n].iter().any(|&v| fixed[v] || !keep(v)))
        .map(|n| {
            let count = graph.neighbours[n].len() as f64;
            let mut mean = [0.0; 3];
            for &m in &graph.neighbours[n] {
                let u = values[graph.members[m][0]];
                for k in 0..3 {
                    mean[k] += u[k] / count;
                }
            }
            (n, mean)
        })
        .collect();
    for (n, u) in updates {
        for &v in &graph.members[n] {
            values[v] = u;
        }
    }
}

/// Relaxes the displacements `fields` (metres) where they turn triangles over, neutral or
/// under a mouth shape, keeping the vertices flagged in `fixed` (the rigid eyeballs) as they
/// are; then, where a mouth shape still folds (its generic delta overshoots on the fitted
/// face, as a blink collapsing a lid's sliver the other way round), relaxes that shape's
/// displacement from the generic shape the same way, through its deltas.
/// Returns the number of triangles still turned over, neutral or where a shape moves them (0
/// but in a pathological case).
pub(crate) fn relax(
    model: &GenericModel,
    graph: &Graph,
    fields: &mut [[f64; 3]],
    fixed: &[bool],
    shapes: &mut [ShapeDeltas],
) -> usize {
    let all: Vec<usize> = (0..model.triangles.len()).collect();
    // A shape can only turn the triangles that touch its vertices: elsewhere it is the
    // neutral head.
    let touched: Vec<Vec<usize>> = shapes
        .iter()
        .map(|(g, _)| {
            let mut member = vec![false; model.positions.len()];
            for &(v, _) in g {
                member[v as usize] = true;
            }
            (0..model.triangles.len())
                .filter(|&i| model.triangles[i].iter().any(|&v| member[v as usize]))
                .collect()
        })
        .collect();
    // The generic head under each shape (it does not change).
    let generic_shaped: Vec<Vec<[f32; 3]>> = shapes
        .iter()
        .map(|(g, _)| shaped(&model.positions, g))
        .collect();
    for step in 0..MAX_RELAX_STEPS {
        let neutral = fitted(model, fields);
        let mut folded = vec![false; model.positions.len()];
        mark(model, &all, &model.positions, &neutral, &mut folded);
        for (((_, f), which), generic) in shapes.iter().zip(&touched).zip(&generic_shaped) {
            mark(model, which, generic, &shaped(&neutral, f), &mut folded);
        }
        if !folded.iter().any(|&f| f) {
            break;
        }
        smooth(graph, fields, &around(graph, &folded, step), fixed, |_| {
            true
        });
    }
    let neutral = fitted(model, fields);
    for (((g, f), which), generic) in shapes.iter_mut().zip(&touched).zip(&generic_shaped) {
        // The shaped head's displacement from the generic shaped head: the neutral's plus
        // what the fit changed in the shape's deltas. It is smoothed round a fold, and only
        // the shape's own vertices (their deltas) can move.
        let mut moved = fields.to_vec();
        let mut member = vec![false; model.positions.len()];
        for (&(v, dg), &(_, df)) in g.iter().zip(f.iter()) {
            let v = v as usize;
            member[v] = true;
            for k in 0..3 {
                moved[v][k] += f64::from(df[k]) - f64::from(dg[k]);
            }
        }
        let deltas = |moved: &[[f64; 3]]| -> Vec<(u32, [f32; 3])> {
            g.iter()
                .map(|&(v, dg)| {
                    let u = v as usize;
                    (
                        v,
                        std::array::from_fn(|k| {
                            (f64::from(dg[k]) + moved[u][k] - fields[u][k]) as f32
                        }),
                    )
                })
                .collect()
        };
        for step in 0..MAX_RELAX_STEPS {
            let mut folded = vec![false; model.positions.len()];
            mark(
                model,
                which,
                generic,
                &shaped(&neutral, &deltas(&moved)),
                &mut folded,
            );
            if !folded.iter().any(|&x| x) {
                break;
            }
            smooth(
                graph,
                &mut moved,
                &around(graph, &folded, step),
                fixed,
                |v| member[v],
            );
        }
        *f = deltas(&moved);
    }
    let neutral = fitted(model, fields);
    let mut left = 0;
    let mut count = |which: &[usize], generic: &[[f32; 3]], fitted: &[[f32; 3]]| {
        left += which
            .iter()
            .filter(|&&i| turned(&model.positions, generic, fitted, model.triangles[i]))
            .count();
    };
    count(&all, &model.positions, &neutral);
    for (((_, f), which), generic) in shapes.iter().zip(&touched).zip(&generic_shaped) {
        count(which, generic, &shaped(&neutral, f));
    }
    left
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertex_pushed_through_the_cheek_is_relaxed_and_the_rest_left_alone() {
        let model = GenericModel::load().unwrap();
        let graph = Graph::new(&model);
        // the skin vertex nearest to a point on the left cheek, pushed 2 cm into the head
        let target = [0.045f32, -0.03, 0.03];
        let v = (0..model.positions.len())
            .min_by(|&a, &b| {
                let d = |i: usize| {
                    (0..3)
                        .map(|k| (model.positions[i][k] - target[k]).powi(2))
                        .sum::<f32>()
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        let mut fields = vec![[0.0f64; 3]; model.positions.len()];
        for &u in &graph.members[graph.node[v]] {
            fields[u] = [-0.02, 0.0, -0.01];
        }
        let fixed = vec![false; model.positions.len()];
        let neutral = fitted(&model, &fields);
        let before = model
            .triangles
            .iter()
            .filter(|&&t| turned(&model.positions, &model.positions, &neutral, t))
            .count();
        assert!(before > 0, "the push folds nothing");
        let left = relax(&model, &graph, &mut fields, &fixed, &mut []);
        assert_eq!(left, 0);
        // vertices 4 cm or more from the push are where they were
        let p = model.positions[v];
        for (u, f) in fields.iter().enumerate() {
            let d: f32 = (0..3)
                .map(|k| (model.positions[u][k] - p[k]).powi(2))
                .sum::<f32>()
                .sqrt();
            if d > 0.04 {
                assert_eq!(*f, [0.0; 3], "vertex {u}, {d} m away, moved");
            }
        }
    }
}
