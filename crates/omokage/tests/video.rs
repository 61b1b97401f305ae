//! Talking-head video: A/V sync measured in the decoded MP4 (ffmpeg, test-only), mouth shapes
//! measured in rendered frames, clear errors for bad input.

mod common;

use std::path::Path;
use std::process::Command;

use omokage::SayOptions;
use omokage::talking::{self, FaceRenderer, Head};
use omokage_display_plan::PlanConfig;

use common::{assert_fails, tempdir};

/// A pixel that is not skin: lips, tongue, teeth, the dark gap (skin has g/r about 0.8).
fn mouthish(r: u8, g: u8, b: u8) -> bool {
    let (r, g, b) = (r as f64, g as f64, b as f64);
    let ratio = g / r.max(1.0);
    let teeth = r > 200.0 && r - b < 40.0;
    r + g + b < 150.0 || ratio < 0.72 || teeth
}

/// A pixel of the open mouth's inside: the dark cavity (its ambient occlusion) or the
/// teeth. The sync signal counts these rather than [`mouthish`] pixels: the lips' own
/// pixels change with the light (a highlight can lift them out of the lip colours) while
/// the inside only shows as the lips part; measured both ways under two light sets, the
/// inside's onsets moved by 1.5 ms, the lips' by 10 ms.
fn inside_mouth(r: u8, g: u8, b: u8) -> bool {
    let (r, g, b) = (r as f64, g as f64, b as f64);
    let teeth = r > 170.0 && g > 160.0 && r - b < 45.0;
    0.2126 * r + 0.7152 * g + 0.0722 * b < 70.0 || teeth
}

fn have_ffmpeg() -> bool {
    let found = ["ffmpeg", "ffprobe"].iter().all(|t| {
        Command::new(t)
            .arg("-version")
            .output()
            .is_ok_and(|o| o.status.success())
    });
    common::tool_available("ffmpeg", found, "apt-get install -y ffmpeg")
}

fn ffmpeg_raw(args: &[&str]) -> Vec<u8> {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin"])
        .args(args)
        .output()
        .expect("run ffmpeg");
    assert!(
        out.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Onsets of sound after at least `min_silence_s` of silence, seconds.
fn sound_onsets(samples: &[f32], rate: f64, min_silence_s: f64) -> Vec<f64> {
    let win = (rate * 0.005) as usize;
    let rms: Vec<f64> = samples
        .chunks(win)
        .map(|c| (c.iter().map(|&x| (x as f64).powi(2)).sum::<f64>() / c.len() as f64).sqrt())
        .collect();
    let peak = rms.iter().cloned().fold(0.0, f64::max);
    let (quiet, loud) = (0.01 * peak, 0.05 * peak);
    let need = (min_silence_s / 0.005) as usize;
    let mut onsets = Vec::new();
    let mut silent_run = need; // the file starts in silence
    for (k, &r) in rms.iter().enumerate() {
        if r < quiet {
            silent_run += 1;
        } else if r >= loud {
            if silent_run >= need {
                onsets.push(k as f64 * 0.005);
            }
            silent_run = 0;
        }
    }
    onsets
}

/// Onsets of mouth opening, one per sound onset: from the closed level (the minimum of the
/// 300 ms before the sound onset) to the open level (the opening at the centre of the first
/// vowel after the sound onset, from `vowel_centres` in seconds; the maximum of the 300 ms
/// after the onset if there is none that soon), the (interpolated) instant the opening
/// signal first crosses `level` of the way up.
fn mouth_onsets(
    signal: &[f64],
    fps: f64,
    sound: &[f64],
    vowel_centres: &[f64],
    level: f64,
) -> Vec<f64> {
    let frame = |t: f64| ((t * fps).round() as isize).clamp(0, signal.len() as isize - 1) as usize;
    sound
        .iter()
        .map(|&s| {
            let (a, c, b) = (frame(s - 0.3), frame(s), frame(s + 0.3));
            let closed = signal[a..=c].iter().cloned().fold(f64::INFINITY, f64::min);
            let start = a + signal[a..=c]
                .iter()
                .rposition(|&v| v <= closed)
                .unwrap_or(0);
            let vowel = vowel_centres
                .iter()
                .find(|&&v| v > s && v < s + 0.3)
                .map_or(b, |&v| frame(v).max(c + 1));
            let open = signal[c..=vowel]
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            let th = closed + level * (open - closed);
            let k = (start + 1..=b).find(|&k| signal[k] >= th).unwrap_or(b);
            let (p, v) = (signal[k - 1], signal[k]);
            let frac = ((th - p) / (v - p)).clamp(0.0, 1.0);
            (k as f64 - 1.0 + frac) / fps
        })
        .collect()
}

/// Centres of the vowels (a i u e o) of a phoneme list, seconds.
fn vowel_centres<'a>(phonemes: impl IntoIterator<Item = (&'a str, f64, f64)>) -> Vec<f64> {
    phonemes
        .into_iter()
        .filter(|(s, _, _)| ["a", "i", "u", "e", "o"].contains(s))
        .map(|(_, a, b)| (a + b) / 2.0)
        .collect()
}

