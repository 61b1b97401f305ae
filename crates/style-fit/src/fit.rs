//! The fits: inner linear solve (sign pattern + IRLS), outer search, and the public entry
//! points.

use omokage_f0model::style::{
    N_PHRASE_FEATURES, NonLinguisticParams, PHRASE_FORCE_LIMIT, PHRASE_LEVEL_LIMIT,
    PhraseCoefficients, PhraseRules, SentenceShape, Style, add_over, mora_features,
};
use omokage_f0model::{
    FRAME_S, NonLinguisticInput, SpeakerParams, Tone, basis, frame_time_s, generate, mora_response,
};

use crate::filter::{Zoh, component_response_range, n_response};
use crate::linalg::solve_bounded;
use crate::metrics::{fit_report, input_problems, is_voiced};
use crate::search::nelder_mead;
use crate::{
    FitError, FitOptions, FitReport, MIN_PHRASE_UTTERANCES, PHRASE_SHRINKAGE_GRID, ParamRanges,
    PhraseFit, Reliability, Utterance,
};
use crate::{UtteranceFit, style_from};

/// Index of `ln Fb`, `A_H`, `A_L` in the linear unknowns; the curve's parameters follow.
const N_SPEAKER: usize = 3;

/// An utterance's compared frames.
#[derive(Clone)]
struct Rows<'a> {
    utt: &'a Utterance,
    /// Frame indices of the voiced vowel frames.
    rows: Vec<usize>,
    /// Observed `ln F0` there.
    y: Vec<f64>,
}

impl<'a> Rows<'a> {
    fn new(utt: &'a Utterance) -> Self {
        let rows: Vec<usize> = (0..utt.n_frames)
            .filter(|&k| utt.voiced_vowel[k] && is_voiced(utt.observed_f0_hz[k]))
            .collect();
        let y = rows.iter().map(|&k| utt.observed_f0_hz[k].ln()).collect();
        Self { utt, rows, y }
    }
}

/// One component of `n` (the curve of one linear unknown), with its support `[first, end)`
/// (frames outside it are zero).
struct Comp {
    values: Vec<f64>,
    first: usize,
    end: usize,
}

impl Comp {
    fn new(values: Vec<f64>) -> Self {
        let first = values.iter().position(|&v| v != 0.0).unwrap_or(0);
        let end = values.iter().rposition(|&v| v != 0.0).map_or(0, |e| e + 1);
        Self { values, first, end }
    }
}

/// The linear part of a problem: per-utterance components of `n` (one per curve parameter,
/// the same count for every utterance), optional per-mora phrase features (then the phrase
/// gains' columns follow `ln Fb`, `A_H`, `A_L`), bounds of all unknowns, the quadratic penalty
/// `theta' P theta - 2 q' theta` (P row-major), and an optional equality `c . theta = 0`.
struct Linear {
    comps: Vec<Vec<Comp>>,
    /// Per utterance, per mora: the features of the mora's accent phrase (zeros outside any
    /// phrase). `None`: no gain columns.
    gains: Option<Vec<Vec<[f64; N_PHRASE_FEATURES]>>>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    pen: Vec<f64>,
    q: Vec<f64>,
    equality: Option<Vec<f64>>,
}

impl Linear {
    /// Number of dense (non-curve) unknowns: `ln Fb`, `A_H`, `A_L` and the gain columns.
    fn n_dense(&self) -> usize {
        N_SPEAKER
            + if self.gains.is_some() {
                2 * N_PHRASE_FEATURES
            } else {
                0
            }
    }
}

/// The nonlinear constants of one candidate.
#[derive(Debug, Clone, Copy)]
struct Nonlin {
    w1: f64,
    w2: f64,
    lead: f64,
}

impl Nonlin {
    fn speaker(&self, theta: &[f64]) -> SpeakerParams {
        SpeakerParams {
            base_f0_hz: theta[0].exp(),
            rise_force: theta[1].max(0.0),
            fall_force: theta[2].max(0.0),
            rise_rate: self.w1,
            fall_rate: self.w2,
            lead_s: self.lead,
        }
    }

    /// The rates and lead at unit-box coordinates `x` (the first three of [`axes`]).
    fn at(ax: &[Axis; 4], x: &[f64]) -> Nonlin {
        Nonlin {
            w1: ax[0].value(x[0]),
            w2: ax[1].value(x[1]),
            lead: ax[2].value(x[2]),
        }
    }

    /// Their unit-box coordinates (see [`Nonlin::at`]).
    fn coords(&self, ax: &[Axis; 4]) -> [f64; 3] {
        [
            ax[0].coord(self.w1),
            ax[1].coord(self.w2),
            ax[2].coord(self.lead),
        ]
    }
}

/// A curve column at the rows: values for rows `[start, start + values.len())`, zero
/// elsewhere.
#[derive(Default)]
struct Column {
    start: usize,
    values: Vec<f64>,
}

