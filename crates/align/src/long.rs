//! Alignment of long recordings in chunks: memory bounded by the chunk, time linear in the
//! length.

use crate::align::band_cells;
use crate::{AlignConfig, AlignError, AlignReport, MfccConfig, PathSlopeStats, align_audio};

/// One piece of the reference (typically one sentence of our synthesis), made on demand by
/// the caller of [`align_long`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePiece {
    /// Mono samples.
    pub samples: Vec<f64>,
    /// Their rate, Hz.
    pub rate_hz: u32,
    /// Boundaries to carry over, seconds from the piece's start, non-decreasing, inside
    /// the piece (e.g. every phoneme's start and the last one's end).
    pub boundaries_s: Vec<f64>,
}

/// The result of [`align_long`].
#[derive(Debug, Clone, PartialEq)]
pub struct LongAlignment {
    /// Every piece's boundaries carried over to the recording, seconds from its start, in
    /// piece order (piece 0's, then piece 1's, ...), non-decreasing.
    pub boundaries_s: Vec<f64>,
    /// All chunks' figures together: costs are frame-weighted means, the worst window and
    /// the longest stall are the worst over the chunks; `problems` name the chunk's span of
    /// the recording.
    pub report: AlignReport,
    /// The reference filterbank warp used (chosen on the first chunk).
    pub warp: f64,
    /// How many chunks were aligned.
    pub chunks: usize,
}

