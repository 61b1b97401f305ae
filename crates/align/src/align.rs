//! DTW alignment of a recording to a reference whose boundaries are known.

use crate::mfcc::mfcc_warped;
use crate::{AlignError, Features, MfccConfig, mfcc};

/// Local distance between two feature frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Distance {
    /// Euclidean distance.
    Euclidean,
    /// `1 - cos(angle)` between the two frames (0 = same direction, 2 = opposite).
    Cosine,
}

/// DTW step pattern (local slope constraint).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepPattern {
    /// Sakoe-Chiba symmetric, no slope limit: steps (1,1) weight 2, (1,0) and (0,1) weight 1.
    Symmetric2,
    /// Sakoe-Chiba symmetric with slope constraint P = 1: the path's local slope stays in
    /// [1/2, 2] (steps (1,1), (2,1), (1,2)); the lengths may differ by at most 2x.
    SymmetricP1,
}

/// How [`align`] works and when it calls an alignment reliable.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignConfig {
    /// Local distance. Default [`Distance::Cosine`].
    pub distance: Distance,
    /// Step pattern. Default [`StepPattern::SymmetricP1`] (across voices it halved the
    /// boundary error of `Symmetric2`, whose path wanders).
    pub step: StepPattern,
    /// Sakoe-Chiba band half-width as a fraction of the longer sequence, measured around
    /// the straight line from (0, 0) to (end, end), so a uniform tempo difference costs no
    /// width. Default 0.25.
    pub band_fraction: f64,
    /// Minimum band half-width, seconds. Default 0.3.
    pub band_min_s: f64,
    /// Snap each boundary to the strongest spectral change within
    /// [`refine_radius_s`](Self::refine_radius_s). Default false: it made the boundary
    /// error worse in every measured case (see the crate docs).
    pub refine: bool,
    /// Search radius of the refinement, seconds. Default 0.02.
    pub refine_radius_s: f64,
    /// Most band cells (one byte each) an alignment may use. Default 200 million, about
    /// 100 s of speech at the default band.
    pub max_cells: usize,
    /// Reliable only if `mean_cost / band_mean_cost` is at most this. Default 0.6 (same
    /// text: at most 0.46 across voices; a different text: 0.68 and up, in the tests).
    pub max_cost_ratio: f64,
    /// Reliable only if neither side stalls (the path runs horizontally or vertically) for
    /// longer than this, seconds. Default 0.6.
    pub max_stall_s: f64,
    /// Reliable only if the loudest recording frame is at least this loud, dB (see
    /// [`Features::energy_db`]). Default -50.
    pub min_peak_db: f64,
    /// Filterbank warps [`align_audio`] tries on the reference (vocal tract length
    /// normalisation); the one with the lowest cost ratio wins. Above 1 suits a recording
    /// by a longer vocal tract than the reference voice's (a man against Mei). Not used by
    /// [`align`]. Default 0.66 to 1.52 in 7 steps of x1.15 (Mei against the male
    /// nitech voice picks 1.32; the reverse 0.66 to 0.76).
    pub warps: Vec<f64>,
    /// Check that the recording follows the transcript's order: align it a second time to
    /// the reference reversed in time (same sounds, wrong order) and compare. Default true.
    pub check_order: bool,
    /// Reliable only if the path cost against the reference is at most this fraction of
    /// the path cost against the reversed reference ([`AlignReport::order_ratio`]).
    /// Default 0.85 (see the crate docs for the measured spread).
    pub max_order_ratio: f64,
    /// Reliable only if no window of [`order_window_s`](Self::order_window_s) of speech has
    /// a local order ratio above this ([`AlignReport::worst_window_order_ratio`]): catches
    /// a few changed words in an otherwise right transcript. Default 1.0.
    pub max_window_order_ratio: f64,
    /// Length of the windows of the local order check, seconds of recording. Default 1.0.
    pub order_window_s: f64,
    /// Reliable only if [`AlignReport::free_ratio`] is at most this. Default 1.7 (chosen
    /// with [`max_window_free_ratio`](Self::max_window_free_ratio) on 200 pairs across
    /// voices, speeds, 16 kHz and noise; see the crate docs for the measured spread). Not
    /// applied when the path costs under [`free_min_cost_ratio`](Self::free_min_cost_ratio)
    /// of the band.
    pub max_free_ratio: f64,
    /// The least [`AlignReport::cost_ratio`] at which the whole-recording free match check
    /// applies. Default 0.1: the reference's own voice 20 % faster costs up to 0.09 and its
    /// free match ratio measures timing, not words. With the reference made at the
    /// recording's speaking rate the voice's own recordings cost 0.01 to 0.04 and with a
    /// word changed 0.06 and up, so `omokage` uses 0.05.
    pub free_min_cost_ratio: f64,
    /// Reliable only if [`AlignReport::worst_window_free_ratio`] is at most this. Default
    /// infinite (off): against a reference 10 % slower or faster than the recording, a
    /// right transcript reaches 2.4. With the reference made at the recording's speaking
    /// rate, 2.0 catches a changed word (what `omokage` uses; see the crate docs).
    pub max_window_free_ratio: f64,
    /// The free match counts the recording's loud frames only: within this many dB of the
    /// loudest (vowels and voiced sounds, where background noise matters least). Default 12.
    pub free_loud_db: f64,
    /// How far from the path's reference frame the free match may look, seconds of
    /// reference either way. Default 5 (all of a sentence of up to 5 s, wherever the
    /// frame is in it).
    pub free_reach_s: f64,
    /// Length of the windows of [`AlignReport::worst_window_free_ratio`], seconds of
    /// recording. Default 0.6.
    pub free_window_s: f64,
    /// Quiet padding [`align_audio`] puts before and after the recording, seconds (0 =
    /// none). The reference is our synthesis, which starts and ends in silence; a recording
    /// cut tight to the speech has none, and the path then pays for matching the
    /// reference's silence to speech (of 19 neural-voice recordings that start within
    /// 50 ms of their first sound, 18 failed the free-match checks without padding and 2
    /// with it; our own speech cut tight fails without it). Times in the result are on the
    /// recording as given. Default 0.25.
    pub edge_pad_s: f64,
    /// Least reference length of one chunk of [`align_long`](crate::align_long), seconds.
    /// Default 15 (a window of two chunks, about 30 s of reference against up to 75 s of
    /// recording, stays well inside [`max_cells`](Self::max_cells)).
    pub chunk_s: f64,
}

