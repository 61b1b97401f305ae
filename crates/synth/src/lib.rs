//! HTS speech synthesis with jbonsai, split in the paper's plan-then-speak order.
//!
//! 1. [`Voice::plan`] takes a sentence's full-context labels and fixes every phoneme's
//!    duration (HTS duration model), the voiced/unvoiced decision per frame (HTS MSD) and the
//!    spectral parameters. No audio exists yet: the face side can build its display plan now.
//! 2. [`Voice::speak`] vocodes the plan with *our* log-F0 on the voiced frames.
//!
//! Frames are the voice's frame period (5 ms = 240 samples at 48 kHz for the shipped voices).

use std::path::Path;

use jbonsai::duration::DurationEstimator;
use jbonsai::mlpg_adjust::MlpgAdjust;
use jbonsai::model::Models;
use jbonsai::speech::SpeechGenerator;
use jbonsai::vocoder::Vocoder;

/// jbonsai's marker for an unvoiced log-F0 frame.
const UNVOICED_LF0: f64 = -1e10;

/// Errors of synthesis.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The voice file could not be read or parsed.
    #[error("cannot load the HTS voice {path}: {message}")]
    Voice {
        /// The voice file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A voice option could not be understood.
    #[error("the HTS voice has an invalid option {0}")]
    VoiceOption(String),
    /// No labels were given.
    #[error("nothing to synthesize: no labels")]
    NoLabels,
    /// Speed out of range.
    #[error("speed {0} is out of range (0.25 to 4)")]
    Speed(f64),
    /// Phoneme durations given for alignment do not fit the labels.
    #[error("{got} phoneme durations given for {expected} phonemes")]
    DurationCount {
        /// Phonemes in the plan.
        expected: usize,
        /// Durations given.
        got: usize,
    },
    /// The F0 contour does not match the plan.
    #[error("the F0 contour has {got} frames but the plan has {expected}")]
    F0Length {
        /// Frames in the plan.
        expected: usize,
        /// Frames in the contour.
        got: usize,
    },
    /// An F0 value on a voiced frame is not a usable frequency (natural log of Hz outside
    /// 1 to 12, i.e. 2.7 Hz to 163 kHz, or not finite).
    #[error(
        "the F0 contour has an unusable value at frame {frame}: {value} log-Hz ({hz} Hz), \
         a voiced frame needs 1 to 12 log-Hz (2.7 Hz to 163 kHz)",
        hz = .value.exp()
    )]
    F0Value {
        /// The frame.
        frame: usize,
        /// The value (natural log of Hz).
        value: f64,
    },
}

/// The largest `.htsvoice` file [`Voice::load`] reads, in bytes (published voices are 1 to
/// 20 MB).
pub const MAX_VOICE_BYTES: u64 = 256 << 20;

/// Why [`from_bytes`] failed.
enum LoadError {
    Parse(String),
    Option(String),
}

/// Reads a voice file: a regular file (not a FIFO or device) of at most [`MAX_VOICE_BYTES`].
fn read_bounded(path: &Path) -> Result<Vec<u8>, String> {
    use std::io::Read;
    // Checked before opening: opening a FIFO would wait for a writer.
    if !std::fs::metadata(path)
        .map_err(|e| e.to_string())?
        .is_file()
    {
        return Err("not a regular file".into());
    }
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let meta = file.metadata().map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("not a regular file".into());
    }
    if meta.len() > MAX_VOICE_BYTES {
        return Err(format!(
            "{} bytes is too large for an HTS voice (at most {MAX_VOICE_BYTES})",
            meta.len()
        ));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(MAX_VOICE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > MAX_VOICE_BYTES {
        return Err(format!("larger than {MAX_VOICE_BYTES} bytes"));
    }
    Ok(bytes)
}

/// The value of `KEY:value` in a header section.
fn header_value<'a>(section: &'a str, key: &str) -> Option<&'a str> {
    section.lines().find_map(|l| {
        l.strip_prefix(key)
            .and_then(|r| r.strip_prefix(':'))
            .map(str::trim)
    })
}