/// Best linear unknowns for fixed nonlinear constants, and their exact objective (mean
/// absolute relative deviation, as a fraction, pooled over all rows).
fn solve_linear(
    data: &[Rows],
    lin: &Linear,
    nl: Nonlin,
    theta_start: &[f64],
    passes: usize,
    floor: f64,
) -> Result<(Vec<f64>, f64), FitError> {
    let p = lin.lower.len();
    let nd = lin.n_dense();
    let n_curve = p - nd;
    let rise = Zoh::new(nl.w1);
    let fall = Zoh::new(nl.w2);
    let probe = SpeakerParams {
        rise_rate: nl.w1,
        fall_rate: nl.w2,
        lead_s: nl.lead,
        ..SpeakerParams::default()
    };
    // Dense columns at the rows: 1, the High and (negated) Low unit responses, and with
    // phrase features each feature's High and Low responses.
    let mut dense: Vec<Vec<Vec<f64>>> = Vec::with_capacity(data.len());
    for (u, d) in data.iter().enumerate() {
        let n = d.utt.n_frames;
        let ling = &d.utt.linguistic;
        let b = basis(&probe, ling, &NonLinguisticInput::zeros(n), n)?;
        let at =
            |v: &[f64], sign: f64| -> Vec<f64> { d.rows.iter().map(|&k| sign * v[k]).collect() };
        let mut cols = vec![vec![1.0; d.rows.len()], at(&b.high, 1.0), at(&b.low, -1.0)];
        if let Some(g) = &lin.gains {
            let feats = &g[u];
            for (tone, sign) in [(Tone::High, 1.0), (Tone::Low, -1.0)] {
                for f in 0..N_PHRASE_FEATURES {
                    let weights: Vec<f64> = feats.iter().map(|x| x[f]).collect();
                    let r = mora_response(&probe, ling, tone, &weights, n)?;
                    cols.push(at(&r, sign));
                }
            }
        }
        dense.push(cols);
    }
    let max_frames = data.iter().map(|d| d.utt.n_frames).max().unwrap_or(0);
    let mut n_buf = vec![0.0; max_frames];
    let mut out = vec![0.0; max_frames];
    let mut tmp = vec![0.0; max_frames];
    let mut side = vec![true; max_frames];
    let mut resp = Vec::with_capacity(max_frames);
    let total_rows: usize = data.iter().map(|d| d.rows.len()).sum();
    let mut resid = vec![0.0; total_rows];
    let mut cols: Vec<Column> = (0..n_curve).map(|_| Column::default()).collect();
    let mut w = Vec::with_capacity(total_rows);
    let mut a = vec![0.0; nd];

    let mut theta = theta_start.to_vec();
    let mut best: Option<(Vec<f64>, f64)> = None;
    for pass in 0..=passes {
        // Exact residuals and objective of `theta`.
        let mut obj = 0.0;
        let mut r_i = 0;
        for (u, d) in data.iter().enumerate() {
            let n = d.utt.n_frames;
            curve_into(&lin.comps[u], &theta[nd..], &mut n_buf[..n]);
            n_response(&rise, &fall, &n_buf[..n], &mut out[..n], &mut tmp[..n]);
            let dc = &dense[u];
            for (i, &k) in d.rows.iter().enumerate() {
                let mut model = out[k];
                for (c, t) in dc.iter().zip(&theta[..nd]) {
                    model += t * c[i];
                }
                let r = model - d.y[i];
                resid[r_i] = r;
                r_i += 1;
                obj += (r.exp() - 1.0).abs();
            }
        }
        let obj = obj / total_rows.max(1) as f64;
        if best.as_ref().is_none_or(|b| obj < b.1) {
            best = Some((theta.clone(), obj));
        }
        if pass == passes {
            break;
        }
        // Normal equations linearised at the sign pattern of the current n.
        let mut m = vec![0.0; p * p];
        let mut rhs = vec![0.0; p];
        let mut r_i = 0;
        let mut sum_w = 0.0;
        for (u, d) in data.iter().enumerate() {
            let n = d.utt.n_frames;
            let rows = d.rows.len();
            curve_into(&lin.comps[u], &theta[nd..], &mut n_buf[..n]);
            for k in 0..n {
                side[k] = n_buf[k] >= 0.0;
            }
            for (c, col) in lin.comps[u].iter().zip(cols.iter_mut()) {
                let first = component_response_range(
                    &rise,
                    &fall,
                    &c.values,
                    &side[..n],
                    (c.first, c.end),
                    &mut resp,
                );
                let start = d.rows.partition_point(|&k| k < first);
                let stop = d.rows.partition_point(|&k| k < first + resp.len());
                col.start = start;
                col.values.clear();
                col.values
                    .extend(d.rows[start..stop].iter().map(|&k| resp[k - first]));
            }
            w.clear();
            w.extend((0..rows).map(|i| {
                if pass == 0 {
                    1.0
                } else {
                    1.0 / resid[r_i + i].abs().max(floor)
                }
            }));
            r_i += rows;
            sum_w += w.iter().sum::<f64>();
            let dc = &dense[u];
            let y = &d.y;
            // Dense block.
            for i in 0..rows {
                for (ar, c) in a.iter_mut().zip(dc) {
                    *ar = c[i];
                }
                for r in 0..nd {
                    let war = w[i] * a[r];
                    if war == 0.0 {
                        continue;
                    }
                    rhs[r] += war * y[i];
                    for c in r..nd {
                        m[r * p + c] += war * a[c];
                    }
                }
            }
            // Curve columns: against the dense columns, y, and each other where they
            // overlap.
            for (j, cj) in cols.iter().enumerate() {
                let pj = nd + j;
                let mut sy = 0.0;
                for (o, &v) in cj.values.iter().enumerate() {
                    sy += w[cj.start + o] * v * y[cj.start + o];
                }
                for (r, c) in dc.iter().enumerate() {
                    let acc: f64 = cj
                        .values
                        .iter()
                        .enumerate()
                        .map(|(o, &v)| w[cj.start + o] * v * c[cj.start + o])
                        .sum();
                    m[r * p + pj] += acc;
                }
                rhs[pj] += sy;
                let j_end = cj.start + cj.values.len();
                for (k, ck) in cols.iter().enumerate().skip(j) {
                    let lo = cj.start.max(ck.start);
                    let hi = j_end.min(ck.start + ck.values.len());
                    if lo >= hi {
                        continue;
                    }
                    let acc: f64 = w[lo..hi]
                        .iter()
                        .zip(&cj.values[lo - cj.start..hi - cj.start])
                        .zip(&ck.values[lo - ck.start..hi - ck.start])
                        .map(|((wi, a), b)| wi * a * b)
                        .sum();
                    m[pj * p + nd + k] += acc;
                }
            }
        }
        let inv = 1.0 / sum_w.max(1e-300);
        for r in 0..p {
            rhs[r] = rhs[r] * inv + lin.q[r];
            for c in r..p {
                let v = m[r * p + c] * inv + lin.pen[r * p + c];
                m[r * p + c] = v;
                m[c * p + r] = v;
            }
        }
        theta = solve_bounded(&m, &rhs, &lin.lower, &lin.upper, lin.equality.as_deref())
            .ok_or(FitError::Singular)?;
    }
    Ok(best.expect("at least one pass is scored"))
}

