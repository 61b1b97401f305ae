//! Output files, each written to a temporary file beside its target and renamed into place,
//! so a failure never leaves a half-written file.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use crate::engine::{Speech, SpeechPlan};

/// Writes `path` atomically: `fill` writes into a temporary file in the same folder, which is
/// renamed onto `path` only when `fill` succeeded; otherwise it is removed.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<std::fs::File>) -> Result<()>,
) -> Result<()> {
    let tmp = temp_path(path)?;
    let result = (|| -> Result<()> {
        let file = std::fs::File::create(&tmp)
            .with_context(|| format!("cannot write {}", path.display()))?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        let file = w
            .into_inner()
            .map_err(|e| e.into_error())
            .with_context(|| format!("cannot write {}", path.display()))?;
        file.sync_all()
            .with_context(|| format!("cannot write {}", path.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Checks, before long work, that `path` can be written: its folder exists, it is not a
/// folder, and a file can be created beside it (the probe is removed again).
pub fn check_writable(path: &Path) -> Result<()> {
    let tmp = temp_path(path)?;
    std::fs::File::create(&tmp).with_context(|| format!("cannot write {}", path.display()))?;
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

/// The temporary file beside `path` that [`write_atomic`] fills.
fn temp_path(path: &Path) -> Result<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!(
            "cannot write {}: folder {} does not exist",
            path.display(),
            dir.display()
        );
    }
    if path.is_dir() {
        bail!("cannot write {}: it is a folder", path.display());
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    Ok(dir.join(format!(".{name}.{}.tmp", std::process::id())))
}

/// 16-bit PCM mono WAV.
pub fn write_wav(path: &Path, speech: &Speech) -> Result<()> {
    write_atomic(path, |w| {
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: speech.plan.sample_rate_hz,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut wav = hound::WavWriter::new(w, spec)?;
        for &s in &speech.samples {
            wav.write_sample((s * 32767.0).round().clamp(-32768.0, 32767.0) as i16)?;
        }
        wav.finalize()?;
        Ok(())
    })
}

/// Phoneme times as an HTK label file (start and end in 100 ns units, then the phoneme), or
/// as JSON when the path ends in `.json`.
pub fn write_timings(path: &Path, plan: &SpeechPlan) -> Result<()> {
    let json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    write_atomic(path, |w| {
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
            for p in &plan.phonemes {
                writeln!(
                    w,
                    "{} {} {}",
                    (p.start_s * 1e7).round() as u64,
                    (p.end_s * 1e7).round() as u64,
                    p.symbol
                )?;
            }
        }
        Ok(())
    })
}

/// The model F0 per frame: `time_s<TAB>f0_hz`, 0 on unvoiced frames, with a header line.
pub fn write_f0(path: &Path, plan: &SpeechPlan) -> Result<()> {
    write_atomic(path, |w| {
        writeln!(w, "time_s\tf0_hz")?;
        for (k, f) in plan.f0_hz.iter().enumerate() {
            writeln!(w, "{:.3}\t{:.2}", k as f64 * plan.frame_s, f)?;
        }
        Ok(())
    })
}