impl Default for AlignConfig {
    fn default() -> Self {
        AlignConfig {
            distance: Distance::Cosine,
            step: StepPattern::SymmetricP1,
            band_fraction: 0.25,
            band_min_s: 0.3,
            refine: false,
            refine_radius_s: 0.02,
            max_cells: 200_000_000,
            max_cost_ratio: 0.6,
            max_stall_s: 0.6,
            min_peak_db: -50.0,
            warps: vec![0.66, 0.76, 0.87, 1.0, 1.15, 1.32, 1.52],
            check_order: true,
            max_order_ratio: 0.85,
            max_window_order_ratio: 1.0,
            order_window_s: 1.0,
            max_free_ratio: 1.7,
            free_min_cost_ratio: 0.1,
            max_window_free_ratio: f64::INFINITY,
            free_loud_db: 12.0,
            free_reach_s: 5.0,
            free_window_s: 0.6,
            edge_pad_s: 0.25,
            chunk_s: 15.0,
        }
    }
}

/// Shape of the warping path. Slopes are recording seconds per reference second.
#[derive(Debug, Clone, PartialEq)]
pub struct PathSlopeStats {
    /// Recording duration / reference duration.
    pub mean_slope: f64,
    /// 10th percentile of the local slope over 50 ms reference windows.
    pub slope_p10: f64,
    /// 90th percentile of the local slope over 50 ms reference windows.
    pub slope_p90: f64,
    /// Fraction of path steps that advance both sequences.
    pub diagonal_fraction: f64,
    /// Longest stretch over which one sequence advances while the other stands still,
    /// seconds (of the advancing one).
    pub longest_stall_s: f64,
}

/// How well the recording matched the reference.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignReport {
    /// Mean local distance along the warping path (units of the distance: for Euclidean,
    /// normalised-feature units).
    pub mean_cost: f64,
    /// Mean local distance over the whole search band: what unrelated frames cost.
    pub band_mean_cost: f64,
    /// `mean_cost / band_mean_cost`: in the tests at most 0.46 for the same text across
    /// voices (0.03 to 0.1 for the same voice), 0.68 and up for a different text or noise.
    pub cost_ratio: f64,
    /// Shape of the path.
    pub path_slope_stats: PathSlopeStats,
    /// Loudest recording frame, dB.
    pub peak_db: f64,
    /// Mean local distance along the best path against the reference reversed in time:
    /// what matching the same sounds in the wrong order costs (NaN when
    /// [`AlignConfig::check_order`] is off).
    pub reversed_mean_cost: f64,
    /// `mean_cost / reversed_mean_cost`: well below 1 when the recording follows the
    /// transcript, about 1 for another text, above 1 for speech reversed in time (NaN when
    /// the check is off).
    pub order_ratio: f64,
    /// The largest local order ratio over windows of [`AlignConfig::order_window_s`] of
    /// speech (frames within 30 dB of the loudest), comparing the two paths' costs at the
    /// same recording frames (NaN when the check is off or the recording has no such
    /// window).
    pub worst_window_order_ratio: f64,
    /// Start of that window in the recording, seconds (NaN when there is none).
    pub worst_window_s: f64,
    /// The "free match" ratio over the recording's loud frames (within
    /// [`AlignConfig::free_loud_db`] of the loudest): the path's cost there (its best point
    /// at each recording frame) over the cost of matching each recording frame to
    /// whichever reference frame fits it best, in any order, within
    /// [`AlignConfig::free_reach_s`] of where the path puts it (a free loop over the
    /// reference's sounds nearby). Near 1 when the recording says the transcript; words that
    /// differ make the path pay for sounds the reference has elsewhere or not at all (NaN
    /// when the check is off).
    pub free_ratio: f64,
    /// The largest free match ratio over windows of [`AlignConfig::free_window_s`] of
    /// the recording (at least half of it loud frames): a word or two changed concentrate
    /// their cost there, where the whole recording's [`free_ratio`](Self::free_ratio)
    /// dilutes it (NaN when the check is off or the recording has no such window).
    pub worst_window_free_ratio: f64,
    /// Start of that window in the recording, seconds (NaN when there is none).
    pub worst_free_window_s: f64,
    /// False if any check failed; `problems` says which.
    pub reliable: bool,
    /// Why the alignment is unreliable (empty when reliable).
    pub problems: Vec<String>,
}

/// The result of [`align`].
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// The reference boundaries carried over to the recording, seconds, non-decreasing,
    /// within `[0, recording duration]`; one per input boundary.
    pub boundaries_s: Vec<f64>,
    /// Warping path as (recording frame, reference frame) pairs, from (0, 0) to the last
    /// frames of both (with [`AlignConfig::edge_pad_s`], the part over the recording's own
    /// frames: it may then start after reference frame 0 and end before its last).
    pub path: Vec<(usize, usize)>,
    /// Mean local distance of the path points at each recording frame.
    pub frame_cost: Vec<f64>,
    /// Quality figures and the reliability verdict.
    pub report: AlignReport,
    /// The reference filterbank warp used (1 from [`align`]; see [`align_audio`]).
    pub warp: f64,
}

