//! Small dense least squares: normal equations, Cholesky with a diagonal safeguard, box bounds
//! by an active set.

/// Solves `min_theta  sum_r w_r (a_r . theta - y_r)^2 / sum_r w_r + theta' P theta - 2 q' theta`
/// subject to `lower <= theta <= upper`, given the accumulated normal matrix `m`
/// (`= A' W A / sum w + P`, row-major `p x p`) and right-hand side `b` (`= A' W y / sum w + q`).
///
/// Bounds: variables whose unconstrained value leaves the box are clamped to the bound and the
/// rest re-solved, until every free variable is inside (at most `p` rounds). Variables with
/// `lower == upper` are fixed from the start. With `equality = Some(c)` the solution also
/// satisfies `c . theta = 0` exactly (Lagrange multiplier on the free variables; the clamped
/// ones move to the right-hand side). Returns `None` only if the reduced matrix stays
/// non-positive-definite after the diagonal safeguard (never with a positive ridge).
pub(crate) fn solve_bounded(
    m: &[f64],
    b: &[f64],
    lower: &[f64],
    upper: &[f64],
    equality: Option<&[f64]>,
) -> Option<Vec<f64>> {
    let p = b.len();
    let mut theta: Vec<f64> = (0..p).map(|j| 0.5 * (lower[j] + upper[j])).collect();
    let mut fixed: Vec<bool> = (0..p).map(|j| lower[j] >= upper[j]).collect();
    for j in 0..p {
        if fixed[j] {
            theta[j] = lower[j];
        }
    }
    for _round in 0..=p {
        // Dense variables (coupled to more than half of the others) last, the rest in their
        // order: a banded problem with a dense border then factors in O(p * band^2).
        let nonzeros = |j: usize| (0..p).filter(|&k| m[j * p + k] != 0.0).count();
        let (mut free, dense): (Vec<usize>, Vec<usize>) = (0..p)
            .filter(|&j| !fixed[j])
            .partition(|&j| 2 * nonzeros(j) <= p);
        free.extend(dense);
        if free.is_empty() {
            return Some(theta);
        }
        let nf = free.len();
        let mut mr = vec![0.0; nf * nf];
        let mut br = vec![0.0; nf];
        for (i, &fi) in free.iter().enumerate() {
            let mut rhs = b[fi];
            for j in 0..p {
                if fixed[j] {
                    rhs -= m[fi * p + j] * theta[j];
                }
            }
            br[i] = rhs;
            for (k, &fk) in free.iter().enumerate() {
                mr[i * nf + k] = m[fi * p + fk];
            }
        }
        let sol = match equality {
            None => cholesky_solve(&mut mr, &br)?,
            Some(c) => {
                let cf: Vec<f64> = free.iter().map(|&j| c[j]).collect();
                let d: f64 = -(0..p)
                    .filter(|&j| fixed[j])
                    .map(|j| c[j] * theta[j])
                    .sum::<f64>();
                let mut rhs2 = br.clone();
                rhs2.extend_from_slice(&cf);
                let both = cholesky_solve_many(&mut mr, &rhs2, 2)?;
                let (x1, x2) = both.split_at(nf);
                let cx1: f64 = cf.iter().zip(x1).map(|(a, b)| a * b).sum();
                let cx2: f64 = cf.iter().zip(x2).map(|(a, b)| a * b).sum();
                if cx2.abs() > 1e-300 {
                    let lambda = (cx1 - d) / cx2;
                    x1.iter().zip(x2).map(|(a, b)| a - lambda * b).collect()
                } else {
                    x1.to_vec()
                }
            }
        };
        let mut violated = false;
        for (i, &fi) in free.iter().enumerate() {
            let v = sol[i];
            if v < lower[fi] {
                theta[fi] = lower[fi];
                fixed[fi] = true;
                violated = true;
            } else if v > upper[fi] {
                theta[fi] = upper[fi];
                fixed[fi] = true;
                violated = true;
            } else {
                theta[fi] = v;
            }
        }
        if !violated {
            return Some(theta);
        }
    }
    Some(theta)
}

/// Solves `M x = b` for symmetric positive (semi-)definite `M` (row-major, overwritten by its
/// factor). If a pivot is not positive, a growing multiple of the mean diagonal is added
/// (at most 6 tries). `None` if it still fails or a value is not finite.
fn cholesky_solve(m: &mut [f64], b: &[f64]) -> Option<Vec<f64>> {
    cholesky_solve_many(m, b, 1)
}

/// [`cholesky_solve`] for `count` right-hand sides stacked in `b`.
fn cholesky_solve_many(m: &mut [f64], b: &[f64], count: usize) -> Option<Vec<f64>> {
    let n = b.len() / count;
    let original = m.to_vec();
    let mean_diag = ((0..n).map(|i| original[i * n + i].abs()).sum::<f64>() / n as f64).max(1e-300);
    let mut jitter = 0.0;
    for attempt in 0..7 {
        m.copy_from_slice(&original);
        for i in 0..n {
            m[i * n + i] += jitter;
        }
        if let Some(first) = factor(m, n) {
            let x: Vec<f64> = b
                .chunks(n)
                .flat_map(|r| substitute(m, n, &first, r))
                .collect();
            if x.iter().all(|v| v.is_finite()) {
                return Some(x);
            }
        }
        jitter = mean_diag * 1e-12 * 100f64.powi(attempt);
    }
    None
}

