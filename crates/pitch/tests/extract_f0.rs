//! `extract_f0` on synthetic signals with known F0, and its edge cases.

mod common;

use common::{Enc, TempDir, harmonic_tone, harmonic_tone_in_noise, median, write_wav};
use omokage_pitch::{
    Audio, F0Track, FRAME_S, Method, PitchConfig, PitchError, cents, extract_f0, read_wav,
};

fn config(method: Method) -> PitchConfig {
    PitchConfig {
        method,
        ..PitchConfig::default()
    }
}

fn voiced(track: &F0Track) -> Vec<f64> {
    track.f0_hz.iter().copied().filter(|&f| f > 0.0).collect()
}

fn assert_sane(track: &F0Track, audio: &Audio) {
    let expected_frames =
        (audio.samples.len() as f64 / f64::from(audio.sample_rate_hz) / FRAME_S) as usize + 1;
    assert_eq!(track.frame_s, FRAME_S);
    assert_eq!(track.len(), expected_frames, "frame count");
    for &f in &track.f0_hz {
        assert!(f.is_finite() && f >= 0.0, "bad F0 value {f}");
    }
}

#[test]
fn harmonic_tone_150hz_through_wav_files() {
    let truth = 150.0;
    let tone_16k = harmonic_tone(16_000, 1.0, |_| truth);
    let tone_48k = harmonic_tone(48_000, 1.0, |_| truth);
    let dir = TempDir::new();
    for (fs, tone) in [(16_000, &tone_16k), (48_000, &tone_48k)] {
        for enc in [Enc::Int16, Enc::Float32] {
            for channels in [1u16, 2] {
                let what = format!("{fs} Hz {enc:?} {channels} ch");
                let path = dir.path(&format!("tone-{fs}-{enc:?}-{channels}.wav"));
                write_wav(&path, fs, channels, enc, tone);
                let audio = read_wav(&path).unwrap();
                assert_eq!(audio.sample_rate_hz, fs, "{what}");
                assert_eq!(audio.samples.len(), tone.len(), "{what}");

                let track = extract_f0(&audio, &PitchConfig::default()).unwrap();
                assert_sane(&track, &audio);
                let v = voiced(&track);
                let voiced_fraction = v.len() as f64 / track.len() as f64;
                let err = cents(median(&v), truth);
                eprintln!("{what}: median error {err:+.2} cents, {voiced_fraction:.3} voiced");
                assert!(err.abs() < 5.0, "{what}: median off by {err} cents");
                assert!(voiced_fraction > 0.95, "{what}: {voiced_fraction} voiced");
            }
        }
    }
}

#[test]
fn dio_also_tracks_a_steady_tone() {
    let truth = 150.0;
    for fs in [16_000, 48_000] {
        let audio = Audio::from_samples(fs, harmonic_tone(fs, 1.0, |_| truth));
        let track = extract_f0(&audio, &config(Method::Dio)).unwrap();
        assert_sane(&track, &audio);
        let v = voiced(&track);
        let voiced_fraction = v.len() as f64 / track.len() as f64;
        let err = cents(median(&v), truth);
        eprintln!("DIO {fs} Hz: median error {err:+.2} cents, {voiced_fraction:.3} voiced");
        assert!(err.abs() < 5.0, "DIO {fs} Hz: median off by {err} cents");
        assert!(
            voiced_fraction > 0.9,
            "DIO {fs} Hz: {voiced_fraction} voiced"
        );
    }
}

#[test]
fn glide_120_to_240hz_is_tracked() {
    let duration = 2.0;
    // Exponential glide: one octave over the whole signal.
    let truth = |t: f64| 120.0 * 2f64.powf(t / duration);
    for method in [Method::Harvest, Method::Dio] {
        for fs in [16_000, 48_000] {
            let audio = Audio::from_samples(fs, harmonic_tone(fs, duration, truth));
            let track = extract_f0(&audio, &config(method)).unwrap();
            assert_sane(&track, &audio);
            let errors: Vec<f64> = (0..track.len())
                .filter(|&k| track.f0_hz[k] > 0.0)
                .map(|k| cents(track.f0_hz[k], truth(track.time_s(k))).abs())
                .collect();
            let voiced_fraction = errors.len() as f64 / track.len() as f64;
            let med = median(&errors);
            let gross = errors.iter().filter(|&&e| e > 100.0).count();
            eprintln!(
                "{method:?} {fs} Hz glide: median |error| {med:.2} cents, {gross} frames \
                 over 100 cents, {voiced_fraction:.3} voiced"
            );
            assert!(med < 20.0, "{method:?} {fs} Hz: median |error| {med} cents");
            assert!(
                voiced_fraction > 0.9,
                "{method:?} {fs} Hz: {voiced_fraction}"
            );
            if method == Method::Harvest {
                assert_eq!(gross, 0, "Harvest {fs} Hz: gross errors");
            }
        }
    }
}

