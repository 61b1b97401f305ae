use super::*;

const TOL: f64 = 1e-9;

fn params(lead_s: f64) -> SpeakerParams {
    SpeakerParams {
        lead_s,
        ..SpeakerParams::default()
    }
}

fn mora(start_s: f64, end_s: f64, tone: Tone) -> Mora {
    Mora {
        start_s,
        end_s,
        tone,
    }
}

/// Analytic superposition of step responses: force `amp` on each `[a, b)` of `intervals`
/// plus the per-frame force `frame_force` (held over each frame), evaluated at `t`.
fn analytic(w: f64, intervals: &[(f64, f64)], amp: f64, frame_force: &[f64], t: f64) -> f64 {
    let ling: f64 = intervals
        .iter()
        .map(|&(a, b)| amp * (step_response(w, t - a) - step_response(w, t - b)))
        .sum();
    let non: f64 = frame_force
        .iter()
        .enumerate()
        .map(|(k, &f)| {
            f * (step_response(w, t - frame_time_s(k)) - step_response(w, t - frame_time_s(k + 1)))
        })
        .sum();
    ling + non
}

/// Force intervals of the moras with `tone`, moved `lead_s` earlier (test-side reference).
fn shifted(ling: &LinguisticInput, tone: Tone, lead_s: f64) -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    for m in &ling.moras {
        if m.tone == tone {
            v.push((m.start_s - lead_s, m.end_s - lead_s));
        }
    }
    v
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn diff(c: &Contour) -> Vec<f64> {
    c.x1.iter().zip(&c.x2).map(|(a, b)| a - b).collect()
}

/// An irregular H/L sequence with pauses; no boundary on a frame boundary.
fn sample_moras() -> LinguisticInput {
    LinguisticInput::new(vec![
        mora(0.0213, 0.1437, Tone::Low),
        mora(0.1437, 0.2611, Tone::High),
        mora(0.2611, 0.3902, Tone::High),
        mora(0.3902, 0.4771, Tone::Low),
        mora(0.6123, 0.7309, Tone::Low),
        mora(0.7309, 0.8222, Tone::High),
        mora(0.8222, 0.9991, Tone::Low),
    ])
    .unwrap()
}

#[test]
fn step_response_closed_form_values() {
    let w = 20.0;
    assert_eq!(step_response(w, 0.0), 0.0);
    assert_eq!(step_response(w, -1.0), 0.0);
    assert!((step_response(w, 1.0 / w) - (1.0 - 2.0 / std::f64::consts::E)).abs() < 1e-15);
    assert!((step_response(w, 10.0) - 1.0).abs() < 1e-15);
    let mut prev = 0.0;
    for k in 1..1000 {
        let s = step_response(w, k as f64 * 1e-3);
        assert!(s > prev && s < 1.0, "not monotone in (0, 1) at k = {k}");
        prev = s;
    }
}

#[test]
fn rise_step_starting_mid_frame_matches_closed_form() {
    let p = params(0.0);
    let t0 = 0.1234; // between frames 24 and 25
    let ling = LinguisticInput::new(vec![mora(t0, 1e3, Tone::High)]).unwrap();
    let n = 400;
    let c = generate(&p, &ling, &NonLinguisticInput::zeros(n), n).unwrap();
    for k in 0..n {
        let want = p.rise_force * step_response(p.rise_rate, frame_time_s(k) - t0);
        assert!(
            (c.x1[k] - want).abs() < TOL,
            "frame {k}: {} vs {want}",
            c.x1[k]
        );
        assert_eq!(c.x2[k], 0.0);
        let ln = p.ln_base_f0() + c.x1[k];
        assert!((c.ln_f0[k] - ln).abs() < 1e-12);
    }
    assert!(c.x1[24] == 0.0 && c.x1[25] > 0.0);
}

