//! Boundary error of the alignment on speech whose true boundaries are known: our own
//! synthesizer. The reference is the Mei voice at speed 1.0; each "recording" is the same
//! text made differently (speed, voice, pitch, sample rate), with its phoneme times known
//! exactly. Also: a different sentence, silence and noise are flagged unreliable.
//!
//! Run with `--nocapture` to see the table.

use std::sync::OnceLock;

use omokage::styles::default_style;
use omokage::{Engine, SayOptions, Speech};
use omokage_align::{
    AlignConfig, Alignment, Distance, MfccConfig, StepPattern, align, align_audio, mfcc,
};
use omokage_data::{Cache, StderrProgress, Voice};

const SENTENCES: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定です。",
    "彼女は毎朝六時に起きて、公園を走ります。",
    "ありがとうございました。",
];

fn engine(voice: Voice) -> Engine {
    let cache = Cache::new(None).expect("cache folder");
    let dict = cache
        .dictionary(&StderrProgress::new())
        .expect("dictionary");
    let file = cache.voice(voice, &StderrProgress::new()).expect("voice");
    Engine::load(&dict, &file).expect("engine")
}

fn mei() -> &'static Engine {
    static E: OnceLock<Engine> = OnceLock::new();
    E.get_or_init(|| engine(Voice::Mei))
}

fn nitech() -> &'static Engine {
    static E: OnceLock<Engine> = OnceLock::new();
    E.get_or_init(|| engine(Voice::Nitech))
}

fn say(engine: &Engine, voice: &str, text: &str, speed: f64, shift: f64) -> Speech {
    let options = SayOptions {
        style: default_style(voice),
        speed,
        pitch_shift_semitones: shift,
    };
    engine.say(text, &options).expect("synthesis")
}

fn samples(speech: &Speech) -> Vec<f64> {
    speech.samples.iter().map(|&s| f64::from(s)).collect()
}

/// Internal phoneme boundaries (every phoneme's start but the first), seconds.
fn boundaries(speech: &Speech) -> Vec<f64> {
    speech.plan.phonemes[1..]
        .iter()
        .map(|p| p.start_s)
        .collect()
}

/// 48 kHz -> 16 kHz by a 3-tap mean then every third sample (crude, but the test is about
/// a different rate, not about resampling quality).
fn to_16k(x: &[f64]) -> Vec<f64> {
    x.chunks(3)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect()
}

struct Case {
    name: &'static str,
    recordings: Vec<(Vec<f64>, u32, Vec<f64>)>,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// How one configuration is run.
enum Run {
    /// `align_audio` (warp search) with these settings.
    Audio(MfccConfig, AlignConfig),
    /// Plain `align` on unwarped features.
    Plain(MfccConfig, AlignConfig),
}

impl Run {
    fn align(&self, rec: &[f64], rate: u32, reference: &[f64], ref_b: &[f64]) -> Alignment {
        match self {
            Run::Audio(m, a) => align_audio(rec, rate, reference, 48_000, ref_b, m, a),
            Run::Plain(m, a) => align(&mfcc(rec, rate, m), &mfcc(reference, 48_000, m), ref_b, a),
        }
        .expect("align")
    }
}

struct Measured {
    mean: f64,
    median: f64,
    p90: f64,
    all_reliable: bool,
    worst_ratio: f64,
    warps: Vec<f64>,
    count: usize,
}

/// Absolute boundary errors in ms over all sentences of a case.
fn measure(refs: &[(Vec<f64>, Vec<f64>)], case: &Case, run: &Run) -> Measured {
    let mut errs = Vec::new();
    let mut all_reliable = true;
    let mut worst_ratio: f64 = 0.0;
    let mut warps = Vec::new();
    for ((reference, ref_b), (rec, rate, truth)) in refs.iter().zip(&case.recordings) {
        let a = run.align(rec, *rate, reference, ref_b);
        all_reliable &= a.report.reliable;
        worst_ratio = worst_ratio.max(a.report.cost_ratio);
        warps.push(a.warp);
        assert_eq!(a.boundaries_s.len(), truth.len());
        errs.extend(
            a.boundaries_s
                .iter()
                .zip(truth)
                .map(|(e, t)| (e - t).abs() * 1000.0),
        );
    }
    errs.sort_by(f64::total_cmp);
    Measured {
        mean: errs.iter().sum::<f64>() / errs.len() as f64,
        median: percentile(&errs, 0.5),
        p90: percentile(&errs, 0.9),
        all_reliable,
        worst_ratio,
        warps,
        count: errs.len(),
    }
}

#[test]
fn boundary_error_on_synthetic_speech_with_known_times() {
    let refs: Vec<(Vec<f64>, Vec<f64>)> = SENTENCES
        .iter()
        .map(|text| {
            let s = say(mei(), "mei", text, 1.0, 0.0);
            (samples(&s), boundaries(&s))
        })
        .collect();
    let make = |name: &'static str, f: &dyn Fn(&str) -> Speech, down: bool| {
        let recordings = SENTENCES
            .iter()
            .zip(&refs)
            .map(|(text, (_, ref_b))| {
                let s = f(text);
                let b = boundaries(&s);
                assert_eq!(b.len(), ref_b.len(), "same phonemes for {text}");
                let x = samples(&s);
                if down {
                    (to_16k(&x), 16_000, b)
                } else {
                    (x, s.plan.sample_rate_hz, b)
                }
            })
            .collect();
        Case { name, recordings }
    };
    let cases = [
        make(
            "mei speed 0.85",
            &|t| say(mei(), "mei", t, 0.85, 0.0),
            false,
        ),
        make("mei speed 1.2", &|t| say(mei(), "mei", t, 1.2, 0.0), false),
        make(
            "mei pitch +4 st",
            &|t| say(mei(), "mei", t, 1.0, 4.0),
            false,
        ),
        make(
            "mei speed 0.85, 16 kHz",
            &|t| say(mei(), "mei", t, 0.85, 0.0),
            true,
        ),
        make(
            "nitech speed 1.0",
            &|t| say(nitech(), "nitech", t, 1.0, 0.0),
            false,
        ),
        make(
            "nitech speed 1.2",
            &|t| say(nitech(), "nitech", t, 1.2, 0.0),
            false,
        ),
    ];