/// Aligns a recording to a reference given as pieces (sentences) whose durations are known
/// in advance and whose audio is made on demand by `piece(k)`: consecutive pieces are
/// grouped into chunks of at least [`AlignConfig::chunk_s`] seconds of reference; each chunk
/// is aligned together with the next one (the look-ahead) to the stretch of recording where
/// they are expected (from the recording's current anchor, the chunks' length scaled by the
/// recording-to-reference length ratio, plus 25 %), and only the first chunk's part is kept;
/// the recording time of its end is the next anchor. The last chunk runs to the recording's
/// end. At most two chunks of reference audio are held at a time, so memory is bounded by
/// the chunk length, and time is linear in the recording's length.
///
/// With one chunk in all this is [`align_audio`] on the whole reference.
///
/// # Errors
/// [`AlignError::LengthMismatch`] before any piece is made, when the recording is more than
/// twice or less than half the reference's length; [`AlignError::Reference`] when `piece`
/// fails or makes a piece whose length differs from `piece_durations_s` by more than 0.1 s;
/// otherwise as [`align_audio`].
pub fn align_long<E: std::fmt::Display>(
    recording: &[f64],
    recording_rate_hz: u32,
    piece_durations_s: &[f64],
    mut piece: impl FnMut(usize) -> Result<ReferencePiece, E>,
    mfcc_config: &MfccConfig,
    config: &AlignConfig,
) -> Result<LongAlignment, AlignError> {
    if recording_rate_hz == 0 || recording.is_empty() {
        return Err(AlignError::NoFrames { which: "recording" });
    }
    if piece_durations_s.is_empty() {
        return Err(AlignError::NoFrames { which: "reference" });
    }
    if let Some(k) = piece_durations_s
        .iter()
        .position(|d| !(d.is_finite() && *d >= 0.0))
    {
        return Err(AlignError::Reference(format!(
            "piece {k} has duration {} s",
            piece_durations_s[k]
        )));
    }
    if config.chunk_s.is_nan() || config.chunk_s <= 0.0 {
        return Err(AlignError::Config(format!(
            "chunk_s must be positive, not {}",
            config.chunk_s
        )));
    }
    let rate = f64::from(recording_rate_hz);
    let recording_s = recording.len() as f64 / rate;
    let reference_s: f64 = piece_durations_s.iter().sum();
    if reference_s.is_nan()
        || reference_s <= 0.0
        || recording_s > 2.0 * reference_s
        || recording_s < 0.5 * reference_s
    {
        return Err(AlignError::LengthMismatch {
            recording_s,
            reference_s,
        });
    }
    let ratio = recording_s / reference_s;

    // Chunks: runs of pieces of at least chunk_s seconds (the last may be shorter).
    let mut chunks: Vec<std::ops::Range<usize>> = Vec::new();
    let mut start = 0;
    let mut acc = 0.0;
    for (k, d) in piece_durations_s.iter().enumerate() {
        acc += d;
        if acc >= config.chunk_s {
            chunks.push(start..k + 1);
            start = k + 1;
            acc = 0.0;
        }
    }
    if start < piece_durations_s.len() {
        match chunks.last_mut() {
            // A short tail joins the chunk before it.
            Some(last) if acc < 0.5 * config.chunk_s => last.end = piece_durations_s.len(),
            _ => chunks.push(start..piece_durations_s.len()),
        }
    }
    // Size check before any piece is made: the largest window (two chunks).
    let hop = mfcc_config.hop_s.max(1e-4);
    let chunk_s = |c: &std::ops::Range<usize>| -> f64 { piece_durations_s[c.clone()].iter().sum() };
    for w in 0..chunks.len() {
        let ref_s = chunk_s(&chunks[w]) + chunks.get(w + 1).map_or(0.0, chunk_s);
        let rec_s = (ref_s * ratio * 1.25).min(recording_s);
        let cells = band_cells(
            (rec_s / hop) as usize + 1,
            (ref_s / hop) as usize + 1,
            hop,
            config,
        );
        if cells > config.max_cells {
            return Err(AlignError::TooLong {
                recording_s: rec_s,
                reference_s: ref_s,
                cells,
                limit: config.max_cells,
            });
        }
    }

    let make = |k: usize, piece: &mut dyn FnMut(usize) -> Result<ReferencePiece, E>| {
        let p = piece(k).map_err(|e| AlignError::Reference(format!("piece {k}: {e}")))?;
        let d = p.samples.len() as f64 / f64::from(p.rate_hz.max(1));
        if p.rate_hz == 0 || (d - piece_durations_s[k]).abs() > 0.1 {
            return Err(AlignError::Reference(format!(
                "piece {k} is {d:.2} s long at {} Hz, {:.2} s was announced",
                p.rate_hz, piece_durations_s[k]
            )));
        }
        Ok(p)
    };
    let mut config = config.clone();
    let mut out = Vec::new();
    let mut anchor = 0usize; // recording sample where the current chunk starts
    let mut held: std::collections::VecDeque<ReferencePiece> = Default::default();
    let mut next_piece = 0usize;
    let mut stats = Combined::default();
    let mut warp = 1.0;
    for (c, chunk) in chunks.iter().enumerate() {
        let window = match chunks.get(c + 1) {
            Some(next) => chunk.start..next.end,
            None => chunk.clone(),
        };
        while next_piece < window.end {
            held.push_back(make(next_piece, &mut piece)?);
            next_piece += 1;
        }
        // The window's reference: its pieces end to end, at the first piece's rate.
        let pieces: Vec<&ReferencePiece> = held.iter().take(window.len()).collect();
        let ref_rate = pieces[0].rate_hz;
        let join = |ps: &[&ReferencePiece]| -> (Vec<f64>, Vec<f64>) {
            let mut samples = Vec::new();
            let mut bounds = Vec::new();
            for p in ps {
                // where the piece starts; never before the previous piece's last boundary
                // (its end: the two agree up to rounding, and boundaries must not decrease)
                let offset = (samples.len() as f64 / f64::from(ref_rate))
                    .max(bounds.last().copied().unwrap_or(0.0));
                if p.rate_hz == ref_rate {
                    samples.extend_from_slice(&p.samples);
                } else {
                    samples.extend(resample_linear(&p.samples, p.rate_hz, ref_rate));
                }
                bounds.extend(p.boundaries_s.iter().map(|b| offset + b));
            }
            (samples, bounds)
        };
        let (chunk_samples, chunk_bounds) = join(&pieces[..chunk.len()]);
        let last = c + 1 == chunks.len();
        let end = if last {
            recording.len()
        } else {
            // Pass 1: the chunk and the next one against where they are expected in the
            // recording; the chunk's end there is this chunk's end in the recording.
            let (samples, _) = join(&pieces);
            let chunk_end_s = chunk_samples.len() as f64 / f64::from(ref_rate);
            let window_ref_s = samples.len() as f64 / f64::from(ref_rate);
            let want = anchor + (window_ref_s * ratio * rate) as usize;
            let end = want.clamp(
                anchor + ((window_ref_s * 0.55 * rate) as usize),
                anchor + ((window_ref_s * 1.9 * rate) as usize),
            );
            let end = end.min(recording.len());
            let rec = &recording[anchor..end];
            // The window ends inside speech: no padding after it (the chunk's reference
            // ends in its pause, which must land on the recording's).
            let find = AlignConfig {
                check_order: false,
                edge_pad_s: 0.0,
                ..config.clone()
            };
            let a = align_audio(
                rec,
                recording_rate_hz,
                &samples,
                ref_rate,
                &[chunk_end_s],
                mfcc_config,
                &find,
            )
            .map_err(|e| no_fit(e, anchor as f64 / rate, c, chunks.len()))?;
            if c == 0 {
                warp = a.warp;
                config.warps = vec![warp];
            }
            (anchor + (a.boundaries_s[0] * rate).round() as usize)
                .clamp(anchor + 1, recording.len())
        };
        // Pass 2: the chunk alone between its two anchors, with every check.
        let rec = &recording[anchor..end];
        let a = align_audio(
            rec,
            recording_rate_hz,
            &chunk_samples,
            ref_rate,
            &chunk_bounds,
            mfcc_config,
            &config,
        )
        .map_err(|e| no_fit(e, anchor as f64 / rate, c, chunks.len()))?;
        if c == 0 {
            warp = a.warp;
            config.warps = vec![warp];
        }
        let offset_s = anchor as f64 / rate;
        out.extend(a.boundaries_s.iter().map(|b| offset_s + b));
        stats.add(
            &a.report,
            a.frame_cost.len(),
            (offset_s, end as f64 / rate),
            chunks.len() == 1,
        );
        for _ in 0..chunk.len() {
            held.pop_front();
        }
        anchor = end.min(recording.len() - 1);
    }
    // Boundaries are non-decreasing across chunks (an anchor is where the next chunk starts).
    for k in 1..out.len() {
        if out[k] < out[k - 1] {
            out[k] = out[k - 1];
        }
    }
    Ok(LongAlignment {
        boundaries_s: out,
        report: stats.report(recording_s / reference_s),
        warp,
        chunks: chunks.len(),
    })
}