/// Computes features of both signals and aligns them ([`align`]), trying every warp of
/// `config.warps` on the reference's filterbank and keeping the alignment with the lowest
/// cost ratio (ties: the earliest). `mfcc_config.warp` is ignored, and its `high_hz` is
/// lowered to [`SHARED_BAND`] times the lower of the two rates, so both sides are analysed
/// over the same band. Samples are mono, at any rates (Hz); boundaries in seconds on the
/// reference.
///
/// # Errors
/// As [`align`]; also [`AlignError::Config`] when `config.warps` is empty or holds a
/// non-positive or non-finite warp. [`AlignError::TooLong`] is returned before any feature
/// is computed.
pub fn align_audio(
    recording: &[f64],
    recording_rate_hz: u32,
    reference: &[f64],
    reference_rate_hz: u32,
    reference_boundaries_s: &[f64],
    mfcc_config: &MfccConfig,
    config: &AlignConfig,
) -> Result<Alignment, AlignError> {
    if config.warps.is_empty() || config.warps.iter().any(|w| !(w.is_finite() && *w > 0.0)) {
        return Err(AlignError::Config(format!(
            "warps must be a non-empty list of positive numbers, not {:?}",
            config.warps
        )));
    }
    if !(config.edge_pad_s.is_finite() && (0.0..=5.0).contains(&config.edge_pad_s)) {
        return Err(AlignError::Config(format!(
            "edge_pad_s must be 0 to 5 s, not {}",
            config.edge_pad_s
        )));
    }
    let given = recording;
    let pad = (config.edge_pad_s * f64::from(recording_rate_hz)).round() as usize;
    let padded;
    let recording = if pad > 0 && !given.is_empty() {
        padded = pad_quietly(given, pad);
        &padded[..]
    } else {
        given
    };
    // Size check before the (costly) features: frames from the durations.
    let hop = mfcc_config.hop_s.max(1e-4);
    let frames = |len: usize, rate: u32| {
        if rate == 0 || len == 0 {
            0
        } else {
            (len as f64 / f64::from(rate) / hop + 1e-9).floor() as usize + 1
        }
    };
    let (n, m) = (
        frames(recording.len(), recording_rate_hz),
        frames(reference.len(), reference_rate_hz),
    );
    if n > 0 && m > 0 {
        let cells = Band::cells_estimate(n, m, band_width(n, m, hop, config));
        if cells > config.max_cells {
            return Err(AlignError::TooLong {
                recording_s: recording.len() as f64 / f64::from(recording_rate_hz),
                reference_s: reference.len() as f64 / f64::from(reference_rate_hz),
                cells,
                limit: config.max_cells,
            });
        }
    }
    // Both sides analysed over the band both have: a 16 kHz recording has nothing above
    // its anti-alias filter (a little below 8 kHz), where the reference has its fricatives.
    let shared_rate = f64::from(recording_rate_hz.min(reference_rate_hz));
    let mfcc_config = &MfccConfig {
        high_hz: mfcc_config.high_hz.min(SHARED_BAND * shared_rate),
        ..mfcc_config.clone()
    };
    let rec = mfcc(
        recording,
        recording_rate_hz,
        &MfccConfig {
            warp: 1.0,
            ..mfcc_config.clone()
        },
    );
    let mut best: Option<(Alignment, Features)> = None;
    for (warp, reference) in config.warps.iter().zip(mfcc_warped(
        reference,
        reference_rate_hz,
        mfcc_config,
        &config.warps,
    )) {
        let mut a = align_forward(&rec, &reference, reference_boundaries_s, config)?;
        a.warp = *warp;
        if best
            .as_ref()
            .is_none_or(|(b, _)| a.report.cost_ratio < b.report.cost_ratio)
        {
            best = Some((a, reference));
        }
    }
    let (mut a, reference) = best.ok_or_else(|| AlignError::Config("no warps".into()))?;
    if config.check_order {
        check_order(&rec, &reference, &mut a, config);
    }
    if recording.len() != given.len() {
        let pad_s = pad as f64 / f64::from(recording_rate_hz);
        let duration_s = given.len() as f64 / f64::from(recording_rate_hz);
        unpad(
            &mut a,
            pad_s,
            (pad_s / hop).round() as usize,
            frames(given.len(), recording_rate_hz),
            duration_s,
        );
    }
    Ok(a)
}