/// Checks the layout of an `.htsvoice` file before it is parsed: what jbonsai's parser
/// would index without checking.
fn check_structure(bytes: &[u8]) -> Result<(), String> {
    const DATA: &[u8] = b"\n[DATA]\n";
    if !bytes.starts_with(b"[GLOBAL]\n") {
        return Err("not an HTS voice: it does not start with [GLOBAL]".into());
    }
    let data_at = bytes
        .windows(DATA.len())
        .position(|w| w == DATA)
        .ok_or("the file has no [DATA] section (truncated?)")?;
    let data_len = bytes.len() - (data_at + DATA.len());
    // the header up to and with the newline before [DATA] (an empty last section still ends
    // in its tag's newline)
    let head = std::str::from_utf8(&bytes[..=data_at])
        .map_err(|_| "the header sections are not UTF-8 text".to_string())?;
    let section = |name: &str| -> Result<&str, String> {
        let tag = format!("[{name}]\n");
        let start = head
            .find(&tag)
            .ok_or_else(|| format!("the file has no [{name}] section"))?;
        let body = &head[start + tag.len()..];
        Ok(body.find("\n[").map_or(body, |end| &body[..end]))
    };
    let global = section("GLOBAL")?;
    let position = section("POSITION")?;
    section("STREAM")?;
    let number = |key: &str, range: std::ops::RangeInclusive<usize>| -> Result<usize, String> {
        let v = header_value(global, key).ok_or_else(|| format!("[GLOBAL] has no {key}"))?;
        v.parse::<usize>()
            .ok()
            .filter(|n| range.contains(n))
            .ok_or_else(|| {
                format!(
                    "[GLOBAL] {key}:{v} is not a number from {} to {}",
                    range.start(),
                    range.end()
                )
            })
    };
    let rate = number("SAMPLING_FREQUENCY", 8_000..=192_000)?;
    number("FRAME_PERIOD", 1..=rate / 10)?;
    number("NUM_STATES", 1..=64)?;
    number("NUM_STREAMS", 3..=16)?;
    let streams = header_value(global, "STREAM_TYPE").ok_or("[GLOBAL] has no STREAM_TYPE")?;
    if streams.split(',').count() < 3 {
        return Err(format!(
            "[GLOBAL] STREAM_TYPE:{streams} lists fewer than the 3 streams needed \
             (spectrum, log-F0, low-pass filter)"
        ));
    }
    for line in position.lines().filter(|l| !l.trim().is_empty()) {
        let Some((key, value)) = line.split_once(':') else {
            return Err(format!("[POSITION] line {line:?} has no ':'"));
        };
        for range in value.split(',') {
            let parsed = range.split_once('-').and_then(|(a, b)| {
                Some((
                    a.trim().parse::<usize>().ok()?,
                    b.trim().parse::<usize>().ok()?,
                ))
            });
            match parsed {
                Some((a, b)) if a <= b && b < data_len => {}
                Some((a, b)) => {
                    return Err(format!(
                        "[POSITION] {key} {a}-{b} lies outside the {data_len} bytes of [DATA] \
                         (the file is truncated or damaged)"
                    ));
                }
                None => return Err(format!("[POSITION] {key} has a bad range {range:?}")),
            }
        }
    }
    Ok(())
}

/// Parses a checked voice file and reads its synthesis options (may panic on malformed data
/// the checks did not catch: the caller catches that).
fn from_bytes(bytes: Vec<u8>) -> Result<Voice, LoadError> {
    let engine =
        jbonsai::Engine::load_from_bytes([bytes]).map_err(|e| LoadError::Parse(e.to_string()))?;
    let global = engine.voices.global_metadata();
    // Streams: 0 spectrum, 1 log-F0, 2 low-pass filter (all shipped voices have three).
    if global.num_streams < 3 || global.stream_type.len() < 3 {
        return Err(LoadError::Parse(
            "the voice needs spectrum, log-F0 and low-pass filter streams".into(),
        ));
    }
    let mut stage = 0;
    let mut use_log_gain = false;
    for option in &engine.voices.stream_metadata(0).option {
        match option.split_once('=') {
            Some(("GAMMA", v)) => {
                stage = v.parse().map_err(|_| LoadError::Option(option.clone()))?
            }
            Some(("LN_GAIN", v)) => use_log_gain = v == "1",
            _ => {}
        }
    }
    if engine.condition.get_sampling_frequency() == 0 || engine.condition.get_fperiod() == 0 {
        return Err(LoadError::Parse(
            "the sampling rate or frame period is zero".into(),
        ));
    }
    Ok(Voice {
        engine,
        stage,
        use_log_gain,
    })
}

