//! Shared helpers for the integration tests: synthetic media and ffmpeg/ffprobe access.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub const W: u32 = 160;
pub const H: u32 = 120;
pub const FPS: u32 = 25;
pub const FRAMES: u32 = 50;
pub const ONSET_FRAME: u32 = 25;
pub const RATE: u32 = 48_000;
pub const BOX: u32 = 32;

/// A fresh, empty scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("omokage-video-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Frame `k`: black, and from frame 25 on a bright box moving right whose colour changes
/// every frame.
pub fn synthetic_frame(k: u32) -> Vec<u8> {
    let mut f = vec![0u8; (W * H * 4) as usize];
    for px in f.chunks_exact_mut(4) {
        px[3] = 255;
    }
    if k >= ONSET_FRAME {
        let j = k - ONSET_FRAME;
        let x0 = 8 + j * 4;
        let y0 = 44;
        let colour = [255u8, 255 - (j % 8) as u8 * 10, 255 - (j % 5) as u8 * 12];
        for y in y0..y0 + BOX {
            for x in x0..(x0 + BOX).min(W) {
                let i = ((y * W + x) * 4) as usize;
                f[i..i + 3].copy_from_slice(&colour);
            }
        }
    }
    f
}

/// 2 s of silence then, from exactly 1.0 s, a 1 kHz tone of amplitude 0.5 starting at phase 0.
pub fn synthetic_audio() -> Vec<f32> {
    let onset = (RATE * ONSET_FRAME / FPS) as usize;
    (0..(RATE * FRAMES / FPS) as usize)
        .map(|i| {
            if i < onset {
                0.0
            } else {
                let t = (i - onset) as f64 / f64::from(RATE);
                (0.5 * (2.0 * std::f64::consts::PI * 1000.0 * t).sin()) as f32
            }
        })
        .collect()
}

/// True when ffmpeg and ffprobe are usable. Absent: panics with instructions, unless
/// `OMOKAGE_SKIP_FFMPEG=1` outside CI, in which case it prints a loud notice and returns
/// false. With `CI` set a missing ffmpeg always fails, so a green CI run decoded every MP4.
pub fn have_ffmpeg() -> bool {
    let ok = |tool: &str| {
        Command::new(tool)
            .arg("-version")
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if ok("ffprobe") && ok("ffmpeg") {
        return true;
    }
    if std::env::var("OMOKAGE_SKIP_FFMPEG").as_deref() == Ok("1")
        && std::env::var_os("CI").is_none()
    {
        // Written to the real stderr (not the test harness's captured one) so it is seen.
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "\n!!!!!!!! SKIPPED: ffmpeg/ffprobe not on PATH and OMOKAGE_SKIP_FFMPEG=1: \
             the MP4 decode checks did NOT run !!!!!!!!\n"
        );
        return false;
    }
    panic!(
        "ffmpeg/ffprobe not found on PATH: these tests decode the MP4 to check it. \
         Install it (apt-get install -y ffmpeg) or set OMOKAGE_SKIP_FFMPEG=1 to skip (not \
         honoured when CI is set)."
    );
}