/// In-place lower Cholesky factor (lower triangle of `m`) on the envelope of `m`: row `i` of
/// the factor is zero before the first nonzero of row `i` of `m` (no fill-in outside the
/// envelope), so a banded matrix costs O(n band^2). Also returns that first column per row.
/// `None` if a pivot is not positive.
fn factor(m: &mut [f64], n: usize) -> Option<Vec<usize>> {
    let first: Vec<usize> = (0..n)
        .map(|i| (0..i).find(|&j| m[i * n + j] != 0.0).unwrap_or(i))
        .collect();
    for i in 0..n {
        for j in first[i]..=i {
            let mut s = m[i * n + j];
            for k in first[i].max(first[j])..j {
                s -= m[i * n + k] * m[j * n + k];
            }
            if j < i {
                m[i * n + j] = s / m[j * n + j];
            } else {
                if s.is_nan() || s <= 0.0 || !s.is_finite() {
                    return None;
                }
                m[i * n + i] = s.sqrt();
            }
        }
        // Clear the upper triangle's copy so the substitution reads only the factor.
        for j in i + 1..n {
            m[i * n + j] = 0.0;
        }
    }
    Some(first)
}

fn substitute(l: &[f64], n: usize, first: &[usize], b: &[f64]) -> Vec<f64> {
    let mut y = b.to_vec();
    for i in 0..n {
        let mut s = y[i];
        for k in first[i]..i {
            s -= l[i * n + k] * y[k];
        }
        y[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        y[i] /= l[i * n + i];
        let yi = y[i];
        for k in first[i]..i {
            y[k] -= l[i * n + k] * yi;
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_system_and_respects_bounds() {
        // M = [[2, 1], [1, 2]], b = [3, 3] -> x = [1, 1].
        let m = [2.0, 1.0, 1.0, 2.0];
        let x = solve_bounded(&m, &[3.0, 3.0], &[-10.0, -10.0], &[10.0, 10.0], None).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12);
        // With x0 <= 0.5: x0 = 0.5, x1 = (3 - 0.5) / 2 = 1.25.
        let x = solve_bounded(&m, &[3.0, 3.0], &[-10.0, -10.0], &[0.5, 10.0], None).unwrap();
        assert!((x[0] - 0.5).abs() < 1e-12 && (x[1] - 1.25).abs() < 1e-12);
        // A fixed variable stays put.
        let x = solve_bounded(&m, &[3.0, 3.0], &[2.0, -10.0], &[2.0, 10.0], None).unwrap();
        assert_eq!(x[0], 2.0);
        assert!((x[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn equality_constraint_holds_exactly() {
        // min (x0 - 1)^2 + (x1 - 3)^2 subject to x0 + x1 = 0 -> x = (-1, 1).
        let m = [1.0, 0.0, 0.0, 1.0];
        let c = [1.0, 1.0];
        let x = solve_bounded(&m, &[1.0, 3.0], &[-10.0; 2], &[10.0; 2], Some(&c)).unwrap();
        assert!(
            (x[0] + 1.0).abs() < 1e-12 && (x[1] - 1.0).abs() < 1e-12,
            "{x:?}"
        );
        // With x1 <= 0.5 the constraint puts x0 at -0.5.
        let x = solve_bounded(&m, &[1.0, 3.0], &[-10.0; 2], &[10.0, 0.5], Some(&c)).unwrap();
        assert!(
            (x[0] + 0.5).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12,
            "{x:?}"
        );
    }

    #[test]
    fn banded_system_with_a_dense_border_matches_the_dense_solution() {
        // Tridiagonal 8 x 8 plus variable 0 coupled to everything (a dense border that the
        // solver moves last).
        let p = 9;
        let mut m = vec![0.0; p * p];
        for i in 1..p {
            m[i * p + i] = 4.0;
            if i + 1 < p {
                m[i * p + i + 1] = -1.0;
                m[(i + 1) * p + i] = -1.0;
            }
            m[i] = 0.5;
            m[i * p] = 0.5;
        }
        m[0] = 6.0;
        let b: Vec<f64> = (0..p).map(|i| 1.0 + i as f64).collect();
        let x = solve_bounded(&m, &b, &[-100.0; 9], &[100.0; 9], None).unwrap();
        for i in 0..p {
            let got: f64 = (0..p).map(|j| m[i * p + j] * x[j]).sum();
            assert!((got - b[i]).abs() < 1e-12, "row {i}: {got} vs {}", b[i]);
        }
    }

    #[test]
    fn singular_matrix_gets_the_safeguard_not_nan() {
        let m = [1.0, 1.0, 1.0, 1.0];
        let x = solve_bounded(&m, &[1.0, 1.0], &[-10.0, -10.0], &[10.0, 10.0], None).unwrap();
        assert!(x.iter().all(|v| v.is_finite()));
        assert!((x[0] + x[1] - 1.0).abs() < 1e-6);
    }
}