/// A loaded HTS voice with its synthesis settings.
#[derive(Clone)]
pub struct Voice {
    engine: jbonsai::Engine,
    stage: usize,
    use_log_gain: bool,
}

/// The plan of one sentence: durations, voicing and spectra, before any audio.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Frames of every phoneme (one per label), in order.
    pub phoneme_frames: Vec<usize>,
    /// Voiced (true) or unvoiced, per frame, from the HTS MSD decision.
    pub voiced: Vec<bool>,
    /// HTS's own log-F0 per frame (natural log of Hz); `None` on unvoiced frames.
    pub hts_ln_f0: Vec<Option<f64>>,
    spectrum: Vec<Vec<f64>>,
    lpf: Vec<Vec<f64>>,
}

impl Plan {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.voiced.len()
    }
}

impl Voice {
    /// Loads an `.htsvoice` file (a regular file of at most [`MAX_VOICE_BYTES`] bytes).
    ///
    /// The file's structure is checked before the parser sees it: the four sections, the
    /// header values it relies on (sampling rate, frame period, states, streams) and that
    /// every byte range of `[POSITION]` lies inside `[DATA]` (a truncated file fails here,
    /// naming the range). A malformation the checks miss that makes the parser panic is
    /// caught and returned as [`SynthError::Voice`] too: loading never panics.
    pub fn load(path: &Path) -> Result<Voice, SynthError> {
        let fail = |message: String| SynthError::Voice {
            path: path.display().to_string(),
            message,
        };
        let bytes = read_bounded(path).map_err(fail)?;
        check_structure(&bytes).map_err(fail)?;
        let loaded = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| from_bytes(bytes)));
        match loaded {
            Ok(result) => result.map_err(|e| match e {
                LoadError::Parse(m) => fail(m),
                LoadError::Option(o) => SynthError::VoiceOption(o),
            }),
            Err(panic) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "no message".into());
                Err(fail(format!(
                    "the file is malformed: the HTS voice parser failed ({what})"
                )))
            }
        }
    }

    /// Output sample rate in Hz.
    pub fn sample_rate_hz(&self) -> u32 {
        self.engine.condition.get_sampling_frequency() as u32
    }

    /// Frame period in samples.
    pub fn frame_samples(&self) -> usize {
        self.engine.condition.get_fperiod()
    }

    /// Frame period in seconds.
    pub fn frame_s(&self) -> f64 {
        self.frame_samples() as f64 / self.sample_rate_hz() as f64
    }

    /// Plans a sentence at a speaking rate (`speed` 1.0 = the voice's own; 2.0 = twice as
    /// fast), with phoneme durations from the HTS duration model.
    pub fn plan(&self, labels: &[jlabel::Label], speed: f64) -> Result<Plan, SynthError> {
        if !(0.25..=4.0).contains(&speed) {
            return Err(SynthError::Speed(speed));
        }
        self.plan_with(labels, |est| est.create(speed))
    }

    /// Plans a sentence whose phoneme durations (frames, one per label) are given, e.g. from
    /// the alignment of a recording. States share each phoneme's frames as HTS would.
    pub fn plan_aligned(
        &self,
        labels: &[jlabel::Label],
        phoneme_frames: &[usize],
    ) -> Result<Plan, SynthError> {
        if phoneme_frames.len() != labels.len() {
            return Err(SynthError::DurationCount {
                expected: labels.len(),
                got: phoneme_frames.len(),
            });
        }
        let mut end = 0usize;
        let times: Vec<(f64, f64)> = phoneme_frames
            .iter()
            .map(|&n| {
                let start = end;
                end += n.max(1);
                (start as f64, end as f64)
            })
            .collect();
        self.plan_with(labels, |est| est.create_with_alignment(&times))
    }

    fn plan_with(
        &self,
        labels: &[jlabel::Label],
        durations: impl FnOnce(&DurationEstimator) -> Vec<usize>,
    ) -> Result<Plan, SynthError> {
        if labels.is_empty() {
            return Err(SynthError::NoLabels);
        }
        let cond = &self.engine.condition;
        let voices = &self.engine.voices;
        let models = Models::new(labels, voices, cond.get_interporation_weight());
        let nstate = models.nstate();
        let estimator = DurationEstimator::new(models.duration(), nstate);
        let state_frames = durations(&estimator);
        let phoneme_frames: Vec<usize> = state_frames
            .chunks(nstate)
            .map(|c| c.iter().sum())
            .collect();
        let stream = |i: usize| {
            MlpgAdjust::new(
                cond.get_gv_weight(i),
                cond.get_msd_threshold(i),
                models.model_stream(i),
            )
            .create(&state_frames)
        };
        let spectrum = stream(0);
        let lf0 = stream(1);
        let lpf = stream(2);
        let hts_ln_f0: Vec<Option<f64>> = lf0
            .iter()
            .map(|v| v.first().copied().filter(|&x| x > UNVOICED_LF0 / 2.0))
            .collect();
        Ok(Plan {
            phoneme_frames,
            voiced: hts_ln_f0.iter().map(Option::is_some).collect(),
            hts_ln_f0,
            spectrum,
            lpf,
        })
    }

    /// Vocodes a plan with the given log-F0 (natural log of Hz, one value per frame; values on
    /// unvoiced frames are ignored). Returns samples scaled to [-1, 1] at
    /// [`Voice::sample_rate_hz`].
    pub fn speak(&self, plan: &Plan, ln_f0: &[f64]) -> Result<Vec<f32>, SynthError> {
        if ln_f0.len() != plan.frames() {
            return Err(SynthError::F0Length {
                expected: plan.frames(),
                got: ln_f0.len(),
            });
        }
        let lf0: Vec<Vec<f64>> = plan
            .voiced
            .iter()
            .zip(ln_f0)
            .enumerate()
            .map(|(frame, (&voiced, &v))| {
                if !voiced {
                    Ok(vec![UNVOICED_LF0])
                } else if v.is_finite() && (1.0..12.0).contains(&v) {
                    Ok(vec![v])
                } else {
                    Err(SynthError::F0Value { frame, value: v })
                }
            })
            .collect::<Result<_, _>>()?;
        Ok(self.vocode(plan, lf0))
    }

    /// Vocodes a plan with HTS's own F0 (the voice as trained), for comparison.
    pub fn speak_hts_f0(&self, plan: &Plan) -> Vec<f32> {
        let lf0 = plan
            .hts_ln_f0
            .iter()
            .map(|v| vec![v.unwrap_or(UNVOICED_LF0)])
            .collect();
        self.vocode(plan, lf0)
    }

    fn vocode(&self, plan: &Plan, lf0: Vec<Vec<f64>>) -> Vec<f32> {
        let cond = &self.engine.condition;
        let voices = &self.engine.voices;
        let vocoder = Vocoder::new(
            voices.stream_metadata(0).vector_length,
            voices.stream_metadata(2).vector_length,
            self.stage,
            self.use_log_gain,
            cond.get_sampling_frequency(),
            cond.get_alpha(),
            cond.get_beta(),
            1.0,
            cond.get_fperiod(),
        );
        let generator = SpeechGenerator::new(
            cond.get_fperiod(),
            vocoder,
            plan.spectrum.clone(),
            lf0,
            plan.lpf.clone(),
        );
        generator
            .generate_all()
            .into_iter()
            .map(|x| (x / 32768.0).clamp(-1.0, 1.0) as f32)
            .collect()
    }
}
