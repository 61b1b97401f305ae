//! `omokage analyze` and `omokage learn`: a person's speaking style from recordings.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use omokage::Engine;
use omokage::analysis::{PreparedRecording, TimingSource};
use omokage::output::{check_distinct, check_writable, existing, write_atomic};
use omokage::progress::ProgressLine;
use omokage::styles;
use omokage_f0model::style::Style;
use omokage_f0model::{Contour, LinguisticInput, Tone};
use omokage_files::{Limit, input};
use omokage_style_fit::{FitReport, cross_validate_with, evaluate_style, fit_style};

/// Arguments of `omokage analyze`.
#[derive(Args)]
pub struct AnalyzeArgs {
    /// The recording (WAV: any rate, 8-32 bit, mono or stereo) of one sentence.
    pub recording: PathBuf,
    /// Its transcript (Japanese).
    #[arg(long)]
    pub text: String,
    /// Phoneme times as an HTK label file; without it the recording is aligned to our own
    /// synthesis of the text automatically.
    #[arg(long, value_name = "FILE")]
    pub lab: Option<PathBuf>,
    /// Write a plot (SVG): extracted F0, model F0, the moras with H/L, rise and fall forces.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
    /// A style (preset or TOML file): with --no-fit, how well it predicts the recording;
    /// otherwise the starting point and the alignment reference.
    #[arg(long, value_name = "NAME|FILE")]
    pub style: Option<String>,
    /// Do not fit: evaluate --style on the recording, with the recording's own timing.
    #[arg(long)]
    pub no_fit: bool,
    /// The voice the alignment reference is synthesized with: mei or nitech.
    #[arg(long, default_value = "mei")]
    pub voice: String,
}

/// Arguments of `omokage learn`.
#[derive(Args)]
pub struct LearnArgs {
    /// A folder of `name.wav` + `name.txt` pairs (and optional `name.lab`). A recording may
    /// hold several sentences: each becomes one utterance of the fit (`name#1`, `name#2`).
    pub dir: Option<PathBuf>,
    /// Where to write the learned style (TOML, as `omokage say --style` reads it).
    #[arg(long, short = 'o', value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Print a short reading list to record instead (10-20 sentences).
    #[arg(long, conflicts_with_all = ["dir", "output"])]
    pub script: bool,
    /// Folds of the cross-validation (2 or more; the number of sentences = leave one out).
    #[arg(long, default_value_t = 5)]
    pub folds: usize,
    /// The voice the alignment reference is synthesized with: mei or nitech.
    #[arg(long, default_value = "mei")]
    pub voice: String,
    /// A name for the style.
    #[arg(long)]
    pub name: Option<String>,
}

/// Sentences covering the accent types, questions and long sentences with commas.
pub const SCRIPT: &[&str] = &[
    "今日はいい天気ですね。",
    "明日の会議は何時に始まりますか？",
    "駅前の新しいパン屋は、朝七時から開いています。",
    "私の弟は、去年から大阪の大学に通っています。",
    "この資料を読んでおいてください。",
    "本当にそれでいいんですか？",
    "雨が降りそうなので、傘を持って行きましょう。",
    "山の上から見る景色は、とてもきれいでした。",
    "猫と犬と、どちらが好きですか？",
    "電車が遅れたので、会議に間に合いませんでした。",
    "日曜日には、家族で公園に行くつもりです。",
    "ありがとうございました。",
    "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定です。",
    "それは誰のかばんですか？",
];

/// The label file's entries, when a label file is given.
fn read_lab(lab: Option<&Path>) -> Result<Option<Vec<omokage_align::LabEntry>>> {
    lab.map(|p| omokage_align::read_lab(p).with_context(|| format!("cannot use {}", p.display())))
        .transpose()
}

/// Phoneme times from the label entries when there are some, else from alignment.
fn timing_source(entries: &Option<Vec<omokage_align::LabEntry>>) -> TimingSource<'_> {
    match entries {
        Some(e) => TimingSource::Lab(e),
        None => TimingSource::Align,
    }
}

fn read_recording(path: &Path) -> Result<omokage_pitch::Audio> {
    omokage_pitch::read_wav(path).with_context(|| format!("cannot use {}", path.display()))
}