/// Mouth-opening onsets in the decoded frames of a 320 px, 25 fps MP4 against sound onsets
/// (after >= 150 ms of silence) in its decoded audio: (mean |offset|, max |offset|, onsets)
/// in seconds, at 50 % of the opening movement to the first vowel (30 % is printed too).
fn measure_sync(out: &Path, vowels: &[f64]) -> (f64, f64, usize) {
    // Frames: the mouth box of the 320 px frame, RGB.
    let (bx, by, bw, bh) = (110usize, 200usize, 100usize, 60usize);
    let crop = format!("crop={bw}:{bh}:{bx}:{by}");
    let path = out.to_str().unwrap();
    let raw = ffmpeg_raw(&[
        "-i", path, "-vf", &crop, "-f", "rawvideo", "-pix_fmt", "rgb24", "-",
    ]);
    let frame_len = bw * bh * 3;
    assert_eq!(raw.len() % frame_len, 0);
    // Opening signal: the area of the mouth's inside (cavity and teeth) in the box.
    let signal: Vec<f64> = raw
        .chunks(frame_len)
        .map(|f| {
            f.chunks(3)
                .filter(|p| inside_mouth(p[0], p[1], p[2]))
                .count() as f64
        })
        .collect();
    let pcm = ffmpeg_raw(&["-i", path, "-f", "s16le", "-ac", "1", "-ar", "48000", "-"]);
    let samples: Vec<f32> = pcm
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]) as f32 / 32768.0)
        .collect();

    let sound = sound_onsets(&samples, 48000.0, 0.15);
    eprintln!("sound onsets {sound:.3?}");
    let mut result = (0.0, 0.0);
    for level in [0.3, 0.5] {
        let mouth = mouth_onsets(&signal, 25.0, &sound, vowels, level);
        let offsets: Vec<f64> = mouth.iter().zip(&sound).map(|(m, s)| m - s).collect();
        let mean = offsets.iter().map(|o| o.abs()).sum::<f64>() / offsets.len() as f64;
        let max = offsets.iter().map(|o| o.abs()).fold(0.0, f64::max);
        let signed = offsets.iter().sum::<f64>() / offsets.len() as f64;
        eprintln!(
            "A/V sync, mouth {:.0} % open, over {} sentence onsets: offsets (mouth - sound) \
             {:.0?} ms; mean |offset| {:.1} ms, max {:.1} ms, mean signed {:.1} ms",
            level * 100.0,
            offsets.len(),
            offsets.iter().map(|o| o * 1000.0).collect::<Vec<_>>(),
            mean * 1000.0,
            max * 1000.0,
            signed * 1000.0
        );
        result = (mean, max);
    }
    (result.0, result.1, sound.len())
}

