//! `read_wav`: formats, mixing, scaling and typed errors.

mod common;

use common::{Enc, TempDir, raw_wav, write_wav};
use omokage_pitch::{Audio, PitchError, read_wav};

/// Writes `values` (mono, or as the left channel with `right` beside it) and
/// reads the file back.
fn round_trip(enc: Enc, fs: u32, values: &[f64]) -> Audio {
    let dir = TempDir::new();
    let path = dir.path("x.wav");
    write_wav(&path, fs, 1, enc, values);
    read_wav(&path).unwrap()
}

#[test]
fn integer_and_float_samples_are_scaled_to_unit_range() {
    let values = [0.0, 0.5, -0.5, -1.0, 0.25];
    for (enc, tol) in [
        (Enc::Int8, 1.0 / 128.0),
        (Enc::Int16, 1.0 / 32768.0),
        (Enc::Int24, 1.0 / 8_388_608.0),
        (Enc::Int32, 1e-9),
        (Enc::Float32, 1e-7),
    ] {
        let audio = round_trip(enc, 22_050, &values);
        assert_eq!(audio.sample_rate_hz, 22_050, "{enc:?}");
        assert_eq!(audio.samples.len(), values.len(), "{enc:?}");
        for (got, want) in audio.samples.iter().zip(values) {
            assert!(
                (got - want).abs() <= tol,
                "{enc:?}: read {got}, wrote {want}"
            );
            assert!((-1.0..=1.0).contains(got), "{enc:?}: {got} outside [-1, 1]");
        }
    }
}

#[test]
fn integer_full_scale_maps_to_exactly_minus_one() {
    let audio = round_trip(Enc::Int16, 8000, &[-1.0, 0.5]);
    assert_eq!(audio.samples, vec![-1.0, 0.5]);
}

#[test]
fn float_samples_beyond_full_scale_are_clipped() {
    let audio = round_trip(Enc::Float32, 8000, &[1.5, -3.0, 0.75]);
    assert_eq!(audio.samples, vec![1.0, -1.0, 0.75]);
}

#[test]
fn stereo_is_averaged_to_mono() {
    let dir = TempDir::new();
    let path = dir.path("stereo.wav");
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 48_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&path, spec).unwrap();
    for (l, r) in [(16384i16, -8192i16), (-32768, -32768), (1000, 3000)] {
        w.write_sample(l).unwrap();
        w.write_sample(r).unwrap();
    }
    w.finalize().unwrap();
    let audio = read_wav(&path).unwrap();
    assert_eq!(audio.sample_rate_hz, 48_000);
    let want = [0.125, -1.0, 2000.0 / 32768.0];
    assert_eq!(audio.samples.len(), want.len());
    for (got, want) in audio.samples.iter().zip(want) {
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }
}

#[test]
fn three_channels_are_averaged_too() {
    let dir = TempDir::new();
    let path = dir.path("3ch.wav");
    // Channel c holds v / (c + 1): the mix is v * (1 + 1/2 + 1/3) / 3.
    write_wav(&path, 16_000, 3, Enc::Float32, &[0.6, -0.3]);
    let audio = read_wav(&path).unwrap();
    let gain = (1.0 + 0.5 + 1.0 / 3.0) / 3.0;
    assert_eq!(audio.samples.len(), 2);
    for (got, want) in audio.samples.iter().zip([0.6 * gain, -0.3 * gain]) {
        assert!((got - want).abs() < 1e-7, "{got} vs {want}");
    }
}

#[test]
fn one_sample_wav_reads_as_one_sample() {
    let audio = round_trip(Enc::Int16, 16_000, &[0.5]);
    assert_eq!(audio.samples, vec![0.5]);
    assert_eq!(audio.duration_s(), 1.0 / 16_000.0);
}

#[test]
fn zero_sample_wav_is_a_typed_error() {
    let dir = TempDir::new();
    let path = dir.path("empty.wav");
    write_wav(&path, 16_000, 1, Enc::Int16, &[]);
    match read_wav(&path) {
        Err(PitchError::NoSamples { path: p }) => assert_eq!(p, path),
        other => panic!("expected NoSamples, got {other:?}"),
    }
}

