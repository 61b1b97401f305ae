//! The video options shared by `omokage say` and `omokage lipsync`, and the rendering loop
//! with its progress line.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use omokage::SpeechPlan;
use omokage::output::check_writable;
use omokage::talking::{self, AudioChoice, Head, VideoOptions, VideoOutput};
use omokage_render::{Background, Texture};

/// Talking-head video options.
#[derive(Args)]
pub struct VideoArgs {
    /// Also (or only) write the talking head's frames as PNG files into DIR.
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// The person whose head speaks (a directory from `omokage face fit`) [default: the
    /// generic head].
    #[arg(long, value_name = "DIR")]
    pub person: Option<PathBuf>,
    /// Video size in pixels: one number for a square (`640`), or WIDTHxHEIGHT (`1920x1080`,
    /// `1080x1920` for vertical video); each side even, 16 to 2048. With `--framing bust`
    /// head and shoulders fill the height; with `head` the head fills the height, or in a
    /// vertical frame the width, above the middle.
    #[arg(long, value_name = "N|WxH", default_value = "640")]
    pub size: String,
    /// How much of the person the video shows: `head` (head and neck, filling the frame) or
    /// `bust` (head, neck and shoulders in plain clothing: the photo's colour below the chin
    /// when the photo shows clothing there).
    #[arg(long, value_name = "head|bust", default_value = "bust")]
    pub framing: String,
    /// Turn the camera round the head, degrees (-60 to 60; positive: from the subject's
    /// left, as a three-quarter view at 30-40). The eyes still look into the camera.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub turn: f32,
    /// Video frames per second (1 to 60).
    #[arg(long, default_value_t = 25)]
    pub fps: u32,
    /// Audio codec of an MP4: aac or opus.
    #[arg(long, default_value = "aac")]
    pub audio: String,
    /// Extra lead of the mouth over the sound, milliseconds (-100 to 200; the blending of
    /// mouth shapes already leads by about 30 ms, so the default takes 15 ms back).
    #[arg(long, value_name = "MS", default_value_t = talking::DEFAULT_LEAD_MS, allow_negative_numbers = true)]
    pub lead_ms: f64,
    /// Video background: a colour (#RRGGBB), an image file (PNG or JPEG, stretched to the
    /// frame) or `transparent` (for an animated PNG, PNG frames or a GIF, to lay the head
    /// over other footage).
    #[arg(
        long,
        value_name = "#RRGGBB|IMAGE|transparent",
        default_value = "#CED0D6"
    )]
    pub background: String,
    /// Also write the mouth-shape display plan: JSON (per-frame weights, ARKit names, head
    /// pose) or, for a .tsv file, Rhubarb-style mouth cues.
    #[arg(long, value_name = "FILE")]
    pub display_plan: Option<PathBuf>,
}

/// A checked video job: outputs, the head and the settings, ready before any synthesis.
pub struct VideoJob {
    /// Video outputs (MP4 / GIF / PNG folder).
    pub outputs: Vec<VideoOutput>,
    head: Head,
    options: VideoOptions,
    display_plan: Option<PathBuf>,
    /// Where baked occlusion is kept between runs ([`VideoJob::keep_occlusion_in`]).
    occlusion_cache: Option<PathBuf>,
}