/// `n = sum_j theta_j comps_j` into `out`.
fn curve_into(comps: &[Comp], theta: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for (c, &t) in comps.iter().zip(theta) {
        if t == 0.0 {
            continue;
        }
        for (o, v) in out[c.first..c.end]
            .iter_mut()
            .zip(&c.values[c.first..c.end])
        {
            *o += t * v;
        }
    }
}

/// Unit-box coordinate <-> value of a nonlinear constant.
#[derive(Debug, Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Axis {
    fn value(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if self.log {
            self.lo * (self.hi / self.lo).powf(u)
        } else {
            self.lo + (self.hi - self.lo) * u
        }
    }

    fn coord(&self, v: f64) -> f64 {
        if self.hi <= self.lo {
            return 0.0;
        }
        let v = v.clamp(self.lo, self.hi);
        if self.log {
            (v / self.lo).ln() / (self.hi / self.lo).ln()
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }
}

/// Grid over the first three coordinates (`w1`, `w2`, lead) plus the start, then Nelder-Mead
/// from the best grid point. `f` maps unit-box coordinates to the objective.
fn search(mut f: impl FnMut(&[f64]) -> f64, start: &[f64], budget: usize) -> (Vec<f64>, f64) {
    let mut best = (start.to_vec(), f(start));
    let mut used = 1;
    for &u1 in &[0.25, 0.5, 0.75] {
        for &u2 in &[0.25, 0.5, 0.75] {
            for &u3 in &[0.25, 0.6] {
                let mut x = start.to_vec();
                x[0] = u1;
                x[1] = u2;
                x[2] = u3;
                let v = f(&x);
                used += 1;
                if v < best.1 {
                    best = (x, v);
                }
            }
        }
    }
    let remaining = budget.saturating_sub(used).max(2 * start.len() + 2);
    let (x, v) = nelder_mead(&mut f, &best.0, 0.12, remaining, 1e-7);
    if v < best.1 { (x, v) } else { best }
}

fn check_duration(utts: &[Utterance], opts: &FitOptions) -> Result<(), FitError> {
    for (index, u) in utts.iter().enumerate() {
        u.validate()?;
        if u.duration_s() > opts.max_utterance_s {
            return Err(FitError::TooLong {
                index,
                duration_s: u.duration_s(),
                max_s: opts.max_utterance_s,
            });
        }
    }
    Ok(())
}

fn axes(r: &ParamRanges) -> [Axis; 4] {
    [
        Axis {
            lo: r.rise_rate.0,
            hi: r.rise_rate.1,
            log: true,
        },
        Axis {
            lo: r.fall_rate.0,
            hi: r.fall_rate.1,
            log: true,
        },
        Axis {
            lo: r.lead_s.0,
            hi: r.lead_s.1,
            log: false,
        },
        Axis {
            lo: r.question_rise_s.0,
            hi: r.question_rise_s.1,
            log: true,
        },
    ]
}

fn speaker_bounds(r: &ParamRanges) -> ([f64; 3], [f64; 3]) {
    (
        [r.base_f0_hz.0.ln(), r.rise_force.0, r.fall_force.0],
        [r.base_f0_hz.1.ln(), r.rise_force.1, r.fall_force.1],
    )
}

