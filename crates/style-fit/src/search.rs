//! Derivative-free search over a few nonlinear constants in the unit box: Nelder-Mead with
//! projection onto the box. Deterministic.

/// Minimises `f` over `[0, 1]^d` from `x0` with an initial simplex of edge `step`; stops after
/// `max_evals` evaluations or when the simplex's values differ by less than `f_tol`.
/// Returns the best point and value.
pub(crate) fn nelder_mead(
    mut f: impl FnMut(&[f64]) -> f64,
    x0: &[f64],
    step: f64,
    max_evals: usize,
    f_tol: f64,
) -> (Vec<f64>, f64) {
    let d = x0.len();
    let clamp = |x: &mut Vec<f64>| {
        for v in x.iter_mut() {
            *v = v.clamp(0.0, 1.0);
        }
    };
    let mut evals = 0usize;
    let mut eval = |x: &[f64], evals: &mut usize| {
        *evals += 1;
        let v = f(x);
        if v.is_finite() { v } else { f64::MAX }
    };
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(d + 1);
    let mut p0 = x0.to_vec();
    clamp(&mut p0);
    let f0 = eval(&p0, &mut evals);
    simplex.push((p0.clone(), f0));
    for i in 0..d {
        let mut p = p0.clone();
        // Step inward if the start sits on the upper face.
        p[i] = if p[i] + step <= 1.0 {
            p[i] + step
        } else {
            p[i] - step
        };
        clamp(&mut p);
        let fp = eval(&p, &mut evals);
        simplex.push((p, fp));
    }
    while evals < max_evals {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let best = simplex[0].1;
        let worst = simplex[d].1;
        if (worst - best).abs() <= f_tol {
            break;
        }
        let mut centroid = vec![0.0; d];
        for (p, _) in &simplex[..d] {
            for (c, v) in centroid.iter_mut().zip(p) {
                *c += v / d as f64;
            }
        }
        let along = |t: f64| -> Vec<f64> {
            let mut p: Vec<f64> = centroid
                .iter()
                .zip(&simplex[d].0)
                .map(|(c, w)| c + t * (c - w))
                .collect();
            clamp(&mut p);
            p
        };
        let xr = along(1.0);
        let fr = eval(&xr, &mut evals);
        if fr < simplex[0].1 {
            let xe = along(2.0);
            let fe = eval(&xe, &mut evals);
            simplex[d] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[d - 1].1 {
            simplex[d] = (xr, fr);
        } else {
            let t = if fr < simplex[d].1 { 0.5 } else { -0.5 };
            let xc = along(t);
            let fc = eval(&xc, &mut evals);
            if fc < simplex[d].1.min(fr) {
                simplex[d] = (xc, fc);
            } else {
                // Shrink toward the best point.
                let best_p = simplex[0].0.clone();
                for item in simplex.iter_mut().skip(1) {
                    let mut p: Vec<f64> = best_p
                        .iter()
                        .zip(&item.0)
                        .map(|(b, v)| b + 0.5 * (v - b))
                        .collect();
                    clamp(&mut p);
                    let fp = eval(&p, &mut evals);
                    *item = (p, fp);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (x, fx) = simplex.swap_remove(0);
    (x, fx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_minimum_of_a_bowl_inside_the_box() {
        let (x, fx) = nelder_mead(
            |x| (x[0] - 0.3).powi(2) + 2.0 * (x[1] - 0.7).powi(2),
            &[0.5, 0.5],
            0.2,
            300,
            1e-14,
        );
        assert!(
            (x[0] - 0.3).abs() < 1e-4 && (x[1] - 0.7).abs() < 1e-4,
            "{x:?} {fx}"
        );
    }

    #[test]
    fn stays_in_the_box_when_the_minimum_is_outside() {
        let (x, _) = nelder_mead(|x| (x[0] - 2.0).powi(2), &[0.5], 0.2, 200, 1e-14);
        assert!((x[0] - 1.0).abs() < 1e-6);
    }
}
