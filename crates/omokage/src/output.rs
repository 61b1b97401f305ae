//! Output files, all through `omokage-files`: each is written to an exclusive temporary beside
//! its target and renamed into place (devices and FIFOs are written through), so a failure or
//! an interruption never leaves a half-written file. Companion outputs of one command are
//! prepared first and committed together ([`commit_all`]).

use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{Context, Result};
pub use omokage_files::{OutputFile, commit_all};

use crate::engine::{Speech, SpeechPlan};

/// The writer a `fill` closure writes into.
pub type Sink<'a> = BufWriter<&'a mut OutputFile>;

/// Writes `path` atomically: `fill` writes into a temporary file in the same folder, which is
/// renamed onto `path` only when `fill` succeeded; otherwise it is removed.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut Sink<'_>) -> Result<()>) -> Result<()> {
    prepare(path, fill)?.commit()?;
    Ok(())
}

/// Writes `path` like [`write_atomic`] but leaves it uncommitted, for [`commit_all`].
pub fn prepare(path: &Path, fill: impl FnOnce(&mut Sink<'_>) -> Result<()>) -> Result<OutputFile> {
    omokage_files::prepare_file(path, |w| {
        fill(w).with_context(|| format!("cannot write {}", path.display()))
    })
}

/// Checks, before long work, that `path` can be written: its folder exists, it is not a
/// folder or a device of the wrong kind, and a temporary can be created beside it (and is
/// removed again).
pub fn check_writable(path: &Path) -> Result<()> {
    drop(OutputFile::create(path)?);
    Ok(())
}

/// Refuses, before any work, outputs that would overwrite an input or each other (compared
/// by file identity, so `a.wav`, `./a.wav` and a link to it are one file).
pub fn check_distinct(inputs: &[&Path], outputs: &[&Path]) -> Result<()> {
    Ok(omokage_files::check_distinct(inputs, outputs)?)
}

/// The files among `paths` that exist (the inputs an output may not overwrite).
pub fn existing<'a>(paths: impl IntoIterator<Item = Option<&'a Path>>) -> Vec<&'a Path> {
    paths.into_iter().flatten().filter(|p| p.exists()).collect()
}

/// 16-bit PCM mono WAV (prepared, see [`commit_all`]).
pub fn write_wav(path: &Path, speech: &Speech) -> Result<OutputFile> {
    prepare(path, |w| wav_into(w, speech))
}

/// A sample in [-1, 1] as the 16-bit integer our WAV files hold.
pub fn pcm16(sample: f32) -> i16 {
    (sample * 32767.0).round().clamp(-32768.0, 32767.0) as i16
}

/// The samples as 16-bit little-endian PCM (the data of our WAV files, without a header).
pub fn pcm16_bytes(speech: &Speech) -> Vec<u8> {
    speech
        .samples
        .iter()
        .flat_map(|&s| pcm16(s).to_le_bytes())
        .collect()
}

/// The speech as a 16-bit PCM mono WAV file in memory.
pub fn wav_bytes(speech: &Speech) -> Result<Vec<u8>> {
    let mut out = std::io::Cursor::new(Vec::new());
    wav_into(&mut out, speech)?;
    Ok(out.into_inner())
}

fn wav_into<W: Write + std::io::Seek>(w: W, speech: &Speech) -> Result<()> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: speech.plan.sample_rate_hz,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut wav = hound::WavWriter::new(w, spec)?;
    for &s in &speech.samples {
        wav.write_sample(pcm16(s))?;
    }
    wav.finalize()?;
    Ok(())
}

/// Phoneme times as HTK label text: one line per phoneme, start and end in 100 ns units,
/// then the phoneme.
pub fn lab_text(plan: &SpeechPlan) -> String {
    let mut out = String::new();
    for p in &plan.phonemes {
        out.push_str(&format!(
            "{} {} {}\n",
            (p.start_s * 1e7).round() as u64,
            (p.end_s * 1e7).round() as u64,
            p.symbol
        ));
    }
    out
}

/// Phoneme times as an HTK label file (start and end in 100 ns units, then the phoneme), or
/// as JSON when the path ends in `.json` (prepared, see [`commit_all`]).
pub fn write_timings(path: &Path, plan: &SpeechPlan) -> Result<OutputFile> {
    let json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    prepare(path, |w| {
        if json {
            let doc = serde_json::json!({
                "sample_rate_hz": plan.sample_rate_hz,
                "frame_s": plan.frame_s,
                "duration_s": plan.duration_s(),
                "phonemes": plan.phonemes,
                "moras": plan.moras,
            });
            serde_json::to_writer_pretty(&mut *w, &doc)?;
            writeln!(w)?;
        } else {
            w.write_all(lab_text(plan).as_bytes())?;
        }
        Ok(())
    })
}

/// The model F0 per frame: `time_s<TAB>f0_hz`, 0 on unvoiced frames, with a header line
/// (prepared, see [`commit_all`]).
pub fn write_f0(path: &Path, plan: &SpeechPlan) -> Result<OutputFile> {
    prepare(path, |w| {
        writeln!(w, "time_s\tf0_hz")?;
        for (k, f) in plan.f0_hz.iter().enumerate() {
            writeln!(w, "{:.3}\t{:.2}", k as f64 * plan.frame_s, f)?;
        }
        Ok(())
    })
}