fn speaker_prior(s: &SpeakerParams, r: &ParamRanges) -> [f64; 3] {
    let (lo, hi) = speaker_bounds(r);
    [
        s.ln_base_f0().clamp(lo[0], hi[0]),
        s.rise_force.clamp(lo[1], hi[1]),
        s.fall_force.clamp(lo[2], hi[2]),
    ]
}

/// Fits the speaker constants and a free smooth curve `n(t)` to ONE utterance (see the crate
/// docs). Inputs that cannot be fitted meaningfully (too few voiced vowel frames, noise) still
/// give a result, with `report.reliable == false`; with no voiced vowel frame at all the
/// result is the prior with `n = 0`.
pub fn fit_utterance(utt: &Utterance, opts: &FitOptions) -> Result<UtteranceFit, FitError> {
    opts.validate()?;
    check_duration(std::slice::from_ref(utt), opts)?;
    let n_frames = utt.n_frames;
    let data = vec![Rows::new(utt)];
    let r = &opts.ranges;
    let ax = axes(r);
    let prior = opts.prior.speaker;

    // Knots over the speech span; the last knot value is eliminated by the zero-mean
    // constraint over that span.
    let t_end = n_frames as f64 * FRAME_S;
    let (t_a, t_b) = match (utt.linguistic.moras.first(), utt.linguistic.moras.last()) {
        (Some(f), Some(l)) => ((f.start_s - 0.1).max(0.0), l.end_s.min(t_end)),
        _ => (0.0, t_end),
    };
    let (t_a, t_b) = if t_b > t_a { (t_a, t_b) } else { (0.0, t_end) };
    let n_knots = (((t_b - t_a) / opts.knot_spacing_s).round() as usize + 1).max(2);
    let knot_t: Vec<f64> = (0..n_knots)
        .map(|j| t_a + (t_b - t_a) * j as f64 / (n_knots - 1) as f64)
        .collect();
    let mut hats = Vec::with_capacity(n_knots);
    for j in 0..n_knots {
        let knots: Vec<(f64, f64)> = knot_t
            .iter()
            .enumerate()
            .map(|(i, &t)| (t, if i == j { 1.0 } else { 0.0 }))
            .collect();
        hats.push(NonLinguisticInput::from_knots(&knots, n_frames)?.values);
    }
    let span: Vec<usize> = (0..n_frames)
        .filter(|&k| {
            let t = frame_time_s(k);
            t >= t_a && t <= t_b
        })
        .collect();
    let span_len = span.len().max(1) as f64;
    // Zero mean over the span: sum_j means[j] a_j = 0, imposed exactly.
    let means: Vec<f64> = hats
        .iter()
        .map(|h| span.iter().map(|&k| h[k]).sum::<f64>() / span_len)
        .collect();
    let p = N_SPEAKER + n_knots;
    let mut equality = vec![0.0; p];
    equality[N_SPEAKER..].copy_from_slice(&means);
    let mut pen = vec![0.0; p * p];
    let mut q = vec![0.0; p];
    let sp = speaker_prior(&prior, r);
    for i in 0..p {
        pen[i * p + i] += opts.ridge;
    }
    for i in 0..N_SPEAKER {
        q[i] += opts.ridge * sp[i];
    }
    if n_knots >= 3 {
        let lam = opts.smoothness / (n_knots - 2) as f64;
        for s in 1..n_knots - 1 {
            let idx = [s - 1, s, s + 1].map(|j| N_SPEAKER + j);
            let coef = [1.0, -2.0, 1.0];
            for (x, cx) in idx.iter().zip(coef) {
                for (y, cy) in idx.iter().zip(coef) {
                    pen[x * p + y] += lam * cx * cy;
                }
            }
        }
    }
    let (slo, shi) = speaker_bounds(r);
    let mut lower = slo.to_vec();
    let mut upper = shi.to_vec();
    lower.extend(std::iter::repeat_n(r.curve.0, n_knots));
    upper.extend(std::iter::repeat_n(r.curve.1, n_knots));
    let lin = Linear {
        comps: vec![hats.into_iter().map(Comp::new).collect()],
        gains: None,
        lower,
        upper,
        pen,
        q,
        equality: Some(equality),
    };

    let mut theta0 = sp.to_vec();
    theta0.extend(std::iter::repeat_n(0.0, n_knots));
    let mut nl = Nonlin {
        w1: prior.rise_rate.clamp(r.rise_rate.0, r.rise_rate.1),
        w2: prior.fall_rate.clamp(r.fall_rate.0, r.fall_rate.1),
        lead: prior.lead_s.clamp(r.lead_s.0, r.lead_s.1),
    };
    let mut theta = theta0.clone();
    if !data[0].rows.is_empty() {
        let start = nl.coords(&ax);
        let mut warm = theta0.clone();
        let mut failure = None;
        let (x, _) = search(
            |x| {
                let cand = Nonlin::at(&ax, x);
                match solve_linear(&data, &lin, cand, &warm, opts.irls_passes, opts.irls_floor) {
                    Ok((t, v)) => {
                        warm = t;
                        v
                    }
                    Err(e) => {
                        failure.get_or_insert(e);
                        f64::MAX
                    }
                }
            },
            &start,
            opts.max_candidates,
        );
        if let Some(e) = failure {
            return Err(e);
        }
        nl = Nonlin::at(&ax, &x);
        theta = solve_linear(
            &data,
            &lin,
            nl,
            &warm,
            2 * opts.irls_passes,
            opts.irls_floor,
        )?
        .0;
    }
    let speaker = nl.speaker(&theta);
    let knots: Vec<(f64, f64)> = knot_t
        .iter()
        .zip(&theta[N_SPEAKER..])
        .map(|(&t, &v)| (t, v))
        .collect();
    let nonlinguistic = NonLinguisticInput::from_knots(&knots, n_frames)?;
    let contour = generate(&speaker, &utt.linguistic, &nonlinguistic, n_frames)?;
    let report = fit_report(
        &contour.ln_f0,
        &utt.observed_f0_hz,
        &utt.voiced_vowel,
        utt.model_voiced.as_deref(),
        &opts.reliability,
    );
    Ok(UtteranceFit {
        speaker,
        knots,
        nonlinguistic,
        model_ln_f0: contour.ln_f0,
        report,
    })
}