/// A JSON number, or null for NaN and infinities.
fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The fit's figures; `alignment_problems` (why the alignment is unreliable) make the
/// verdict NO as well.
fn report_lines(r: &FitReport, alignment_problems: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "  mean absolute relative deviation: {:.2} %  (eq. 1 signed: {:+.2} %)",
        r.mean_abs_rel_dev_pct, r.signed_rel_dev_pct
    );
    let _ = writeln!(s, "  RMSE: {:.1} cents", r.rmse_cents);
    if let Some(c) = r.correlation_ln_f0 {
        let _ = writeln!(s, "  correlation (log F0): {c:.3}");
    }
    if let Some(v) = r.vuv_disagreement_pct {
        let _ = writeln!(s, "  voiced/unvoiced disagreement: {v:.1} %");
    }
    let _ = writeln!(
        s,
        "  frames compared: {} voiced vowel frames of {}",
        r.n_voiced_vowel_frames, r.n_frames
    );
    let mut reasons: Vec<String> = alignment_problems
        .iter()
        .map(|p| format!("alignment: {p}"))
        .collect();
    reasons.extend(r.reasons.iter().map(|x| x.to_string()));
    if r.reliable && reasons.is_empty() {
        let _ = writeln!(s, "  reliable: yes");
    } else {
        let _ = writeln!(s, "  reliable: NO ({})", reasons.join("; "));
    }
    s
}

fn load_engine_for(
    cache: &omokage_data::Cache,
    progress: &dyn omokage_data::Progress,
    voice: &str,
) -> Result<Engine> {
    let id: omokage_data::Voice = voice
        .parse()
        .map_err(|_| anyhow::anyhow!("unknown voice {voice:?}: use mei or nitech"))?;
    let dict = cache.dictionary(progress)?;
    let front = omokage_accent::FrontEnd::load(&dict)?;
    let voice = omokage_synth::Voice::load(&cache.voice(id, progress)?)?;
    Ok(Engine::from_parts(front, voice))
}

/// Prepares a recording for fitting: one sentence (`analyze`), or one prepared recording per
/// sentence of its transcript (`learn`, `sentences`).
fn prepare(
    engine: &Engine,
    wav: &Path,
    text: &str,
    lab: Option<&Path>,
    style: &Style,
    sentences: bool,
) -> Result<Vec<PreparedRecording>> {
    let audio = read_recording(wav)?;
    let entries = read_lab(lab)?;
    let timing = timing_source(&entries);
    let prepared = if sentences {
        engine.prepare_recording_sentences(&audio, text, timing, style)
    } else {
        engine
            .prepare_recording(&audio, text, timing, style)
            .map(|p| vec![p])
    };
    prepared.with_context(|| format!("cannot analyse {}", wav.display()))
}