#[test]
fn fall_step_starting_mid_frame_matches_closed_form() {
    let p = params(0.0);
    let t0 = 0.0777;
    let ling = LinguisticInput::new(vec![mora(t0, 1e3, Tone::Low)]).unwrap();
    let n = 400;
    let c = generate(&p, &ling, &NonLinguisticInput::zeros(n), n).unwrap();
    for k in 0..n {
        let want = p.fall_force * step_response(p.fall_rate, frame_time_s(k) - t0);
        assert!(
            (c.x2[k] - want).abs() < TOL,
            "frame {k}: {} vs {want}",
            c.x2[k]
        );
        assert_eq!(c.x1[k], 0.0);
        assert!((c.ln_f0[k] - (p.ln_base_f0() - want)).abs() < TOL);
    }
}

#[test]
fn nonlinguistic_steps_match_closed_form_in_both_channels() {
    // n = +0.2 from 0.1 s, -0.3 from 0.5 s (knots at frame times, so exact steps).
    let p = params(0.0);
    let n = 300;
    let nl = NonLinguisticInput::from_knots(
        &[(0.0, 0.0), (0.1, 0.0), (0.1, 0.2), (0.5, 0.2), (0.5, -0.3)],
        n,
    )
    .unwrap();
    let c = generate(&p, &LinguisticInput::default(), &nl, n).unwrap();
    for k in 0..n {
        let t = frame_time_s(k);
        let x1 = 0.2 * (step_response(p.rise_rate, t - 0.1) - step_response(p.rise_rate, t - 0.5));
        let x2 = 0.3 * step_response(p.fall_rate, t - 0.5);
        assert!((c.x1[k] - x1).abs() < TOL, "x1 frame {k}");
        assert!((c.x2[k] - x2).abs() < TOL, "x2 frame {k}");
    }
}

#[test]
fn mora_sequence_with_lead_and_signed_n_matches_analytic_superposition() {
    let p = params(0.03);
    let ling = sample_moras();
    let n = 260;
    let nl = NonLinguisticInput::from_knots(&[(0.05, 0.1), (0.4, -0.15), (1.1, 0.05)], n).unwrap();
    let c = generate(&p, &ling, &nl, n).unwrap();
    let high = shifted(&ling, Tone::High, p.lead_s);
    let low = shifted(&ling, Tone::Low, p.lead_s);
    let n_pos: Vec<f64> = nl.values.iter().map(|v| v.max(0.0)).collect();
    let n_neg: Vec<f64> = nl.values.iter().map(|v| (-v).max(0.0)).collect();
    let mut max_x = 0.0f64;
    for k in 0..n {
        let t = frame_time_s(k);
        let x1 = analytic(p.rise_rate, &high, p.rise_force, &n_pos, t);
        let x2 = analytic(p.fall_rate, &low, p.fall_force, &n_neg, t);
        assert!(
            (c.x1[k] - x1).abs() < TOL,
            "x1 frame {k}: {} vs {x1}",
            c.x1[k]
        );
        assert!(
            (c.x2[k] - x2).abs() < TOL,
            "x2 frame {k}: {} vs {x2}",
            c.x2[k]
        );
        max_x = max_x.max(x1.abs()).max(x2.abs());
    }
    assert!(max_x > 0.1, "test input too weak to be meaningful");
}

#[test]
fn lead_starts_the_rise_earlier_by_delta() {
    let t0 = 0.5;
    let lead = 0.03; // 6 frames
    let ling = LinguisticInput::new(vec![mora(t0, 0.8, Tone::High)]).unwrap();
    let n = 300;
    let nl = NonLinguisticInput::zeros(n);
    let late = generate(&params(0.0), &ling, &nl, n).unwrap();
    let early = generate(&params(lead), &ling, &nl, n).unwrap();
    // Without lead the rise starts after frame 100 (t = 0.5); with it, after frame 94.
    assert_eq!(late.x1[100], 0.0);
    assert!(late.x1[101] > 0.0);
    assert_eq!(early.x1[94], 0.0);
    assert!(early.x1[95] > 0.0);
    assert_eq!(early.tau1[93], 0.0);
    assert_eq!(early.tau1[94], SpeakerParams::default().rise_force);
    // The whole response is shifted by exactly 6 frames.
    for k in 0..n - 6 {
        assert!((early.x1[k] - late.x1[k + 6]).abs() < TOL, "frame {k}");
    }
}