#[test]
fn silence_is_all_unvoiced() {
    for method in [Method::Harvest, Method::Dio] {
        for fs in [16_000, 48_000] {
            let audio = Audio::from_samples(fs, vec![0.0; fs as usize]);
            let track = extract_f0(&audio, &config(method)).unwrap();
            assert_sane(&track, &audio);
            assert!(
                track.f0_hz.iter().all(|&f| f == 0.0),
                "{method:?} {fs} Hz: voiced frames in silence"
            );
            assert_eq!(track.at(0.5), None);
        }
    }
}

/// Frame k is at k * 5 ms: a tone from 0.5 s to 1.5 s must be voiced from
/// about frame 100 to frame 300.
#[test]
fn frame_times_follow_worlds_convention() {
    let (on, off) = (0.5, 1.5);
    for method in [Method::Harvest, Method::Dio] {
        for fs in [16_000, 48_000] {
            let tone = |t: f64| if (on..off).contains(&t) { 150.0 } else { 0.0 };
            let audio = Audio::from_samples(fs, harmonic_tone(fs, 2.0, tone));
            let track = extract_f0(&audio, &config(method)).unwrap();
            assert_sane(&track, &audio);
            let first = track.f0_hz.iter().position(|&f| f > 0.0).unwrap();
            let last = track.f0_hz.iter().rposition(|&f| f > 0.0).unwrap();
            let (t_first, t_last) = (track.time_s(first), track.time_s(last));
            eprintln!("{method:?} {fs} Hz: voiced {t_first:.3} s .. {t_last:.3} s");
            assert!(
                (t_first - on).abs() <= 0.015,
                "{method:?} {fs} Hz: first voiced frame at {t_first} s, tone starts at {on} s"
            );
            // The last voiced frame is at or before the end: frames late by
            // half a window would show as a 12+ ms shift of both edges.
            assert!(
                (t_last - (off - FRAME_S)).abs() <= 0.015,
                "{method:?} {fs} Hz: last voiced frame at {t_last} s, tone ends at {off} s"
            );
            let mid = (t_first + t_last + FRAME_S) / 2.0;
            assert!(
                (mid - (on + off) / 2.0).abs() <= 0.005,
                "{method:?} {fs} Hz: voiced stretch centred at {mid} s"
            );
            assert!(track.at(1.0).is_some_and(|f| cents(f, 150.0).abs() < 5.0));
            assert_eq!(track.at(0.25), None);
            assert_eq!(track.at(1.75), None);
        }
    }
}