#[test]
fn missing_file_is_not_found_and_names_it() {
    let dir = TempDir::new();
    let path = dir.path("does-not-exist.wav");
    let err = read_wav(&path).unwrap_err();
    assert!(
        matches!(&err, PitchError::NotFound { path: p } if *p == path),
        "{err:?}"
    );
    assert!(err.to_string().contains("does-not-exist.wav"), "{err}");
}

#[test]
fn non_wav_files_are_not_wav_errors() {
    let dir = TempDir::new();
    for (name, bytes) in [
        (
            "text.wav",
            &b"this is not a wav file at all, just some text\n"[..],
        ),
        ("empty.wav", &b""[..]),
        ("short.wav", &b"RIFF"[..]),
        ("riff-not-wave.wav", &b"RIFF\x10\0\0\0AVI LIST\0\0\0\0"[..]),
    ] {
        let path = dir.path(name);
        std::fs::write(&path, bytes).unwrap();
        let err = read_wav(&path).unwrap_err();
        assert!(
            matches!(&err, PitchError::NotWav { path: p, .. } if *p == path),
            "{name}: {err:?}"
        );
        assert!(err.to_string().contains(name), "{name}: {err}");
    }
}

#[test]
fn compressed_and_16_bit_float_wavs_are_unsupported() {
    let dir = TempDir::new();
    for (name, tag, bits, says) in [
        ("mulaw.wav", 7u16, 8u16, "mu-law"),
        ("alaw.wav", 6, 8, "A-law"),
        ("adpcm.wav", 2, 4, "ADPCM"),
        ("ima.wav", 0x11, 4, "IMA ADPCM"),
        ("f16.wav", 3, 16, "16-bit float"),
        ("int12.wav", 1, 12, "12-bit integer"),
    ] {
        let path = dir.path(name);
        std::fs::write(&path, raw_wav(tag, 1, 8000, bits, &[0; 64])).unwrap();
        let err = read_wav(&path).unwrap_err();
        assert!(
            matches!(&err, PitchError::UnsupportedFormat { path: p, .. } if *p == path),
            "{name}: {err:?}"
        );
        let msg = err.to_string();
        assert!(msg.contains(name) && msg.contains(says), "{name}: {msg}");
    }
}

#[test]
fn handmade_64_bit_float_wav_is_read() {
    let dir = TempDir::new();
    let path = dir.path("f64.wav");
    let data: Vec<u8> = [0.25f64, -0.75, 3.0]
        .iter()
        .flat_map(|s| s.to_le_bytes())
        .collect();
    std::fs::write(&path, raw_wav(3, 1, 8000, 64, &data)).unwrap();
    assert_eq!(read_wav(&path).unwrap().samples, vec![0.25, -0.75, 1.0]);
}

#[test]
fn handmade_pcm_wav_is_read() {
    // Guards raw_wav itself, so the unsupported-format test means something.
    let dir = TempDir::new();
    let path = dir.path("pcm.wav");
    let data: Vec<u8> = [16384i16, -16384]
        .iter()
        .flat_map(|s| s.to_le_bytes())
        .collect();
    std::fs::write(&path, raw_wav(1, 1, 8000, 16, &data)).unwrap();
    assert_eq!(read_wav(&path).unwrap().samples, vec![0.5, -0.5]);
}

#[test]
fn truncated_data_is_broken_data() {
    let dir = TempDir::new();
    let path = dir.path("truncated.wav");
    write_wav(&path, 16_000, 1, Enc::Int16, &[0.1; 1000]);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 500]).unwrap();
    let err = read_wav(&path).unwrap_err();
    assert!(
        matches!(&err, PitchError::BrokenData { path: p, .. } if *p == path),
        "{err:?}"
    );
}

#[test]
fn nan_float_sample_is_broken_data() {
    let dir = TempDir::new();
    let path = dir.path("nan.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 8000,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut w = hound::WavWriter::create(&path, spec).unwrap();
    for s in [0.0f32, f32::NAN, 0.0] {
        w.write_sample(s).unwrap();
    }
    w.finalize().unwrap();
    let err = read_wav(&path).unwrap_err();
    assert!(
        matches!(&err, PitchError::BrokenData { reason, .. } if reason.contains("sample 1")),
        "{err:?}"
    );
}
