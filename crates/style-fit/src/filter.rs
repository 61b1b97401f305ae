//! Fast exact response of a critically damped channel to a per-frame (zero-order hold) force.
//!
//! Over one frame of constant force `u` the flow of `x'' + 2 w x' + w^2 x = w^2 u` is an affine
//! map with constant coefficients, so the whole response costs six multiply-adds per frame and
//! no `exp` per step. It reproduces [`omokage_f0model::frame_response`] to round-off (tested).

use omokage_f0model::FRAME_S;

/// One frame of the exact flow of a critically damped channel with rate `w` (1/s).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Zoh {
    w: f64,
    a11: f64,
    a12: f64,
    a21: f64,
    a22: f64,
    b1: f64,
    b2: f64,
}

impl Zoh {
    pub(crate) fn new(w: f64) -> Self {
        let h = FRAME_S;
        let d = (-w * h).exp();
        let whd = w * h * d;
        Self {
            w,
            a11: d + whd,
            a12: h * d,
            a21: -w * whd,
            a22: d - whd,
            b1: 1.0 - d - whd,
            b2: w * whd,
        }
    }

    /// One frame from `(x, v)` under the force `f`.
    #[inline]
    pub(crate) fn step(&self, x: f64, v: f64, f: f64) -> (f64, f64) {
        (
            self.a11 * x + self.a12 * v + self.b1 * f,
            self.a21 * x + self.a22 * v + self.b2 * f,
        )
    }

    /// Displacement at each frame instant for the force `u(k)` held over frame `k`, starting at
    /// rest at `t = 0`; writes `out[k]` for `k < n`.
    #[inline]
    pub(crate) fn run(&self, n: usize, u: impl Fn(usize) -> f64, out: &mut [f64]) {
        let (mut x, mut v) = (0.0, 0.0);
        for (k, o) in out.iter_mut().enumerate().take(n) {
            *o = x;
            let f = u(k);
            let nx = self.a11 * x + self.a12 * v + self.b1 * f;
            v = self.a21 * x + self.a22 * v + self.b2 * f;
            x = nx;
        }
    }
}

/// Linearised response of a component `c` whose support (nonzero force) is the frame range
/// `[first, end)`: like [`component_response`] but computed only from `first` on, and only
/// until the state has decayed below `1e-14` of its peak after the force ends. Returns the
/// first frame and the values from there (frames before `first` and after the returned ones are
/// exactly zero, or below that threshold).
pub(crate) fn component_response_range(
    rise: &Zoh,
    fall: &Zoh,
    c: &[f64],
    rise_side: &[bool],
    (first, end): (usize, usize),
    out: &mut Vec<f64>,
) -> usize {
    out.clear();
    let n = c.len();
    if first >= end {
        return first;
    }
    let (mut x1, mut v1, mut x2, mut v2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut peak = 0.0f64;
    let (s1, s2) = (1.0 / rise.w, 1.0 / fall.w);
    for k in first..n {
        let x = x1 + x2;
        out.push(x);
        peak = peak.max(x1.abs() + x2.abs());
        if k >= end {
            let size = x1.abs() + (v1 * s1).abs() + x2.abs() + (v2 * s2).abs();
            if size <= 1e-14 * peak {
                break;
            }
        }
        let (f1, f2) = if k < end {
            if rise_side[k] {
                (c[k], 0.0)
            } else {
                (0.0, c[k])
            }
        } else {
            (0.0, 0.0)
        };
        (x1, v1) = rise.step(x1, v1, f1);
        (x2, v2) = fall.step(x2, v2, f2);
    }
    first
}

/// Contribution of the signed curve `n` to `ln F0`: `R1(max(n, 0)) - R2(max(-n, 0))`, the exact
/// non-linguistic part of [`omokage_f0model::generate`].
pub(crate) fn n_response(rise: &Zoh, fall: &Zoh, n: &[f64], out: &mut [f64], tmp: &mut [f64]) {
    let len = n.len();
    rise.run(len, |k| n[k].max(0.0), out);
    fall.run(len, |k| (-n[k]).max(0.0), tmp);
    for (o, t) in out.iter_mut().zip(tmp.iter()) {
        *o -= t;
    }
}

/// Linearised response of a component `c` of `n` for a fixed sign pattern of `n`
/// (`rise_side[k]` = true where `n >= 0`): `R1(c [n >= 0]) + R2(c [n < 0])`. The reference
/// for [`component_response_range`] in the tests.
#[cfg(test)]
fn component_response(
    rise: &Zoh,
    fall: &Zoh,
    c: &[f64],
    rise_side: &[bool],
    out: &mut [f64],
    tmp: &mut [f64],
) {
    let len = c.len();
    rise.run(len, |k| if rise_side[k] { c[k] } else { 0.0 }, out);
    fall.run(len, |k| if rise_side[k] { 0.0 } else { c[k] }, tmp);
    for (o, t) in out.iter_mut().zip(tmp.iter()) {
        *o += t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_f0model_frame_response() {
        let force: Vec<f64> = (0..400)
            .map(|k| ((k as f64) * 0.037).sin() * 0.4 + if k > 200 { 0.2 } else { 0.0 })
            .collect();
        for w in [6.0, 20.0, 55.0] {
            let want = omokage_f0model::frame_response(w, &force).unwrap();
            let mut got = vec![0.0; force.len()];
            Zoh::new(w).run(force.len(), |k| force[k], &mut got);
            let err = want
                .iter()
                .zip(&got)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "w = {w}: max error {err}");
        }
    }

    #[test]
    fn ranged_component_response_matches_the_full_one() {
        let n = 2000;
        let c: Vec<f64> = (0..n)
            .map(|k| {
                if (100..180).contains(&k) {
                    0.3 + 0.001 * k as f64
                } else {
                    0.0
                }
            })
            .collect();
        let side: Vec<bool> = (0..n).map(|k| k % 50 < 30).collect();
        let (rise, fall) = (Zoh::new(12.0), Zoh::new(31.0));
        let mut full = vec![0.0; n];
        let mut tmp = vec![0.0; n];
        component_response(&rise, &fall, &c, &side, &mut full, &mut tmp);
        let mut part = Vec::new();
        let first = component_response_range(&rise, &fall, &c, &side, (100, 180), &mut part);
        assert_eq!(first, 100);
        assert!(part.len() < n - 100, "truncated after decay");
        let peak = full.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for (k, &want) in full.iter().enumerate() {
            let got = if k >= first && k - first < part.len() {
                part[k - first]
            } else {
                0.0
            };
            assert!(
                (got - want).abs() <= 1e-13 * peak,
                "frame {k}: {got} vs {want}"
            );
        }
    }
}