/// Harvest finds "F0" in faint noise; the default silence gate removes it
/// without touching the tone.
#[test]
fn faint_noise_in_pauses_is_unvoiced_with_the_gate() {
    let (on, off) = (0.5, 1.5);
    let tone = |t: f64| if (on..off).contains(&t) { 150.0 } else { 0.0 };
    let mut spurious_ungated = 0;
    for fs in [16_000, 48_000] {
        // Noise RMS 0.0017: 39 dB below the tone, heard as a noisy room.
        let loud = Audio::from_samples(fs, harmonic_tone_in_noise(fs, 2.0, tone, 0.003));
        // ...and 59 dB below it, a quiet studio or a synthesizer's pause.
        let quiet = Audio::from_samples(fs, harmonic_tone(fs, 2.0, tone));
        let in_pause = |track: &F0Track| {
            (0..track.len())
                .filter(|&k| {
                    let t = track.time_s(k);
                    track.f0_hz[k] > 0.0 && !(on - 0.05..off + 0.05).contains(&t)
                })
                .count()
        };
        let ungated = PitchConfig {
            silence_gate_db: None,
            ..PitchConfig::default()
        };
        let raw_loud = extract_f0(&loud, &ungated).unwrap();
        let raw_quiet = extract_f0(&quiet, &ungated).unwrap();
        let gated_quiet = extract_f0(&quiet, &PitchConfig::default()).unwrap();
        let gated_loud = extract_f0(&loud, &PitchConfig::default()).unwrap();
        eprintln!(
            "{fs} Hz: voiced frames in pauses: ungated {} / {} (noise -39 / -59 dB), \
             gated {} / {}",
            in_pause(&raw_loud),
            in_pause(&raw_quiet),
            in_pause(&gated_loud),
            in_pause(&gated_quiet)
        );
        spurious_ungated += in_pause(&raw_quiet);
        assert_eq!(in_pause(&gated_quiet), 0, "{fs} Hz: gate let noise through");
        let tone_frames = |track: &F0Track| {
            (0..track.len())
                .filter(|&k| (on..off).contains(&track.time_s(k)) && track.f0_hz[k] > 0.0)
                .count()
        };
        assert_eq!(
            tone_frames(&gated_quiet),
            tone_frames(&raw_quiet),
            "{fs} Hz"
        );
        assert_eq!(tone_frames(&gated_quiet), 200, "{fs} Hz");
    }
    // Otherwise this test would not show that the gate does anything.
    assert!(spurious_ungated > 0, "Harvest voiced no noise frame at all");
}