/// Runs `omokage analyze`.
pub fn analyze(
    cache: &omokage_data::Cache,
    progress: &dyn omokage_data::Progress,
    args: AnalyzeArgs,
) -> Result<()> {
    if args.no_fit && args.style.is_none() {
        bail!("--no-fit needs --style (the style to evaluate)");
    }
    if let Some(plot) = &args.plot {
        let inputs = existing([
            Some(args.recording.as_path()),
            args.lab.as_deref(),
            args.style.as_deref().map(Path::new),
        ]);
        check_distinct(&inputs, &[plot.as_path()])?;
        check_writable(plot)?;
    }
    let style = styles::resolve(args.style.as_deref(), &args.voice)?;
    let engine = load_engine_for(cache, progress, &args.voice)?;
    let sentences = engine.front_end().analyze(&args.text)?.sentences.len();
    if sentences > 1 {
        bail!(
            "the transcript has {sentences} sentences: analyze takes a recording of one \
             (learn and lipsync take recordings of several)"
        );
    }
    let prepared = prepare(
        &engine,
        &args.recording,
        &args.text,
        args.lab.as_deref(),
        &style,
        false,
    )?
    .remove(0);
    let utt = &prepared.utterance;
    let (report, speaker, contour) = if args.no_fit {
        let (contour, _) = style.contour(&utt.linguistic, &utt.shape)?;
        (evaluate_style(&style, utt), style.speaker, contour)
    } else {
        let opts = omokage::analysis::fit_options(&style);
        let fit = omokage_style_fit::fit_utterance(utt, &opts)
            .with_context(|| format!("cannot fit {}", args.recording.display()))?;
        let contour = omokage_f0model::generate(
            &fit.speaker,
            &utt.linguistic,
            &fit.nonlinguistic,
            utt.n_frames,
        )?;
        (fit.report, fit.speaker, contour)
    };
    if let Some(path) = &args.plot {
        let svg = plot_svg(&utt.linguistic, &utt.observed_f0_hz, &contour);
        write_atomic(path, |w| Ok(w.write_all(svg.as_bytes())?))?;
    }
    let timing = if args.lab.is_some() {
        "label file"
    } else {
        "aligned"
    };
    let alignment_problems: Vec<String> = prepared
        .alignment
        .as_ref()
        .map_or_else(Vec::new, |a| a.problems.clone());
    if !alignment_problems.is_empty() {
        eprintln!(
            "omokage: warning: {}: the alignment to the transcript is unreliable ({}); the \
             figures below are not to be trusted",
            args.recording.display(),
            alignment_problems.join("; ")
        );
    }
    if args.json {
        let doc = serde_json::json!({
            "recording": args.recording,
            "text": args.text,
            "timing": timing,
            "reliable": report.reliable && alignment_problems.is_empty(),
            "alignment_reliable": prepared.alignment.as_ref().map(|a| a.reliable),
            "alignment_problems": alignment_problems,
            "alignment": prepared.alignment.as_ref().map(|a| serde_json::json!({
                "cost_ratio": finite(a.cost_ratio),
                "order_ratio": finite(a.order_ratio),
                "worst_window_order_ratio": finite(a.worst_window_order_ratio),
            })),
            "fitted": !args.no_fit,
            "style": if args.no_fit { Some(style.name.clone()) } else { None },
            "report": report,
            "speaker": speaker,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!(
            "{} ({:.2} s, timing: {timing}{}){}",
            args.recording.display(),
            utt.duration_s(),
            match &prepared.alignment {
                Some(a) if !a.reliable =>
                    format!(", alignment UNRELIABLE: {}", a.problems.join("; ")),
                _ => String::new(),
            },
            if args.no_fit {
                format!(" predicted by style {:?}", style.name)
            } else {
                " fitted".to_string()
            }
        );
        print!("{}", report_lines(&report, &alignment_problems));
        println!(
            "  speaker: Fb {:.1} Hz, rise force {:.3}, fall force {:.3}, rates {:.1}/{:.1} /s, lead {:.0} ms",
            speaker.base_f0_hz,
            speaker.rise_force,
            speaker.fall_force,
            speaker.rise_rate,
            speaker.fall_rate,
            speaker.lead_s * 1e3
        );
    }
    Ok(())
}

/// One recording to learn a style from (see [`learn_style`]).
pub(crate) struct LearnRecording {
    /// Its name in the report (a file stem); a recording of several sentences gives
    /// `NAME#1`, `NAME#2`, ... to its sentences.
    pub(crate) name: String,
    /// The WAV file (any rate, 8-32 bit integer or float, mono or stereo).
    pub(crate) wav: PathBuf,
    /// How messages name the recording (its path in the CLI).
    pub(crate) shown: String,
    /// How messages name its transcript (the `.txt` file's path in the CLI).
    pub(crate) transcript_shown: String,
    /// The transcript (Japanese, any number of sentences), trimmed.
    pub(crate) text: String,
    /// An HTK label file with its phoneme times; `None`: aligned to our synthesis.
    pub(crate) lab: Option<PathBuf>,
}

/// What [`learn_style`] reports while it works.
pub(crate) enum LearnEvent<'a> {
    /// Recording `index` (0-based) of `total` is being analysed.
    Analysing {
        /// 0-based.
        index: usize,
        /// How many recordings there are.
        total: usize,
        /// The recording.
        recording: &'a LearnRecording,
    },
    /// That recording is left out: its alignment to the transcript is unreliable, for
    /// `problems`.
    Skipped {
        /// The recording.
        recording: &'a LearnRecording,
        /// What is wrong with its alignment.
        problems: &'a [String],
    },
    /// The joint fit begins, over `sentences` sentences from `recordings` recordings (all
    /// given, the skipped ones too).
    Fitting {
        /// Sentences fitted.
        sentences: usize,
        /// Recordings given.
        recordings: usize,
    },
}

/// One sentence a style was learned from.
pub(crate) struct LearnedSentence {
    /// `NAME`, or `NAME#k` for the k-th (1-based) sentence of a recording of several.
    pub(crate) name: String,
    /// Index (0-based) of its recording in [`learn_style`]'s list.
    pub(crate) recording: usize,
    /// How well the learned style fits it.
    pub(crate) fit: FitReport,
    /// How well a style learned without its fold predicts it; `None` without
    /// cross-validation (fewer than 2 sentences).
    pub(crate) cv: Option<FitReport>,
}

/// A recording left out of the learning.
pub(crate) struct SkippedRecording {
    /// Index (0-based) of the recording in [`learn_style`]'s list.
    pub(crate) recording: usize,
    /// Why its alignment to the transcript is unreliable.
    pub(crate) problems: Vec<String>,
}

/// A learned style and how well it fits.
pub(crate) struct Learned {
    /// The style, named and described.
    pub(crate) style: Style,
    /// The sentences learned from, in order.
    pub(crate) sentences: Vec<LearnedSentence>,
    /// Folds of the cross-validation; 0 when there was none (fewer than 2 sentences).
    pub(crate) folds: usize,
    /// The recordings left out.
    pub(crate) skipped: Vec<SkippedRecording>,
}

impl Learned {
    /// Mean absolute relative deviation of the fit over the sentences, % (eq. 1 unsigned).
    pub(crate) fn fit_pct(&self) -> f64 {
        mean_pct(self.sentences.iter().map(|s| &s.fit))
    }

    /// The same, cross-validated, %; `None` without cross-validation.
    pub(crate) fn cv_pct(&self) -> Option<f64> {
        (self.folds > 0).then(|| mean_pct(self.sentences.iter().filter_map(|s| s.cv.as_ref())))
    }

    /// A warning when more recordings would help: too few sentences for the accent-phrase
    /// rules or for a steady style, or a held-out figure far above the fit's (the style
    /// follows its recordings more closely than it can generalise).
    pub(crate) fn advice(&self) -> Option<String> {
        let n = self.sentences.len();
        if n < RECOMMENDED_SENTENCES {
            return Some(format!(
                "only {n} sentence(s): with {RECOMMENDED_SENTENCES} or more (`omokage learn \
                 --script` prints a reading list) the style predicts new sentences better{}",
                if n < omokage_style_fit::MIN_PHRASE_UTTERANCES {
                    format!(
                        "; the accent-phrase rules need at least {} and were not learned",
                        omokage_style_fit::MIN_PHRASE_UTTERANCES
                    )
                } else {
                    String::new()
                }
            ));
        }
        let cv = self.cv_pct()?;
        let fit = self.fit_pct();
        (cv > 1.5 * fit + 2.0).then(|| {
            format!(
                "new sentences are predicted to {cv:.1} % against {fit:.1} % on the \
                 recordings: more recordings (of varied sentences) would make the style \
                 steadier"
            )
        })
    }
}

/// Sentences below which `learn` says more recordings would help.
pub(crate) const RECOMMENDED_SENTENCES: usize = 10;

/// Mean of the reports' mean absolute relative deviations, %; 0 for none.
pub(crate) fn mean_pct<'a>(reports: impl Iterator<Item = &'a FitReport>) -> f64 {
    let (sum, n) = reports.fold((0.0, 0usize), |(s, n), r| {
        (s + r.mean_abs_rel_dev_pct, n + 1)
    });
    sum / n.max(1) as f64
}