    // Configurations compared: the default first; the others are printed for the record
    // (they are why the defaults are what they are).
    let m = MfccConfig::default;
    let a = AlignConfig::default;
    let variants: Vec<(&str, Run)> = vec![
        ("default (align_audio)", Run::Audio(m(), a())),
        ("align, no warp", Run::Plain(m(), a())),
        (
            "refine ±20 ms",
            Run::Audio(
                m(),
                AlignConfig {
                    refine: true,
                    ..a()
                },
            ),
        ),
        (
            "euclidean",
            Run::Audio(
                m(),
                AlignConfig {
                    distance: Distance::Euclidean,
                    ..a()
                },
            ),
        ),
        (
            "symmetric2",
            Run::Audio(
                m(),
                AlignConfig {
                    step: StepPattern::Symmetric2,
                    ..a()
                },
            ),
        ),
        (
            "13 cepstra",
            Run::Audio(MfccConfig { cepstra: 13, ..m() }, a()),
        ),
    ];
    eprintln!(
        "\n| {:<24} | {:<22} | {:>7} | {:>7} | {:>7} | {:>8} | {:>5} |",
        "recording", "config", "mean ms", "med ms", "p90 ms", "reliable", "ratio"
    );
    let mut default_results = Vec::new();
    for case in &cases {
        for (k, (vname, run)) in variants.iter().enumerate() {
            let r = measure(&refs, case, run);
            eprintln!(
                "| {:<24} | {:<22} | {:>7.1} | {:>7.1} | {:>7.1} | {:>8} | {:>5.2} |{}",
                case.name,
                vname,
                r.mean,
                r.median,
                r.p90,
                r.all_reliable,
                r.worst_ratio,
                if k == 0 {
                    format!(" {} boundaries, warps {:?}", r.count, r.warps)
                } else {
                    String::new()
                }
            );
            if k == 0 {
                default_results.push((case.name, r));
            }
        }
    }
    for (name, r) in default_results {
        assert!(r.all_reliable, "{name}: flagged unreliable");
        let (max_med, max_mean) = if name.starts_with("nitech") {
            (12.0, 15.0)
        } else {
            (10.0, 10.0)
        };
        assert!(
            r.median < max_med,
            "{name}: median {:.1} ms >= {max_med}",
            r.median
        );
        assert!(
            r.mean < max_mean,
            "{name}: mean {:.1} ms >= {max_mean}",
            r.mean
        );
    }
}

