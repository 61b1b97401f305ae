//! The `omokage` command line.

mod analyze_cli;
mod face_cli;
mod face_points;
mod lipsync_cli;
mod serve_cli;
mod serve_styles;
mod video_cli;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use omokage::output::{check_distinct, commit_all, existing, write_f0, write_timings, write_wav};
use omokage::progress::ProgressLine;
use omokage::prosody::ProsodyEdits;
use omokage::{Engine, SayOptions, styles};
use omokage_accent::{FrontEnd, Text};
use omokage_data::{Cache, Progress, Quiet, StderrProgress, Voice as VoiceId};
use omokage_synth::Voice;

/// The cache's folder for baked head occlusion (one small file per head, named by a hash
/// of what the bake depends on).
const OCCLUSION_CACHE_DIR: &str = "occlusion";

/// Japanese speech in a person's speaking style, and their talking face built from two photos.
#[derive(Parser)]
#[command(name = "omokage", version, about, long_about = None)]
struct Cli {
    /// Cache folder for the dictionary, voices and face models [default: $OMOKAGE_CACHE, else
    /// $XDG_CACHE_HOME/omokage, else ~/.cache/omokage].
    #[arg(long, global = true, value_name = "DIR")]
    cache_dir: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Speak Japanese text: a WAV file (48 kHz, 16-bit mono), or a talking-head video
    /// (.mp4 with sound, .gif, animated .png, or --frames DIR).
    Say(SayArgs),
    /// Show how a text is read: accent phrases and the High/Low of every mora.
    Text(TextArgs),
    /// Fetch and build the dictionary, voices and face models now (otherwise done on first
    /// use).
    Fetch {
        /// Which voice to fetch besides the dictionary: mei, nitech or all.
        #[arg(long, default_value = "all")]
        voice: String,
        /// Check every cached file against the SHA-256 recorded when it was built, and
        /// build again what is damaged or missing.
        #[arg(long)]
        rebuild: bool,
    },
    /// Fit our F0 model to a recording (analysis-by-synthesis) and print how well it fits.
    Analyze(analyze_cli::AnalyzeArgs),
    /// Make a talking-head video driven by a recording (its phoneme times from --lab or
    /// automatic alignment), with the recording as the sound.
    Lipsync(lipsync_cli::LipsyncArgs),
    /// Learn a speaking style from a folder of recordings (or print a reading list).
    Learn(analyze_cli::LearnArgs),
    /// Build a person's head from photos, preview it, export it (see `omokage face --help`).
    Face(face_cli::FaceArgs),
    /// Open the studio: a local web page to type Japanese and watch and hear the head speak
    /// (prints its address; Ctrl-C stops it).
    Serve(serve_cli::ServeArgs),
    /// Print a speaking style as TOML (a starting point for your own style file).
    Style {
        /// A preset name or a style file.
        #[arg(default_value = "default")]
        style: String,
        /// The voice the style is set for.
        #[arg(long, default_value = "mei")]
        voice: String,
    },
}

#[derive(Args)]
struct InputArgs {
    /// The text to speak. Omit it (or give "-") to read standard input.
    text: Option<String>,
    /// Read the text from a UTF-8 file.
    #[arg(long, short = 'f', value_name = "FILE", conflicts_with = "text")]
    file: Option<PathBuf>,
}

#[derive(Args)]
struct SayArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Output file: .wav (speech only), .mp4 (talking head with sound), .gif or .png (an
    /// animated PNG, which can have a transparent background).
    #[arg(
        long,
        short = 'o',
        value_name = "FILE",
        required_unless_present = "frames"
    )]
    output: Option<PathBuf>,
    #[command(flatten)]
    video: video_cli::VideoArgs,
    /// Also write every phoneme's time: HTK label (100 ns units), or JSON if FILE ends in .json.
    #[arg(long, value_name = "FILE")]
    timings: Option<PathBuf>,
    /// Also write the model F0 per 5 ms frame as TSV (time_s, f0_hz; 0 when unvoiced).
    #[arg(long, value_name = "FILE")]
    f0: Option<PathBuf>,
    /// Voice: mei (female) or nitech (male).
    #[arg(long, default_value = "mei")]
    voice: String,
    /// Speaking rate: 1.0 is the voice's own, 1.5 is 50 % faster (0.25 to 4).
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Shift the whole pitch contour, in semitones (-24 to 24).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pitch_shift: f64,
    /// Speaking style: a preset (default) or a style TOML file (see `omokage style`).
    #[arg(long, value_name = "NAME|FILE")]
    style: Option<String>,
    /// Pitch edits saved by the studio's pitch editor (JSON): High/Low of moras, accent
    /// phrase starts and the edited style. Without a text argument, the file's text is
    /// spoken; --style, if given, wins over the file's style.
    #[arg(long, value_name = "FILE")]
    prosody: Option<PathBuf>,
}