/// `samples` with `pad` samples of faint noise (80 dB below its peak, a fixed sequence)
/// before and after it: silence that the features can take a logarithm of.
fn pad_quietly(samples: &[f64], pad: usize) -> Vec<f64> {
    let peak = samples.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let level = 1e-4 * if peak > 0.0 { peak } else { 1.0 };
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut noise = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        level * (((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0)
    };
    let mut out = Vec::with_capacity(samples.len() + 2 * pad);
    out.extend((0..pad).map(|_| noise()));
    out.extend_from_slice(samples);
    out.extend((0..pad).map(|_| noise()));
    out
}

/// Takes an alignment of a padded recording back to the recording as given: `pad_s`
/// seconds (`pad_frames` frames) were added before it; it has `frames` frames and lasts
/// `duration_s`.
fn unpad(a: &mut Alignment, pad_s: f64, pad_frames: usize, frames: usize, duration_s: f64) {
    for b in &mut a.boundaries_s {
        *b = (*b - pad_s).clamp(0.0, duration_s);
    }
    let last = frames.saturating_sub(1);
    let mut path: Vec<(usize, usize)> = a
        .path
        .iter()
        .filter(|(i, _)| *i >= pad_frames && *i - pad_frames <= last)
        .map(|&(i, j)| (i - pad_frames, j))
        .collect();
    path.dedup();
    a.path = path;
    let end = (pad_frames + frames).min(a.frame_cost.len());
    a.frame_cost = a
        .frame_cost
        .get(pad_frames.min(end)..end)
        .unwrap_or(&[])
        .to_vec();
    for t in [
        &mut a.report.worst_window_s,
        &mut a.report.worst_free_window_s,
    ] {
        if t.is_finite() {
            *t = (*t - pad_s).clamp(0.0, duration_s);
        }
    }
}

/// The highest frequency [`align_audio`] analyses, as a fraction of the lower of the two
/// sample rates: 0.42 (84 % of the Nyquist frequency, below any usual anti-alias filter).
pub const SHARED_BAND: f64 = 0.42;

/// Band cells of an alignment of `n` against `m` frames (an upper bound).
pub(crate) fn band_cells(n: usize, m: usize, hop: f64, config: &AlignConfig) -> usize {
    Band::cells_estimate(n, m, band_width(n, m, hop, config))
}

fn band_width(n: usize, m: usize, hop: f64, config: &AlignConfig) -> usize {
    ((config.band_fraction * n.max(m) as f64).max(config.band_min_s / hop)).ceil() as usize
}

/// Aligns `recording` to `reference` with DTW and carries `reference_boundaries_s`
/// (seconds on the reference, non-decreasing, e.g. every phoneme's start plus the last
/// end) over to the recording's time.
///
/// Both feature sets must come from [`mfcc`](crate::mfcc) with the same hop and layout.
/// A boundary is mapped through the path: reference frame `j` goes to the mean of the
/// recording frames paired with it, linearly interpolated between frames; boundaries at
/// or beyond the reference's ends map to the recording's ends.
///
/// Time and memory: O(N * B) for N recording frames and a band of B frames (one byte per
/// cell for the back-pointers).
///
/// # Errors
/// [`AlignError::NoFrames`], [`AlignError::Incompatible`], [`AlignError::BadBoundary`],
/// [`AlignError::TooLong`] (more than `max_cells`), [`AlignError::NoPath`] (with
/// [`StepPattern::SymmetricP1`] and lengths more than 2x apart), [`AlignError::Config`].
///
/// With [`AlignConfig::check_order`] the recording is aligned a second time, to the
/// reference reversed in time, and the two costs are compared ([`AlignReport::order_ratio`]).
pub fn align(
    recording: &Features,
    reference: &Features,
    reference_boundaries_s: &[f64],
    config: &AlignConfig,
) -> Result<Alignment, AlignError> {
    let mut a = align_forward(recording, reference, reference_boundaries_s, config)?;
    if config.check_order {
        check_order(recording, reference, &mut a, config);
    }
    Ok(a)
}

/// The reference's frames in reverse order: the statics reversed in time, the deltas also
/// negated (what the features of the time-reversed audio are, up to the window edges).
fn reversed(f: &Features) -> Features {
    let nc = f.config.cepstra.min(f.dim);
    let mut data = Vec::with_capacity(f.data.len());
    for k in (0..f.len()).rev() {
        let frame = f.frame(k);
        data.extend_from_slice(&frame[..nc]);
        data.extend(frame[nc..].iter().map(|v| -v));
    }
    Features {
        hop_s: f.hop_s,
        dim: f.dim,
        data,
        energy_db: f.energy_db.iter().rev().copied().collect(),
        duration_s: f.duration_s,
        config: f.config.clone(),
    }
}

/// Aligns the recording to the reversed reference and records how the forward path's cost
/// compares, overall and over windows of speech; adds a problem when the recording does
/// not follow the transcript.
fn check_order(
    recording: &Features,
    reference: &Features,
    a: &mut Alignment,
    config: &AlignConfig,
) {
    let backwards = reversed(reference);
    let Ok(null) = align_forward(recording, &backwards, &[], config) else {
        return; // same lengths as the forward alignment, so this does not happen
    };
    let r = &mut a.report;
    r.reversed_mean_cost = null.report.mean_cost;
    r.order_ratio = if null.report.mean_cost > 0.0 {
        r.mean_cost / null.report.mean_cost
    } else {
        1.0
    };
    // Windows of speech: frames within 30 dB of the loudest.
    let hop = recording.hop_s;
    let speech: Vec<bool> = recording
        .energy_db
        .iter()
        .map(|&e| e > r.peak_db - 30.0)
        .collect();
    let w = ((config.order_window_s / hop).round() as usize).max(1);
    let n = a.frame_cost.len();
    let (worst, worst_at) = worst_window(n, w, |k| {
        speech[k].then(|| (a.frame_cost[k], null.frame_cost[k]))
    });
    let worst_at = worst_at * hop;
    r.worst_window_order_ratio = worst;
    r.worst_window_s = worst_at;
    // The free match: each recording frame against its best reference frame in any order
    // within `free_reach_s` of where the path puts it (so the figure does not depend on how
    // long the reference is: a long one offers more sounds to match freely).
    let metric = Metric::new(recording, reference, config.distance);
    let m = reference.len();
    let reach = ((config.free_reach_s / reference.hop_s).round() as usize).max(1);
    // Per recording frame, the path's best point there: where the recording is faster than
    // the reference the path pairs a frame with several reference frames, and their mean
    // would count the transitions between them as mismatch.
    let mut at = vec![0usize; n];
    let mut on_path = vec![f64::INFINITY; n];
    for &(i, j) in &a.path {
        at[i] = j;
        on_path[i] = on_path[i].min(metric.dist(i, j));
    }
    let free: Vec<f64> = (0..n)
        .map(|i| {
            let (lo, hi) = (at[i].saturating_sub(reach), (at[i] + reach).min(m - 1));
            (lo..=hi)
                .map(|j| metric.dist(i, j))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let loud: Vec<bool> = recording
        .energy_db
        .iter()
        .map(|&e| e > r.peak_db - config.free_loud_db)
        .collect();
    let (path_sum, free_sum) = (0..n)
        .filter(|&k| loud[k])
        .fold((0.0, 0.0), |(p, f), k| (p + on_path[k], f + free[k]));
    r.free_ratio = if free_sum > 0.0 {
        path_sum / free_sum
    } else {
        f64::NAN
    };
    let fw = ((config.free_window_s / hop).round() as usize).max(1);
    (r.worst_window_free_ratio, r.worst_free_window_s) =
        worst_window(n, fw, |k| loud[k].then(|| (on_path[k], free[k])));
    r.worst_free_window_s *= hop;
    if r.order_ratio.is_nan() || r.order_ratio > config.max_order_ratio {
        r.problems.push(format!(
            "the recording does not follow the transcript (it matches the transcript's \
             reference no better than the same reference reversed in time: order ratio \
             {:.2} > {:.2}): a wrong transcript, or speech reversed in time",
            r.order_ratio, config.max_order_ratio
        ));
    } else if r.free_ratio > config.max_free_ratio && r.cost_ratio >= config.free_min_cost_ratio {
        // (under that, the recording is the reference's own voice saying nearly exactly
        // the reference: the ratio of two costs near zero measures timing, not words)
        r.problems.push(format!(
            "the recording does not say the transcript (its sounds fit the transcript's \
             reference in order far worse than out of order: free match ratio {:.2} > \
             {:.2}): words missing, added or changed?",
            r.free_ratio, config.max_free_ratio
        ));
    } else if r.worst_window_free_ratio > config.max_window_free_ratio {
        r.problems.push(format!(
            "around {:.1} s to {:.1} s the recording does not say the transcript (its sounds \
             there fit the transcript's reference in order far worse than out of order: free \
             match ratio {:.2} > {:.2}): a word changed?",
            r.worst_free_window_s,
            r.worst_free_window_s + config.free_window_s,
            r.worst_window_free_ratio,
            config.max_window_free_ratio
        ));
    } else if worst > config.max_window_order_ratio {
        r.problems.push(format!(
            "around {:.1} s to {:.1} s the recording does not follow the transcript (local \
             order ratio {worst:.2} > {:.2}): words there differ from the transcript?",
            worst_at,
            worst_at + config.order_window_s,
            config.max_window_order_ratio
        ));
    }
    r.reliable = r.problems.is_empty();
}

/// The largest `sum(a) / sum(b)` over windows of `w` frames (stepped by a quarter window)
/// of the `n` frames, counting the frames for which `pair` gives `Some((a, b))`; a window
/// counts only if at least half its frames do. Returns (ratio, first frame of the window),
/// both NaN when no window counts.
fn worst_window(n: usize, w: usize, pair: impl Fn(usize) -> Option<(f64, f64)>) -> (f64, f64) {
    let step = (w / 4).max(1);
    let (mut worst, mut worst_at) = (f64::NAN, f64::NAN);
    let mut start = 0;
    while start < n {
        let end = (start + w).min(n);
        let (mut sa, mut sb, mut count) = (0.0, 0.0, 0usize);
        for (a, b) in (start..end).filter_map(&pair) {
            sa += a;
            sb += b;
            count += 1;
        }
        if count * 2 >= w && sb > 0.0 && (worst.is_nan() || sa / sb > worst) {
            worst = sa / sb;
            worst_at = start as f64;
        }
        if end == n {
            break;
        }
        start += step;
    }
    (worst, worst_at)
}

/// [`align`] without the order check.
fn align_forward(
    recording: &Features,
    reference: &Features,
    reference_boundaries_s: &[f64],
    config: &AlignConfig,
) -> Result<Alignment, AlignError> {
    if recording.is_empty() {
        return Err(AlignError::NoFrames { which: "recording" });
    }
    if reference.is_empty() {
        return Err(AlignError::NoFrames { which: "reference" });
    }
    if (recording.hop_s - reference.hop_s).abs() > 1e-12 || recording.dim != reference.dim {
        return Err(AlignError::Incompatible(format!(
            "hop {} s / {} s, {} / {} values per frame",
            recording.hop_s, reference.hop_s, recording.dim, reference.dim
        )));
    }
    if !(config.band_fraction >= 0.0 && config.band_min_s >= 0.0 && config.refine_radius_s >= 0.0) {
        return Err(AlignError::Config(
            "band_fraction, band_min_s and refine_radius_s must be non-negative".into(),
        ));
    }
    let ref_end_s = reference
        .duration_s
        .max(reference.time_s(reference.len() - 1));
    let mut prev = f64::NEG_INFINITY;
    for (index, &t) in reference_boundaries_s.iter().enumerate() {
        let bad = |reason: &str| AlignError::BadBoundary {
            index,
            time_s: t,
            reason: reason.into(),
        };
        if !t.is_finite() {
            return Err(bad("not a finite time"));
        }
        if t < -reference.hop_s || t > ref_end_s + reference.hop_s {
            return Err(bad("outside the reference"));
        }
        if t < prev {
            return Err(bad("earlier than the boundary before it"));
        }
        prev = t;
    }

    let hop = recording.hop_s;
    let (n, m) = (recording.len(), reference.len());
    let width = band_width(n, m, hop, config);
    let band = Band::new(n, m, width);
    if band.cells > config.max_cells {
        return Err(AlignError::TooLong {
            recording_s: recording.duration_s,
            reference_s: reference.duration_s,
            cells: band.cells,
            limit: config.max_cells,
        });
    }
    let metric = Metric::new(recording, reference, config.distance);
    let silent = silent_frames(reference);
    let (path, band_mean_cost) =
        dtw(&metric, &band, config.step, &silent).ok_or(AlignError::NoPath {
            recording_frames: n,
            reference_frames: m,
        })?;

    // Per-frame costs along the path.
    let mut frame_sum = vec![0.0; n];
    let mut frame_count = vec![0usize; n];
    let mut total = 0.0;
    for &(i, j) in &path {
        let d = metric.dist(i, j);
        frame_sum[i] += d;
        frame_count[i] += 1;
        total += d;
    }
    let frame_cost: Vec<f64> = frame_sum
        .iter()
        .zip(&frame_count)
        .map(|(s, &c)| s / c.max(1) as f64)
        .collect();
    let mean_cost = total / path.len() as f64;

    // Reference frame -> mean recording frame.
    let mut col_sum = vec![0.0; m];
    let mut col_count = vec![0usize; m];
    for &(i, j) in &path {
        col_sum[j] += i as f64;
        col_count[j] += 1;
    }
    let g: Vec<f64> = col_sum
        .iter()
        .zip(&col_count)
        .map(|(s, &c)| s / c.max(1) as f64)
        .collect();
    let rec_end_s = recording.duration_s.max(recording.time_s(n - 1));
    let mut boundaries_s: Vec<f64> = reference_boundaries_s
        .iter()
        .map(|&t| {
            if t <= 0.0 {
                return 0.0;
            }
            if t >= ref_end_s - 1e-9 {
                return rec_end_s;
            }
            let r = (t / hop).min((m - 1) as f64);
            let j = r.floor() as usize;
            let frac = r - j as f64;
            let x = if j + 1 < m {
                g[j] * (1.0 - frac) + g[j + 1] * frac
            } else {
                g[j]
            };
            (x * hop).clamp(0.0, rec_end_s)
        })
        .collect();
    if config.refine {
        refine(
            recording,
            &mut boundaries_s,
            config.refine_radius_s,
            rec_end_s,
        );
    }

    let path_slope_stats = slope_stats(&path, &g, n, m, hop, &silent);
    let peak_db = recording
        .energy_db
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let cost_ratio = if band_mean_cost > 0.0 {
        mean_cost / band_mean_cost
    } else {
        1.0
    };
    let mut problems = Vec::new();
    if peak_db < config.min_peak_db {
        problems.push(format!(
            "the recording is silent (loudest frame {peak_db:.0} dB < {:.0} dB)",
            config.min_peak_db
        ));
    }
    if cost_ratio.is_nan() || cost_ratio > config.max_cost_ratio {
        problems.push(format!(
            "the recording does not match the reference well (cost ratio {cost_ratio:.2} > {:.2}): \
             a different text, noise, or a very different voice",
            config.max_cost_ratio
        ));
    }
    if path_slope_stats.longest_stall_s > config.max_stall_s {
        problems.push(format!(
            "the warping path stalls for {:.2} s (> {:.2} s): part of one side has no \
             counterpart in the other",
            path_slope_stats.longest_stall_s, config.max_stall_s
        ));
    }
    Ok(Alignment {
        boundaries_s,
        path,
        frame_cost,
        warp: 1.0,
        report: AlignReport {
            mean_cost,
            band_mean_cost,
            cost_ratio,
            path_slope_stats,
            peak_db,
            reversed_mean_cost: f64::NAN,
            order_ratio: f64::NAN,
            worst_window_order_ratio: f64::NAN,
            worst_window_s: f64::NAN,
            free_ratio: f64::NAN,
            worst_window_free_ratio: f64::NAN,
            worst_free_window_s: f64::NAN,
            reliable: problems.is_empty(),
            problems,
        },
    })
}

/// Local distances between recording frame `i` and reference frame `j`.
struct Metric<'a> {
    a: &'a Features,
    b: &'a Features,
    kind: Distance,
    inv_norm_a: Vec<f64>,
    inv_norm_b: Vec<f64>,
}

impl<'a> Metric<'a> {
    fn new(a: &'a Features, b: &'a Features, kind: Distance) -> Self {
        let inv = |f: &Features| -> Vec<f64> {
            (0..f.len())
                .map(|k| {
                    let n = f.frame(k).iter().map(|v| v * v).sum::<f64>().sqrt();
                    if n > 1e-12 { 1.0 / n } else { 0.0 }
                })
                .collect()
        };
        let (inv_norm_a, inv_norm_b) = match kind {
            Distance::Cosine => (inv(a), inv(b)),
            Distance::Euclidean => (Vec::new(), Vec::new()),
        };
        Metric {
            a,
            b,
            kind,
            inv_norm_a,
            inv_norm_b,
        }
    }

    #[inline]
    fn dist(&self, i: usize, j: usize) -> f64 {
        let (x, y) = (self.a.frame(i), self.b.frame(j));
        match self.kind {
            Distance::Euclidean => x
                .iter()
                .zip(y)
                .map(|(p, q)| (p - q) * (p - q))
                .sum::<f64>()
                .sqrt(),
            Distance::Cosine => {
                let dot: f64 = x.iter().zip(y).map(|(p, q)| p * q).sum();
                1.0 - dot * self.inv_norm_a[i] * self.inv_norm_b[j]
            }
        }
    }
}

/// A Sakoe-Chiba band around the straight line from (0, 0) to (n-1, m-1).
struct Band {
    lo: Vec<usize>,
    hi: Vec<usize>,
    offset: Vec<usize>,
    cells: usize,
}

impl Band {
    /// Cells of `Band::new(n, m, width)`, without building it (at most, up to rounding).
    fn cells_estimate(n: usize, m: usize, width: usize) -> usize {
        n.saturating_mul((2 * width + 2).min(m))
    }

    fn new(n: usize, m: usize, width: usize) -> Band {
        let slope = if n > 1 {
            (m - 1) as f64 / (n - 1) as f64
        } else {
            0.0
        };
        let mut lo: Vec<usize> = (0..n)
            .map(|i| ((i as f64 * slope).floor() as usize).saturating_sub(width))
            .collect();
        let mut hi: Vec<usize> = (0..n)
            .map(|i| (((i as f64 * slope).ceil() as usize) + width).min(m - 1))
            .collect();
        // The corners are always inside.
        lo[0] = 0;
        hi[n - 1] = m - 1;
        // Neighbouring rows overlap (the centre moves by `slope` <= width + 1 per row... or
        // not, for extreme ratios): widen so every row reaches back to the previous row's end.
        for i in 1..n {
            lo[i] = lo[i].min(hi[i - 1]);
        }
        for i in (0..n - 1).rev() {
            hi[i] = hi[i].max(lo[i + 1]);
        }
        let mut offset = Vec::with_capacity(n + 1);
        let mut cells = 0usize;
        for i in 0..n {
            offset.push(cells);
            cells = cells.saturating_add(hi[i] - lo[i] + 1);
        }
        offset.push(cells);
        Band {
            lo,
            hi,
            offset,
            cells,
        }
    }
}

/// One DP row, stored over its band columns.
struct Row {
    lo: usize,
    cost: Vec<f64>,
    dist: Vec<f64>,
}

impl Row {
    fn empty() -> Row {
        Row {
            lo: 0,
            cost: Vec::new(),
            dist: Vec::new(),
        }
    }

    #[inline]
    fn cost(&self, j: usize) -> f64 {
        if j >= self.lo && j - self.lo < self.cost.len() {
            self.cost[j - self.lo]
        } else {
            f64::INFINITY
        }
    }

    #[inline]
    fn dist(&self, j: usize) -> f64 {
        if j >= self.lo && j - self.lo < self.dist.len() {
            self.dist[j - self.lo]
        } else {
            f64::INFINITY
        }
    }
}

/// Back-pointer codes.
const FROM_DIAG: u8 = 0;
const FROM_UP: u8 = 1; // (i-1, j) in Symmetric2; (i-2, j-1) via (i-1, j) in P1
const FROM_LEFT: u8 = 2; // (i, j-1) in Symmetric2; (i-1, j-2) via (i, j-1) in P1
const FROM_NONE: u8 = 3;
const FROM_PAUSE: u8 = 4; // (i-1, j) at a silent reference frame, in P1

/// Reference frames that are silence: more than 40 dB below the loudest reference frame.
/// A recording's pause of any length may stay on one of them (the reference's `sil` or
/// `pau`) without the slope limit, so pauses longer than the reference's are absorbed there
/// instead of stretching the speech around them.
fn silent_frames(reference: &Features) -> Vec<bool> {
    let peak = reference
        .energy_db
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    reference
        .energy_db
        .iter()
        .map(|&e| e < peak - 40.0)
        .collect()
}

/// Runs the DP; returns the path (start to end) and the mean local distance over the band.
fn dtw(
    metric: &Metric,
    band: &Band,
    step: StepPattern,
    silent: &[bool],
) -> Option<(Vec<(usize, usize)>, f64)> {
    let n = band.lo.len();
    let m = metric.b.len();
    let mut back = vec![FROM_NONE; band.cells];
    let (mut r2, mut r1, mut r0) = (Row::empty(), Row::empty(), Row::empty());
    let mut dist_sum = 0.0;
    for i in 0..n {
        let (lo, hi) = (band.lo[i], band.hi[i]);
        r0.lo = lo;
        r0.cost.clear();
        r0.dist.clear();
        for j in lo..=hi {
            let d = metric.dist(i, j);
            dist_sum += d;
            r0.dist.push(d);
        }
        let bp = &mut back[band.offset[i]..band.offset[i + 1]];
        for j in lo..=hi {
            let d = r0.dist[j - lo];
            let (best, code) = if i == 0 && j == 0 {
                (2.0 * d, FROM_NONE)
            } else {
                let left = if j > lo {
                    r0.cost[j - lo - 1]
                } else {
                    f64::INFINITY
                };
                match step {
                    StepPattern::Symmetric2 => {
                        let diag = if i > 0 && j > 0 {
                            r1.cost(j - 1)
                        } else {
                            f64::INFINITY
                        };
                        let up = if i > 0 { r1.cost(j) } else { f64::INFINITY };
                        pick(diag + 2.0 * d, up + d, left + d)
                    }
                    StepPattern::SymmetricP1 => {
                        let diag = if i > 0 && j > 0 {
                            r1.cost(j - 1)
                        } else {
                            f64::INFINITY
                        };
                        let up = if i > 1 && j > 0 {
                            r2.cost(j - 1) + 2.0 * r1.dist(j) + d
                        } else {
                            f64::INFINITY
                        };
                        let side = if i > 0 && j > 1 {
                            r1.cost(j - 2) + 2.0 * r0.dist(j - 1) + d
                        } else {
                            f64::INFINITY
                        };
                        let _ = left;
                        let (best, code) = pick(diag + 2.0 * d, up, side);
                        let pause = if i > 0 && silent[j] {
                            r1.cost(j) + d
                        } else {
                            f64::INFINITY
                        };
                        if pause < best {
                            (pause, FROM_PAUSE)
                        } else {
                            (best, code)
                        }
                    }
                }
            };
            r0.cost.push(best);
            bp[j - lo] = code;
        }
        std::mem::swap(&mut r2, &mut r1);
        std::mem::swap(&mut r1, &mut r0);
    }
    // r1 is the last row now.
    if !r1.cost(m - 1).is_finite() {
        return None;
    }
    let mut path = Vec::with_capacity(n + m);
    let (mut i, mut j) = (n - 1, m - 1);
    loop {
        path.push((i, j));
        if i == 0 && j == 0 {
            break;
        }
        if j < band.lo[i] || j > band.hi[i] {
            return None;
        }
        let code = back[band.offset[i] + j - band.lo[i]];
        match (step, code) {
            (_, FROM_DIAG) if i >= 1 && j >= 1 => {
                i -= 1;
                j -= 1;
            }
            (StepPattern::Symmetric2, FROM_UP) if i >= 1 => i -= 1,
            (StepPattern::Symmetric2, FROM_LEFT) if j >= 1 => j -= 1,
            (StepPattern::SymmetricP1, FROM_UP) if i >= 2 && j >= 1 => {
                path.push((i - 1, j));
                i -= 2;
                j -= 1;
            }
            (StepPattern::SymmetricP1, FROM_PAUSE) if i >= 1 => i -= 1,
            (StepPattern::SymmetricP1, FROM_LEFT) if i >= 1 && j >= 2 => {
                path.push((i, j - 1));
                i -= 1;
                j -= 2;
            }
            _ => return None,
        }
    }
    path.reverse();
    Some((path, dist_sum / band.cells.max(1) as f64))
}

#[inline]
fn pick(diag: f64, up: f64, left: f64) -> (f64, u8) {
    if diag <= up && diag <= left {
        (diag, FROM_DIAG)
    } else if up <= left {
        (up, FROM_UP)
    } else {
        (left, FROM_LEFT)
    }
}

/// The path's shape; a recording's pause held on a silent reference frame is not a stall.
fn slope_stats(
    path: &[(usize, usize)],
    g: &[f64],
    n: usize,
    m: usize,
    hop: f64,
    silent: &[bool],
) -> PathSlopeStats {
    let mut diagonal = 0usize;
    let (mut run_i, mut run_j, mut longest) = (0usize, 0usize, 0usize);
    for w in path.windows(2) {
        let (di, dj) = (w[1].0 - w[0].0, w[1].1 - w[0].1);
        if di > 0 && dj > 0 {
            diagonal += 1;
            run_i = 0;
            run_j = 0;
        } else if di > 0 && silent[w[1].1] {
            run_i = 0;
            run_j = 0;
        } else if di > 0 {
            run_i += di;
            run_j = 0;
        } else {
            run_j += dj;
            run_i = 0;
        }
        longest = longest.max(run_i).max(run_j);
    }
    let window = ((0.05 / hop).round() as usize).max(1);
    let mut slopes: Vec<f64> = (0..m.saturating_sub(window))
        .step_by(window)
        .map(|j| (g[j + window] - g[j]) / window as f64)
        .collect();
    slopes.sort_by(f64::total_cmp);
    let pct = |p: f64| -> f64 {
        if slopes.is_empty() {
            return n as f64 / m as f64;
        }
        slopes[((slopes.len() - 1) as f64 * p).round() as usize]
    };
    PathSlopeStats {
        mean_slope: if m > 1 {
            (n - 1) as f64 / (m - 1) as f64
        } else {
            1.0
        },
        slope_p10: pct(0.1),
        slope_p90: pct(0.9),
        diagonal_fraction: diagonal as f64 / path.len().saturating_sub(1).max(1) as f64,
        longest_stall_s: longest as f64 * hop,
    }
}

/// Moves each boundary to the strongest spectral change (distance between the static
/// cepstra one frame before and one frame after) within `radius_s`.
fn refine(features: &Features, boundaries_s: &mut [f64], radius_s: f64, end_s: f64) {
    let n = features.len();
    if n < 3 {
        return;
    }
    let nc = features.config.cepstra.min(features.dim);
    let change: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            features.frame(a)[..nc]
                .iter()
                .zip(&features.frame(b)[..nc])
                .map(|(p, q)| (p - q) * (p - q))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let hop = features.hop_s;
    let r = (radius_s / hop).round() as i64;
    for t in boundaries_s.iter_mut() {
        if *t <= 0.0 || *t >= end_s {
            continue;
        }
        let k0 = (*t / hop).round() as i64;
        let mut best = (f64::NEG_INFINITY, k0);
        for k in (k0 - r).max(1)..=(k0 + r).min(n as i64 - 2) {
            if change[k as usize] > best.0 {
                best = (change[k as usize], k);
            }
        }
        if best.0.is_finite() {
            *t = best.1 as f64 * hop;
        }
    }
    // Keep the order.
    for k in 1..boundaries_s.len() {
        if boundaries_s[k] < boundaries_s[k - 1] {
            boundaries_s[k] = boundaries_s[k - 1];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Features following a smooth made-up trajectory `f(u)` for `u` in [0, 1], sampled at
    /// `n` frames with the time map `u = (k / (n-1))^power`.
    fn fake(n: usize, power: f64) -> Features {
        let dim = 4;
        let mut data = Vec::with_capacity(n * dim);
        for k in 0..n {
            let u = (k as f64 / (n - 1) as f64).powf(power);
            for c in 0..dim {
                data.push((u * (7.0 + 3.0 * c as f64) + c as f64).sin());
            }
        }
        Features {
            hop_s: 0.005,
            dim,
            data,
            energy_db: vec![-20.0; n],
            duration_s: (n - 1) as f64 * 0.005,
            config: MfccConfig::default(),
        }
    }

    #[test]
    fn recovers_a_known_warp() {
        // Reference: uniform over 400 frames. Recording: 520 frames, warped by u = t^1.2.
        let reference = fake(400, 1.0);
        let recording = fake(520, 1.2);
        let ref_b: Vec<f64> = (1..10)
            .map(|q| q as f64 * 0.1 * reference.duration_s)
            .collect();
        for step in [StepPattern::Symmetric2, StepPattern::SymmetricP1] {
            for distance in [Distance::Euclidean, Distance::Cosine] {
                let cfg = AlignConfig {
                    step,
                    distance,
                    ..AlignConfig::default()
                };
                let a = align(&recording, &reference, &ref_b, &cfg).unwrap();
                assert_eq!(a.path[0], (0, 0));
                assert_eq!(*a.path.last().unwrap(), (519, 399));
                for (b, &t) in a.boundaries_s.iter().zip(&ref_b) {
                    // u = t_rec_frac^1.2 => t_rec_frac = u^(1/1.2).
                    let truth = (t / reference.duration_s).powf(1.0 / 1.2) * recording.duration_s;
                    assert!(
                        (b - truth).abs() < 0.011,
                        "{step:?} {distance:?}: {b} vs {truth}"
                    );
                }
                assert!(a.report.reliable, "{:?}", a.report);
                assert_eq!(a.frame_cost.len(), 520);
            }
        }
    }

    #[test]
    fn input_errors() {
        let r = fake(100, 1.0);
        let cfg = AlignConfig::default();
        let empty = Features {
            data: Vec::new(),
            energy_db: Vec::new(),
            ..r.clone()
        };
        assert!(matches!(
            align(&empty, &r, &[], &cfg),
            Err(AlignError::NoFrames { .. })
        ));
        assert!(matches!(
            align(&r, &empty, &[], &cfg),
            Err(AlignError::NoFrames { .. })
        ));
        let other = Features {
            hop_s: 0.01,
            ..r.clone()
        };
        assert!(matches!(
            align(&other, &r, &[], &cfg),
            Err(AlignError::Incompatible(_))
        ));
        for bad in [[0.2, 0.1], [f64::NAN, 0.1], [0.1, 9.0]] {
            assert!(matches!(
                align(&r, &r, &bad, &cfg),
                Err(AlignError::BadBoundary { .. })
            ));
        }
        // P1 cannot warp by more than 2x; Symmetric2 can.
        let short = fake(30, 1.0);
        assert!(matches!(
            align(&short, &r, &[0.1], &cfg),
            Err(AlignError::NoPath { .. })
        ));
        let sym2 = AlignConfig {
            step: StepPattern::Symmetric2,
            ..cfg.clone()
        };
        assert!(align(&short, &r, &[0.1], &sym2).is_ok());
        let tiny = AlignConfig {
            max_cells: 10,
            ..cfg
        };
        assert!(matches!(
            align(&r, &r, &[0.1], &tiny),
            Err(AlignError::TooLong { .. })
        ));
    }

    #[test]
    fn ends_map_to_ends() {
        let a = fake(200, 1.0);
        let b = fake(300, 1.0);
        let out = align(&b, &a, &[0.0, a.duration_s], &AlignConfig::default()).unwrap();
        assert_eq!(out.boundaries_s, vec![0.0, b.duration_s]);
    }
}