/// Order of the rule parameters among the linear unknowns (after `ln Fb`, `A_H`, `A_L`).
const RULES: usize = 6;

/// Appends the bounds and starting values of the plain rule parameters (in the order of
/// [`rule_values`]): each within its range of `opts.ranges`, starting at `start`'s value
/// (clamped into it), except `phrase_start`, held at the prior's value unless
/// [`FitOptions::fit_phrase_start`].
fn push_rule_bounds(
    start: &NonLinguisticParams,
    opts: &FitOptions,
    lower: &mut Vec<f64>,
    upper: &mut Vec<f64>,
    theta0: &mut Vec<f64>,
) {
    let r = &opts.ranges;
    let ranges = [
        r.phrase_start,
        r.declination_per_s,
        r.later_phrase_step,
        r.accent_phrase_reset,
        r.final_lowering,
        r.question_rise,
    ];
    let prior = rule_values(&opts.prior.nonlinguistic);
    for (j, (v, range)) in rule_values(start).into_iter().zip(ranges).enumerate() {
        if j == 0 && !opts.fit_phrase_start {
            lower.push(prior[0]);
            upper.push(prior[0]);
            theta0.push(prior[0]);
        } else {
            lower.push(range.0);
            upper.push(range.1);
            theta0.push(v.clamp(range.0, range.1));
        }
    }
}

fn rule_values(p: &NonLinguisticParams) -> [f64; RULES] {
    [
        p.phrase_start,
        p.declination_per_s,
        p.later_phrase_step,
        p.accent_phrase_reset,
        p.final_lowering,
        p.question_rise,
    ]
}

fn rules_from(v: &[f64], question_rise_s: f64) -> NonLinguisticParams {
    NonLinguisticParams {
        phrase_start: v[0],
        declination_per_s: v[1],
        later_phrase_step: v[2],
        accent_phrase_reset: v[3],
        final_lowering: v[4],
        question_rise: v[5],
        question_rise_s,
    }
}

/// The curve of each rule parameter alone (value 1, the others 0) for a shape.
fn rule_components(shape: &SentenceShape, question_rise_s: f64) -> Result<Vec<Vec<f64>>, FitError> {
    let mut out = Vec::with_capacity(RULES);
    for j in 0..RULES {
        let mut v = [0.0; RULES];
        v[j] = 1.0;
        out.push(rules_from(&v, question_rise_s).curve(shape)?.values);
    }
    Ok(out)
}

/// Whether an utterance's input can take part in a joint fit.
fn usable(utt: &Utterance, rel: &Reliability) -> bool {
    input_problems(&utt.observed_f0_hz, &utt.voiced_vowel, rel).is_empty()
}