#[test]
fn mp4_audio_and_mouth_are_in_sync_over_six_sentences() {
    if !have_ffmpeg() {
        return;
    }
    let dir = tempdir("sync");
    let out = dir.join("sync.mp4");
    // Every sentence starts with a vowel after the silence between sentences, so the first
    // sound and the first mouth opening of each pair unambiguously.
    let text = "朝ごはんを食べました。大きな犬が走っています。青い空がきれいです。\
                遅くなってごめんなさい。駅まで歩きます。おはようございます。";
    let lab = dir.join("sync.lab");
    let o = common::bin()
        .args(["say", text, "-o"])
        .arg(&out)
        .args([
            "--size",
            "320",
            "--fps",
            "25",
            "-q",
            "--framing",
            "head",
            "--timings",
        ])
        .arg(&lab)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let timings = omokage_align::read_lab(&lab).unwrap();
    let vowels = vowel_centres(
        timings
            .iter()
            .map(|e| (e.symbol.as_str(), e.start_s, e.end_s)),
    );

    let (mean, max, onsets) = measure_sync(&out, &vowels);
    assert!(onsets >= 6, "found {onsets} sound onsets");
    // Asserted at the midpoint of the opening movement (50 %).
    assert!(mean <= 0.040, "mean |offset| {mean:.3} s");
    assert!(max <= 0.080, "max |offset| {max:.3} s");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mouth_shapes_at_vowel_centres_and_closures() {
    let engine = common::engine();
    let plan = engine
        .plan(
            "あ、い、う、え、お、まみむめも、パパとババ。",
            &SayOptions::new(omokage::styles::resolve(None, "mei").unwrap()),
        )
        .unwrap();
    let config = PlanConfig::default();
    let display = talking::display_plan(&plan, &config).unwrap();
    let head = Head::generic().unwrap();
    let size = 320;
    let mut face = FaceRenderer::new(
        &head,
        talking::FrameSize::square(size),
        omokage_render::Background::Color([0, 0, 0, 255]),
    )
    .unwrap();
    // (symbol, lip opening px, lip width px (projected lip vertices), mouth height and width
    // in the rendered pixels)
    let mut rows: Vec<(String, f64, f64, usize, usize)> = Vec::new();
    for p in &plan.phonemes {
        if !["a", "i", "u", "e", "o", "m", "p", "b"].contains(&p.symbol.as_str()) {
            continue;
        }
        let t = (p.start_s + p.end_s) / 2.0 - config.anticipation_s;
        let frame = display.frame(t);
        let img = face.render(&frame.weights, &frame.head).unwrap().to_vec();
        let [up, lo, l, r] = face.lip_pixels(&frame.head);
        let opening = (lo[1] - up[1]) as f64;
        let width = (l[0] - r[0]).abs() as f64;
        // Pixel measures: the mouth's height on the column through the lip midpoint and
        // its width on the row through the mouth corners.
        let px = |x: usize, y: usize| {
            let i = (y * size as usize + x) * 4;
            mouthish(img[i], img[i + 1], img[i + 2])
        };
        let cx = ((up[0] + lo[0]) / 2.0).round() as usize;
        let cy = ((l[1] + r[1]) / 2.0).round() as usize;
        let extent = |v: Vec<usize>| v.last().unwrap_or(&0) - v.first().unwrap_or(&0);
        let height_px = extent((cy - 30..cy + 40).filter(|&y| px(cx, y)).collect());
        let width_px = extent((cx - 60..cx + 60).filter(|&x| px(x, cy)).collect());
        let _ = &img;
        rows.push((p.symbol.clone(), opening, width, height_px, width_px));
    }
    for r in &rows {
        eprintln!(
            "{:>2}: lip opening {:5.1} px, lip width {:5.1} px; rendered mouth height {:3} px, \
             width {:3} px",
            r.0, r.1, r.2, r.3, r.4
        );
    }
    type Row = (String, f64, f64, usize, usize);
    let mean = |s: &str, f: &dyn Fn(&Row) -> f64| {
        let v: Vec<f64> = rows.iter().filter(|r| r.0 == s).map(f).collect();
        assert!(!v.is_empty(), "no {s}");
        v.iter().sum::<f64>() / v.len() as f64
    };
    let open = |s: &str| mean(s, &|r| r.1);
    let width = |s: &str| mean(s, &|r| r.2);
    let height_px = |s: &str| mean(s, &|r| r.3 as f64);
    let width_px = |s: &str| mean(s, &|r| r.4 as f64);
    // a opens most, o (half open, rounded) clearly less, then e; i and u least
    assert!(
        open("a") > open("o") * 1.15 && open("o") > open("e"),
        "a opens {}, o {}, e {}",
        open("a"),
        open("o"),
        open("e")
    );
    assert!(height_px("a") > height_px("o"));
    for v in ["i", "u", "e"] {
        assert!(
            open("a") > open(v) * 1.2,
            "a opens {} vs {v} {}",
            open("a"),
            open(v)
        );
        assert!(
            height_px("a") > height_px(v),
            "a rendered height {} vs {v} {}",
            height_px("a"),
            height_px(v)
        );
    }
    for s in ["i", "e"] {
        for r in ["u", "o"] {
            assert!(
                width(s) > width(r) + 1.0,
                "{s} width {} vs {r} {}",
                width(s),
                width(r)
            );
            assert!(
                width_px(s) > width_px(r),
                "{s} rendered width {} vs {r} {}",
                width_px(s),
                width_px(r)
            );
        }
    }
    let closed_a = open("a");
    for r in rows
        .iter()
        .filter(|r| ["m", "p", "b"].contains(&r.0.as_str()))
    {
        assert!(r.1 < 0.1 * closed_a, "lips not closed at m: {:.1} px", r.1);
        assert!(
            (r.3 as f64) < 0.8 * height_px("a"),
            "rendered mouth height at m {} px",
            r.3
        );
    }
}

#[test]
fn bad_video_input_gives_clear_errors_and_no_output() {
    let dir = tempdir("bad");
    let out = dir.join("out.mp4");
    let o = out.to_str().unwrap();
    assert_fails(
        &["say", "あ", "-o", o, "--fps", "0"],
        "invalid frame rate 0",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--fps", "1000"],
        "invalid frame rate 1000",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--size", "0"],
        "invalid video size 0",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--size", "100000"],
        "invalid video size 100000",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--size", "641"],
        "invalid video size 641",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--size", "320x181"],
        "invalid video size 320x181",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--size", "320by180"],
        "WIDTHxHEIGHT",
        &out,
    );
    let missing = dir.join("nobody");
    assert_fails(
        &["say", "あ", "-o", o, "--person", missing.to_str().unwrap()],
        &format!("person directory {}", missing.display()),
        &out,
    );
    let corrupt = dir.join("corrupt");
    std::fs::create_dir_all(&corrupt).unwrap();
    std::fs::write(corrupt.join("person.toml"), "not = [valid").unwrap();
    assert_fails(
        &["say", "あ", "-o", o, "--person", corrupt.to_str().unwrap()],
        &format!("person directory {}", corrupt.display()),
        &out,
    );
    let nowhere = dir.join("no-such-folder").join("out.mp4");
    assert_fails(
        &["say", "あ", "-o", nowhere.to_str().unwrap()],
        "does not exist",
        &nowhere,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--turn", "90"],
        "the camera's turn must be -60 to 60 degrees",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--audio", "mp3"],
        "unknown audio codec",
        &out,
    );
    assert_fails(
        &["say", "あ", "-o", o, "--background", "red"],
        "background",
        &out,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gif_and_png_frames_are_written() {
    let dir = tempdir("gif");
    let gif = dir.join("a.gif");
    let frames = dir.join("frames");
    let o = common::bin()
        .args([
            "say",
            "こんにちは。",
            "-q",
            "--size",
            "64",
            "--fps",
            "10",
            "-o",
        ])
        .arg(&gif)
        .arg("--frames")
        .arg(&frames)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&gif).unwrap();
    assert!(bytes.starts_with(b"GIF8"));
    let n = std::fs::read_dir(&frames).unwrap().count();
    assert!(n >= 5, "{n} PNG frames");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The box `[left, top, right, bottom]` (pixels, exclusive) of a PNG frame's pixels that are
/// not the black background, and the frame's size.
fn head_box(png: &Path) -> ([usize; 4], [usize; 2]) {
    let img = image::open(png).unwrap().to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut b = [w, h, 0, 0];
    for (x, y, p) in img.enumerate_pixels() {
        if p.0.iter().map(|&c| c as u32).sum::<u32>() > 60 {
            let (x, y) = (x as usize, y as usize);
            b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
        }
    }
    (b, [w, h])
}

/// [`head_box`] of the skin and hair only (redder than blue: the clothing is a slate blue).
fn skin_box(png: &Path) -> ([usize; 4], [usize; 2]) {
    let img = image::open(png).unwrap().to_rgb8();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut b = [w, h, 0, 0];
    for (x, y, p) in img.enumerate_pixels() {
        let [r, g, bl] = p.0.map(|c| c as u32);
        if r + g + bl > 60 && r > bl + 10 {
            let (x, y) = (x as usize, y as usize);
            b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
        }
    }
    (b, [w, h])
}

#[test]
fn any_frame_size_wide_and_vertical() {
    let dir = tempdir("sizes");
    let say_framed = |size: &str, out: &Path, frames: &Path, framing: &str| {
        let o = common::bin()
            .args([
                "say",
                "こんにちは。",
                "-q",
                "--fps",
                "5",
                "--background",
                "#000000",
                "--framing",
                framing,
            ])
            .args(["--size", size, "-o"])
            .arg(out)
            .arg("--frames")
            .arg(frames)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{size}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let say = |size: &str, out: &Path, frames: &Path| say_framed(size, out, frames, "head");
    let first = |frames: &Path| {
        let mut names: Vec<_> = std::fs::read_dir(frames)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        names.sort();
        names[0].clone()
    };
    // square, wide and vertical frames of the same speech
    let (sq, wide, tall) = (dir.join("sq"), dir.join("wide"), dir.join("tall"));
    say("160", &dir.join("sq.gif"), &sq);
    say("320x180", &dir.join("wide.mp4"), &wide);
    say("180x320", &dir.join("tall.gif"), &tall);
    let (s, s_size) = head_box(&first(&sq));
    let (w, w_size) = head_box(&first(&wide));
    let (_, t_size) = head_box(&first(&tall));
    assert_eq!(
        (s_size, w_size, t_size),
        ([160, 160], [320, 180], [180, 320])
    );
    let centre_x = |b: [usize; 4]| (b[0] + b[2]) as f64 / 2.0;
    let height = |b: [usize; 4]| (b[3] - b[1]) as f64;
    let width = |b: [usize; 4]| (b[2] - b[0]) as f64;
    // wide: the head as tall (relative to the frame) as in the square, in the middle
    assert!(
        (height(w) / 180.0 - height(s) / 160.0).abs() < 0.03,
        "head {} of 180 px high, {} of 160 in the square",
        height(w),
        height(s)
    );
    assert!((centre_x(w) - 160.0).abs() < 4.0, "wide: head box {w:?}");
    // vertical: the head (its skin and hair) at least as wide (relative to the frame) as in
    // the square (closer in, so that the frame ends above the shoulders' hem), clear of the
    // sides and the top, above the middle
    let (t, _) = skin_box(&first(&tall));
    let (s_skin, _) = skin_box(&first(&sq));
    assert!(
        width(t) / 180.0 >= width(s_skin) / 160.0 - 0.01 && width(t) < 180.0 * 0.8,
        "head {} of 180 px wide, {} of 160 in the square",
        width(t),
        width(s_skin)
    );
    assert!(
        (centre_x(t) - 90.0).abs() < 4.0 && t[0] > 0 && t[2] < 180,
        "tall: {t:?}"
    );
    let middle = (t[1] + t[3]) as f64 / 2.0 / 320.0;
    assert!(
        t[1] > 0 && middle < 0.5,
        "tall: head and neck box {t:?}, its middle at {middle:.2}"
    );
    // No neck cut: the neck runs into the shoulders, which run out of the frame's bottom
    // (the figure's run through the bottom row's middle is wider than the head).
    let no_cut = |frames: &Path| {
        let png = first(frames);
        let img = image::open(&png).unwrap().to_rgb8();
        let (w, y) = (img.width() as usize, img.height() - 1);
        let figure = |x: usize| {
            img.get_pixel(x as u32, y)
                .0
                .iter()
                .map(|&c| c as u32)
                .sum::<u32>()
                > 60
        };
        let left = (0..=w / 2).rev().take_while(|&x| figure(x)).count();
        let right = (w / 2..w).take_while(|&x| figure(x)).count();
        let head = width(skin_box(&png).0);
        assert!(
            left + right > head as usize,
            "{}: the bottom row's figure {} px wide, the head {head} px",
            frames.display(),
            left + right
        );
    };
    for frames in [&sq, &wide, &tall] {
        no_cut(frames);
    }
    if have_ffmpeg() {
        let o = Command::new("ffprobe")
            .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
            .args(["stream=width,height", "-of", "csv=p=0"])
            .arg(dir.join("wide.mp4"))
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), "320,180");
    }
    // the bust (the default): head and shoulders, centred, clear of the top, the
    // shoulders running out of the frame at the bottom in every shape of frame
    for (name, size, [fw, fh]) in [
        ("bust_sq", "160", [160usize, 160usize]),
        ("bust_wide", "320x180", [320, 180]),
        ("bust_tall", "180x320", [180, 320]),
    ] {
        let frames = dir.join(name);
        say_framed(size, &dir.join(format!("{name}.gif")), &frames, "bust");
        let (b, got) = head_box(&first(&frames));
        assert_eq!(got, [fw, fh]);
        assert!(b[1] > 0 && b[3] == fh, "{name}: figure box {b:?}");
        assert!(
            (centre_x(b) - fw as f64 / 2.0).abs() < 4.0,
            "{name}: figure box {b:?}"
        );
        no_cut(&frames);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_transparent_background_in_an_animated_png_and_png_frames() {
    let dir = tempdir("alpha");
    let (apng, frames, mp4) = (dir.join("a.png"), dir.join("f"), dir.join("a.mp4"));
    let o = common::bin()
        .args([
            "say",
            "こんにちは。",
            "-q",
            "--fps",
            "10",
            "--size",
            "96x128",
        ])
        .args(["--background", "transparent", "-o"])
        .arg(&apng)
        .arg("--frames")
        .arg(&frames)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pngs = std::fs::read_dir(&frames).unwrap().count();
    // the animated PNG: every frame, 1/10 s each, RGBA
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&apng).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let actl = reader.info().animation_control.unwrap();
    assert_eq!(actl.num_frames as usize, pngs);
    assert_eq!(reader.info().color_type, png::ColorType::Rgba);
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (96, 128));
    let fc = reader.info().frame_control.unwrap();
    assert_eq!((fc.delay_num, fc.delay_den), (1, 10));
    // clear round the head, opaque on it, partly clear only along the (anti-aliased)
    // outline, a band a pixel wide
    let alpha: Vec<u8> = buf.chunks_exact(4).map(|p| p[3]).collect();
    let clear = alpha.iter().filter(|&&a| a == 0).count() as f64 / alpha.len() as f64;
    let opaque = alpha.iter().filter(|&&a| a == 255).count() as f64 / alpha.len() as f64;
    let partial = 1.0 - clear - opaque;
    assert!(alpha[0] == 0 && alpha[95] == 0, "top corners");
    assert!(
        clear > 0.3 && opaque > 0.2 && (0.005..0.05).contains(&partial),
        "{clear} clear, {opaque} opaque, {partial} partly"
    );
    let centre = (40 * 96 + 48) * 4;
    assert_eq!(buf[centre + 3], 255, "the face's middle");
    // a PNG frame carries the same alpha
    let first = image::open(frames.join("frame_000000.png"))
        .unwrap()
        .to_rgba8();
    let same = first
        .pixels()
        .zip(alpha.iter())
        .filter(|(p, a)| p.0[3] == **a)
        .count();
    assert_eq!(same, alpha.len());
    // an MP4 cannot be transparent: refused before anything is made
    assert_fails(
        &[
            "say",
            "あ",
            "-o",
            mp4.to_str().unwrap(),
            "--background",
            "transparent",
        ],
        "has no transparency",
        &mp4,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// PSNR (dB) of `a` against the reference `r` (RGBA frames of one size) over the pixels
/// `band` (their indices), RGB only.
fn psnr(a: &[u8], r: &[u8], band: &[usize]) -> f64 {
    let mut se = 0.0;
    for &k in band {
        for c in 0..3 {
            se += (a[k * 4 + c] as f64 - r[k * 4 + c] as f64).powi(2);
        }
    }
    let mse = se / (band.len() * 3).max(1) as f64;
    10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10()
}

/// Renderers of `head` on the default background, square, at `n` px and at `n * k` px
/// (the supersampled reference).
fn supersampling_pair(head: &Head, n: usize, k: usize) -> (FaceRenderer<'_>, FaceRenderer<'_>) {
    let bg = omokage_render::Background::Color(talking::DEFAULT_BACKGROUND);
    let at = |side: usize| {
        FaceRenderer::new(head, talking::FrameSize::square(side as u32), bg.clone()).unwrap()
    };
    (at(n), at(n * k))
}

#[test]
fn the_outline_is_anti_aliased_toward_a_4x4_supersampled_frame() {
    // The same frame at 160 px, and at 640 px averaged over 4 x 4 pixels (the reference):
    // PSNR over the outline band (the pixels the reference's silhouette crosses), without
    // and with the outline's anti-aliasing, head upright and turned.
    let head = Head::generic().unwrap();
    let (n, k) = (160usize, 4usize);
    let (mut small, mut big) = supersampling_pair(&head, n, k);
    big.set_smooth_outline(false);
    let weights = omokage_display_plan::Weights::default();
    for (what, yaw, roll) in [("upright", 0.0, 0.0), ("turned", 0.35, 0.12)] {
        let pose = omokage_display_plan::HeadPose {
            yaw_rad: yaw,
            pitch_rad: 0.05,
            roll_rad: roll,
        };
        let reference_big = big.render(&weights, &pose).unwrap().to_vec();
        // the reference and how much of each pixel the head covers (its background is
        // opaque, so coverage is where the big frame differs from the background)
        let mut reference = vec![0u8; n * n * 4];
        let mut band = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let (mut sum, mut covered) = ([0u32; 4], 0);
                for dy in 0..k {
                    for dx in 0..k {
                        let q = ((y * k + dy) * n * k + x * k + dx) * 4;
                        let p = &reference_big[q..q + 4];
                        for c in 0..4 {
                            sum[c] += p[c] as u32;
                        }
                        if p[..3] != talking::DEFAULT_BACKGROUND[..3] {
                            covered += 1;
                        }
                    }
                }
                for c in 0..4 {
                    reference[(y * n + x) * 4 + c] = ((sum[c] + 8) / 16) as u8;
                }
                if covered > 0 && covered < k * k {
                    band.push(y * n + x);
                }
            }
        }
        assert!(
            band.len() > 200,
            "{what}: outline band of {} pixels",
            band.len()
        );
        small.set_smooth_outline(false);
        let plain = psnr(small.render(&weights, &pose).unwrap(), &reference, &band);
        small.set_smooth_outline(true);
        let smooth = psnr(small.render(&weights, &pose).unwrap(), &reference, &band);
        println!(
            "{what}: outline band {} px, PSNR {plain:.1} dB without, {smooth:.1} dB with",
            band.len()
        );
        assert!(
            smooth > plain + 3.0,
            "{what}: {plain:.1} dB without, {smooth:.1} dB with"
        );
    }
}

#[test]
fn interior_edges_are_anti_aliased_toward_a_4x4_supersampled_frame() {
    // As the outline test, for the edges inside the head: the band is the pixels whose
    // 4 x 4 samples in the reference are all head but lie on two surfaces (a depth step
    // of over 1.5 % of the head's depth range: eyelids over the eyes, lips over the teeth,
    // the nose over the far cheek). The head speaks "a" (teeth showing), upright and
    // turned; the outline is smoothed in all three frames.
    let head = Head::generic().unwrap();
    let (n, k) = (200usize, 4usize);
    let (mut small, mut big) = supersampling_pair(&head, n, k);
    big.set_smooth_interior(false);
    let weights = omokage_display_plan::Weights {
        rest: 0.3,
        a: 0.7,
        ..Default::default()
    };
    for (what, yaw, roll) in [("upright", 0.0, 0.0), ("turned", 0.45, 0.1)] {
        let pose = omokage_display_plan::HeadPose {
            yaw_rad: yaw,
            pitch_rad: 0.05,
            roll_rad: roll,
        };
        let reference_big = big.render(&weights, &pose).unwrap().to_vec();
        let depth = big.depth().to_vec();
        let (lo, hi) = depth
            .iter()
            .filter(|d| d.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &d| {
                (l.min(d), h.max(d))
            });
        let step = 0.015 * (hi - lo);
        let mut reference = vec![0u8; n * n * 4];
        let mut band = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let (mut sum, mut all_head) = ([0u32; 4], true);
                let (mut near, mut far) = (f32::INFINITY, f32::NEG_INFINITY);
                for dy in 0..k {
                    for dx in 0..k {
                        let q = (y * k + dy) * n * k + x * k + dx;
                        for c in 0..4 {
                            sum[c] += reference_big[q * 4 + c] as u32;
                        }
                        let d = depth[q];
                        all_head &= d.is_finite();
                        near = near.min(d);
                        far = far.max(d);
                    }
                }
                for c in 0..4 {
                    reference[(y * n + x) * 4 + c] = ((sum[c] + 8) / 16) as u8;
                }
                if all_head && far - near > step {
                    band.push(y * n + x);
                }
            }
        }
        assert!(
            band.len() > 150,
            "{what}: interior band of {} pixels",
            band.len()
        );
        let all: Vec<usize> = (0..n * n).collect();
        small.set_smooth_interior(false);
        let frame = small.render(&weights, &pose).unwrap();
        let (plain, plain_all) = (
            psnr(frame, &reference, &band),
            psnr(frame, &reference, &all),
        );
        small.set_smooth_interior(true);
        let frame = small.render(&weights, &pose).unwrap();
        let (smooth, smooth_all) = (
            psnr(frame, &reference, &band),
            psnr(frame, &reference, &all),
        );
        println!(
            "{what}: interior band {} px, PSNR {plain:.1} dB without, {smooth:.1} dB with \
             (whole frame {plain_all:.2} / {smooth_all:.2} dB)",
            band.len()
        );
        assert!(smooth_all >= plain_all, "{what}: the whole frame got worse");
        assert!(
            smooth > plain + 1.0,
            "{what}: {plain:.1} dB without, {smooth:.1} dB with"
        );
    }
}

