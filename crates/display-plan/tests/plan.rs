//! Measured properties of the display plan.

use omokage_display_plan::{
    ARKIT_UNITS, BLINK_RECIPE, DisplayPlan, Hints, PhonemeTiming, PlanConfig, PlanError,
    PlanExport, Shape, Weights,
};

/// Contiguous timings from (symbol, duration) pairs, starting at 0.
fn seq(items: &[(&str, f64)]) -> Vec<PhonemeTiming> {
    let mut t = 0.0;
    items
        .iter()
        .map(|&(s, d)| {
            let p = PhonemeTiming::new(s, t, t + d);
            t += d;
            p
        })
        .collect()
}

/// "a ma mi mu me mo" with realistic durations.
fn amamimumemo() -> Vec<PhonemeTiming> {
    seq(&[
        ("sil", 0.30),
        ("a", 0.10),
        ("m", 0.07),
        ("a", 0.10),
        ("m", 0.065),
        ("i", 0.09),
        ("m", 0.07),
        ("u", 0.09),
        ("m", 0.065),
        ("e", 0.10),
        ("m", 0.07),
        ("o", 0.12),
        ("sil", 0.30),
    ])
}

fn vowel_shape(s: &str) -> Option<Shape> {
    Some(match s {
        "a" => Shape::A,
        "i" => Shape::I,
        "u" => Shape::U,
        "e" => Shape::E,
        "o" => Shape::O,
        _ => return None,
    })
}

fn mid(p: &PhonemeTiming) -> f64 {
    0.5 * (p.start_s + p.end_s)
}

fn check_vowels_and_closures(cfg: &PlanConfig) {
    let ph = amamimumemo();
    let plan = DisplayPlan::new(&ph, cfg).unwrap();
    let lead = cfg.anticipation_s;
    let mut vowels = 0;
    let mut closures = 0;
    for p in &ph {
        let t = mid(p) - lead;
        let w = plan.sample(t);
        if let Some(v) = vowel_shape(&p.symbol) {
            assert_eq!(w.dominant(), Some(v), "{} at {t}: {w:?}", p.symbol);
            vowels += 1;
        } else if p.symbol == "m" {
            assert!(w.m >= 0.9, "m closure at {t}: m = {}", w.m);
            closures += 1;
        }
    }
    assert_eq!((vowels, closures), (6, 5));
}

#[test]
fn vowels_dominate_and_lips_close_at_led_centres() {
    check_vowels_and_closures(&PlanConfig::default());
}

#[test]
fn vowels_dominate_and_lips_close_at_acoustic_centres_without_lead() {
    check_vowels_and_closures(&PlanConfig {
        anticipation_s: 0.0,
        ..PlanConfig::default()
    });
}

/// The time of the maximum of `f` on a 0.5 ms grid over `[a, b]`.
fn argmax(a: f64, b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let n = ((b - a) / 0.0005).round() as usize;
    let mut best = (a, f64::NEG_INFINITY);
    for k in 0..=n {
        let t = a + k as f64 * 0.0005;
        let v = f(t);
        if v > best.1 {
            best = (t, v);
        }
    }
    best.0
}

#[test]
fn a_peaks_one_anticipation_before_its_centre() {
    for lead in [0.040, 0.025, 0.0] {
        let cfg = PlanConfig {
            anticipation_s: lead,
            ..PlanConfig::default()
        };
        let ph = amamimumemo();
        let plan = DisplayPlan::new(&ph, &cfg).unwrap();
        // The "a" of "ma" (index 3), between two closures.
        let c = mid(&ph[3]);
        let peak = argmax(c - 0.1, c + 0.1, |t| plan.sample(t).a);
        let before = c - peak;
        assert!(
            (before - lead).abs() <= 0.015,
            "lead {lead}: a peaks {before} s before its centre"
        );
    }
}