/// Fits ONE style (speaker constants and the structural rules) jointly to several utterances
/// of one speaker, so that it applies to new text through
/// [`NonLinguisticParams::curve`]. Utterances whose input is unusable (too few voiced vowel
/// frames, erratic or implausible F0) are left out of the fit but still get a report. Returns
/// the style and one report per utterance (in order), each computed with
/// [`omokage_f0model::generate`] from the fitted style.
pub fn fit_style(
    utts: &[Utterance],
    opts: &FitOptions,
) -> Result<(Style, Vec<FitReport>), FitError> {
    opts.validate()?;
    check_duration(utts, opts)?;
    let rel = &opts.reliability;
    let chosen: Vec<&Utterance> = utts.iter().filter(|u| usable(u, rel)).collect();
    if chosen.is_empty() {
        return Err(FitError::NoUsableData {
            utterances: utts.len(),
        });
    }
    let data: Vec<Rows> = chosen.iter().map(|u| Rows::new(u)).collect();
    let r = &opts.ranges;
    let ax = axes(r);
    let prior = &opts.prior;
    let has_question = chosen.iter().any(|u| u.shape.question);

    let p = N_SPEAKER + RULES;
    let (slo, shi) = speaker_bounds(r);
    let mut lower = slo.to_vec();
    let mut upper = shi.to_vec();
    let mut theta0 = speaker_prior(&prior.speaker, r).to_vec();
    push_rule_bounds(
        &prior.nonlinguistic,
        opts,
        &mut lower,
        &mut upper,
        &mut theta0,
    );
    let mut pen = vec![0.0; p * p];
    let mut q = vec![0.0; p];
    for i in 0..p {
        pen[i * p + i] = opts.ridge;
        q[i] = opts.ridge * theta0[i];
    }
    let build = |qrs: f64| -> Result<Linear, FitError> {
        let comps = chosen
            .iter()
            .map(|u| rule_components(&u.shape, qrs))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Linear {
            comps: comps
                .into_iter()
                .map(|c| c.into_iter().map(Comp::new).collect())
                .collect(),
            gains: None,
            equality: None,
            lower: lower.clone(),
            upper: upper.clone(),
            pen: pen.clone(),
            q: q.clone(),
        })
    };
    let qrs0 = prior
        .nonlinguistic
        .question_rise_s
        .clamp(r.question_rise_s.0, r.question_rise_s.1);
    let fixed_lin = build(qrs0)?;
    let mut start = vec![
        ax[0].coord(prior.speaker.rise_rate),
        ax[1].coord(prior.speaker.fall_rate),
        ax[2].coord(prior.speaker.lead_s),
    ];
    if has_question {
        start.push(ax[3].coord(qrs0));
    }
    let mut warm = theta0.clone();
    let mut failure = None;
    let decode = |x: &[f64]| -> (Nonlin, f64) {
        (
            Nonlin::at(&ax, x),
            x.get(3).map_or(qrs0, |&u| ax[3].value(u)),
        )
    };
    let (x, _) = search(
        |x| {
            let (nl, qrs) = decode(x);
            let built;
            let lin = if has_question {
                built = build(qrs);
                built.as_ref().map_err(Clone::clone)
            } else {
                Ok(&fixed_lin)
            };
            let res = lin.and_then(|lin| {
                solve_linear(&data, lin, nl, &warm, opts.irls_passes, opts.irls_floor)
            });
            match res {
                Ok((t, v)) => {
                    warm = t;
                    v
                }
                Err(e) => {
                    failure.get_or_insert(e);
                    f64::MAX
                }
            }
        },
        &start,
        opts.max_candidates,
    );
    if let Some(e) = failure {
        return Err(e);
    }
    let (nl, qrs) = decode(&x);
    let lin = build(qrs)?;
    let (theta, _) = solve_linear(
        &data,
        &lin,
        nl,
        &warm,
        2 * opts.irls_passes,
        opts.irls_floor,
    )?;
    let mut style = style_from(
        nl.speaker(&theta),
        rules_from(&theta[N_SPEAKER..], qrs),
        "fitted",
        String::new(),
    );
    let shrinkage = match opts.phrase_rules {
        PhraseFit::Off => None,
        PhraseFit::Shrinkage(v) => Some(v),
        PhraseFit::Auto => choose_shrinkage(&data, &style, nl, opts)?,
    };
    if let Some(shrinkage) = shrinkage {
        let nl = if opts.phrase_rate_search > 0 {
            search_phrase_rates(&data, &style, nl, shrinkage, opts)?
        } else {
            nl
        };
        style = fit_phrases(&data, &style, nl, Some(shrinkage), opts)?.0;
    }
    style.description = format!(
        "fitted by omokage-style-fit to {} of {} utterances ({} voiced vowel frames){}",
        chosen.len(),
        utts.len(),
        data.iter().map(|d| d.rows.len()).sum::<usize>(),
        match shrinkage {
            Some(v) => format!(", accent-phrase rules with shrinkage {v}"),
            None => String::new(),
        }
    );
    let reports = utts
        .iter()
        .map(|u| evaluate_style_with(&style, u, rel))
        .collect();
    Ok((style, reports))
}

/// The curve of each level coefficient alone (value 1, the others 0): each mora's feature
/// over its interval.
fn level_components(u: &Utterance, features: &[[f64; N_PHRASE_FEATURES]]) -> Vec<Vec<f64>> {
    let mut out = vec![vec![0.0; u.n_frames]; N_PHRASE_FEATURES];
    for (m, f) in u.linguistic.moras.iter().zip(features) {
        for (k, comp) in out.iter_mut().enumerate() {
            add_over(m.start_s, m.end_s, f[k], comp);
        }
    }
    out
}

/// Offsets of the phrase-rule unknowns: `[ln Fb, A_H, A_L | rise gains | fall gains | plain
/// rules | levels]`.
const GAIN_H: usize = N_SPEAKER;
const GAIN_L: usize = GAIN_H + N_PHRASE_FEATURES;
const PLAIN: usize = GAIN_L + N_PHRASE_FEATURES;
const LEVEL: usize = PLAIN + RULES;

