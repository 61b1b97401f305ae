//! The head's silhouette seen from the side, as a mask of square cells.

use crate::GenericModel;

/// The side silhouette of some of a model's triangles: the triangles projected onto the
/// side view's plane (z, y) and rasterised into square cells. A cell is inside when a
/// triangle covers its centre, so the boundary is unbiased to half a cell.
///
/// Cell `(i, j)` spans z from `origin[0] + i * cell` and y from `origin[1] + j * cell`
/// (metres): i grows toward the face (+z), j upward (+y). The rows are laid from the top of
/// the triangles down, and the mask has a border of at least two empty cells on every side.
#[derive(Debug, Clone)]
pub struct SideSilhouette {
    /// The corner of cell (0, 0), (z, y) metres.
    pub origin: [f64; 2],
    /// The side of a cell, metres.
    pub cell: f64,
    /// Cells along z.
    pub width: usize,
    /// Cells along y.
    pub height: usize,
    inside: Vec<bool>,
}

impl SideSilhouette {
    /// Rasterises `triangles` (indices into `model.positions`) at `cell` metres.
    pub fn new(model: &GenericModel, triangles: &[[u32; 3]], cell: f64) -> SideSilhouette {
        let side = |v: u32| {
            let p = model.positions[v as usize];
            [p[2] as f64, p[1] as f64]
        };
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for t in triangles {
            for &v in t {
                let p = side(v);
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        if lo[0] > hi[0] {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let (width, height) = (
            ((hi[0] - lo[0]) / cell).ceil() as usize + 5,
            ((hi[1] - lo[1]) / cell).ceil() as usize + 5,
        );
        // the rows are laid from the top (two empty cells above the highest point)
        let origin = [
            lo[0] - 2.0 * cell,
            hi[1] + 2.0 * cell - height as f64 * cell,
        ];
        let mut inside = vec![false; width * height];
        for t in triangles {
            let q = t.map(|v| {
                let p = side(v);
                [(p[0] - origin[0]) / cell, (p[1] - origin[1]) / cell]
            });
            let area = (q[1][0] - q[0][0]) * (q[2][1] - q[0][1])
                - (q[2][0] - q[0][0]) * (q[1][1] - q[0][1]);
            if area.abs() < 1e-8 {
                continue;
            }
            let (x0, x1) = (
                q.iter().map(|p| p[0]).fold(f64::MAX, f64::min),
                q.iter().map(|p| p[0]).fold(f64::MIN, f64::max),
            );
            let (y0, y1) = (
                q.iter().map(|p| p[1]).fold(f64::MAX, f64::min),
                q.iter().map(|p| p[1]).fold(f64::MIN, f64::max),
            );
            for y in (y0.floor().max(0.0) as usize)..=(y1.ceil() as usize).min(height - 1) {
                for x in (x0.floor().max(0.0) as usize)..=(x1.ceil() as usize).min(width - 1) {
                    let p = [x as f64 + 0.5, y as f64 + 0.5];
                    // barycentric weights, a hair of tolerance for centres on an edge
                    let w = |a: [f64; 2], b: [f64; 2]| {
                        ((b[0] - a[0]) * (p[1] - a[1]) - (p[0] - a[0]) * (b[1] - a[1])) / area
                    };
                    if w(q[0], q[1]) >= -1e-9 && w(q[1], q[2]) >= -1e-9 && w(q[2], q[0]) >= -1e-9 {
                        inside[y * width + x] = true;
                    }
                }
            }
        }
        SideSilhouette {
            origin,
            cell,
            width,
            height,
            inside,
        }
    }

    /// Whether cell `(i, j)` is inside; cells off the mask are not.
    pub fn inside(&self, i: isize, j: isize) -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < self.width
            && (j as usize) < self.height
            && self.inside[j as usize * self.width + i as usize]
    }

    /// The cell holding the side-view point `(z, y)`, metres.
    pub fn cell_of(&self, z: f64, y: f64) -> (isize, isize) {
        (
            ((z - self.origin[0]) / self.cell).floor() as isize,
            ((y - self.origin[1]) / self.cell).floor() as isize,
        )
    }

    /// Whether the side-view point `(z, y)` (metres) is within `cells` cells of the
    /// outside, so on the silhouette's edge (or outside it).
    pub fn near_edge(&self, z: f64, y: f64, cells: isize) -> bool {
        let (i, j) = self.cell_of(z, y);
        (-cells..=cells).any(|dj| (-cells..=cells).any(|di| !self.inside(i + di, j + dj)))
    }

    /// The silhouette's boundary, row by row from the top: for every inside cell and each of
    /// its 4 neighbours that is outside, the midpoint of the side they share (z, y metres) and the outward normal
    /// (a unit step along z or y).
    pub fn boundary(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let c = self.cell;
        (0..self.height as isize).rev().flat_map(move |j| {
            (0..self.width as isize).flat_map(move |i| {
                [(-1isize, 0isize), (1, 0), (0, 1), (0, -1)]
                    .into_iter()
                    .filter(move |&(di, dj)| self.inside(i, j) && !self.inside(i + di, j + dj))
                    .map(move |(di, dj)| {
                        (
                            [
                                self.origin[0] + (i as f64 + 0.5 + 0.5 * di as f64) * c,
                                self.origin[1] + (j as f64 + 0.5 + 0.5 * dj as f64) * c,
                            ],
                            [di as f64, dj as f64],
                        )
                    })
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Material;

    #[test]
    fn the_skin_silhouette_holds_the_face_and_its_edge_runs_past_the_nose_tip() {
        let model = GenericModel::load().unwrap();
        let skin = &model.triangles[model.part(Material::Skin)];
        let s = SideSilhouette::new(&model, skin, 0.001);
        let p = |n: &str| model.positions[model.feature_point(n).unwrap().vertex as usize];
        let (nose, tragus) = (p("nose_tip"), p("tragus"));
        // between the ear and the nose the head is solid
        let mid = [(nose[2] + tragus[2]) as f64 / 2.0, nose[1] as f64];
        let (i, j) = s.cell_of(mid[0], mid[1]);
        assert!(s.inside(i, j) && !s.near_edge(mid[0], mid[1], 2));
        // the nose tip is on the edge, and the boundary passes within a cell of it
        assert!(s.near_edge(nose[2] as f64, nose[1] as f64, 2));
        let nearest = s
            .boundary()
            .map(|(at, _)| (at[0] - nose[2] as f64).hypot(at[1] - nose[1] as f64))
            .fold(f64::MAX, f64::min);
        assert!(nearest < 0.0015, "{nearest} m");
        // the boundary in front of the nose faces forward
        let front = s
            .boundary()
            .max_by(|a, b| a.0[0].total_cmp(&b.0[0]))
            .unwrap();
        assert_eq!(front.1, [1.0, 0.0]);
        assert!(!s.inside(-1, 0) && !s.inside(0, s.height as isize));
    }
}