#[test]
fn mismatched_text_silence_and_noise_are_unreliable() {
    let cfg_m = MfccConfig::default();
    let cfg = AlignConfig::default();
    let reference = say(mei(), "mei", SENTENCES[2], 1.0, 0.0);
    let ref_x = samples(&reference);
    let ref_b = boundaries(&reference);
    let dur = reference.samples.len();
    let run = |x: &[f64]| align_audio(x, 48_000, &ref_x, 48_000, &ref_b, &cfg_m, &cfg).unwrap();

    // The same text is reliable (the control), with another voice and speed too.
    let same = say(nitech(), "nitech", SENTENCES[2], 1.1, 0.0);
    let a = run(&samples(&same));
    eprintln!("same text, other voice: {:?}", a.report);
    assert!(a.report.reliable, "{:?}", a.report.problems);

    // A different sentence, same voice and speed, or the other voice.
    for (engine, voice) in [(mei(), "mei"), (nitech(), "nitech")] {
        for other in [
            SENTENCES[3],
            "昨日は雨が降っていたので、一日中家で本を読んでいました。",
        ] {
            let s = say(engine, voice, other, 1.0, 0.0);
            let a = run(&samples(&s));
            eprintln!("different text {voice} {other}: {:?}", a.report);
            assert!(
                !a.report.reliable,
                "different text taken as reliable: {:?}",
                a.report
            );
        }
    }

    // Digital silence.
    let a = run(&vec![0.0; dur]);
    eprintln!("silence: {:?}", a.report);
    assert!(!a.report.reliable);
    assert!(a.boundaries_s.iter().all(|t| t.is_finite()));

    // White noise (a simple LCG), loud and very quiet.
    for level in [0.3, 1e-4] {
        let mut state = 12345u64;
        let noise: Vec<f64> = (0..dur)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * level
            })
            .collect();
        let a = run(&noise);
        eprintln!("noise {level}: {:?}", a.report);
        assert!(!a.report.reliable, "noise {level} taken as reliable");
    }

    // A 1-sample recording: no panic; with the slope-limited default it has no path.
    match align_audio(&[0.1], 48_000, &ref_x, 48_000, &ref_b, &cfg_m, &cfg) {
        Ok(a) => assert!(!a.report.reliable),
        Err(e) => eprintln!("1 sample: {e}"),
    }
    let sym2 = AlignConfig {
        step: StepPattern::Symmetric2,
        ..AlignConfig::default()
    };
    let a = align_audio(&[0.1], 48_000, &ref_x, 48_000, &ref_b, &cfg_m, &sym2).unwrap();
    assert!(!a.report.reliable);

    // Two hours against one sentence: a clear error before any work.
    let long = vec![0.0; 48_000 * 7200];
    let err = align_audio(&long, 48_000, &ref_x, 48_000, &ref_b, &cfg_m, &cfg).unwrap_err();
    eprintln!("2 hours: {err}");
    assert!(
        matches!(err, omokage_align::AlignError::TooLong { .. }),
        "{err}"
    );
}

/// A recording cut tight to its speech (no silence before the first sound or after the
/// last, as a trimmed recording or a neural voice gives): with the default edge padding it
/// aligns as well as with its silences and passes every check.
#[test]
fn a_recording_cut_tight_to_its_speech_aligns() {
    let mut errors = Vec::new();
    let mut reliable = true;
    let mut reliable_unpadded = true;
    for text in SENTENCES {
        let reference = say(mei(), "mei", text, 1.0, 0.0);
        let rec = say(nitech(), "nitech", text, 1.1, 0.0);
        let phonemes = &rec.plan.phonemes;
        // Cut off the leading and trailing silence (the first and last phoneme, `sil`).
        let (first, last) = (&phonemes[0], &phonemes[phonemes.len() - 1]);
        assert!(first.symbol == "sil" && last.symbol == "sil");
        let rate = f64::from(rec.plan.sample_rate_hz);
        let (a, b) = (
            (first.end_s * rate) as usize,
            (last.start_s * rate) as usize,
        );
        let cut = &samples(&rec)[a..b];
        let offset = a as f64 / rate;
        // The reference's boundaries between the two silences; the truth on the cut.
        let ref_b: Vec<f64> = reference.plan.phonemes[1..reference.plan.phonemes.len() - 1]
            .iter()
            .map(|p| p.start_s)
            .collect();
        let truth: Vec<f64> = phonemes[1..phonemes.len() - 1]
            .iter()
            .map(|p| p.start_s - offset)
            .collect();
        let reference_samples = samples(&reference);
        let run = |config: &AlignConfig| {
            align_audio(
                cut,
                rec.plan.sample_rate_hz,
                &reference_samples,
                48_000,
                &ref_b,
                &MfccConfig::default(),
                config,
            )
            .expect("align")
        };
        let got = run(&AlignConfig::default());
        reliable &= got.report.reliable;
        errors.extend(
            got.boundaries_s
                .iter()
                .zip(&truth)
                .map(|(e, t)| (e - t).abs() * 1000.0),
        );
        let plain = run(&AlignConfig {
            edge_pad_s: 0.0,
            ..AlignConfig::default()
        });
        reliable_unpadded &= plain.report.reliable;
        assert!(
            got.boundaries_s
                .iter()
                .all(|&t| (0.0..=cut.len() as f64 / rate).contains(&t))
        );
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    eprintln!(
        "cut tight, nitech at 1.1 against mei: mean {mean:.1} ms, p90 {:.1} ms; reliable \
         {reliable} (without padding {reliable_unpadded})",
        percentile(&errors, 0.9)
    );
    assert!(reliable, "a tight recording was judged unreliable");
    assert!(mean < 15.0, "mean boundary error {mean:.1} ms");
}