/// A chunk that cannot be aligned, named by where it starts in the recording.
fn no_fit(e: AlignError, from_s: f64, chunk: usize, chunks: usize) -> AlignError {
    match e {
        AlignError::NoPath { .. } => AlignError::Reference(format!(
            "the recording from {from_s:.1} s does not fit chunk {} of {chunks} of the \
             transcript ({e})",
            chunk + 1
        )),
        e => e,
    }
}

/// Linear-interpolation resampling (pieces at another rate than the first; not the usual
/// case, where all come from one voice).
fn resample_linear(x: &[f64], from: u32, to: u32) -> Vec<f64> {
    let n = (x.len() as u64 * u64::from(to) / u64::from(from.max(1))) as usize;
    let step = f64::from(from) / f64::from(to);
    (0..n)
        .map(|i| {
            let t = i as f64 * step;
            let k = (t.floor() as usize).min(x.len().saturating_sub(1));
            let f = t - k as f64;
            let a = x[k];
            let b = x[(k + 1).min(x.len() - 1)];
            a + (b - a) * f
        })
        .collect()
}

/// Sums of the chunks' figures.
#[derive(Default)]
struct Combined {
    frames: f64,
    mean_cost: f64,
    band_mean_cost: f64,
    cost_ratio: f64,
    reversed_mean_cost: f64,
    order_ratio: f64,
    worst_window: f64,
    worst_window_s: f64,
    free_ratio: f64,
    worst_free: f64,
    worst_free_s: f64,
    slope_p10: f64,
    slope_p90: f64,
    diagonal: f64,
    stall: f64,
    peak_db: f64,
    problems: Vec<String>,
    any: bool,
}

impl Combined {
    /// Adds a chunk's report; `whole`: the only chunk (its problems need no place).
    fn add(&mut self, r: &AlignReport, frames: usize, span: (f64, f64), whole: bool) {
        let w = frames as f64;
        if !self.any {
            self.slope_p10 = f64::INFINITY;
            self.peak_db = f64::NEG_INFINITY;
            self.worst_window = f64::NAN;
            self.worst_window_s = f64::NAN;
            self.worst_free = f64::NAN;
            self.worst_free_s = f64::NAN;
            self.any = true;
        }
        self.frames += w;
        self.mean_cost += w * r.mean_cost;
        self.band_mean_cost += w * r.band_mean_cost;
        self.cost_ratio += w * r.cost_ratio;
        self.reversed_mean_cost += w * r.reversed_mean_cost;
        self.order_ratio += w * r.order_ratio;
        if r.worst_window_order_ratio > self.worst_window || self.worst_window.is_nan() {
            self.worst_window = r.worst_window_order_ratio;
            self.worst_window_s = span.0 + r.worst_window_s;
        }
        self.free_ratio += w * r.free_ratio;
        if r.worst_window_free_ratio > self.worst_free || self.worst_free.is_nan() {
            self.worst_free = r.worst_window_free_ratio;
            self.worst_free_s = span.0 + r.worst_free_window_s;
        }
        let s = &r.path_slope_stats;
        self.slope_p10 = self.slope_p10.min(s.slope_p10);
        self.slope_p90 = self.slope_p90.max(s.slope_p90);
        self.diagonal += w * s.diagonal_fraction;
        self.stall = self.stall.max(s.longest_stall_s);
        self.peak_db = self.peak_db.max(r.peak_db);
        self.problems.extend(r.problems.iter().map(|p| {
            if whole {
                p.clone()
            } else {
                format!("{:.1} s to {:.1} s of the recording: {p}", span.0, span.1)
            }
        }));
    }

    fn report(self, mean_slope: f64) -> AlignReport {
        let f = self.frames.max(1.0);
        AlignReport {
            mean_cost: self.mean_cost / f,
            band_mean_cost: self.band_mean_cost / f,
            cost_ratio: self.cost_ratio / f,
            path_slope_stats: PathSlopeStats {
                mean_slope,
                slope_p10: self.slope_p10,
                slope_p90: self.slope_p90,
                diagonal_fraction: self.diagonal / f,
                longest_stall_s: self.stall,
            },
            peak_db: self.peak_db,
            reversed_mean_cost: self.reversed_mean_cost / f,
            order_ratio: self.order_ratio / f,
            worst_window_order_ratio: self.worst_window,
            worst_window_s: self.worst_window_s,
            free_ratio: self.free_ratio / f,
            worst_window_free_ratio: self.worst_free,
            worst_free_window_s: self.worst_free_s,
            reliable: self.problems.is_empty(),
            problems: self.problems,
        }
    }
}
