//! Chunked alignment ([`align_long`]) on speech whose true boundaries are known: six
//! sentences by the male nitech voice (speeds 0.9 to 1.2, pauses 0.2 to 1.1 s between them)
//! against Mei references made sentence by sentence on demand, in chunks of at least 4 s so
//! that a 20 s recording is cut into several (two warps only, to keep the debug test short); the error must stay that of one-shot
//! alignment across voices (crate docs: mean 8.5 ms). Lengths far apart are refused before
//! any reference is made.

use std::cell::Cell;

use omokage::styles::default_style;
use omokage::{Engine, SayOptions};
use omokage_align::{AlignConfig, AlignError, MfccConfig, ReferencePiece, align_long};
use omokage_data::{Cache, StderrProgress, Voice};

const SENTENCES: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "駅前の新しいパン屋は、朝七時から開いています。",
    "私の弟は、去年から大阪の大学に通っています。",
    "この資料を読んでおいてください。",
    "本当にそれでいいんですか？",
];

fn engine(voice: Voice) -> Engine {
    let cache = Cache::new(None).expect("cache folder");
    let dict = cache
        .dictionary(&StderrProgress::new())
        .expect("dictionary");
    let file = cache.voice(voice, &StderrProgress::new()).expect("voice");
    Engine::load(&dict, &file).expect("engine")
}

fn options(voice: &str, speed: f64) -> SayOptions {
    SayOptions {
        speed,
        ..SayOptions::new(default_style(voice))
    }
}

#[test]
fn chunked_alignment_keeps_the_one_shot_accuracy() {
    let (mei, nitech) = (engine(Voice::Mei), engine(Voice::Nitech));
    // The recording and its true boundaries (every phoneme's start and each sentence's end,
    // as the pieces give them).
    let mut recording: Vec<f64> = Vec::new();
    let mut truth = Vec::new();
    // Whether a boundary can be seen in the sound: not the ones inside a pause (a sentence's
    // end and the next sentence's leading silence are silence against silence: any point in
    // the pause is as right as another, and the mouth is closed throughout).
    let mut observable = Vec::new();
    for (k, text) in SENTENCES.iter().enumerate() {
        let speed = 0.9 + 0.3 * ((k * 7) % 10) as f64 / 10.0;
        let speech = nitech.say(text, &options("nitech", speed)).unwrap();
        let offset = recording.len() as f64 / 48_000.0;
        truth.extend(speech.plan.phonemes.iter().map(|p| offset + p.start_s));
        observable.extend((0..speech.plan.phonemes.len()).map(|i| i > 0 || k == 0));
        recording.extend(speech.samples.iter().map(|&x| f64::from(x)));
        truth.push(recording.len() as f64 / 48_000.0);
        observable.push(false);
        let pause = 0.2 + 0.1 * ((k * 3) % 10) as f64;
        recording.extend(std::iter::repeat_n(0.0, (pause * 48_000.0) as usize));
    }
    let plans: Vec<_> = SENTENCES
        .iter()
        .map(|t| mei.plan(t, &options("mei", 1.0)).unwrap())
        .collect();
    let durations: Vec<f64> = plans.iter().map(|p| p.duration_s()).collect();
    let mut plans: Vec<_> = plans.into_iter().map(Some).collect();
    let made = Cell::new(0);
    let config = AlignConfig {
        chunk_s: 4.0,
        warps: vec![1.15, 1.32],
        ..AlignConfig::default()
    };
    let a = align_long(
        &recording,
        48_000,
        &durations,
        |k| -> Result<ReferencePiece, String> {
            made.set(made.get() + 1);
            let plan = plans[k].take().ok_or("asked twice")?;
            let mut boundaries_s: Vec<f64> = plan.phonemes.iter().map(|p| p.start_s).collect();
            boundaries_s.push(plan.duration_s());
            let speech = mei.speak(plan).map_err(|e| e.to_string())?;
            Ok(ReferencePiece {
                samples: speech.samples.iter().map(|&x| f64::from(x)).collect(),
                rate_hz: 48_000,
                boundaries_s,
            })
        },
        &MfccConfig::default(),
        &config,
    )
    .unwrap();
    assert_eq!(made.get(), SENTENCES.len(), "each piece made once");
    assert!(a.chunks >= 3, "{} chunks", a.chunks);
    assert_eq!(a.boundaries_s.len(), truth.len());
    let mut errors: Vec<f64> = a
        .boundaries_s
        .iter()
        .zip(&truth)
        .zip(&observable)
        .filter(|(_, seen)| **seen)
        .map(|((b, t), _)| (b - t).abs() * 1e3)
        .collect();
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p90 = errors[errors.len() * 9 / 10];
    eprintln!(
        "{} chunks, {} boundaries: mean {mean:.1} ms, p90 {p90:.1} ms, max {:.1} ms, warp {}",
        a.chunks,
        errors.len(),
        errors[errors.len() - 1],
        a.warp
    );
    assert!(
        mean < 20.0 && p90 < 40.0 && errors[errors.len() - 1] < 250.0,
        "mean {mean:.1} ms, p90 {p90:.1} ms"
    );
    assert!(a.report.reliable, "{:?}", a.report.problems);
    for w in a.boundaries_s.windows(2) {
        assert!(w[1] >= w[0]);
    }

    // A recording 3x the reference's length: refused before any piece is made.
    let made = Cell::new(0);
    let err = align_long(
        &recording,
        48_000,
        &[durations.iter().sum::<f64>() / 3.0],
        |_| -> Result<ReferencePiece, String> {
            made.set(1);
            Err("not to be called".into())
        },
        &MfccConfig::default(),
        &config,
    )
    .unwrap_err();
    assert!(matches!(err, AlignError::LengthMismatch { .. }), "{err}");
    assert_eq!(made.get(), 0);
}