#[test]
fn lead_before_time_zero_is_integrated() {
    // A mora at t = 0 with a lead puts force on from -lead; frame 0 already responds.
    let p = params(0.03);
    let ling = LinguisticInput::new(vec![mora(0.0, 0.2, Tone::High)]).unwrap();
    let n = 100;
    let c = generate(&p, &ling, &NonLinguisticInput::zeros(n), n).unwrap();
    for k in 0..n {
        let t = frame_time_s(k);
        let want = p.rise_force
            * (step_response(p.rise_rate, t + 0.03) - step_response(p.rise_rate, t - 0.17));
        assert!((c.x1[k] - want).abs() < TOL, "frame {k}");
    }
    assert!(c.x1[0] > 0.01);
}

#[test]
fn scaling_linguistic_amplitudes_scales_output_with_zero_n() {
    let p = params(0.03);
    let ling = sample_moras();
    let n = 260;
    let nl = NonLinguisticInput::zeros(n);
    let c = 1.7;
    let scaled = SpeakerParams {
        rise_force: p.rise_force * c,
        fall_force: p.fall_force * c,
        ..p
    };
    let a = diff(&generate(&p, &ling, &nl, n).unwrap());
    let b = diff(&generate(&scaled, &ling, &nl, n).unwrap());
    let a_scaled: Vec<f64> = a.iter().map(|v| v * c).collect();
    assert!(max_abs_diff(&a_scaled, &b) < 1e-12);
    assert!(a.iter().any(|v| v.abs() > 0.1));
}

#[test]
fn scaling_all_forces_scales_output_with_one_signed_n() {
    for sign in [1.0, -1.0] {
        let p = params(0.03);
        let ling = sample_moras();
        let n = 260;
        let knots = [(0.0, 0.0), (0.3, 0.2 * sign), (0.9, 0.05 * sign)];
        let nl = NonLinguisticInput::from_knots(&knots, n).unwrap();
        let c = 0.6;
        let scaled_knots: Vec<(f64, f64)> = knots.iter().map(|&(t, v)| (t, v * c)).collect();
        let nl_scaled = NonLinguisticInput::from_knots(&scaled_knots, n).unwrap();
        let scaled = SpeakerParams {
            rise_force: p.rise_force * c,
            fall_force: p.fall_force * c,
            ..p
        };
        let a = diff(&generate(&p, &ling, &nl, n).unwrap());
        let b = diff(&generate(&scaled, &ling, &nl_scaled, n).unwrap());
        let a_scaled: Vec<f64> = a.iter().map(|v| v * c).collect();
        assert!(max_abs_diff(&a_scaled, &b) < 1e-12, "sign {sign}");
    }
}

#[test]
fn superposition_of_two_inputs_holds() {
    let p = params(0.03);
    let n = 260;
    let all = sample_moras();
    // Split the moras into two disjoint linguistic inputs.
    let (even, odd): (Vec<_>, Vec<_>) = all
        .moras
        .iter()
        .enumerate()
        .partition(|(i, _)| i.is_multiple_of(2));
    let even = LinguisticInput::new(even.into_iter().map(|(_, m)| *m).collect()).unwrap();
    let odd = LinguisticInput::new(odd.into_iter().map(|(_, m)| *m).collect()).unwrap();
    // Two non-linguistic inputs of the same sign (the sign split is then linear).
    let na = NonLinguisticInput::from_knots(&[(0.1, 0.0), (0.5, 0.2), (1.0, 0.0)], n).unwrap();
    let nb = NonLinguisticInput::from_knots(&[(0.0, 0.05), (1.2, 0.15)], n).unwrap();
    let nab = NonLinguisticInput::from_values(
        na.values
            .iter()
            .zip(&nb.values)
            .map(|(a, b)| a + b)
            .collect(),
    )
    .unwrap();
    let zero = NonLinguisticInput::zeros(n);
    let empty = LinguisticInput::default();

    let sum = diff(&generate(&p, &all, &nab, n).unwrap());
    let parts = [
        diff(&generate(&p, &even, &zero, n).unwrap()),
        diff(&generate(&p, &odd, &zero, n).unwrap()),
        diff(&generate(&p, &empty, &na, n).unwrap()),
        diff(&generate(&p, &empty, &nb, n).unwrap()),
    ];
    let total: Vec<f64> = (0..n).map(|k| parts.iter().map(|v| v[k]).sum()).collect();
    assert!(max_abs_diff(&sum, &total) < 1e-12);
    assert!(parts.iter().all(|v| v.iter().any(|x| x.abs() > 0.02)));
}

