//! Bad input, atomic output, GIF, animated PNG and PNG sequences (no ffmpeg needed).

mod common;

use common::*;
use omokage_video::{
    ApngWriter, AudioCodec, AudioConfig, GifWriter, Mp4Writer, RateControl, VideoConfig,
    VideoError, png_frame_name, rgba_to_i420, write_gif, write_png_frames,
};

fn entries(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn bad_sizes_and_rates_are_typed_errors() {
    let dir = scratch("bad");
    let out = dir.join("x.mp4");
    let create = |c: VideoConfig| Mp4Writer::create(&out, c, None).map(|_| ());
    for (w, h) in [
        (0, 480),
        (640, 0),
        (641, 480),
        (640, 479),
        (5000, 480),
        (3000, 3000),
        (100000, 100000),
    ] {
        let e = create(VideoConfig::new(w, h, 25)).unwrap_err();
        assert!(matches!(e, VideoError::BadSize { .. }), "{w}x{h}: {e}");
        eprintln!("{w}x{h}: {e}");
    }
    for fps in [0, 121, 1000] {
        let e = create(VideoConfig::new(64, 64, fps)).unwrap_err();
        assert!(matches!(e, VideoError::BadFps(f) if f == fps), "{e}");
    }
    let e = create(VideoConfig {
        rate: RateControl::ConstantQp(60),
        ..VideoConfig::new(64, 64, 25)
    })
    .unwrap_err();
    assert!(matches!(e, VideoError::BadRate { .. }), "{e}");
    let opus44 = AudioConfig {
        sample_rate_hz: 44_100,
        codec: AudioCodec::Opus,
        bitrate_bps: 64_000,
    };
    let e = Mp4Writer::create(&out, VideoConfig::new(64, 64, 25), Some(opus44)).unwrap_err();
    assert!(matches!(e, VideoError::SampleRate { .. }), "{e}");
    // Nothing was created by the failed attempts.
    assert!(entries(&dir).is_empty(), "{:?}", entries(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn wrong_frame_length_is_an_error_and_nothing_is_left_behind() {
    let dir = scratch("len");
    let out = dir.join("x.mp4");
    let mut w = Mp4Writer::create(
        &out,
        VideoConfig::new(64, 48, 25),
        Some(AudioConfig::default()),
    )
    .unwrap();
    assert_eq!(
        entries(&dir).len(),
        1,
        "temporary file exists while writing"
    );
    let e = w.push_frame(&[0u8; 100]).unwrap_err();
    assert!(
        matches!(
            e,
            VideoError::FrameLength {
                index: 0,
                got: 100,
                expected: 12288,
                ..
            }
        ),
        "{e}"
    );
    w.push_frame(&vec![128u8; 64 * 48 * 4]).unwrap();
    drop(w); // dropped without finish
    assert!(entries(&dir).is_empty(), "{:?}", entries(&dir));
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn finish_without_frames_fails_cleanly() {
    let dir = scratch("noframes");
    let out = dir.join("x.mp4");
    let w = Mp4Writer::create(&out, VideoConfig::new(64, 48, 25), None).unwrap();
    assert!(matches!(w.finish(), Err(VideoError::NoFrames)));
    assert!(entries(&dir).is_empty(), "{:?}", entries(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unwritable_output_is_a_file_error_naming_it() {
    let out = std::path::Path::new("/nonexistent-omokage-dir/out.mp4");
    let e = Mp4Writer::create(out, VideoConfig::new(64, 48, 25), None).unwrap_err();
    assert!(matches!(e, VideoError::File(_)), "{e}");
    assert!(e.to_string().contains("does not exist"), "{e}");
    assert!(
        e.to_string().contains("/nonexistent-omokage-dir/out.mp4"),
        "{e}"
    );
}

#[test]
fn finished_mp4_replaces_the_target_atomically() {
    let dir = scratch("atomic");
    let out = dir.join("x.mp4");
    std::fs::write(&out, b"old").unwrap();
    let mut w = Mp4Writer::create(
        &out,
        VideoConfig::new(64, 48, 25),
        Some(AudioConfig::default()),
    )
    .unwrap();
    assert_eq!(
        std::fs::read(&out).unwrap(),
        b"old",
        "target untouched while writing"
    );
    for k in 0..5u8 {
        w.push_frame(&vec![k * 40; 64 * 48 * 4]).unwrap();
    }
    w.push_audio(&vec![0.0; 48_000 / 5]).unwrap();
    let stats = w.finish().unwrap();
    assert_eq!(stats.video_frames, 5);
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(bytes.len() as u64, stats.bytes);
    assert_eq!(&bytes[4..8], b"ftyp");
    let boxes = top_level_boxes(&bytes);
    let moov = boxes.iter().position(|b| b == "moov").unwrap();
    let mdat = boxes.iter().position(|b| b == "mdat").unwrap();
    assert!(moov < mdat, "{boxes:?}");
    assert_eq!(entries(&dir), ["x.mp4"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn audio_encoded_ahead_gives_the_same_file_and_closes_the_soundtrack() {
    let dir = scratch("ahead");
    // a 440 Hz tone, so the AAC packets carry something
    let tone: Vec<f32> = (0..48_000 / 2)
        .map(|i| 0.3 * (i as f32 * 440.0 * std::f32::consts::TAU / 48_000.0).sin())
        .collect();
    let frames: Vec<Vec<u8>> = (0..12u8).map(|k| vec![k * 20; 64 * 48 * 4]).collect();
    for codec in [AudioConfig::aac_48k(), AudioConfig::opus_48k()] {
        let write = |name: &str, ahead: bool| {
            let out = dir.join(name);
            let mut w = Mp4Writer::create(&out, VideoConfig::new(64, 48, 25), Some(codec)).unwrap();
            w.push_audio(&tone[..1000]).unwrap();
            w.push_audio(&tone[1000..]).unwrap();
            if ahead {
                w.encode_audio_ahead();
                assert!(matches!(
                    w.push_audio(&tone[..10]),
                    Err(VideoError::AudioClosed)
                ));
            }
            for f in &frames {
                w.push_frame(f).unwrap();
            }
            let stats = w.finish().unwrap();
            assert_eq!(stats.audio_samples, tone.len() as u64);
            assert!(stats.audio_packets > 10, "{stats:?}");
            std::fs::read(&out).unwrap()
        };
        let (late, early) = (write("late.mp4", false), write("early.mp4", true));
        assert!(late == early, "{codec:?}: the files differ");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn frames_given_as_i420_planes_make_the_file_rgba_frames_make() {
    let dir = scratch("i420");
    let (w, h) = (64usize, 48usize);
    let frames: Vec<Vec<u8>> = (0..8u32)
        .map(|k| {
            (0..w * h * 4)
                .map(|i| ((i as u32 * 7 + k * 31) % 256) as u8)
                .collect()
        })
        .collect();
    let write = |name: &str, planes: bool| {
        let out = dir.join(name);
        let mut wr =
            Mp4Writer::create(&out, VideoConfig::new(w as u32, h as u32, 25), None).unwrap();
        for f in &frames {
            if planes {
                let mut yuv = vec![0u8; w * h * 3 / 2];
                let (y, c) = yuv.split_at_mut(w * h);
                let (u, v) = c.split_at_mut(w * h / 4);
                rgba_to_i420(f, w, h, y, u, v);
                wr.push_i420(&yuv).unwrap();
            } else {
                wr.push_frame(f).unwrap();
            }
        }
        if planes {
            let short = wr.push_i420(&[0; 10]);
            assert!(
                matches!(short, Err(VideoError::FrameLength { got: 10, .. })),
                "{short:?}"
            );
        }
        wr.finish().unwrap();
        std::fs::read(&out).unwrap()
    };
    assert!(
        write("rgba.mp4", false) == write("planes.mp4", true),
        "the files differ"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn gif_has_every_frame_at_the_right_size_and_timing() {
    use image::AnimationDecoder;
    let dir = scratch("gif");
    let out = dir.join("anim.gif");
    let frames: Vec<Vec<u8>> = (0..FRAMES).map(synthetic_frame).collect();
    write_gif(&out, &frames, W, H, FPS).unwrap();
    assert_eq!(entries(&dir), ["anim.gif"]);
    let file = std::io::BufReader::new(std::fs::File::open(&out).unwrap());
    let decoded = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(decoded.len(), FRAMES as usize);
    let mut total_ms = 0u32;
    for (k, f) in decoded.iter().enumerate() {
        assert_eq!(f.buffer().dimensions(), (W, H), "frame {k}");
        let (num, den) = f.delay().numer_denom_ms();
        total_ms += num / den;
    }
    assert_eq!(total_ms, FRAMES * 1000 / FPS);
    // The box appears in frame 25, not before.
    let bright = |f: &image::Frame| f.buffer().pixels().filter(|p| p.0[0] > 128).count();
    assert_eq!(bright(&decoded[ONSET_FRAME as usize - 1]), 0);
    assert!(bright(&decoded[ONSET_FRAME as usize]) >= (BOX * BOX) as usize / 2);

    let e = GifWriter::create(dir.join("y.gif"), W, H, 0).unwrap_err();
    assert!(matches!(e, VideoError::BadFps(0)));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn png_sequence_is_written_atomically_and_replaces_an_earlier_run() {
    let dir = scratch("png");
    let seq = dir.join("frames");
    let frames: Vec<Vec<u8>> = (20..30).map(synthetic_frame).collect();
    write_png_frames(&seq, &frames, W, H).unwrap();
    let names = entries(&seq);
    assert_eq!(names.len(), 10);
    assert_eq!(names[0], png_frame_name(0));
    let img = image::open(seq.join(png_frame_name(5))).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), (W, H));
    assert_eq!(img.as_raw(), &frames[5]);
    // A second, shorter run replaces the first one entirely.
    write_png_frames(&seq, &frames[..3], W, H).unwrap();
    assert_eq!(entries(&seq).len(), 3);
    assert_eq!(entries(&dir), ["frames"], "no temporaries left");
    // A directory holding other files is not replaced.
    let other = dir.join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::write(other.join("notes.txt"), b"keep").unwrap();
    let e = write_png_frames(&other, &frames[..3], W, H).unwrap_err();
    assert!(matches!(e, VideoError::DirNotEmpty(_)), "{e}");
    assert_eq!(entries(&other), ["notes.txt"]);
    assert_eq!(entries(&dir), ["frames", "other"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn apng_keeps_alpha_every_frame_and_its_timing() {
    let dir = scratch("apng");
    let out = dir.join("anim.png");
    // the synthetic frames with their black made transparent
    let frames: Vec<Vec<u8>> = (0..FRAMES)
        .map(|k| {
            let mut f = synthetic_frame(k);
            for px in f.chunks_exact_mut(4) {
                if px[0] < 128 {
                    px[3] = 0;
                }
            }
            f
        })
        .collect();
    let mut w = ApngWriter::create(&out, W, H, FPS, FRAMES).unwrap();
    for f in &frames {
        w.push_frame(f).unwrap();
    }
    // one more than announced is refused
    assert!(matches!(
        w.push_frame(&frames[0]),
        Err(VideoError::TooManyFrames(n)) if n == FRAMES
    ));
    assert_eq!(w.finish().unwrap(), FRAMES as u64);
    assert_eq!(entries(&dir), ["anim.png"]);

    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let actl = reader.info().animation_control.unwrap();
    assert_eq!((actl.num_frames, actl.num_plays), (FRAMES, 0));
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    for k in 0..FRAMES {
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (W, H), "frame {k}");
        let fc = reader.info().frame_control.unwrap();
        assert_eq!((fc.delay_num, fc.delay_den), (1, FPS as u16), "frame {k}");
        assert_eq!(
            &buf[..info.buffer_size()],
            &frames[k as usize][..],
            "frame {k}"
        );
    }
    // transparent where the frame was black, opaque on the box once it shows
    let last = &frames[FRAMES as usize - 1];
    assert_eq!(last[3], 0);
    assert!(last.chunks_exact(4).any(|p| p[3] == 255));

    // fewer frames than announced: an error, and nothing left behind
    let short = dir.join("short.png");
    let mut w = ApngWriter::create(&short, W, H, FPS, 3).unwrap();
    w.push_frame(&frames[0]).unwrap();
    assert!(matches!(
        w.finish(),
        Err(VideoError::MissingFrames {
            written: 1,
            announced: 3
        })
    ));
    assert_eq!(entries(&dir), ["anim.png"]);
    assert!(matches!(
        ApngWriter::create(dir.join("z.png"), W, H, FPS, 0),
        Err(VideoError::NoFrames)
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}