/// Refits the amplitudes and rules of `base` at its rates and lead (`nl`): with
/// `shrinkage`, jointly with the phrase rules (ridge `shrinkage / utterances` toward 0);
/// without, the plain rules alone. Returns the style and its objective on `data`.
fn fit_phrases(
    data: &[Rows],
    base: &Style,
    nl: Nonlin,
    shrinkage: Option<f64>,
    opts: &FitOptions,
) -> Result<(Style, f64), FitError> {
    let r = &opts.ranges;
    let qrs = base.nonlinguistic.question_rise_s;
    let with = shrinkage.is_some();
    let mut comps = Vec::with_capacity(data.len());
    let mut gains = Vec::with_capacity(data.len());
    for d in data {
        let mut c = rule_components(&d.utt.shape, qrs)?;
        if with {
            let f = mora_features(&d.utt.linguistic, &d.utt.shape)?;
            c.extend(level_components(d.utt, &f));
            gains.push(f);
        }
        comps.push(c.into_iter().map(Comp::new).collect());
    }
    let gains = with.then_some(gains);
    let (slo, shi) = speaker_bounds(r);
    let mut lower = slo.to_vec();
    let mut upper = shi.to_vec();
    let mut theta0 = speaker_prior(&base.speaker, r).to_vec();
    if with {
        let force = r.rise_force.1.max(r.fall_force.1);
        lower.extend(std::iter::repeat_n(-force, 2 * N_PHRASE_FEATURES));
        upper.extend(std::iter::repeat_n(force, 2 * N_PHRASE_FEATURES));
        theta0.extend(std::iter::repeat_n(0.0, 2 * N_PHRASE_FEATURES));
    }
    push_rule_bounds(
        &base.nonlinguistic,
        opts,
        &mut lower,
        &mut upper,
        &mut theta0,
    );
    if with {
        lower.extend(std::iter::repeat_n(-PHRASE_LEVEL_LIMIT, N_PHRASE_FEATURES));
        upper.extend(std::iter::repeat_n(PHRASE_LEVEL_LIMIT, N_PHRASE_FEATURES));
        theta0.extend(std::iter::repeat_n(0.0, N_PHRASE_FEATURES));
    }
    let p = theta0.len();
    let mut pen = vec![0.0; p * p];
    let mut q = vec![0.0; p];
    let prior_speaker = speaker_prior(&opts.prior.speaker, r);
    let prior_rules = rule_values(&opts.prior.nonlinguistic);
    let shrink = shrinkage.unwrap_or(0.0) / data.len().max(1) as f64;
    for i in 0..p {
        let phrase = with && ((GAIN_H..PLAIN).contains(&i) || i >= LEVEL);
        pen[i * p + i] = opts.ridge + if phrase { shrink } else { 0.0 };
        q[i] = opts.ridge
            * if i < N_SPEAKER {
                prior_speaker[i]
            } else if phrase {
                0.0
            } else {
                prior_rules[i - if with { PLAIN } else { N_SPEAKER }]
            };
    }
    let lin = Linear {
        comps,
        gains,
        lower,
        upper,
        pen,
        q,
        equality: None,
    };
    let (theta, obj) = solve_linear(
        data,
        &lin,
        nl,
        &theta0,
        2 * opts.irls_passes,
        opts.irls_floor,
    )?;
    let speaker = nl.speaker(&theta);
    let plain = if with { PLAIN } else { N_SPEAKER };
    let mut style = style_from(
        speaker,
        rules_from(&theta[plain..plain + RULES], qrs),
        &base.name,
        base.description.clone(),
    );
    if with {
        // The gain columns are additive forces (log-Hz): kept as such, so they act even
        // where the fit leaves the speaker's own A_H or A_L at 0 (as a ratio to it they
        // were lost there); a mora's total is used with the sign the fit gave it.
        let additive = |b: &[f64]| -> [f64; N_PHRASE_FEATURES] {
            std::array::from_fn(|k| b[k].clamp(-PHRASE_FORCE_LIMIT, PHRASE_FORCE_LIMIT))
        };
        style.phrases = PhraseRules {
            rise_force: PhraseCoefficients::from_array(additive(&theta[GAIN_H..GAIN_L])),
            fall_force: PhraseCoefficients::from_array(additive(&theta[GAIN_L..PLAIN])),
            level: PhraseCoefficients::from_array(std::array::from_fn(|k| theta[LEVEL + k])),
            ..PhraseRules::default()
        };
    }
    Ok((style, obj))
}

/// [`FitOptions::phrase_rate_search`]: the rates and lead (from `nl`, the plain rules' ones)
/// that minimise the objective of [`fit_phrases`] with the phrase rules at `shrinkage`, by
/// Nelder-Mead over the unit box of [`ParamRanges`] (`question_rise_s` kept).
fn search_phrase_rates(
    data: &[Rows],
    base: &Style,
    nl: Nonlin,
    shrinkage: f64,
    opts: &FitOptions,
) -> Result<Nonlin, FitError> {
    let ax = axes(&opts.ranges);
    let start = nl.coords(&ax);
    let mut failure = None;
    let (x, _) = nelder_mead(
        |x| match fit_phrases(data, base, Nonlin::at(&ax, x), Some(shrinkage), opts) {
            Ok((_, v)) => v,
            Err(e) => {
                failure.get_or_insert(e);
                f64::MAX
            }
        },
        &start,
        0.12,
        opts.phrase_rate_search,
        1e-7,
    );
    match failure {
        Some(e) => Err(e),
        None => Ok(Nonlin::at(&ax, &x)),
    }
}