#[test]
fn basis_reconstructs_generated_contour() {
    let p = params(0.03);
    let ling = sample_moras();
    let n = 260;
    let nl = NonLinguisticInput::from_knots(&[(0.05, 0.1), (0.4, -0.15), (1.1, 0.05)], n).unwrap();
    let c = generate(&p, &ling, &nl, n).unwrap();
    let b = basis(&p, &ling, &nl, n).unwrap();
    assert_eq!(b.len(), n);
    let ln = b.ln_f0(p.ln_base_f0(), p.rise_force, p.fall_force);
    assert!(max_abs_diff(&ln, &c.ln_f0) < 1e-12);
    // The n parts are what frame_response gives for the split forces.
    let pos: Vec<f64> = nl.values.iter().map(|v| v.max(0.0)).collect();
    let neg: Vec<f64> = nl.values.iter().map(|v| (-v).max(0.0)).collect();
    let r = frame_response(p.rise_rate, &pos).unwrap();
    let f = frame_response(p.fall_rate, &neg).unwrap();
    assert!(max_abs_diff(&r, &b.n_rise) < 1e-15);
    assert!(max_abs_diff(&f, &b.n_fall) < 1e-15);
    assert!(b.n_rise.iter().any(|v| *v > 0.01) && b.n_fall.iter().any(|v| *v > 0.01));
}

#[test]
fn ten_minute_alternating_utterance_is_bounded_finite_and_exact() {
    let p = params(0.03);
    let dur = 600.0;
    let n = (dur / FRAME_S) as usize + 1;
    let mut moras = Vec::new();
    let mut t = 0.0101;
    let mut i = 0usize;
    while t < dur - 1.0 {
        let len = 0.1 + 0.037 * ((i % 5) as f64) / 4.0; // 100 to 137 ms
        let tone = if i.is_multiple_of(2) {
            Tone::High
        } else {
            Tone::Low
        };
        moras.push(mora(t, t + len, tone));
        t += len;
        if i % 17 == 16 {
            t += 0.3013; // a pause
        }
        i += 1;
    }
    let ling = LinguisticInput::new(moras).unwrap();
    let c = generate(&p, &ling, &NonLinguisticInput::zeros(n), n).unwrap();
    assert_eq!(c.len(), n);
    let ln_fb = p.ln_base_f0();
    for k in 0..n {
        assert!(c.ln_f0[k].is_finite(), "frame {k} not finite");
        // Critically damped: non-negative impulse response, so 0 <= x <= amplitude.
        assert!(
            c.x1[k] >= -1e-12 && c.x1[k] <= p.rise_force + 1e-12,
            "x1 frame {k}"
        );
        assert!(
            c.x2[k] >= -1e-12 && c.x2[k] <= p.fall_force + 1e-12,
            "x2 frame {k}"
        );
        let d = c.ln_f0[k] - ln_fb;
        assert!(d >= -p.fall_force - 1e-12 && d <= p.rise_force + 1e-12);
    }
    // No drift: late frames still equal the analytic superposition. Moras that ended more
    // than 5 s earlier contribute < 1e-40 and are left out of the reference.
    let high = shifted(&ling, Tone::High, p.lead_s);
    let low = shifted(&ling, Tone::Low, p.lead_s);
    for k in [n / 2, n - 4000, n - 1234, n - 250, n - 1] {
        let t = frame_time_s(k);
        let recent = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
            v.iter().copied().filter(|&(_, b)| b > t - 5.0).collect()
        };
        let x1 = analytic(p.rise_rate, &recent(&high), p.rise_force, &[], t);
        let x2 = analytic(p.fall_rate, &recent(&low), p.fall_force, &[], t);
        assert!(
            (c.x1[k] - x1).abs() < TOL,
            "x1 frame {k}: {} vs {x1}",
            c.x1[k]
        );
        assert!(
            (c.x2[k] - x2).abs() < TOL,
            "x2 frame {k}: {} vs {x2}",
            c.x2[k]
        );
    }
    assert!(c.x1.iter().fold(0.0f64, |m, v| m.max(*v)) > 0.5 * p.rise_force);
}