/// Serves `page` at `/` and `video` at `/v.mp4` (with byte ranges) until the process ends.
/// Serves the page and the video (with byte ranges) on loopback; a request for
/// `/report?...` stores its query in the returned slot (how the page reports back).
fn serve(page: String, video: Vec<u8>) -> (u16, std::sync::Arc<std::sync::Mutex<Option<String>>>) {
    use std::io::{BufRead, BufReader, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let report = std::sync::Arc::new(std::sync::Mutex::new(None));
    let slot = report.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming().flatten() {
            let (page, video, slot) = (page.clone(), video.clone(), slot.clone());
            std::thread::spawn(move || {
                let mut reader = BufReader::new(stream.try_clone().unwrap());
                let mut first = String::new();
                if reader.read_line(&mut first).is_err() {
                    return;
                }
                let mut range = None;
                loop {
                    let mut line = String::new();
                    if reader.read_line(&mut line).unwrap_or(0) == 0 || line == "\r\n" {
                        break;
                    }
                    let lower = line.to_ascii_lowercase();
                    if let Some(r) = lower.strip_prefix("range: bytes=") {
                        let (a, b) = r.trim().split_once('-').unwrap_or(("0", ""));
                        let a: usize = a.parse().unwrap_or(0);
                        let b: usize = b.parse().unwrap_or(video.len() - 1);
                        range = Some((a, b.min(video.len() - 1)));
                    }
                }
                let mut out = stream;
                if let Some(q) = first
                    .split_whitespace()
                    .nth(1)
                    .and_then(|u| u.strip_prefix("/report?"))
                {
                    *slot.lock().unwrap() = Some(q.to_string());
                    let _ = out.write_all(b"HTTP/1.1 204 No Content\r\nConnection: close\r\n\r\n");
                    return;
                }
                let (head, body): (String, &[u8]) = if first.contains("/v.mp4") {
                    match range {
                        Some((a, b)) => (
                            format!(
                                "HTTP/1.1 206 Partial Content\r\nContent-Type: video/mp4\r\n\
                                 Accept-Ranges: bytes\r\nContent-Range: bytes {a}-{b}/{}\r\n\
                                 Content-Length: {}\r\nConnection: close\r\n\r\n",
                                video.len(),
                                b + 1 - a
                            ),
                            &video[a..=b],
                        ),
                        None => (
                            format!(
                                "HTTP/1.1 200 OK\r\nContent-Type: video/mp4\r\n\
                                 Accept-Ranges: bytes\r\nContent-Length: {}\r\n\
                                 Connection: close\r\n\r\n",
                                video.len()
                            ),
                            &video[..],
                        ),
                    }
                } else {
                    (
                        format!(
                            "HTTP/1.1 200 OK\r\nContent-Type: text/html\r\n\
                             Content-Length: {}\r\nConnection: close\r\n\r\n",
                            page.len()
                        ),
                        page.as_bytes(),
                    )
                };
                let _ = out.write_all(head.as_bytes());
                let _ = out.write_all(body);
            });
        }
    });
    (port, report)
}