/// Learns a speaking style from recordings, as `omokage learn` does (the studio's style page
/// calls it too): each recording prepared for fitting (its F0, and its phoneme times from
/// its label file or by alignment to our synthesis of its transcript in `prior`; one
/// utterance per sentence), recordings whose alignment is unreliable skipped, one style
/// fitted jointly to every sentence (starting from `prior`), cross-validated with `folds`
/// folds (at most one per sentence; none for a single sentence), named `name` and described
/// as learned from recordings `place` (e.g. `in recordings/`). `on` hears of the progress.
///
/// # Errors
/// `folds` below 2, no recordings, a recording that cannot be read or analysed (named by
/// its `shown`), no recording that aligns to its transcript, and a failed fit.
pub(crate) fn learn_style(
    engine: &Engine,
    recordings: &[LearnRecording],
    prior: &Style,
    folds: usize,
    name: String,
    place: &str,
    on: &mut dyn FnMut(LearnEvent<'_>),
) -> Result<Learned> {
    if folds < 2 {
        bail!("the cross-validation needs at least 2 folds, not {folds}");
    }
    if recordings.is_empty() {
        bail!("no recordings to learn from");
    }
    let mut utterances = Vec::new();
    let mut names = Vec::new();
    let mut skipped = Vec::new();
    for (i, r) in recordings.iter().enumerate() {
        on(LearnEvent::Analysing {
            index: i,
            total: recordings.len(),
            recording: r,
        });
        let prepared = prepare_shown(engine, r, prior)?;
        if let Some(a) = prepared
            .first()
            .and_then(|p| p.alignment.as_ref())
            .filter(|a| !a.reliable)
        {
            on(LearnEvent::Skipped {
                recording: r,
                problems: &a.problems,
            });
            skipped.push(SkippedRecording {
                recording: i,
                problems: a.problems.clone(),
            });
            continue;
        }
        let several = prepared.len() > 1;
        for (k, p) in prepared.into_iter().enumerate() {
            utterances.push(p.utterance);
            names.push((
                if several {
                    format!("{}#{}", r.name, k + 1)
                } else {
                    r.name.clone()
                },
                i,
            ));
        }
    }
    if utterances.is_empty() {
        bail!(
            "no recording {place} aligns to its transcript ({} skipped): nothing to learn from",
            skipped.len()
        );
    }
    on(LearnEvent::Fitting {
        sentences: utterances.len(),
        recordings: recordings.len(),
    });
    let opts = omokage::analysis::fit_options(prior);
    let (mut style, reports) = fit_style(&utterances, &opts)?;
    let folds = folds.min(utterances.len());
    let cv = if utterances.len() >= 2 {
        cross_validate_with(&utterances, folds.max(2), &opts)
    } else {
        Vec::new()
    };
    style.name = name;
    style.description = format!(
        "Learned by analysis-by-synthesis from {} sentences in {} recordings {place}.",
        utterances.len(),
        recordings.len() - skipped.len(),
    );
    let mut cv = cv.into_iter();
    let sentences = names
        .into_iter()
        .zip(reports)
        .map(|((name, recording), fit)| LearnedSentence {
            name,
            recording,
            fit,
            cv: cv.next(),
        })
        .collect::<Vec<_>>();
    let folds = if sentences.len() >= 2 {
        folds.max(2)
    } else {
        0
    };
    Ok(Learned {
        style,
        sentences,
        folds,
        skipped,
    })
}

/// [`prepare`] of one of [`learn_style`]'s recordings, its errors naming it by `shown`.
fn prepare_shown(
    engine: &Engine,
    r: &LearnRecording,
    prior: &Style,
) -> Result<Vec<PreparedRecording>> {
    let audio =
        omokage_pitch::read_wav(&r.wav).with_context(|| format!("cannot use {}", r.shown))?;
    let entries = read_lab(r.lab.as_deref())?;
    let timing = timing_source(&entries);
    engine
        .prepare_recording_sentences(&audio, &r.text, timing, prior)
        .with_context(|| format!("cannot analyse {}", r.shown))
}

/// Runs `omokage learn`.
pub fn learn(
    cache: &omokage_data::Cache,
    progress: &dyn omokage_data::Progress,
    quiet: bool,
    args: LearnArgs,
) -> Result<()> {
    if args.script {
        println!("# Read each sentence naturally, one recording per sentence: NN.wav with NN.txt.");
        for (i, s) in SCRIPT.iter().enumerate() {
            println!("{:02}\t{s}", i + 1);
        }
        return Ok(());
    }
    let (Some(dir), Some(output)) = (args.dir.as_ref(), args.output.as_ref()) else {
        bail!("give a folder of recordings and -o style.toml (or --script for a reading list)");
    };
    if args.folds < 2 {
        bail!("--folds must be at least 2");
    }
    let mut pairs = Vec::new();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("cannot read folder {}", dir.display()))?;
    for e in entries {
        let path = e?.path();
        if path
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("wav"))
        {
            let txt = path.with_extension("txt");
            if !txt.is_file() {
                bail!("{} has no transcript {}", path.display(), txt.display());
            }
            let lab = path.with_extension("lab");
            pairs.push((path, txt, lab.is_file().then_some(lab)));
        }
    }
    pairs.sort();
    if pairs.is_empty() {
        bail!("{} has no .wav recordings", dir.display());
    }
    let inputs: Vec<&Path> = pairs
        .iter()
        .flat_map(|(wav, txt, lab)| [Some(wav.as_path()), Some(txt.as_path()), lab.as_deref()])
        .flatten()
        .collect();
    check_distinct(&inputs, &[output.as_path()])?;
    check_writable(output)?;
    let prior = styles::default_style(&args.voice);
    let engine = load_engine_for(cache, progress, &args.voice)?;
    let mut recordings = Vec::with_capacity(pairs.len());
    for (wav, txt, lab) in pairs {
        let text = input::read_text(&txt, Limit::TEXT)?;
        recordings.push(LearnRecording {
            name: wav
                .file_stem()
                .map_or_else(String::new, |s| s.to_string_lossy().into_owned()),
            shown: wav.display().to_string(),
            transcript_shown: txt.display().to_string(),
            text: text.trim().to_string(),
            wav,
            lab,
        });
    }
    let mut line = ProgressLine::new("analysing: recording", quiet);
    let name = args.name.clone().unwrap_or_else(|| {
        dir.file_name()
            .map_or_else(|| "learned".into(), |n| n.to_string_lossy().into_owned())
    });
    let learned = learn_style(
        &engine,
        &recordings,
        &prior,
        args.folds,
        name,
        &format!("in {}", dir.display()),
        &mut |event| match event {
            LearnEvent::Analysing {
                index,
                total,
                recording,
            } => line.update(index as u64 + 1, total as u64, &recording.shown),
            LearnEvent::Skipped {
                recording,
                problems,
            } => {
                line.finish();
                eprintln!(
                    "omokage: warning: skipping {}: it does not align to {} ({}); check that \
                     the transcript is the recording's",
                    recording.shown,
                    recording.transcript_shown,
                    problems.join("; ")
                );
            }
            LearnEvent::Fitting {
                sentences,
                recordings,
            } => {
                line.finish();
                if !quiet {
                    eprintln!(
                        "fitting the style to {sentences} sentences from {recordings} \
                         recordings..."
                    );
                }
            }
        },
    )?;
    // Held-out figures first: how the style predicts sentences it has not seen is what a
    // user gets on new text; the fit to the recordings themselves is always better.
    println!(
        "{:<16} {:>11} {:>11} {:>9}  reliable",
        "recording", "held-out %", "held-out ct", "fit %"
    );
    for s in &learned.sentences {
        let (cv_pct, cv_ct) = s.cv.as_ref().map_or_else(
            || ("-".to_string(), "-".to_string()),
            |c| {
                (
                    format!("{:.2}", c.mean_abs_rel_dev_pct),
                    format!("{:.1}", c.rmse_cents),
                )
            },
        );
        println!(
            "{:<16} {:>11} {:>11} {:>9.2}  {}",
            s.name,
            cv_pct,
            cv_ct,
            s.fit.mean_abs_rel_dev_pct,
            if s.fit.reliable { "yes" } else { "no" }
        );
    }
    match learned.cv_pct() {
        None => println!(
            "held-out (new sentences): - (cross-validation needs at least 2 sentences); \
             on the recordings themselves {:.2} %",
            learned.fit_pct()
        ),
        Some(cv) => println!(
            "held-out (new sentences, {}-fold cross-validation): {cv:.2} % mean absolute \
             relative deviation; on the recordings themselves {:.2} %",
            learned.folds,
            learned.fit_pct()
        ),
    }
    if let Some(advice) = learned.advice() {
        eprintln!("omokage: warning: {advice}");
    }
    if !learned.skipped.is_empty() {
        println!(
            "skipped {} recording(s) whose alignment to the transcript is unreliable",
            learned.skipped.len()
        );
    }
    let text = styles::to_toml(&learned.style)?;
    write_atomic(output, |w| Ok(w.write_all(text.as_bytes())?))?;
    if !quiet {
        eprintln!("wrote {}", output.display());
    }
    Ok(())
}