#[test]
fn long_constant_high_converges_to_base_plus_rise_force() {
    let p = params(0.03);
    let n = 24_000; // 120 s
    let ling = LinguisticInput::new(vec![mora(0.1, 200.0, Tone::High)]).unwrap();
    let c = generate(&p, &ling, &NonLinguisticInput::zeros(n), n).unwrap();
    let target = p.ln_base_f0() + p.rise_force;
    assert!((c.ln_f0[n - 1] - target).abs() < 1e-12);
    assert!((c.ln_f0[n / 2] - target).abs() < 1e-12);
    assert!((c.f0_hz(n - 1) - p.base_f0_hz * p.rise_force.exp()).abs() < 1e-9);
    // Monotone approach without overshoot.
    for k in 1..n {
        assert!(c.ln_f0[k] >= c.ln_f0[k - 1] && c.ln_f0[k] <= target + 1e-12);
    }
}

#[test]
fn tau_records_forces_at_frame_instants() {
    let p = params(0.0);
    let ling =
        LinguisticInput::new(vec![mora(0.1, 0.2, Tone::High), mora(0.2, 0.3, Tone::Low)]).unwrap();
    let n = 80;
    let nl = NonLinguisticInput::from_knots(&[(0.0, 0.1), (0.25, 0.1), (0.25, -0.05)], n).unwrap();
    let c = generate(&p, &ling, &nl, n).unwrap();
    assert_eq!(c.tau1[10], 0.1); // before the mora: n only
    assert!((c.tau1[20] - (p.rise_force + 0.1)).abs() < 1e-15); // t = 0.1 s
    assert_eq!(c.tau2[20], 0.0);
    assert!((c.tau2[40] - p.fall_force).abs() < 1e-15); // t = 0.2 s, n > 0
    assert_eq!(c.tau1[40], 0.1);
    assert!((c.tau2[55] - (p.fall_force + 0.05)).abs() < 1e-15); // t = 0.275 s, n < 0
    assert_eq!(c.tau1[55], 0.0);
    assert!((c.tau2[70] - 0.05).abs() < 1e-15); // after the moras
}

#[test]
fn from_knots_is_piecewise_linear_and_held_outside() {
    let nl =
        NonLinguisticInput::from_knots(&[(0.1, 1.0), (0.2, 3.0), (0.2, -1.0), (0.3, 0.0)], 100)
            .unwrap();
    assert_eq!(nl.len(), 100);
    assert_eq!(nl.values[0], 1.0); // held before the first knot
    assert_eq!(nl.values[20], 1.0); // t = 0.1
    assert!((nl.values[30] - 2.0).abs() < 1e-12); // t = 0.15
    assert_eq!(nl.values[40], -1.0); // jump at t = 0.2: later knot applies
    assert!((nl.values[50] + 0.5).abs() < 1e-12); // t = 0.25
    assert_eq!(nl.values[60], 0.0); // t = 0.3
    assert_eq!(nl.values[99], 0.0); // held after the last knot
    assert_eq!(
        NonLinguisticInput::from_knots(&[], 5).unwrap(),
        NonLinguisticInput::zeros(5)
    );
    assert!(matches!(
        NonLinguisticInput::from_knots(&[(0.2, 0.0), (0.1, 0.0)], 5),
        Err(F0Error::InvalidKnot { index: 1, .. })
    ));
    assert!(matches!(
        NonLinguisticInput::from_knots(&[(0.2, f64::NAN)], 5),
        Err(F0Error::InvalidKnot { index: 0, .. })
    ));
}