#[test]
fn pause_returns_to_rest() {
    let ph = seq(&[
        ("sil", 0.2),
        ("k", 0.06),
        ("a", 0.1),
        ("pau", 0.3),
        ("a", 0.1),
        ("o", 0.1),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &PlanConfig::default()).unwrap();
    let w = plan.sample(mid(&ph[3]));
    assert!(w.rest >= 0.9, "rest in the pause: {w:?}");
    // And speech around it is not at rest.
    assert!(plan.sample(mid(&ph[2]) - 0.04).rest < 0.3);
    // Before and after the plan: rest.
    assert!(plan.sample(-1.0).rest > 0.999);
    assert!(plan.sample(plan.duration_s() + 1.0).rest > 0.999);
}

#[test]
fn n_before_m_closes_the_lips_and_before_t_does_not() {
    let cfg = PlanConfig::default();
    let lead = cfg.anticipation_s;
    // sanma
    let ph = seq(&[
        ("sil", 0.2),
        ("s", 0.08),
        ("a", 0.1),
        ("N", 0.08),
        ("m", 0.07),
        ("a", 0.12),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &cfg).unwrap();
    let n = &ph[3];
    let w = plan.sample(mid(n) - lead);
    assert!(w.m >= 0.9, "N before m: {w:?}");
    // Closed all the way from N's middle to m's middle.
    let (a, b) = (mid(n) - lead, mid(&ph[4]) - lead);
    for k in 0..=20 {
        let t = a + (b - a) * k as f64 / 20.0;
        assert!(plan.sample(t).m >= 0.9, "closure broken at {t}");
    }
    // santa: N stays slightly open (N shape), no closure.
    let ph = seq(&[
        ("sil", 0.2),
        ("s", 0.08),
        ("a", 0.1),
        ("N", 0.08),
        ("t", 0.07),
        ("a", 0.12),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &cfg).unwrap();
    let w = plan.sample(mid(&ph[3]) - lead);
    assert!(w.m < 0.05, "N before t must not close: {w:?}");
    assert_eq!(w.dominant(), Some(Shape::N), "{w:?}");
}

#[test]
fn geminate_before_p_keeps_the_lips_closed() {
    let cfg = PlanConfig::default();
    let lead = cfg.anticipation_s;
    // kappa
    let ph = seq(&[
        ("sil", 0.2),
        ("k", 0.06),
        ("a", 0.1),
        ("cl", 0.1),
        ("p", 0.04),
        ("a", 0.12),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &cfg).unwrap();
    let (a, b) = (ph[3].start_s, ph[4].end_s);
    let (a, b) = (a + 0.1 * (b - a) - lead, b - 0.1 * (b - a) - lead);
    for k in 0..=40 {
        let t = a + (b - a) * k as f64 / 40.0;
        let w = plan.sample(t);
        assert!(w.m >= 0.9, "cl+p closure at {t}: {w:?}");
    }
    // katta: the geminate before t does not close the lips.
    let ph = seq(&[
        ("sil", 0.2),
        ("k", 0.06),
        ("a", 0.1),
        ("cl", 0.1),
        ("t", 0.04),
        ("a", 0.12),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &cfg).unwrap();
    assert!(plan.sample(mid(&ph[3]) - lead).m < 0.05);
}

#[test]
fn long_vowel_keeps_its_shape_and_glides_and_f_show() {
    let cfg = PlanConfig::default();
    let lead = cfg.anticipation_s;
    // o o k i i (ookii), then wa, ya, fu.
    let ph = seq(&[
        ("sil", 0.2),
        ("o", 0.1),
        ("o", 0.1),
        ("k", 0.06),
        ("i", 0.1),
        ("i", 0.1),
        ("w", 0.06),
        ("a", 0.1),
        ("y", 0.06),
        ("a", 0.1),
        ("f", 0.07),
        ("u", 0.1),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &cfg).unwrap();
    for (i, j, shape) in [(1, 2, Shape::O), (4, 5, Shape::I)] {
        let (a, b) = (mid(&ph[i]) - lead, mid(&ph[j]) - lead);
        for k in 0..=20 {
            let t = a + (b - a) * k as f64 / 20.0;
            let w = plan.sample(t);
            assert!(w.get(shape) >= 0.8, "long vowel at {t}: {w:?}");
        }
    }
    for (i, shape) in [(6, Shape::W), (8, Shape::Y), (10, Shape::F)] {
        let w = plan.sample(mid(&ph[i]) - lead);
        assert_eq!(w.dominant(), Some(shape), "{}: {w:?}", ph[i].symbol);
    }
}

#[test]
fn devoiced_vowels_are_weaker() {
    let cfg = PlanConfig::default();
    let lead = cfg.anticipation_s;
    let make = |u: &str| {
        seq(&[
            ("sil", 0.2),
            ("d", 0.05),
            ("e", 0.1),
            ("s", 0.09),
            (u, 0.07),
            ("sil", 0.2),
        ])
    };
    let voiced = DisplayPlan::new(&make("u"), &cfg).unwrap();
    let devoiced = DisplayPlan::new(&make("U"), &cfg).unwrap();
    let t = mid(&make("u")[4]) - lead;
    let (v, d) = (voiced.sample(t).u, devoiced.sample(t).u);
    assert!(d > 0.05 && d < 0.6 * v, "voiced u {v}, devoiced {d}");
}

fn all_symbols() -> Vec<PhonemeTiming> {
    let syms = [
        "sil", "a", "i", "u", "e", "o", "A", "I", "U", "E", "O", "N", "cl", "pau", "k", "g", "s",
        "z", "t", "d", "n", "h", "b", "p", "m", "y", "r", "w", "ky", "gy", "ny", "hy", "by", "py",
        "my", "ry", "sh", "ch", "ts", "j", "f", "v", "dy", "ty", "kw", "gw", "zy", "sil",
    ];
    // Irregular durations, 5 - 180 ms.
    let items: Vec<(&str, f64)> = syms
        .iter()
        .enumerate()
        .map(|(i, s)| (*s, 0.005 + ((i * 37) % 18) as f64 * 0.01))
        .collect();
    seq(&items)
}

#[test]
fn weights_are_finite_bounded_and_sum_to_one() {
    let ph = all_symbols();
    let plan = DisplayPlan::new(&ph, &PlanConfig::default()).unwrap();
    let mut t = -0.5;
    while t < plan.duration_s() + 0.5 {
        let w = plan.sample(t);
        let all = [w.rest, w.blink]
            .into_iter()
            .chain(w.mouth())
            .collect::<Vec<_>>();
        assert!(
            all.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)),
            "{t}: {w:?}"
        );
        assert!((w.rest + w.mouth_sum() - 1.0).abs() < 1e-9, "{t}: {w:?}");
        for v in w.arkit().values() {
            assert!(v.is_finite() && (0.0..=1.0).contains(v));
        }
        t += 0.001;
    }
}

fn long_plan(seconds: f64, cfg: &PlanConfig) -> DisplayPlan {
    let pattern = [
        ("k", 0.06),
        ("a", 0.1),
        ("m", 0.07),
        ("i", 0.09),
        ("s", 0.08),
        ("o", 0.1),
        ("N", 0.07),
        ("d", 0.05),
        ("e", 0.1),
        ("pau", 0.25),
    ];
    let mut items = vec![("sil", 0.3)];
    let mut t = 0.3;
    while t < seconds - 0.3 {
        for &(s, d) in &pattern {
            items.push((s, d));
            t += d;
        }
    }
    items.push(("sil", 0.3));
    DisplayPlan::new(&seq(&items), cfg).unwrap()
}

#[test]
fn blinks_every_two_to_six_seconds_deterministically() {
    let cfg = PlanConfig::default();
    let plan = long_plan(30.0, &cfg);
    let n = plan.blink_times_s().len();
    assert!((5..=15).contains(&n), "{n} blinks in 30 s");
    for w in plan.blink_times_s().windows(2) {
        let gap = w[1] - w[0];
        assert!((2.0..=6.0).contains(&gap), "blink gap {gap}");
    }
    // Deterministic for a seed, different for another.
    let again = long_plan(30.0, &cfg);
    assert_eq!(plan.blink_times_s(), again.blink_times_s());
    let other = long_plan(
        30.0,
        &PlanConfig {
            seed: 7,
            ..PlanConfig::default()
        },
    );
    assert_ne!(plan.blink_times_s(), other.blink_times_s());
    // The curve: closed (>= 0.99) within each blink, open between blinks.
    let frames = plan.frames(100.0).unwrap();
    let closed: Vec<f64> = frames
        .iter()
        .filter(|f| f.weights.blink >= 0.99)
        .map(|f| f.t_s)
        .collect();
    for &b in plan.blink_times_s() {
        assert!(
            closed.iter().any(|&t| t >= b && t <= b + 0.15),
            "blink at {b}"
        );
    }
    let open = frames.iter().filter(|f| f.weights.blink == 0.0).count();
    assert!(open as f64 > 0.9 * frames.len() as f64);
    // Over many seeds the mean interval is about 4 s.
    let total: usize = (0..40)
        .map(|seed| {
            long_plan(
                30.0,
                &PlanConfig {
                    seed,
                    ..cfg.clone()
                },
            )
            .blink_times_s()
            .len()
        })
        .sum();
    let mean = total as f64 / 40.0;
    assert!((6.0..=9.0).contains(&mean), "mean {mean} blinks per 30 s");
}

#[test]
fn head_pose_is_bounded_and_smooth() {
    let cfg = PlanConfig::default();
    let plan = long_plan(30.0, &cfg);
    let frames = plan.frames(25.0).unwrap();
    let deg = |r: f64| r.to_degrees();
    let mut max_step: f64 = 0.0;
    let mut max_abs = [0.0f64; 3];
    for (k, f) in frames.iter().enumerate() {
        let h = [f.head.yaw_rad, f.head.pitch_rad, f.head.roll_rad].map(deg);
        for i in 0..3 {
            max_abs[i] = max_abs[i].max(h[i].abs());
        }
        if k > 0 {
            let p = frames[k - 1].head;
            let q = [p.yaw_rad, p.pitch_rad, p.roll_rad].map(deg);
            for i in 0..3 {
                max_step = max_step.max((h[i] - q[i]).abs());
            }
        }
    }
    assert!(max_abs[0] <= 2.0 + 1e-9 && max_abs[1] <= 2.0 + 1e-9 && max_abs[2] <= 1.0 + 1e-9);
    // It does move.
    assert!(
        max_abs[0] > 0.3 && max_abs[1] > 0.3 && max_abs[2] > 0.15,
        "{max_abs:?}"
    );
    assert!(
        max_step <= 0.35,
        "max per-frame change {max_step} deg at 25 fps"
    );
}

#[test]
fn the_gaze_holds_the_camera_with_small_quick_saccades() {
    let cfg = PlanConfig::default();
    let plan = long_plan(60.0, &cfg);
    let bound = cfg.saccade_deg;
    // Sampled every 5 ms: bounded, on the camera much of the time, and every change
    // of fixation a jump of at most 40 ms between holds of at least half a second.
    let (mut on, mut n) = (0usize, 0usize);
    let mut moving_since: Option<f64> = None;
    let mut last_jump_end = -1.0f64;
    let mut jumps = 0;
    let mut prev = plan.gaze(0.0);
    for k in 1..12_000 {
        let t = k as f64 * 0.005;
        let g = plan.gaze(t);
        let (yaw, pitch) = (g.yaw_rad.to_degrees(), g.pitch_rad.to_degrees());
        assert!(
            yaw.abs() <= bound + 1e-9 && pitch.abs() <= 0.5 * bound + 1e-9,
            "{g:?} at {t}"
        );
        n += 1;
        if yaw == 0.0 && pitch == 0.0 {
            on += 1;
        }
        let moved = g != prev;
        match (moved, moving_since) {
            (true, None) => {
                assert!(
                    t - last_jump_end >= 0.45,
                    "fixation held only {} s at {t}",
                    t - last_jump_end
                );
                moving_since = Some(t);
            }
            (false, Some(s)) => {
                assert!(t - s <= 0.05 + 1e-9, "saccade took {} s at {t}", t - s);
                moving_since = None;
                last_jump_end = t;
                jumps += 1;
            }
            _ => {}
        }
        prev = g;
    }
    let frac = on as f64 / n as f64;
    assert!(
        (0.25..0.75).contains(&frac),
        "on the camera {frac:.2} of the time"
    );
    assert!((25..=130).contains(&jumps), "{jumps} saccades in 60 s");
    // Deterministic; another seed looks elsewhere; off means straight at the camera.
    assert_eq!(long_plan(60.0, &cfg).gaze(7.3), plan.gaze(7.3));
    let other = long_plan(
        60.0,
        &PlanConfig {
            seed: 9,
            ..cfg.clone()
        },
    );
    assert!((0..600).any(|k| other.gaze(k as f64 * 0.1) != plan.gaze(k as f64 * 0.1)));
    let still = long_plan(
        60.0,
        &PlanConfig {
            saccades: false,
            ..cfg
        },
    );
    assert!((0..600).all(|k| still.gaze(k as f64 * 0.1) == Default::default()));
}

#[test]
fn nod_hints_dip_the_head() {
    let ph = amamimumemo();
    let cfg = PlanConfig {
        nod_at_sentence_starts: false,
        ..PlanConfig::default()
    };
    let plain = DisplayPlan::new(&ph, &cfg).unwrap();
    let hinted = DisplayPlan::with_hints(
        &ph,
        &cfg,
        &Hints {
            nod_times_s: vec![0.8],
        },
    )
    .unwrap();
    // Nod starts 0.1 s before the hint and peaks half-way through its 0.5 s.
    let t = 0.8 - 0.1 + 0.25;
    let dip = hinted.head_pose(t).pitch_rad - plain.head_pose(t).pitch_rad;
    assert!(
        (dip.to_degrees() - 0.8).abs() < 1e-9,
        "nod {}",
        dip.to_degrees()
    );
    assert_eq!(hinted.head_pose(0.5), plain.head_pose(0.5));
}

#[test]
fn rhubarb_tsv_starts_at_zero_without_repeats() {
    let ph = amamimumemo();
    let plan = DisplayPlan::new(&ph, &PlanConfig::default()).unwrap();
    let tsv = plan.to_rhubarb_tsv();
    let rows: Vec<(f64, char)> = tsv
        .lines()
        .map(|l| {
            let (t, c) = l.split_once('\t').unwrap();
            (t.parse().unwrap(), c.chars().next().unwrap())
        })
        .collect();
    assert_eq!(rows[0].0, 0.0);
    for w in rows.windows(2) {
        assert_ne!(w[0].1, w[1].1, "repeat in {tsv}");
        assert!(w[1].0 > w[0].0, "times not increasing in {tsv}");
    }
    let letters: String = rows.iter().map(|r| r.1).collect();
    // sil a m a m i m u m e m o sil
    assert_eq!(letters, "XDADABAFACAEX", "{tsv}");
    assert!(rows.iter().all(|r| "ABCDEFGHX".contains(r.1)));
    // Repeats collapse: long vowels, N + m, cl + p.
    let ph = seq(&[
        ("sil", 0.2),
        ("a", 0.1),
        ("a", 0.1),
        ("N", 0.08),
        ("m", 0.07),
        ("a", 0.1),
        ("cl", 0.1),
        ("p", 0.05),
        ("a", 0.1),
        ("r", 0.04),
        ("i", 0.1),
        ("f", 0.08),
        ("u", 0.1),
        ("sil", 0.2),
    ]);
    let plan = DisplayPlan::new(&ph, &PlanConfig::default()).unwrap();
    let letters: String = plan.rhubarb_cues().iter().map(|c| c.1).collect();
    assert_eq!(letters, "XDADADHBGFX");
    // Leads the audio by the anticipation.
    assert!((plan.rhubarb_cues()[1].0 - (0.2 - 0.04)).abs() < 1e-9);
}

#[test]
fn json_round_trips_and_maps_to_arkit() {
    let ph = amamimumemo();
    let plan = DisplayPlan::new(&ph, &PlanConfig::default()).unwrap();
    let export = plan.export(25.0).unwrap();
    assert_eq!(
        export.frames.len(),
        (plan.duration_s() * 25.0).ceil() as usize
    );
    let text = plan.to_json(25.0).unwrap();
    let back = PlanExport::from_json(&text).unwrap();
    assert_eq!(back, export);
    assert_eq!(back.to_json().unwrap(), text);
    // The generic fields are there by name.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let f0 = &v["frames"][10];
    for k in ["t", "weights", "arkit", "head"] {
        assert!(f0.get(k).is_some(), "{k}");
    }
    for k in [
        "rest", "a", "i", "u", "e", "o", "m", "N", "w", "y", "f", "blink",
    ] {
        assert!(f0["weights"].get(k).is_some(), "{k}");
    }
    for k in ARKIT_UNITS {
        assert!(f0["arkit"].get(k).is_some(), "{k}");
    }
    // ARKit = weights x recipes: a frame at the first "a" opens the jaw.
    let w = plan.sample(mid(&ph[1]) - 0.04);
    let ar = w.arkit();
    let expect: f64 = Shape::ALL
        .iter()
        .map(|s| {
            w.get(*s)
                * s.recipe()
                    .iter()
                    .find(|r| r.0 == "jawOpen")
                    .map_or(0.0, |r| r.1)
        })
        .sum();
    assert!((ar["jawOpen"] - expect).abs() < 1e-12 && ar["jawOpen"] > 0.4);
}

#[test]
fn recipes_match_the_generic_head_asset() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/generic-head/head.json"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let shapes = v["mouth_shapes"].as_array().unwrap();
    let find = |name: &str| {
        let s = shapes.iter().find(|s| s["name"] == name).unwrap();
        let mut r: Vec<(String, f64)> = s["recipe"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
            .collect();
        r.sort_by(|a, b| a.0.cmp(&b.0));
        r
    };
    for s in Shape::ALL {
        let mut ours: Vec<(String, f64)> = s
            .recipe()
            .iter()
            .map(|(k, v)| (k.to_string(), *v))
            .collect();
        ours.sort_by(|a, b| a.0.cmp(&b.0));
        assert_eq!(ours, find(s.name()), "{}", s.name());
    }
    let mut blink: Vec<(String, f64)> = BLINK_RECIPE
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .collect();
    blink.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(blink, find("blink"));
    assert!(find("rest").is_empty());
}

#[test]
fn bad_input_gives_typed_errors() {
    let cfg = PlanConfig::default();
    assert!(matches!(DisplayPlan::new(&[], &cfg), Err(PlanError::Empty)));
    let mut ph = amamimumemo();
    ph[3].end_s = f64::NAN;
    assert!(matches!(
        DisplayPlan::new(&ph, &cfg),
        Err(PlanError::NonFinite { index: 3, .. })
    ));
    let mut ph = amamimumemo();
    ph[4].start_s -= 0.05;
    assert!(matches!(
        DisplayPlan::new(&ph, &cfg),
        Err(PlanError::NonMonotonic { index: 4, .. })
    ));
    let mut ph = amamimumemo();
    ph[2].end_s = ph[2].start_s - 0.01;
    assert!(matches!(
        DisplayPlan::new(&ph, &cfg),
        Err(PlanError::NonMonotonic { index: 2, .. })
    ));
    let mut ph = amamimumemo();
    ph[1].symbol = "xx".into();
    ph[5].symbol = "q".into();
    ph[7].symbol = "xx".into();
    match DisplayPlan::new(&ph, &cfg) {
        Err(e @ PlanError::UnknownSymbols { .. }) => {
            let PlanError::UnknownSymbols { symbols } = &e else {
                unreachable!()
            };
            assert_eq!(symbols, &["xx", "q"]);
            assert!(e.to_string().contains("xx, q"));
        }
        other => panic!("{other:?}"),
    }
    let plan = DisplayPlan::new(&amamimumemo(), &cfg).unwrap();
    for fps in [0.0, -1.0, f64::NAN, 1001.0] {
        assert!(matches!(plan.frames(fps), Err(PlanError::BadFps(_))));
    }
    let bad = PlanConfig {
        anticipation_s: f64::NAN,
        ..PlanConfig::default()
    };
    assert!(matches!(
        DisplayPlan::new(&amamimumemo(), &bad),
        Err(PlanError::Config(_))
    ));
    let hints = Hints {
        nod_times_s: vec![f64::INFINITY],
    };
    assert!(matches!(
        DisplayPlan::with_hints(&amamimumemo(), &cfg, &hints),
        Err(PlanError::Hint(_))
    ));
}

#[test]
fn gaps_between_phonemes_rest() {
    // A 400 ms hole between phonemes with no pau: treated as rest.
    let mut ph = seq(&[("sil", 0.2), ("a", 0.1)]);
    ph.push(PhonemeTiming::new("a", 0.7, 0.8));
    ph.push(PhonemeTiming::new("sil", 0.8, 1.0));
    let plan = DisplayPlan::new(&ph, &PlanConfig::default()).unwrap();
    assert!(plan.sample(0.5).rest >= 0.9);
}

#[test]
fn ten_seconds_at_25_fps_is_fast() {
    let cfg = PlanConfig::default();
    let plan = long_plan(10.0, &cfg);
    let start = std::time::Instant::now();
    let reps = 20;
    let mut n = 0;
    for _ in 0..reps {
        n += plan.frames(25.0).unwrap().len();
    }
    let per = start.elapsed().as_secs_f64() / reps as f64;
    assert!(plan.duration_s() >= 10.0 && n >= reps * 250);
    eprintln!("10 s plan at 25 fps: {:.1} us per plan", per * 1e6);
    // Generous bound so debug builds pass; release is far under 1 ms.
    assert!(per < 0.05, "{per} s");
    let _ = Weights::default();
}
