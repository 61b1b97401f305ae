//! `omokage lipsync`: a talking head driven by a recording instead of our synthesis.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use omokage::analysis::TimingSource;
use omokage::output::{check_distinct, existing};
use omokage::{Engine, Speech, SpeechPlan, styles};
use omokage_files::{Limit, input};

use crate::video_cli::{self, VideoArgs};

/// Arguments of `omokage lipsync`.
#[derive(Args)]
pub struct LipsyncArgs {
    /// The recording (WAV: any rate, 8-32 bit, mono or stereo).
    pub recording: PathBuf,
    /// Its transcript (Japanese; any number of sentences).
    #[arg(
        long,
        required_unless_present = "text_file",
        conflicts_with = "text_file"
    )]
    pub text: Option<String>,
    /// Read the transcript from a UTF-8 text file instead (for long recordings; at most
    /// 16 MB).
    #[arg(long, value_name = "FILE")]
    pub text_file: Option<PathBuf>,
    /// Phoneme times as an HTK label file; without it the recording is aligned to our own
    /// synthesis of the text automatically.
    #[arg(long, value_name = "FILE")]
    pub lab: Option<PathBuf>,
    /// Output video: .mp4 (with the recording as its sound), .gif or .png (animated PNG).
    #[arg(
        long,
        short = 'o',
        value_name = "FILE",
        required_unless_present_any = ["frames", "display_plan"]
    )]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub video: VideoArgs,
    /// The voice the alignment reference is synthesized with: mei or nitech.
    #[arg(long, default_value = "mei")]
    pub voice: String,
}

/// The output sample rate of our videos, Hz.
const VIDEO_AUDIO_HZ: u32 = 48_000;

/// Linear-interpolation resampling to `to_hz` (enough for a video's sound track; a recording
/// already at 48 kHz passes unchanged).
fn resample(samples: &[f64], from_hz: u32, to_hz: u32) -> Vec<f32> {
    if from_hz == to_hz || samples.is_empty() {
        return samples.iter().map(|&x| x as f32).collect();
    }
    let n = (samples.len() as u64 * to_hz as u64 / from_hz as u64) as usize;
    let step = from_hz as f64 / to_hz as f64;
    (0..n)
        .map(|i| {
            let t = i as f64 * step;
            let k = t.floor() as usize;
            let f = t - k as f64;
            let a = samples[k.min(samples.len() - 1)];
            let b = samples[(k + 1).min(samples.len() - 1)];
            (a + (b - a) * f) as f32
        })
        .collect()
}

/// The transcript from `--text` or `--text-file` (a regular UTF-8 file of at most 16 MiB,
/// about 5 hours of speech).
fn transcript(args: &LipsyncArgs) -> Result<String> {
    if let Some(text) = &args.text {
        return Ok(text.clone());
    }
    let Some(path) = &args.text_file else {
        bail!("give the transcript: --text TEXT or --text-file FILE");
    };
    Ok(input::read_text(path, Limit::SETTINGS)?)
}

/// Runs `omokage lipsync`.
pub fn run(
    cache: &omokage_data::Cache,
    progress: &dyn omokage_data::Progress,
    quiet: bool,
    args: LipsyncArgs,
) -> Result<()> {
    let started = Instant::now();
    let (_, job) = video_cli::plan_outputs(args.output.as_deref(), &args.video, false)?;
    let Some(mut job) = job else {
        bail!("give a video to write: -o out.mp4, -o out.gif or --frames DIR");
    };
    job.keep_occlusion_in(cache.root().join(crate::OCCLUSION_CACHE_DIR));
    let inputs = existing([
        Some(args.recording.as_path()),
        args.text_file.as_deref(),
        args.lab.as_deref(),
        args.video.person.as_deref(),
        Some(Path::new(&args.video.background)),
    ]);
    let outputs: Vec<&Path> = [
        args.output.as_deref(),
        args.video.display_plan.as_deref(),
        args.video.frames.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    check_distinct(&inputs, &outputs)?;
    let text = transcript(&args)?;
    let audio = omokage_pitch::read_wav(&args.recording)
        .with_context(|| format!("cannot use {}", args.recording.display()))?;
    let id: omokage_data::Voice = args
        .voice
        .parse()
        .map_err(|_| anyhow::anyhow!("unknown voice {:?}: use mei or nitech", args.voice))?;
    let front = omokage_accent::FrontEnd::load(&cache.dictionary(progress)?)?;
    let voice = omokage_synth::Voice::load(&cache.voice(id, progress)?)?;
    let engine = Engine::from_parts(front, voice);
    let lab = match &args.lab {
        Some(p) => Some(
            omokage_align::read_lab(p).with_context(|| format!("cannot use {}", p.display()))?,
        ),
        None => None,
    };
    let timing = match &lab {
        Some(entries) => TimingSource::Lab(entries),
        None => TimingSource::Align,
    };
    let timed = engine
        .time_recording(&audio, &text, timing, &styles::default_style(id.name()))
        .with_context(|| format!("cannot time {}", args.recording.display()))?;
    if let Some(a) = timed.alignment.as_ref().filter(|a| !a.reliable) {
        eprintln!(
            "omokage: warning: the alignment of {} looks unreliable ({}); the mouth may not \
             follow the speech",
            args.recording.display(),
            a.problems.join("; ")
        );
    }
    let duration_s = audio.duration_s();
    let phonemes = timed.phonemes;
    let aligned_s = started.elapsed().as_secs_f64();
    let speech = Speech {
        plan: SpeechPlan::from_phonemes(phonemes, VIDEO_AUDIO_HZ),
        // Sound only for the videos (a display plan alone needs none).
        samples: if job.outputs.is_empty() {
            Vec::new()
        } else {
            resample(&audio.samples, audio.sample_rate_hz, VIDEO_AUDIO_HZ)
        },
    };
    drop(audio.samples);
    let sound = omokage::talking::Soundtrack::Ready(&speech.samples);
    let summary = video_cli::render(&speech.plan, sound, &mut job, quiet)?;
    if !quiet {
        eprintln!(
            "lip-synced {} ({:.2} s{summary}, {:.2} s, of which timing {aligned_s:.2} s)",
            args.recording.display(),
            duration_s,
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::resample;

    #[test]
    fn resampling_keeps_duration_and_a_tone() {
        let from: Vec<f64> = (0..16_000)
            .map(|i| (2.0 * std::f64::consts::PI * 440.0 * i as f64 / 16_000.0).sin())
            .collect();
        let to = resample(&from, 16_000, 48_000);
        assert_eq!(to.len(), 48_000);
        // Zero crossings: 880 per second for a 440 Hz tone.
        let crossings = to
            .windows(2)
            .filter(|w| (w[0] < 0.0) != (w[1] < 0.0))
            .count();
        assert!((crossings as i64 - 880).abs() <= 2, "{crossings}");
        assert_eq!(resample(&from, 16_000, 16_000).len(), 16_000);
    }
}