/// [`PhraseFit::Auto`]: the shrinkage of [`PHRASE_SHRINKAGE_GRID`] (or `None`, no phrase
/// rules) whose held-out figure is best in a cross-validation of [`fit_phrases`] over the
/// utterances at the rates and lead of `base` (`nl`); `None` with fewer than
/// [`MIN_PHRASE_UTTERANCES`] utterances.
fn choose_shrinkage(
    data: &[Rows],
    base: &Style,
    nl: Nonlin,
    opts: &FitOptions,
) -> Result<Option<f64>, FitError> {
    if data.len() < MIN_PHRASE_UTTERANCES {
        return Ok(None);
    }
    let k = data.len().min(5);
    let candidates: Vec<Option<f64>> = std::iter::once(None)
        .chain(PHRASE_SHRINKAGE_GRID.iter().map(|&v| Some(v)))
        .collect();
    let mut scores = vec![0.0; candidates.len()];
    for fold in 0..k {
        let train: Vec<Rows> = data
            .iter()
            .enumerate()
            .filter(|(i, _)| i % k != fold)
            .map(|(_, d)| d.clone())
            .collect();
        let test: Vec<&Rows> = data
            .iter()
            .enumerate()
            .filter(|(i, _)| i % k == fold)
            .map(|(_, d)| d)
            .collect();
        for (c, score) in candidates.iter().zip(scores.iter_mut()) {
            let (style, _) = fit_phrases(&train, base, nl, *c, opts)?;
            for d in &test {
                let report = evaluate_style_with(&style, d.utt, &opts.reliability);
                *score += report.mean_abs_rel_dev_pct * d.rows.len() as f64;
            }
        }
    }
    let best = scores
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    Ok(candidates[best])
}

/// How well `style` predicts the utterance's F0 without fitting anything (the `--no-fit` case):
/// the style's curve for the utterance's shape, generated on its own timing. Inputs that cannot
/// be used give a report with `reliable == false` and an [`crate::Unreliable::InvalidInput`] reason.
/// Uses the default [`Reliability`] limits.
pub fn evaluate_style(style: &Style, utt: &Utterance) -> FitReport {
    evaluate_style_with(style, utt, &Reliability::default())
}

/// [`evaluate_style`] with explicit reliability limits.
pub fn evaluate_style_with(style: &Style, utt: &Utterance, rel: &Reliability) -> FitReport {
    let run = || -> Result<FitReport, FitError> {
        utt.validate()?;
        style.validate()?;
        let (contour, _) = style.contour(&utt.linguistic, &utt.shape)?;
        Ok(fit_report(
            &contour.ln_f0,
            &utt.observed_f0_hz,
            &utt.voiced_vowel,
            utt.model_voiced.as_deref(),
            rel,
        ))
    };
    run().unwrap_or_else(|e| FitReport::invalid(utt.n_frames, e.to_string()))
}

/// Cross-validation with [`FitOptions::default`]: see [`cross_validate_with`].
pub fn cross_validate(utts: &[Utterance], folds: usize) -> Vec<FitReport> {
    cross_validate_with(utts, folds, &FitOptions::default())
}

/// k-fold cross-validation of [`fit_style`]: utterance `i` belongs to fold `i % k`, with
/// `k = folds` clamped to `2..=utts.len()` (`folds >= utts.len()` is leave-one-out). Each
/// utterance is predicted by [`evaluate_style`] from the style fitted on the other folds.
/// Returns one report per utterance, in order; a fold whose fit fails gives its utterances
/// unreliable reports naming the error. Fewer than two utterances: each gets an unreliable
/// report (nothing to hold out).
pub fn cross_validate_with(utts: &[Utterance], folds: usize, opts: &FitOptions) -> Vec<FitReport> {
    if utts.len() < 2 {
        return utts
            .iter()
            .map(|u| {
                FitReport::invalid(
                    u.n_frames,
                    "cross-validation needs at least two utterances".to_string(),
                )
            })
            .collect();
    }
    let k = folds.clamp(2, utts.len());
    let mut reports: Vec<Option<FitReport>> = vec![None; utts.len()];
    // The folds are independent: fitted on up to as many threads as there are cores.
    let fold_fit = |fold: usize| {
        let train: Vec<Utterance> = utts
            .iter()
            .enumerate()
            .filter(|(i, _)| i % k != fold)
            .map(|(_, u)| u.clone())
            .collect();
        fit_style(&train, opts)
    };
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, k);
    let fitted: Vec<Result<(Style, Vec<FitReport>), FitError>> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let fold_fit = &fold_fit;
                scope.spawn(move || {
                    (t..k)
                        .step_by(threads)
                        .map(|fold| (fold, fold_fit(fold)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        let mut all: Vec<_> = workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect();
        all.sort_by_key(|(fold, _)| *fold);
        all.into_iter().map(|(_, r)| r).collect()
    });
    for (fold, fitted) in fitted.iter().enumerate() {
        for (i, u) in utts.iter().enumerate().filter(|(i, _)| i % k == fold) {
            reports[i] = Some(match fitted {
                Ok((style, _)) => evaluate_style_with(style, u, &opts.reliability),
                Err(e) => FitReport::invalid(u.n_frames, format!("fold {fold}: {e}")),
            });
        }
    }
    reports
        .into_iter()
        .map(|r| r.expect("every index is in one fold"))
        .collect()
}
