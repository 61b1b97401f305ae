//! Encode synthetic media, decode it with ffmpeg/ffprobe and measure what a player would see.

mod common;

use std::path::Path;

use common::*;
use omokage_video::{AudioConfig, Mp4Writer, RateControl, VideoConfig};

fn write_synthetic(path: &Path, audio: AudioConfig) {
    let mut w = Mp4Writer::create(path, VideoConfig::new(W, H, FPS), Some(audio)).unwrap();
    let samples = synthetic_audio();
    // Audio pushed in uneven chunks interleaved with the frames, as a renderer would.
    let per_frame = samples.len() / FRAMES as usize;
    for k in 0..FRAMES {
        w.push_frame(&synthetic_frame(k)).unwrap();
        let a = k as usize * per_frame;
        w.push_audio(&samples[a..a + per_frame / 3]).unwrap();
        w.push_audio(&samples[a + per_frame / 3..a + per_frame])
            .unwrap();
    }
    let stats = w.finish().unwrap();
    assert_eq!(stats.video_frames, u64::from(FRAMES));
    assert_eq!(stats.audio_samples, samples.len() as u64);
}

/// Checks one file; returns the measured A/V offset (audio onset minus box frame), seconds.
fn check_file(path: &Path, audio_codec: &str) -> f64 {
    let bytes = std::fs::read(path).unwrap();
    let boxes = top_level_boxes(&bytes);
    let moov = boxes.iter().position(|b| b == "moov").expect("moov box");
    let mdat = boxes.iter().position(|b| b == "mdat").expect("mdat box");
    assert!(
        moov < mdat,
        "moov must come before mdat (fast start): {boxes:?}"
    );

    let streams: Vec<(String, String)> = probe(path, "", "stream=codec_type,codec_name")
        .into_iter()
        .collect();
    let names: Vec<&str> = streams
        .iter()
        .filter(|(k, _)| k == "codec_name")
        .map(|(_, v)| v.as_str())
        .collect();
    assert_eq!(names, ["h264", audio_codec], "streams: {streams:?}");
    assert_eq!(
        probe_one(path, "v:0", "stream=color_space", "color_space"),
        "bt709"
    );
    assert_eq!(
        probe_one(path, "v:0", "stream=color_range", "color_range"),
        "tv"
    );

    let duration: f64 = probe_one(path, "", "format=duration", "duration")
        .parse()
        .unwrap();
    let expected = f64::from(FRAMES) / f64::from(FPS);
    assert!(
        (duration - expected).abs() <= 1.0 / f64::from(FPS),
        "duration {duration} s, expected {expected} s within one frame"
    );
    assert_eq!(count_video_frames(path), FRAMES, "decoded frame count");
    let times = video_frame_times(path);
    let frames = decode_rgb(path, W, H);
    assert_eq!(times.len(), FRAMES as usize, "frame times {times:?}");
    assert_eq!(frames.len(), FRAMES as usize);
    for (k, t) in times.iter().enumerate() {
        assert!(
            (t - k as f64 / f64::from(FPS)).abs() < 1e-3,
            "frame {k} at {t} s"
        );
    }

    // Visual onset: the first decoded frame with the box.
    let bright: Vec<usize> = frames.iter().map(|f| bright_pixels(f)).collect();
    let first_box = bright
        .iter()
        .position(|&n| n > (BOX * BOX / 2) as usize)
        .expect("box never appears");
    assert_eq!(
        first_box, ONSET_FRAME as usize,
        "bright pixels per frame: {bright:?}"
    );
    assert!(bright[..first_box].iter().all(|&n| n == 0), "{bright:?}");
    let video_onset = times[first_box];

    // Audible onset, by the same detector on the decoded and on the input audio.
    let audio = decode_audio(path);
    let input_onset = onset_seconds(&synthetic_audio(), 0.5).unwrap();
    let audio_onset = onset_seconds(&audio, 0.5).expect("tone never appears");
    let first_loud = audio.iter().position(|x| x.abs() > 0.25).unwrap();
    let peak_before = audio[..first_loud].iter().fold(0f32, |m, x| m.max(x.abs()));
    // The input's onset is at exactly 1.0 s (frame 25); offset = decoded audio onset shift
    // minus decoded video onset shift.
    let offset =
        (audio_onset - input_onset) - (video_onset - f64::from(ONSET_FRAME) / f64::from(FPS));
    eprintln!(
        "A/V sync ({audio_codec}): audio onset {:.3} ms (input {:.3} ms), box first seen in \
         frame {first_box} at {:.3} ms, A/V offset {:+.3} ms; first |x| > 0.25 at {:.3} ms; \
         peak before it {peak_before:.3}; decoded audio {:.3} s",
        audio_onset * 1e3,
        input_onset * 1e3,
        video_onset * 1e3,
        offset * 1e3,
        first_loud as f64 / 48.0,
        audio.len() as f64 / 48_000.0
    );
    assert!(
        offset.abs() < 0.005,
        "A/V offset {:+.3} ms exceeds 5 ms",
        offset * 1e3
    );
    // The decoded audio covers the whole video.
    assert!(audio.len() as f64 / 48_000.0 >= expected - 1.0 / f64::from(FPS));
    offset
}