pub fn run(cmd: &mut Command) -> Vec<u8> {
    let out = cmd.output().expect("run ffmpeg/ffprobe");
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// `key=value` lines of `ffprobe -show_entries <entries>` for one stream selector.
pub fn probe(path: &Path, select: &str, entries: &str) -> Vec<(String, String)> {
    let mut cmd = Command::new("ffprobe");
    cmd.args(["-v", "error"]);
    if !select.is_empty() {
        cmd.args(["-select_streams", select]);
    }
    cmd.args([
        "-show_entries",
        entries,
        "-of",
        "default=noprint_wrappers=1",
    ])
    .arg(path);
    String::from_utf8(run(&mut cmd))
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect()
}

pub fn probe_one(path: &Path, select: &str, entries: &str, key: &str) -> String {
    probe(path, select, entries)
        .into_iter()
        .find(|(k, _)| k == key)
        .unwrap_or_else(|| panic!("ffprobe gave no {key} for {select}"))
        .1
}

/// Presentation times (s) of the decoded video frames.
pub fn video_frame_times(path: &Path) -> Vec<f64> {
    probe(path, "v:0", "frame=pts_time")
        .into_iter()
        .filter(|(k, _)| k == "pts_time")
        .map(|(_, v)| v.parse().unwrap())
        .collect()
}

/// Decoded video frames as RGB24 (ffmpeg's own colour conversion, following the stream's
/// signalled matrix and range).
pub fn decode_rgb(path: &Path, width: u32, height: u32) -> Vec<Vec<u8>> {
    let bytes = run(Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args([
            "-map",
            "0:v:0",
            "-fps_mode",
            "passthrough",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-",
        ]));
    let n = (width * height * 3) as usize;
    assert_eq!(bytes.len() % n, 0);
    bytes.chunks_exact(n).map(<[u8]>::to_vec).collect()
}

/// Decoded mono audio at 48 kHz on ffmpeg's timeline: `aresample=async=1:first_pts=0` pads or
/// trims so that output sample `i` is the instant `i / 48000` s, as a player would present it.
pub fn decode_audio(path: &Path) -> Vec<f32> {
    let bytes = run(Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args([
            "-map",
            "0:a:0",
            "-af",
            "aresample=async=1:first_pts=0",
            "-ac",
            "1",
            "-ar",
            "48000",
            "-f",
            "f32le",
            "-",
        ]));
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

/// Top-level MP4 box types in file order (parsed here, not by ffprobe).
pub fn top_level_boxes(bytes: &[u8]) -> Vec<String> {
    let mut out = Vec::new();
    let mut pos = 0usize;
    while pos + 8 <= bytes.len() {
        let size32 = u32::from_be_bytes(bytes[pos..pos + 4].try_into().unwrap()) as u64;
        let typ = String::from_utf8_lossy(&bytes[pos + 4..pos + 8]).into_owned();
        let size = match size32 {
            0 => (bytes.len() - pos) as u64,
            1 => u64::from_be_bytes(bytes[pos + 8..pos + 16].try_into().unwrap()),
            s => s,
        };
        assert!(size >= 8, "bad box size {size} for {typ} at {pos}");
        out.push(typ);
        pos += size as usize;
    }
    assert_eq!(pos, bytes.len(), "boxes do not tile the file");
    out
}

/// Number of pixels brighter than mid-grey in an RGB24 frame.
pub fn bright_pixels(rgb: &[u8]) -> usize {
    rgb.chunks_exact(3)
        .filter(|p| (u32::from(p[0]) + u32::from(p[1]) + u32::from(p[2])) > 3 * 128)
        .count()
}

pub fn psnr(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    let mse = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (255.0f64.powi(2) / mse.max(1e-12)).log10()
}

/// Frames ffprobe decodes from the first video stream (`-count_frames`).
pub fn count_video_frames(path: &Path) -> u32 {
    let out = run(Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames"])
        .args([
            "-show_entries",
            "stream=nb_read_frames",
            "-of",
            "default=nw=1:nk=1",
        ])
        .arg(path));
    String::from_utf8(out).unwrap().trim().parse().unwrap()
}

/// Onset of a tone in `x` (48 kHz): the first sample at which the RMS over the next 1 ms
/// reaches half the tone's steady RMS (`amplitude / (2 sqrt 2)`). Energy-based, so coding
/// noise spread before a sharp onset (pre-echo) does not trigger it; the detector's own bias
/// cancels when the same detector is run on the input.
pub fn onset_seconds(x: &[f32], amplitude: f32) -> Option<f64> {
    const WIN: usize = 48;
    let target = (amplitude / (2.0 * std::f32::consts::SQRT_2)).powi(2) * WIN as f32;
    let mut energy: f32 = x.iter().take(WIN).map(|v| v * v).sum();
    for i in 0..x.len().saturating_sub(WIN) {
        if energy >= target {
            return Some(i as f64 / 48_000.0);
        }
        energy += x[i + WIN] * x[i + WIN] - x[i] * x[i];
    }
    None
}