/// An SVG plot of a fit: observed F0 (dots), model F0 (line), moras with H/L, and the rise
/// and fall forces below.
fn plot_svg(ling: &LinguisticInput, observed: &[f64], contour: &Contour) -> String {
    let (w, h) = (1000.0, 460.0);
    let n = observed.len().max(1);
    let t_max = n as f64 * omokage_f0model::FRAME_S;
    let x = |t: f64| 50.0 + (t / t_max) * (w - 70.0);
    let voiced: Vec<f64> = observed.iter().copied().filter(|&f| f > 0.0).collect();
    let model: Vec<f64> = contour.ln_f0.iter().map(|v| v.exp()).collect();
    let lo = voiced
        .iter()
        .chain(&model)
        .copied()
        .fold(f64::INFINITY, f64::min)
        .max(30.0)
        * 0.9;
    let hi = voiced
        .iter()
        .chain(&model)
        .copied()
        .fold(0.0, f64::max)
        .max(lo * 1.5)
        * 1.05;
    let y = |f: f64| 20.0 + (1.0 - (f.ln() - lo.ln()) / (hi.ln() - lo.ln())) * 260.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        s,
        "<text x=\"50\" y=\"14\">F0 (Hz, log scale): observed (dots), model (line); {lo:.0}-{hi:.0} Hz</text>"
    );
    for (k, &f) in observed.iter().enumerate() {
        if f > 0.0 {
            let _ = writeln!(
                s,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"1.3\" fill=\"#888\"/>",
                x(k as f64 * omokage_f0model::FRAME_S),
                y(f)
            );
        }
    }
    let line = |vals: &[f64], map: &dyn Fn(f64) -> f64, colour: &str| -> String {
        let pts: Vec<String> = vals
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                format!(
                    "{:.1},{:.1}",
                    x(k as f64 * omokage_f0model::FRAME_S),
                    map(v)
                )
            })
            .collect();
        format!(
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\" points=\"{}\"/>\n",
            pts.join(" ")
        )
    };
    s.push_str(&line(&model, &|f| y(f), "#1f5fbf"));
    for m in &ling.moras {
        let (a, b) = (x(m.start_s), x(m.end_s));
        let high = m.tone == Tone::High;
        let _ = writeln!(
            s,
            "<rect x=\"{a:.1}\" y=\"{}\" width=\"{:.1}\" height=\"14\" fill=\"{}\" stroke=\"white\"/><text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            if high { 292 } else { 304 },
            (b - a).max(0.5),
            if high { "#f2b8a0" } else { "#a8c8e8" },
            (a + b) / 2.0,
            if high { 303 } else { 315 },
            if high { "H" } else { "L" }
        );
    }
    let fmax = contour
        .tau1
        .iter()
        .chain(&contour.tau2)
        .copied()
        .fold(0.05, f64::max);
    let yf = |v: f64| 440.0 - v / fmax * 100.0;
    let _ = writeln!(
        s,
        "<text x=\"50\" y=\"335\">forces (log-Hz): rise tau1 (red), fall tau2 (blue); max {fmax:.2}</text>"
    );
    s.push_str(&line(&contour.tau1, &yf, "#c0392b"));
    s.push_str(&line(&contour.tau2, &yf, "#2471a3"));
    let _ = writeln!(
        s,
        "<text x=\"50\" y=\"455\">0 s</text><text x=\"{:.0}\" y=\"455\" text-anchor=\"end\">{t_max:.2} s</text>",
        w - 20.0
    );
    s.push_str("</svg>\n");
    s
}