#[test]
fn mp4_plays_to_the_end_in_headless_chromium() {
    let Some(chromium) = common::chromium() else {
        return;
    };
    let dir = tempdir("chromium");
    let out = dir.join("play.mp4");
    let o = common::bin()
        .args(["say", "こんにちは。", "-q", "--size", "160", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = r#"<html><body>
<video id="v" src="/v.mp4" playsinline></video>
<script>
const v = document.getElementById('v');
const report = (q) => fetch('/report?' + q);
v.addEventListener('ended', () => report('ended&duration=' + v.duration.toFixed(2) +
  '&time=' + v.currentTime.toFixed(2) + '&audio_bytes=' + (v.webkitAudioDecodedByteCount || 0)));
v.addEventListener('error', () => report('error&code=' + (v.error && v.error.code)));
v.playbackRate = 2;
v.play().catch(e => report('error&play=' + encodeURIComponent(String(e))));
</script></body></html>"#;
    let (port, report) = serve(page.to_string(), std::fs::read(&out).unwrap());
    let profile = dir.join("profile");
    let mut child = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--autoplay-policy=no-user-gesture-required",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("http://127.0.0.1:{port}/"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    let result = loop {
        if let Some(r) = report.lock().unwrap().clone() {
            break Some(r);
        }
        if started.elapsed() > std::time::Duration::from_secs(30) {
            break None;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    let _ = child.kill();
    let _ = child.wait();
    eprintln!("chromium reported: {result:?}");
    let result = result.expect("chromium reported nothing within 30 s");
    assert!(
        result.starts_with("ended"),
        "the video did not play to the end: {result}"
    );
    let field = |k: &str| -> f64 {
        result
            .split('&')
            .find_map(|kv| kv.strip_prefix(k)?.strip_prefix('=')?.parse().ok())
            .unwrap_or(f64::NAN)
    };
    assert!(field("duration") > 0.5, "{result}");
    assert!((field("time") - field("duration")).abs() < 0.1, "{result}");
    assert!(field("audio_bytes") > 0.0, "no audio was decoded: {result}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn lipsync_of_a_16_khz_recording_is_in_sync() {
    if !have_ffmpeg() {
        return;
    }
    let dir = tempdir("lipsync");
    // The "recording": our speech at 48 kHz, decimated to 16 kHz; its pauses give onsets.
    // Two sentences, the second with a comma pause.
    let text = "朝ごはんを食べました。大きな犬が走っています、青い空がきれいです。";
    let speech = common::engine()
        .say(
            text,
            &omokage::SayOptions::new(omokage::styles::default_style("mei")),
        )
        .unwrap();
    let rec = dir.join("rec16.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&rec, spec).unwrap();
    for c in speech.samples.chunks(3) {
        let m = c.iter().sum::<f32>() / c.len() as f32;
        w.write_sample((m * 32767.0) as i16).unwrap();
    }
    w.finalize().unwrap();
    let out = dir.join("lipsync.mp4");
    let o = common::bin()
        .args(["-q", "lipsync"])
        .arg(&rec)
        .args(["--text", text, "--size", "320", "--framing", "head", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let vowels = vowel_centres(
        speech
            .plan
            .phonemes
            .iter()
            .map(|p| (p.symbol.as_str(), p.start_s, p.end_s)),
    );
    let (mean, max, onsets) = measure_sync(&out, &vowels);
    assert!(onsets >= 3, "found {onsets} sound onsets");
    assert!(mean <= 0.040, "mean |offset| {mean:.3} s");
    assert!(max <= 0.080, "max |offset| {max:.3} s");
    // The same with the recording's phoneme times given as a label file (both sentences).
    let lab = dir.join("rec16.lab");
    let (_, entries) = common::as_recording(&speech);
    omokage_align::write_lab(&lab, &entries).unwrap();
    let out_lab = dir.join("lipsync_lab.mp4");
    let o = common::bin()
        .args(["-q", "lipsync"])
        .arg(&rec)
        .args([
            "--text",
            text,
            "--size",
            "320",
            "--framing",
            "head",
            "--lab",
        ])
        .arg(&lab)
        .arg("-o")
        .arg(&out_lab)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (mean, max, _) = measure_sync(&out_lab, &vowels);
    assert!(
        mean <= 0.040 && max <= 0.080,
        "with the label file: {mean:.3} / {max:.3} s"
    );
    // A WAV is not a video output here.
    let o = common::bin()
        .args(["lipsync"])
        .arg(&rec)
        .args(["--text", text, "-o"])
        .arg(dir.join("x.wav"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn display_plan_exports_and_background_images() {
    let dir = tempdir("plan");
    let wav = dir.join("a.wav");
    let json = dir.join("plan.json");
    let tsv = dir.join("plan.tsv");
    for plan in [&json, &tsv] {
        let o = common::bin()
            .args(["-q", "say", "ままとパパ。", "-o"])
            .arg(&wav)
            .arg("--display-plan")
            .arg(plan)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let frames = doc["frames"].as_array().unwrap();
    assert!(frames.len() > 10);
    let max_jaw = frames
        .iter()
        .map(|f| f["arkit"]["jawOpen"].as_f64().unwrap())
        .fold(0.0, f64::max);
    let max_m = frames
        .iter()
        .map(|f| f["weights"]["m"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(max_jaw > 0.2 && max_m > 0.8, "jawOpen {max_jaw}, m {max_m}");
    let cues = std::fs::read_to_string(&tsv).unwrap();
    assert!(cues.starts_with("0.000\tX"), "{cues}");
    assert!(
        cues.lines().any(|l| l.ends_with("\tA")),
        "no closed-lips cue: {cues}"
    );

    // A background image fills the frame's corners.
    let bg = dir.join("bg.png");
    let rgba: Vec<u8> = (0..64 * 64).flat_map(|_| [51u8, 102, 153, 255]).collect();
    omokage_render::write_png(&bg, 64, 64, &rgba).unwrap();
    let frames_dir = dir.join("frames");
    let o = common::bin()
        .args(["-q", "say", "こんにちは。", "--size", "64", "--frames"])
        .arg(&frames_dir)
        .arg("--background")
        .arg(&bg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first = std::fs::read_dir(&frames_dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .min()
        .unwrap();
    let tex = omokage_render::read_png(&first).unwrap();
    let px = &tex.rgba()[..4];
    assert!(
        (px[0] as i32 - 51).abs() < 8 && (px[2] as i32 - 153).abs() < 8,
        "corner {px:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