#[test]
fn nan_mora_time_is_rejected() {
    let err = LinguisticInput::new(vec![
        mora(0.0, 0.1, Tone::High),
        mora(0.1, f64::NAN, Tone::Low),
    ])
    .unwrap_err();
    assert!(matches!(
        err,
        F0Error::NonFiniteTime {
            index: 1,
            field: "end_s",
            ..
        }
    ));
    let err = LinguisticInput::new(vec![mora(f64::INFINITY, 0.1, Tone::High)]).unwrap_err();
    assert!(matches!(
        err,
        F0Error::NonFiniteTime {
            index: 0,
            field: "start_s",
            ..
        }
    ));
    // generate validates too (the field is public).
    let ling = LinguisticInput {
        moras: vec![mora(f64::NAN, 0.1, Tone::High)],
    };
    let n = 10;
    assert!(generate(&params(0.0), &ling, &NonLinguisticInput::zeros(n), n).is_err());
}

#[test]
fn overlapping_or_reversed_moras_are_rejected() {
    let err = LinguisticInput::new(vec![mora(0.0, 0.2, Tone::High), mora(0.15, 0.3, Tone::Low)])
        .unwrap_err();
    assert!(matches!(err, F0Error::Overlap { index: 1, .. }));
    let err = LinguisticInput::new(vec![mora(0.3, 0.2, Tone::High)]).unwrap_err();
    assert!(matches!(err, F0Error::ReversedMora { index: 0, .. }));
    // Touching and empty moras are fine.
    assert!(
        LinguisticInput::new(vec![
            mora(0.0, 0.2, Tone::High),
            mora(0.2, 0.2, Tone::Low),
            mora(0.2, 0.3, Tone::Low),
        ])
        .is_ok()
    );
}

#[test]
fn invalid_speaker_params_are_rejected_naming_the_field() {
    type Breaker = fn(&mut SpeakerParams);
    let cases: [(&str, Breaker); 7] = [
        ("rise_rate", |p| p.rise_rate = -20.0),
        ("fall_rate", |p| p.fall_rate = -1.0),
        ("fall_rate", |p| p.fall_rate = 0.0),
        ("base_f0_hz", |p| p.base_f0_hz = f64::NAN),
        ("rise_force", |p| p.rise_force = -0.1),
        ("fall_force", |p| p.fall_force = f64::INFINITY),
        ("lead_s", |p| p.lead_s = -0.01),
    ];
    let n = 10;
    for (name, break_it) in cases {
        let mut p = SpeakerParams::default();
        break_it(&mut p);
        match p.validate() {
            Err(F0Error::OutOfRange { field, .. }) => assert_eq!(field, name),
            other => panic!("{name}: expected OutOfRange, got {other:?}"),
        }
        let r = generate(&p, &sample_moras(), &NonLinguisticInput::zeros(n), n);
        assert!(matches!(r, Err(F0Error::OutOfRange { field, .. }) if field == name));
    }
    // Implausible but finite values are refused too, naming field, value and range.
    let p = SpeakerParams {
        base_f0_hz: 30000.0,
        ..SpeakerParams::default()
    };
    let text = p.validate().unwrap_err().to_string();
    assert!(
        text.contains("base_f0_hz") && text.contains("30000") && text.contains("1000 Hz"),
        "{text}"
    );
    let p = SpeakerParams {
        rise_force: 40.0,
        ..SpeakerParams::default()
    };
    let text = p.validate().unwrap_err().to_string();
    assert!(
        text.contains("rise_force") && text.contains("log-Hz"),
        "{text}"
    );
    // The bounds themselves are accepted.
    for (i, bound) in SPEAKER_BOUNDS.iter().enumerate() {
        for value in [bound.min, bound.max] {
            let mut p = SpeakerParams::default();
            let field = match i {
                0 => &mut p.base_f0_hz,
                1 => &mut p.rise_force,
                2 => &mut p.fall_force,
                3 => &mut p.rise_rate,
                4 => &mut p.fall_rate,
                _ => &mut p.lead_s,
            };
            *field = value;
            p.validate().unwrap();
        }
    }
    assert!(matches!(
        frame_response(-3.0, &[0.0]),
        Err(F0Error::InvalidParam { field: "w", .. })
    ));
}