#[test]
fn h264_aac_mp4_is_in_sync_and_well_formed() {
    if !have_ffmpeg() {
        return;
    }
    let dir = scratch("aac");
    let path = dir.join("sync.mp4");
    write_synthetic(&path, AudioConfig::aac_48k());
    check_file(&path, "aac");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn h264_opus_mp4_is_in_sync_and_well_formed() {
    if !have_ffmpeg() {
        return;
    }
    let dir = scratch("opus");
    let path = dir.join("sync.mp4");
    write_synthetic(&path, AudioConfig::opus_48k());
    check_file(&path, "opus");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A static, colourful frame: bars aligned to 2x2 chroma blocks plus smooth gradients.
fn colourful_frame(w: u32, h: u32) -> Vec<u8> {
    let bars: [[u8; 3]; 8] = [
        [235, 235, 235],
        [235, 235, 16],
        [16, 235, 235],
        [16, 235, 16],
        [235, 16, 235],
        [235, 16, 16],
        [16, 16, 235],
        [40, 40, 40],
    ];
    let mut f = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h {
        for x in 0..w {
            let px = if y < h / 2 {
                bars[(x * 8 / w) as usize]
            } else {
                [
                    (x * 255 / (w - 1)) as u8,
                    (y * 255 / (h - 1)) as u8,
                    ((x + y) * 255 / (w + h - 2)) as u8,
                ]
            };
            f.extend_from_slice(&px);
            f.push(255);
        }
    }
    f
}

#[test]
fn decoded_colours_match_input_psnr() {
    if !have_ffmpeg() {
        return;
    }
    let (w, h) = (128, 96);
    let dir = scratch("psnr");
    let path = dir.join("colours.mp4");
    let frame = colourful_frame(w, h);
    for (name, rate) in [
        ("default qp26", RateControl::default()),
        ("2 Mbit/s", RateControl::Bitrate(2_000_000)),
    ] {
        let config = VideoConfig {
            rate,
            ..VideoConfig::new(w, h, FPS)
        };
        let mut writer = Mp4Writer::create(&path, config, None).unwrap();
        for _ in 0..10 {
            writer.push_frame(&frame).unwrap();
        }
        writer.finish().unwrap();
        check_psnr(&path, &frame, w, h, name);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn check_psnr(path: &Path, frame: &[u8], w: u32, h: u32, name: &str) {
    let streams = probe(path, "", "stream=codec_name");
    assert_eq!(streams.len(), 1, "video only: {streams:?}");
    let decoded = decode_rgb(path, w, h);
    assert_eq!(decoded.len(), 10);
    let rgb: Vec<u8> = frame
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    for (k, d) in decoded.iter().enumerate() {
        let p = psnr(&rgb, d);
        eprintln!("{name}: frame {k}: PSNR {p:.2} dB");
        assert!(p > 30.0, "{name}: frame {k}: PSNR {p:.2} dB <= 30 dB");
    }
}
