//! Speaking styles: named presets and style TOML files.

use std::path::Path;

use anyhow::{Context, Result, bail};
use omokage_f0model::SpeakerParams;
use omokage_f0model::style::{NonLinguisticParams, Style};

/// Names of the built-in styles.
pub const PRESETS: &[&str] = &["default", "tokyo", "osaka"];

/// The default style for a voice: its base F0 matches the mean F0 the voice itself produces
/// (measured with the `style_vs_voice` example: Mei about 340 Hz, nitech about 115 Hz); the
/// force sizes and the non-linguistic rules were chosen by a small grid search against the
/// voice's own contours on eight sentences (mean absolute deviation about 15 % for Mei,
/// 13 % for nitech; the landscape is flat around the chosen values).
pub fn default_style(voice: &str) -> Style {
    let speaker = match voice {
        "nitech" => SpeakerParams {
            base_f0_hz: 112.0,
            rise_force: 0.25,
            fall_force: 0.20,
            ..SpeakerParams::default()
        },
        _ => SpeakerParams {
            base_f0_hz: 330.0,
            rise_force: 0.25,
            fall_force: 0.20,
            ..SpeakerParams::default()
        },
    };
    Style {
        name: "default".into(),
        description: "Neutral Tokyo reading style, set for the voice's own pitch range.".into(),
        speaker,
        nonlinguistic: NonLinguisticParams::default(),
        phrases: Default::default(),
    }
}

/// The Tokyo preset: the default style (the dictionary's accents are Tokyo's), named so.
pub fn tokyo_style(voice: &str) -> Style {
    Style {
        name: "tokyo".into(),
        description: "Tokyo (standard) reading style: initial lowering, one downstep per accent \
                      phrase, gentle declination; statements fall, questions rise."
            .into(),
        ..default_style(voice)
    }
}

/// The Osaka (Kansai) preset. What it changes, relative to Tokyo, and why:
///
/// - a higher and longer-lasting phrase start with a stronger reset at each accent phrase, so
///   phrase-initial moras are realised high ("high-start" tone class, where Tokyo has its
///   initial lowering); the rise force is kept, the start comes from the non-linguistic
///   input;
/// - stronger and faster falls (fall force 0.30 vs 0.20, fall rate 32 vs 25 /s): Kansai speech
///   has more, and steeper, falling patterns;
/// - a wider range overall and less final lowering in statements (Kansai sentence ends often
///   stay up or fall late), and a steeper question rise.
///
/// Evidence: published descriptions of Kansai intonation (high-start and low-start tone
/// classes, frequent falls), the paper's own summary of its Osaka analyses (§5, refs. 4, 7, 8,
/// whose numbers we do not have). It is set by hand, not learned from recordings: learn your
/// own with `omokage learn`.
///
/// What a Tokyo-accent dictionary limits: the words' accents (which mora falls) come from
/// Open JTalk's Tokyo dictionary, and Kansai tone classes are a property of each word that
/// the dictionary does not record. So low-start words, Kansai-specific accent positions
/// and dialect vocabulary are not reproduced; the preset changes only how the Tokyo accents
/// are realised (the non-linguistic input and the force sizes), which is exactly the part
/// the paper's method lets a style change.
pub fn osaka_style(voice: &str) -> Style {
    let base = default_style(voice);
    Style {
        name: "osaka".into(),
        description: "Osaka (Kansai)-like realisation of Tokyo accents: high phrase starts, \
                      more and steeper falls, wider range, late sentence-final falls. Set by \
                      hand; see the source for evidence and limits."
            .into(),
        speaker: SpeakerParams {
            rise_force: 0.27,
            fall_force: 0.30,
            fall_rate: 32.0,
            ..base.speaker
        },
        nonlinguistic: NonLinguisticParams {
            phrase_start: 0.20,
            declination_per_s: 0.10,
            later_phrase_step: 0.02,
            accent_phrase_reset: 0.12,
            final_lowering: 0.04,
            question_rise: 0.65,
            question_rise_s: 0.07,
        },
        phrases: Default::default(),
    }
}

/// Resolves `--style`: a preset name, or a path to a style TOML file.
pub fn resolve(arg: Option<&str>, voice: &str) -> Result<Style> {
    let Some(arg) = arg else {
        return Ok(default_style(voice));
    };
    match arg {
        "default" => return Ok(default_style(voice)),
        "tokyo" => return Ok(tokyo_style(voice)),
        "osaka" => return Ok(osaka_style(voice)),
        _ => {}
    }
    let path = Path::new(arg);
    if path.exists() || arg.ends_with(".toml") {
        return load(path);
    }
    bail!(
        "unknown style {arg:?}: give a style TOML file or one of: {}",
        PRESETS.join(", ")
    )
}

/// Reads and validates a style TOML file.
pub fn load(path: &Path) -> Result<Style> {
    let text = omokage_files::input::read_text(path, omokage_files::Limit::SETTINGS)
        .with_context(|| format!("cannot read style file {}", path.display()))?;
    let style: Style =
        toml::from_str(&text).with_context(|| format!("invalid style file {}", path.display()))?;
    style
        .validate()
        .with_context(|| format!("invalid style file {}", path.display()))?;
    Ok(style)
}

/// A style as TOML text.
pub fn to_toml(style: &Style) -> Result<String> {
    Ok(toml::to_string_pretty(style)?)
}
