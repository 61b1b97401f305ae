//! Speaking styles: named presets and style TOML files.

use std::path::Path;

use anyhow::{Context, Result, bail};
use omokage_f0model::SpeakerParams;
use omokage_f0model::style::{NonLinguisticParams, Style};

/// Names of the built-in styles.
pub const PRESETS: &[&str] = &["default"];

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
    }
}

/// Resolves `--style`: a preset name, or a path to a style TOML file.
pub fn resolve(arg: Option<&str>, voice: &str) -> Result<Style> {
    let Some(arg) = arg else {
        return Ok(default_style(voice));
    };
    if arg == "default" {
        return Ok(default_style(voice));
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
    let text = std::fs::read_to_string(path)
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