#[test]
fn bad_nonlinguistic_input_is_rejected() {
    let p = SpeakerParams::default();
    let ling = sample_moras();
    assert_eq!(
        generate(&p, &ling, &NonLinguisticInput::zeros(9), 10),
        Err(F0Error::LengthMismatch {
            expected: 10,
            got: 9
        })
    );
    let mut nl = NonLinguisticInput::zeros(10);
    nl.values[3] = f64::NAN;
    assert!(matches!(
        generate(&p, &ling, &nl, 10),
        Err(F0Error::NonFiniteForce { frame: 3, .. })
    ));
    assert!(NonLinguisticInput::from_values(vec![0.0, f64::INFINITY]).is_err());
}

#[test]
fn default_params_are_valid_and_roundtrip_through_serde() {
    let p = SpeakerParams::default();
    p.validate().unwrap();
    let json = serde_json::to_string(&p).unwrap();
    let back: SpeakerParams = serde_json::from_str(&json).unwrap();
    assert_eq!(back, p);
    // Missing fields take defaults; unknown fields are rejected.
    let partial: SpeakerParams = serde_json::from_str(r#"{"base_f0_hz": 180.0}"#).unwrap();
    assert_eq!(partial.base_f0_hz, 180.0);
    assert_eq!(partial.rise_rate, p.rise_rate);
    assert!(serde_json::from_str::<SpeakerParams>(r#"{"rise_rat": 1.0}"#).is_err());
}

#[test]
fn zero_frames_gives_empty_contour() {
    let c = generate(
        &SpeakerParams::default(),
        &sample_moras(),
        &NonLinguisticInput::zeros(0),
        0,
    )
    .unwrap();
    assert!(c.is_empty());
}

#[test]
fn a_contour_out_of_range_names_the_frame_and_its_parts() {
    let p = SpeakerParams {
        base_f0_hz: 900.0,
        rise_force: 2.0,
        ..SpeakerParams::default()
    };
    let ling = sample_moras();
    let n_frames = 260;
    let nl = NonLinguisticInput::from_values(vec![1.5; n_frames]).unwrap();
    let c = generate(&p, &ling, &nl, n_frames).unwrap();
    let err = c
        .check_range(&p, &nl, 0.0, PLAUSIBLE_F0_HZ, |_| true)
        .unwrap_err();
    let F0Error::ContourOutOfRange {
        frame, f0_hz, n, ..
    } = err
    else {
        panic!("{err:?}");
    };
    assert!(f0_hz > PLAUSIBLE_F0_HZ.1 && n == 1.5, "{err:?}");
    assert!(err.to_string().contains("base_f0_hz = 900 Hz"), "{err}");
    // Frames not checked (unvoiced ones, say) do not count.
    assert!(
        c.check_range(&p, &nl, 0.0, PLAUSIBLE_F0_HZ, |k| k < frame)
            .is_ok()
    );
    // The default voice stays inside.
    let d = SpeakerParams::default();
    let z = NonLinguisticInput::zeros(n_frames);
    let c = generate(&d, &ling, &z, n_frames).unwrap();
    c.check_range(&d, &z, 0.0, PLAUSIBLE_F0_HZ, |_| true)
        .unwrap();
}

#[test]
fn per_mora_gains_scale_each_moras_force_exactly() {
    let ling = sample_moras();
    let p = params(0.03);
    let n = NonLinguisticInput::zeros(200);
    let count = ling.moras.len();
    // All gains 1: the plain model, to the bit.
    let ones = vec![1.0; count];
    assert_eq!(
        generate_with_gains(&p, &ling, &ones, &n, 200).unwrap(),
        generate(&p, &ling, &n, 200).unwrap()
    );
    // Gains g: the response is linear in each mora's force, so it equals the weighted
    // responses of mora_response.
    let gains: Vec<f64> = (0..count).map(|i| 0.5 + 0.3 * i as f64).collect();
    let c = generate_with_gains(&p, &ling, &gains, &n, 200).unwrap();
    let high = mora_response(&p, &ling, Tone::High, &gains, 200).unwrap();
    let low = mora_response(&p, &ling, Tone::Low, &gains, 200).unwrap();
    for k in 0..200 {
        let want = p.ln_base_f0() + p.rise_force * high[k] - p.fall_force * low[k];
        assert!((c.ln_f0[k] - want).abs() < 1e-12, "frame {k}");
    }
    // Wrong count, negative or NaN gains: errors naming the problem.
    assert!(matches!(
        generate_with_gains(&p, &ling, &ones[1..], &n, 200),
        Err(F0Error::GainCount { .. })
    ));
    let mut bad = ones.clone();
    bad[2] = -0.1;
    assert!(matches!(
        generate_with_gains(&p, &ling, &bad, &n, 200),
        Err(F0Error::BadGain { index: 2, .. })
    ));
    bad[2] = f64::NAN;
    assert!(mora_response(&p, &ling, Tone::High, &bad, 200).is_err());
}

#[test]
fn per_mora_forces_drive_each_channel_even_where_the_speakers_own_is_zero() {
    let ling = sample_moras();
    let mut p = params(0.03);
    let n = NonLinguisticInput::zeros(200);
    let count = ling.moras.len();
    // Forces of each mora's tone times the gains: the gains' contour.
    let gains: Vec<f64> = (0..count).map(|i| 0.5 + 0.3 * i as f64).collect();
    let forces: Vec<f64> = ling
        .moras
        .iter()
        .zip(&gains)
        .map(|(m, g)| {
            g * match m.tone {
                Tone::High => p.rise_force,
                Tone::Low => p.fall_force,
            }
        })
        .collect();
    assert_eq!(
        generate_with_forces(&p, &ling, &forces, &n, 200).unwrap(),
        generate_with_gains(&p, &ling, &gains, &n, 200).unwrap()
    );
    // With the speaker's A_L at 0 a gain cannot make a fall; a force can, the same one.
    let with_fall = generate_with_forces(&p, &ling, &forces, &n, 200).unwrap();
    p.fall_force = 0.0;
    let c = generate_with_forces(&p, &ling, &forces, &n, 200).unwrap();
    assert_eq!(c, with_fall);
    assert!(c.x2.iter().any(|&x| x > 0.01));
    assert!(
        generate_with_gains(&p, &ling, &gains, &n, 200)
            .unwrap()
            .x2
            .iter()
            .all(|&x| x == 0.0)
    );
    // A negative force drives its channel the other way: the contour is linear in it.
    let low = ling.moras.iter().position(|m| m.tone == Tone::Low).unwrap();
    let mut one = vec![0.0; count];
    one[low] = 0.2;
    let up = generate_with_forces(&p, &ling, &one, &n, 200).unwrap();
    one[low] = -0.2;
    let down = generate_with_forces(&p, &ling, &one, &n, 200).unwrap();
    assert!(up.x2.iter().any(|&x| x > 0.01));
    for (a, b) in up.x2.iter().zip(&down.x2) {
        assert!((a + b).abs() < 1e-12);
    }
    // A force that is not finite is refused.
    let mut bad = forces.clone();
    bad[1] = f64::NAN;
    assert!(matches!(
        generate_with_forces(&p, &ling, &bad, &n, 200),
        Err(F0Error::BadGain { index: 1, .. })
    ));
}