#[derive(Args)]
struct TextArgs {
    #[command(flatten)]
    input: InputArgs,
    /// Print JSON (sentences, accent phrases, words, moras, phonemes) instead of a table.
    #[arg(long)]
    json: bool,
    /// Show the reading with these pitch edits applied (see `omokage say --prosody`).
    #[arg(long, value_name = "FILE")]
    prosody: Option<PathBuf>,
}

fn main() -> ExitCode {
    // Like other command-line tools, stop quietly when the reader of our output goes away
    // (`omokage text ... | head`) instead of failing on the broken pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    // An interrupted run removes its temporary files and folders before it ends.
    if let Err(e) = omokage_files::remove_temporaries_on_signal() {
        eprintln!(
            "omokage: warning: cannot watch for interruptions ({e}); an interrupted run may leave hidden temporary files"
        );
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("omokage: error: {}", describe(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, each once: a cause whose text its parent already quotes (many
/// library errors embed their source in their message) is not repeated.
fn describe(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

fn run(cli: Cli) -> Result<()> {
    let cache = Cache::new(cli.cache_dir.clone()).context("cannot use the cache folder")?;
    let progress: Box<dyn Progress> = if cli.quiet {
        Box::new(Quiet)
    } else {
        Box::new(StderrProgress::new())
    };
    let progress = progress.as_ref();
    match cli.command {
        Command::Say(args) => say(&cache, progress, cli.quiet, args),
        Command::Text(args) => text(&cache, progress, args),
        Command::Fetch { voice, rebuild } => {
            let voices = match voice.as_str() {
                "all" => vec![VoiceId::Mei, VoiceId::Nitech],
                v => vec![parse_voice(v)?],
            };
            let dict = if rebuild {
                cache.repair_dictionary(progress)?
            } else {
                cache.dictionary(progress)?
            };
            if !cli.quiet {
                eprintln!("dictionary: {}", dict.display());
            }
            for v in voices {
                let path = if rebuild {
                    cache.repair_voice(v, progress)?
                } else {
                    cache.voice(v, progress)?
                };
                if !cli.quiet {
                    eprintln!("voice {}: {}", v.name(), path.display());
                }
            }
            let face = if rebuild {
                cache.repair_face_models(progress)?
            } else {
                cache.face_models(progress)?
            };
            if !cli.quiet {
                eprintln!("face models: {}", face.dir.display());
            }
            Ok(())
        }
        Command::Face(args) => face_cli::run(args, &cache, progress, cli.quiet),
        Command::Lipsync(args) => lipsync_cli::run(&cache, progress, cli.quiet, args),
        Command::Analyze(args) => analyze_cli::analyze(&cache, progress, args),
        Command::Learn(args) => analyze_cli::learn(&cache, progress, cli.quiet, args),
        Command::Serve(args) => serve_cli::run(args, &cache, cli.quiet),
        Command::Style { style, voice } => {
            parse_voice(&voice)?;
            print!(
                "{}",
                styles::to_toml(&styles::resolve(Some(&style), &voice)?)?
            );
            Ok(())
        }
    }
}

fn parse_voice(name: &str) -> Result<VoiceId> {
    name.parse::<VoiceId>()
        .map_err(|_| anyhow::anyhow!("unknown voice {name:?}: use mei or nitech"))
}

fn read_input(input: &InputArgs) -> Result<String> {
    use omokage_files::{Limit, input as files};
    if let Some(path) = &input.file {
        return Ok(files::read_text(path, Limit::TEXT)?);
    }
    match input.text.as_deref() {
        Some("-") | None => {
            if input.text.is_none() && std::io::stdin().is_terminal() {
                bail!("no text given: pass it as an argument, with --file, or on standard input");
            }
            Ok(files::read_text_from(
                std::io::stdin().lock(),
                Path::new("standard input"),
                Limit::TEXT,
            )?)
        }
        Some(t) => Ok(t.to_string()),
    }
}

fn load_front_end(cache: &Cache, progress: &dyn Progress) -> Result<FrontEnd> {
    let dict = cache.dictionary(progress)?;
    FrontEnd::load(&dict).context("cannot load the dictionary (try removing the cache folder)")
}

fn say(cache: &Cache, progress: &dyn Progress, quiet: bool, args: SayArgs) -> Result<()> {
    let started = Instant::now();
    let voice_id = parse_voice(&args.voice)?;
    let edits = args
        .prosody
        .as_deref()
        .map(ProsodyEdits::load)
        .transpose()?;
    let style = match (&args.style, edits.as_ref().and_then(|e| e.style.clone())) {
        (None, Some(edited)) => edited,
        (given, edited) => {
            if given.is_some() && edited.is_some() && !quiet {
                eprintln!("omokage: note: --style is used instead of the prosody file's style");
            }
            styles::resolve(given.as_deref(), voice_id.name())?
        }
    };
    let inputs = existing([
        args.input.file.as_deref(),
        args.prosody.as_deref(),
        args.style.as_deref().map(Path::new),
        args.video.person.as_deref(),
        Some(Path::new(&args.video.background)),
    ]);
    let outputs: Vec<&Path> = [
        args.output.as_deref(),
        args.timings.as_deref(),
        args.f0.as_deref(),
        args.video.display_plan.as_deref(),
        args.video.frames.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    check_distinct(&inputs, &outputs)?;
    let text = read_input_or_edited(&args.input, edits.as_ref())?;
    let (wav, mut video) = video_cli::plan_outputs(args.output.as_deref(), &args.video, true)?;
    if let Some(job) = video.as_mut() {
        job.keep_occlusion_in(cache.root().join(OCCLUSION_CACHE_DIR));
    }
    for path in [args.timings.as_ref(), args.f0.as_ref()]
        .into_iter()
        .flatten()
    {
        omokage::output::check_writable(path)?;
    }
    let options = SayOptions {
        style,
        speed: args.speed,
        pitch_shift_semitones: args.pitch_shift,
    };
    options.validate()?;
    // The head's occlusion bakes on the other core while this one loads the dictionary
    // and the voice and plans the speech (both single-threaded).
    let (planned, baked) = std::thread::scope(|scope| {
        let baking = video.as_mut().map(|job| scope.spawn(|| job.bake()));
        let planned = (|| -> Result<(Engine, omokage::SpeechPlan, usize)> {
            let front = load_front_end(cache, progress)?;
            let voice_path = cache.voice(voice_id, progress)?;
            let voice = Voice::load(&voice_path)?;
            let engine = Engine::from_parts(front, voice);

            let mut analysed: Text = engine.front_end().analyze(&text)?;
            if let Some(edits) = &edits {
                apply_edits(edits, &mut analysed, quiet)?;
            }
            let plan = engine.plan_text(&analysed, &options)?;
            Ok((engine, plan, analysed.sentences.len()))
        })();
        let baked = match baking.map(|b| b.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(anyhow::anyhow!("the occlusion bake stopped unexpectedly")),
            None => Ok(()),
        };
        (planned, baked)
    });
    let (engine, plan, total) = planned?;
    baked?;
    // Everything is written before anything appears: the WAV, its timings and its F0 are
    // committed together, after the video (which commits itself) succeeded.
    let mut pending = Vec::new();
    if let Some(path) = &args.timings {
        pending.push(write_timings(path, &plan)?);
    }
    if let Some(path) = &args.f0 {
        pending.push(write_f0(path, &plan)?);
    }
    let duration_s = plan.duration_s();
    let speak = |plan| -> Result<omokage::Speech> {
        let mut line = ProgressLine::new("speaking: sentence", quiet || total < 2);
        let speech = engine.speak_with_progress(plan, &mut |done, total| {
            line.update(done as u64, total as u64, "");
        })?;
        line.finish();
        Ok(speech)
    };
    let rendered = match (&mut video, &wav) {
        (None, _) => {
            let speech = speak(plan)?;
            if let Some(path) = &wav {
                pending.push(write_wav(path, &speech)?);
            }
            String::new()
        }
        // a WAV beside the frames: written before them, as every other output
        (Some(job), Some(path)) => {
            let speech = speak(plan)?;
            pending.push(write_wav(path, &speech)?);
            let sound = omokage::talking::Soundtrack::Ready(&speech.samples);
            video_cli::render(&speech.plan, sound, job, quiet)?
        }
        // The frames are rendered from the plan's phoneme times while the voice synthesizes
        // the audio on the other threads; the video takes the audio when it is done.
        (Some(job), None) => {
            let (spoken, rendered) = std::thread::scope(|scope| {
                let (tx, rx) = std::sync::mpsc::channel();
                let (plan, engine) = (&plan, &engine);
                let speaking = scope.spawn(move || -> Result<()> {
                    let samples = engine.vocode(plan, &mut |_, _| {})?;
                    // a video that failed has stopped listening: its own error is reported
                    let _ = tx.send(samples);
                    Ok(())
                });
                let sound = omokage::talking::Soundtrack::Coming(rx);
                let rendered = video_cli::render(plan, sound, job, quiet);
                let spoken = speaking
                    .join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("the speech stopped unexpectedly")));
                (spoken, rendered)
            });
            // the speech's own error before the video's "no sound"
            spoken?;
            rendered?
        }
    };
    commit_all(pending)?;
    if !quiet {
        let written: Vec<String> = args
            .output
            .iter()
            .chain(args.video.frames.iter())
            .map(|p| p.display().to_string())
            .collect();
        eprintln!(
            "wrote {} ({:.2} s of speech, {} sentence{}{rendered}, {:.2} s)",
            written.join(" and "),
            duration_s,
            total,
            if total == 1 { "" } else { "s" },
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// The text to speak: the argument, file or standard input, or else the text the prosody
/// edits were made for.
fn read_input_or_edited(input: &InputArgs, edits: Option<&ProsodyEdits>) -> Result<String> {
    match edits.and_then(|e| e.text.clone()) {
        Some(text) if input.text.is_none() && input.file.is_none() => Ok(text),
        _ => read_input(input),
    }
}

/// Applies prosody edits, warning about sentence edits that match no sentence of the text.
fn apply_edits(edits: &ProsodyEdits, text: &mut Text, quiet: bool) -> Result<()> {
    let applied = edits
        .apply(text)
        .context("the prosody file does not fit the text")?;
    if !quiet {
        for missing in &applied.unmatched {
            eprintln!(
                "omokage: warning: the prosody file edits a sentence the text does not have: {}",
                omokage_accent::escape_invisible(missing)
            );
        }
    }
    Ok(())
}

fn text(cache: &Cache, progress: &dyn Progress, args: TextArgs) -> Result<()> {
    let edits = args
        .prosody
        .as_deref()
        .map(ProsodyEdits::load)
        .transpose()?;
    let input = read_input_or_edited(&args.input, edits.as_ref())?;
    let front = load_front_end(cache, progress)?;
    let mut analysed = front.analyze(&input)?;
    if let Some(edits) = &edits {
        apply_edits(edits, &mut analysed, false)?;
    }
    if args.json {
        // serde_json escapes C0 controls only; DEL, C1 controls (U+009B acts as CSI on some
        // terminals) and direction overrides are escaped here, as JSON \u escapes.
        let json = serde_json::to_string_pretty(&analysed)?;
        let mut out = String::with_capacity(json.len());
        for c in json.chars() {
            if c != '\n' && omokage_accent::is_invisible(c) {
                let mut units = [0u16; 2];
                for unit in c.encode_utf16(&mut units) {
                    out.push_str(&format!("\\u{unit:04x}"));
                }
            } else {
                out.push(c);
            }
        }
        println!("{out}");
        return Ok(());
    }
    for (i, s) in analysed.sentences.iter().enumerate() {
        let kind = match s.kind {
            omokage_accent::SentenceKind::Statement => "statement",
            omokage_accent::SentenceKind::Question => "question",
        };
        // The sentence as given may hold escape sequences or direction overrides: print
        // them as visible escapes so they cannot act on the terminal.
        println!(
            "sentence {} ({kind}): {}",
            i + 1,
            omokage_accent::escape_invisible(&s.text)
        );
        for (b, bg) in s.breath_groups.iter().enumerate() {
            if b > 0 {
                println!("  (pause)");
            }
            for ap in &s.accent_phrases[bg.accent_phrases.clone()] {
                let moras = &s.moras[ap.moras.clone()];
                let kana: Vec<&str> = moras.iter().map(|m| m.kana.as_str()).collect();
                let tones: String = moras.iter().map(|m| m.tone.letter()).collect();
                let words: Vec<String> = s.words[ap.words.clone()]
                    .iter()
                    .map(|w| omokage_accent::escape_invisible(&w.surface))
                    .collect();
                println!(
                    "  {:<24} {:<10} accent {:<2} {}{}",
                    kana.join(" "),
                    tones,
                    ap.accent,
                    words.join("/"),
                    if ap.interrogative { "  ?" } else { "" }
                );
            }
        }
    }
    Ok(())
}