/// Sorts `-o` into a WAV path (when `allow_wav`) or a video output, adds `--frames`, and
/// checks every video setting and output path, loading the head (not yet baked:
/// [`VideoJob::bake`]). `Ok((wav, None))` when no video is asked for.
pub fn plan_outputs(
    output: Option<&Path>,
    args: &VideoArgs,
    allow_wav: bool,
) -> Result<(Option<PathBuf>, Option<VideoJob>)> {
    let mut outputs = Vec::new();
    let mut wav = None;
    if let Some(path) = output {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("wav") if allow_wav => wav = Some(path.to_path_buf()),
            Some("mp4") => outputs.push(VideoOutput::Mp4 {
                path: path.to_path_buf(),
                audio: match args.audio.as_str() {
                    "aac" => AudioChoice::Aac,
                    "opus" => AudioChoice::Opus,
                    a => bail!("unknown audio codec {a:?}: use aac or opus"),
                },
            }),
            Some("gif") => outputs.push(VideoOutput::Gif(path.to_path_buf())),
            Some("png") => outputs.push(VideoOutput::Apng(path.to_path_buf())),
            _ => bail!(
                "cannot write {}: the output must be {}",
                path.display(),
                if allow_wav {
                    "a .wav, .mp4, .gif or .png (animated) file"
                } else {
                    "a .mp4, .gif or .png (animated) file"
                }
            ),
        }
        check_writable(path)?;
    }
    if let Some(dir) = &args.frames {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "frames".into());
        check_writable(&dir.with_file_name(format!("{name}.probe")))
            .with_context(|| format!("cannot write frames into {}", dir.display()))?;
        outputs.push(VideoOutput::Frames(dir.clone()));
    }
    if let Some(path) = &args.display_plan {
        check_writable(path)?;
    }
    if outputs.is_empty() && args.display_plan.is_none() {
        return Ok((wav, None));
    }
    let size: talking::FrameSize = args.size.parse()?;
    talking::validate(size, args.fps)?;
    if !(-100.0..=200.0).contains(&args.lead_ms) {
        bail!("invalid --lead-ms {}: must be -100 to 200", args.lead_ms);
    }
    let background = if args.background.eq_ignore_ascii_case("transparent") {
        if outputs.iter().any(|o| matches!(o, VideoOutput::Mp4 { .. })) {
            bail!(
                "--background transparent: an MP4 (H.264) has no transparency; write an \
                 animated PNG (-o out.png), PNG frames (--frames DIR) or a GIF"
            );
        }
        Background::Color([0, 0, 0, 0])
    } else if args.background.starts_with('#') {
        Background::Color(talking::parse_colour(&args.background)?)
    } else {
        let path = Path::new(&args.background);
        let photo = omokage_person::photo::Photo::read(path)
            .with_context(|| format!("cannot use background image {}", path.display()))?;
        let rgba = photo
            .rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        Background::Image(Texture::new(photo.width, photo.height, rgba)?)
    };
    if !(args.turn.is_finite() && (-60.0..=60.0).contains(&args.turn)) {
        bail!(
            "--turn {}: the camera's turn must be -60 to 60 degrees",
            args.turn
        );
    }
    let framing: talking::Framing = args
        .framing
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--framing: {e}"))?;
    let head = match &args.person {
        Some(dir) => Head::load_unbaked(dir, framing)?,
        None => Head::generic_unbaked(framing)?,
    };
    let options = VideoOptions {
        size,
        fps: args.fps,
        background,
        plan: omokage_display_plan::PlanConfig {
            anticipation_s: args.lead_ms / 1000.0,
            ..Default::default()
        },
        view_yaw: args.turn.to_radians(),
    };
    Ok((
        wav,
        Some(VideoJob {
            outputs,
            head,
            options,
            display_plan: args.display_plan.clone(),
            occlusion_cache: None,
        }),
    ))
}

impl VideoJob {
    /// Bakes the head's ambient occlusion, or reads it back from the folder given to
    /// [`VideoJob::keep_occlusion_in`] (the one slow step of loading it, left out of
    /// [`plan_outputs`] so that it can run while the speech is synthesized). [`render`]
    /// bakes first if this was not called.
    pub fn bake(&mut self) -> Result<()> {
        match &self.occlusion_cache {
            Some(dir) => self.head.bake_occlusion_in(dir).map(|_| ()),
            None => self.head.bake_occlusion(),
        }
        .context("cannot bake the head's ambient occlusion")
    }

    /// Keeps the head's baked occlusion in the folder `dir` and reads it back next time
    /// ([`Head::bake_occlusion_in`]).
    pub fn keep_occlusion_in(&mut self, dir: PathBuf) {
        self.occlusion_cache = Some(dir);
    }
}

/// Renders every output of `job` from the speech plan `speech` with `sound` as its audio;
/// returns a summary for the final message. A soundtrack still coming is waited for first
/// when there is more than one output.
pub fn render(
    speech: &SpeechPlan,
    sound: talking::Soundtrack,
    job: &mut VideoJob,
    quiet: bool,
) -> Result<String> {
    job.bake()?;
    let held: Vec<f32>;
    let mut sound = match sound {
        talking::Soundtrack::Coming(rx) if job.outputs.len() > 1 => {
            held = rx.recv().map_err(|_| talking::TalkError::NoSound)?;
            talking::Soundtrack::Ready(&held)
        }
        other => other,
    };
    if let Some(path) = &job.display_plan {
        let plan = talking::display_plan(speech, &job.options.plan)?;
        let tsv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("tsv"));
        let text = if tsv {
            plan.to_rhubarb_tsv()
        } else {
            plan.to_json(job.options.fps as f64)?
        };
        omokage::output::write_atomic(path, |w| Ok(w.write_all(text.as_bytes())?))?;
    }
    let mut summary = String::new();
    for output in &job.outputs {
        let mut line = omokage::progress::ProgressLine::new("rendering: frame", quiet);
        let mut last = 0;
        let this = match &sound {
            talking::Soundtrack::Ready(samples) => talking::Soundtrack::Ready(samples),
            talking::Soundtrack::Coming(_) => {
                std::mem::replace(&mut sound, talking::Soundtrack::Ready(&[]))
            }
        };
        let stats = talking::render_plan(
            speech,
            this,
            &job.head,
            &job.options,
            output,
            &mut |done, total| {
                if done == total || done - last >= 5 {
                    last = done;
                    line.update(done as u64, total as u64, "");
                }
            },
        )?;
        line.finish();
        summary = format!(
            ", {} frames at {} fps, render {:.1} ms/frame, encode {:.1} ms/frame",
            stats.frames,
            job.options.fps,
            1000.0 * stats.render_s / stats.frames as f64,
            1000.0 * stats.encode_s / stats.frames as f64
        );
    }
    Ok(summary)
}
