//! The fits: inner linear solve (sign pattern + IRLS), outer search, and the public entry
//! points.

use omokage_f0model::style::{NonLinguisticParams, SentenceShape, Style};
use omokage_f0model::{FRAME_S, NonLinguisticInput, SpeakerParams, basis, frame_time_s, generate};

use crate::filter::{Zoh, component_response_range, n_response};
use crate::linalg::solve_bounded;
use crate::metrics::{fit_report, input_problems, is_voiced};
use crate::search::nelder_mead;
use crate::{FitError, FitOptions, FitReport, ParamRanges, Reliability, Utterance};
use crate::{UtteranceFit, style_from};

/// Index of `ln Fb`, `A_H`, `A_L` in the linear unknowns; the curve's parameters follow.
const N_SPEAKER: usize = 3;

/// An utterance's compared frames.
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
/// the same count for every utterance), bounds of all unknowns, the quadratic penalty
/// `theta' P theta - 2 q' theta` (P row-major), and an optional equality `c . theta = 0`.
struct Linear {
    comps: Vec<Vec<Comp>>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    pen: Vec<f64>,
    q: Vec<f64>,
    equality: Option<Vec<f64>>,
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
    let n_curve = p - N_SPEAKER;
    let rise = Zoh::new(nl.w1);
    let fall = Zoh::new(nl.w2);
    let probe = SpeakerParams {
        rise_rate: nl.w1,
        fall_rate: nl.w2,
        lead_s: nl.lead,
        ..SpeakerParams::default()
    };
    // High / Low unit responses at the rows.
    let mut hl = Vec::with_capacity(data.len());
    for d in data {
        let n = d.utt.n_frames;
        let b = basis(&probe, &d.utt.linguistic, &NonLinguisticInput::zeros(n), n)?;
        let h: Vec<f64> = d.rows.iter().map(|&k| b.high[k]).collect();
        let l: Vec<f64> = d.rows.iter().map(|&k| b.low[k]).collect();
        hl.push((h, l));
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

    let mut theta = theta_start.to_vec();
    let mut best: Option<(Vec<f64>, f64)> = None;
    for pass in 0..=passes {
        // Exact residuals and objective of `theta`.
        let mut obj = 0.0;
        let mut r_i = 0;
        for (u, d) in data.iter().enumerate() {
            let n = d.utt.n_frames;
            curve_into(&lin.comps[u], &theta[N_SPEAKER..], &mut n_buf[..n]);
            n_response(&rise, &fall, &n_buf[..n], &mut out[..n], &mut tmp[..n]);
            let (h, l) = &hl[u];
            for (i, &k) in d.rows.iter().enumerate() {
                let model = theta[0] + theta[1] * h[i] - theta[2] * l[i] + out[k];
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
            curve_into(&lin.comps[u], &theta[N_SPEAKER..], &mut n_buf[..n]);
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
            let (h, l) = &hl[u];
            let y = &d.y;
            // Speaker block (dense columns 1, h, -l).
            for i in 0..rows {
                let a = [1.0, h[i], -l[i]];
                for r in 0..N_SPEAKER {
                    let war = w[i] * a[r];
                    rhs[r] += war * y[i];
                    for c in r..N_SPEAKER {
                        m[r * p + c] += war * a[c];
                    }
                }
            }
            // Curve columns: against the speaker columns, y, and each other where they
            // overlap.
            for (j, cj) in cols.iter().enumerate() {
                let pj = N_SPEAKER + j;
                let (mut s1, mut sh, mut sl, mut sy) = (0.0, 0.0, 0.0, 0.0);
                for (o, &v) in cj.values.iter().enumerate() {
                    let i = cj.start + o;
                    let wv = w[i] * v;
                    s1 += wv;
                    sh += wv * h[i];
                    sl -= wv * l[i];
                    sy += wv * y[i];
                }
                m[pj] += s1;
                m[p + pj] += sh;
                m[2 * p + pj] += sl;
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
                    m[pj * p + N_SPEAKER + k] += acc;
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
        let start = [ax[0].coord(nl.w1), ax[1].coord(nl.w2), ax[2].coord(nl.lead)];
        let mut warm = theta0.clone();
        let mut failure = None;
        let (x, _) = search(
            |x| {
                let cand = Nonlin {
                    w1: ax[0].value(x[0]),
                    w2: ax[1].value(x[1]),
                    lead: ax[2].value(x[2]),
                };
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
        nl = Nonlin {
            w1: ax[0].value(x[0]),
            w2: ax[1].value(x[1]),
            lead: ax[2].value(x[2]),
        };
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
    let rule_ranges = [
        r.phrase_start,
        r.declination_per_s,
        r.later_phrase_step,
        r.accent_phrase_reset,
        r.final_lowering,
        r.question_rise,
    ];
    let mut lower = slo.to_vec();
    let mut upper = shi.to_vec();
    let mut theta0 = speaker_prior(&prior.speaker, r).to_vec();
    for (j, (v, range)) in rule_values(&prior.nonlinguistic)
        .iter()
        .zip(rule_ranges)
        .enumerate()
    {
        if j == 0 && !opts.fit_phrase_start {
            lower.push(*v);
            upper.push(*v);
            theta0.push(*v);
        } else {
            lower.push(range.0);
            upper.push(range.1);
            theta0.push(v.clamp(range.0, range.1));
        }
    }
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
            Nonlin {
                w1: ax[0].value(x[0]),
                w2: ax[1].value(x[1]),
                lead: ax[2].value(x[2]),
            },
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
    let style = style_from(
        nl.speaker(&theta),
        rules_from(&theta[N_SPEAKER..], qrs),
        "fitted",
        format!(
            "fitted by omokage-style-fit to {} of {} utterances ({} voiced vowel frames)",
            chosen.len(),
            utts.len(),
            data.iter().map(|d| d.rows.len()).sum::<usize>()
        ),
    );
    let reports = utts
        .iter()
        .map(|u| evaluate_style_with(&style, u, rel))
        .collect();
    Ok((style, reports))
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
        let n = style.nonlinguistic.curve(&utt.shape)?;
        let contour = generate(&style.speaker, &utt.linguistic, &n, utt.n_frames)?;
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
    for fold in 0..k {
        let train: Vec<Utterance> = utts
            .iter()
            .enumerate()
            .filter(|(i, _)| i % k != fold)
            .map(|(_, u)| u.clone())
            .collect();
        let fitted = fit_style(&train, opts);
        for (i, u) in utts.iter().enumerate().filter(|(i, _)| i % k == fold) {
            reports[i] = Some(match &fitted {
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