#[test]
fn one_sample_wav_is_too_short() {
    let dir = TempDir::new();
    let path = dir.path("one.wav");
    write_wav(&path, 16_000, 1, Enc::Int16, &[0.25]);
    let audio = read_wav(&path).unwrap();
    let err = extract_f0(&audio, &PitchConfig::default()).unwrap_err();
    assert!(
        matches!(
            err,
            PitchError::TooShort {
                samples: 1,
                min_samples: 80,
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn very_short_inputs_never_panic() {
    for method in [Method::Harvest, Method::Dio] {
        for fs in [8_000, 16_000, 44_100, 48_000] {
            let frame = (f64::from(fs) * FRAME_S).ceil() as usize;
            for n in [0, 1, 2, 3, 10, frame - 1] {
                let audio = Audio::from_samples(fs, vec![0.1; n]);
                let err = extract_f0(&audio, &config(method)).unwrap_err();
                assert!(
                    matches!(err, PitchError::TooShort { samples, .. } if samples == n),
                    "{method:?} {fs} Hz {n} samples: {err:?}"
                );
            }
            for n in [frame, frame + 1, 2 * frame, 300, 1000, 5000] {
                let samples = harmonic_tone(fs, n as f64 / f64::from(fs) + 1e-9, |_| 200.0);
                assert_eq!(samples.len(), n);
                let audio = Audio::from_samples(fs, samples);
                let track = extract_f0(&audio, &config(method))
                    .unwrap_or_else(|e| panic!("{method:?} {fs} Hz {n} samples: {e}"));
                assert_sane(&track, &audio);
            }
        }
    }
}

#[test]
fn too_long_input_is_refused_before_any_work() {
    // 31 minutes at 8 kHz: over the default 30-minute limit.
    let audio = Audio::from_samples(8000, vec![0.0; 8000 * 60 * 31]);
    let start = std::time::Instant::now();
    let err = extract_f0(&audio, &PitchConfig::default()).unwrap_err();
    assert!(
        matches!(err, PitchError::TooLong { duration_s, max_s }
            if duration_s == 1860.0 && max_s == 1800.0),
        "{err:?}"
    );
    assert!(
        start.elapsed().as_secs_f64() < 1.0,
        "took {:?}",
        start.elapsed()
    );

    let audio = Audio::from_samples(16_000, vec![0.0; 32_000]);
    let cfg = PitchConfig {
        max_duration_s: 1.5,
        ..PitchConfig::default()
    };
    assert!(matches!(
        extract_f0(&audio, &cfg),
        Err(PitchError::TooLong { .. })
    ));
    let cfg = PitchConfig {
        max_duration_s: 2.0,
        ..PitchConfig::default()
    };
    assert!(extract_f0(&audio, &cfg).is_ok());
}

#[test]
fn bad_configs_are_typed_errors() {
    let audio = Audio::from_samples(16_000, vec![0.0; 1600]);
    let base = PitchConfig::default();
    for cfg in [
        PitchConfig {
            f0_floor_hz: 30.0,
            ..base.clone()
        },
        PitchConfig {
            f0_floor_hz: f64::NAN,
            ..base.clone()
        },
        PitchConfig {
            f0_ceil_hz: 60.0,
            ..base.clone()
        },
        PitchConfig {
            f0_ceil_hz: 8000.0,
            ..base.clone()
        },
        PitchConfig {
            f0_ceil_hz: f64::INFINITY,
            ..base.clone()
        },
        PitchConfig {
            max_duration_s: 0.0,
            ..base.clone()
        },
        PitchConfig {
            max_duration_s: f64::NAN,
            ..base.clone()
        },
        PitchConfig {
            silence_gate_db: Some(0.0),
            ..base.clone()
        },
        PitchConfig {
            silence_gate_db: Some(f64::NAN),
            ..base.clone()
        },
    ] {
        let err = extract_f0(&audio, &cfg).unwrap_err();
        assert!(
            matches!(err, PitchError::InvalidConfig { .. }),
            "{cfg:?}: {err:?}"
        );
    }
    // The default ceiling is above the Nyquist frequency of 1 kHz audio.
    let low_rate = Audio::from_samples(1000, vec![0.0; 1000]);
    assert!(matches!(
        extract_f0(&low_rate, &base),
        Err(PitchError::InvalidConfig { .. })
    ));
}

#[test]
fn bad_audio_is_a_typed_error() {
    let cfg = PitchConfig::default();
    let err = extract_f0(&Audio::from_samples(0, vec![0.0; 100]), &cfg).unwrap_err();
    assert!(matches!(err, PitchError::InvalidAudio { .. }), "{err:?}");

    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut samples = vec![0.0; 1600];
        samples[7] = bad;
        let err = extract_f0(&Audio::from_samples(16_000, samples), &cfg).unwrap_err();
        assert!(
            matches!(&err, PitchError::InvalidAudio { reason } if reason.contains("sample 7")),
            "{err:?}"
        );
    }
}

#[test]
fn low_sample_rate_with_a_suitable_ceiling_works() {
    let fs = 2000;
    let cfg = PitchConfig {
        f0_ceil_hz: 400.0,
        ..PitchConfig::default()
    };
    let audio = Audio::from_samples(fs, harmonic_tone(fs, 1.0, |_| 150.0));
    for method in [Method::Harvest, Method::Dio] {
        let track = extract_f0(
            &audio,
            &PitchConfig {
                method,
                ..cfg.clone()
            },
        )
        .unwrap();
        assert_sane(&track, &audio);
    }
}

#[test]
fn cents_values() {
    assert_eq!(cents(300.0, 150.0), 1200.0);
    assert_eq!(cents(150.0, 300.0), -1200.0);
    assert_eq!(cents(220.0, 220.0), 0.0);
    assert!((cents(440.0 * 2f64.powf(1.0 / 12.0), 440.0) - 100.0).abs() < 1e-9);
    assert!(!cents(0.0, 100.0).is_finite());
}

#[test]
fn at_picks_the_nearest_frame() {
    let track = F0Track {
        frame_s: FRAME_S,
        f0_hz: vec![100.0, 0.0, 120.0, 130.0],
    };
    assert_eq!(track.at(0.0), Some(100.0));
    assert_eq!(track.at(-0.0024), Some(100.0));
    assert_eq!(track.at(-0.0026), None);
    assert_eq!(track.at(0.0024), Some(100.0));
    assert_eq!(track.at(0.005), None); // unvoiced frame
    assert_eq!(track.at(0.0076), Some(120.0));
    assert_eq!(track.at(0.015), Some(130.0));
    assert_eq!(track.at(0.0174), Some(130.0));
    assert_eq!(track.at(0.0176), None);
    assert_eq!(track.at(f64::NAN), None);
    assert_eq!(track.at(f64::INFINITY), None);
    assert_eq!(track.time_s(3), 0.015);
    assert_eq!(track.len(), 4);
    assert!(!track.is_empty());
}
