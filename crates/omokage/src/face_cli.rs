//! `omokage face ...`: the person's head from photos (issue 3): `fit`, `render`, `export`,
//! `template`, `check`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use std::io::Write;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use omokage_generic_model::{GenericModel, View};
use omokage_person::files::OutputFile;
use omokage_person::{
    BuildOptions, Person, Photo, ViewPaths, build_person, check, glb, preview, read_points,
    template,
};

const POINTS_HELP: &str = "\
Feature points are marked by hand on each photo and stored as JSON:

  { \"photo\": \"front.jpg\", \"image_size\": [1024, 1024], \"view\": \"front\",
    \"points\": { \"eye_l_outer\": [612.0, 401.5], \"nose_tip\": [512.3, 520.0], ... } }

- image_size: the photo's [width, height] in pixels (checked against the photo).
- view: \"front\" or \"side\". A side photo is a profile; the right profile with the face
  toward the image's right is the reference, a left profile is detected and mirrored.
- points: every named point of the view and no unknown one, in pixels: x to the right,
  y downward, (0, 0) the top-left corner. In a front photo the subject's left (`_l_`
  names) is on the image's right. The side view's extra outline points (throat,
  under_chin, nape, occiput_upper, crown, upper_forehead) are optional and used when given.

`omokage face template --view front -o front.png` (and --view side) draws where each named
point belongs. Front points: eye/brow corners and tops, nose tip and wings, subnasale,
mouth corners, upper/lower lip, chin, jaw line (3 per side), cheekbones, temples, neck,
head_top. Side points: eye_r_outer, nose_tip, nose_r_wing, subnasale, mouth_r_corner,
upper/lower lip, chin, jaw_r_3, head_top, forehead, nasion, ear_top, ear_bottom, tragus,
back_of_head, neck_front, neck_back.

Photos: PNG or JPEG, at most 8192 px a side and 50 megapixels. The two photos may be taken
at different distances (the side photo's scale comes from the heights of the points marked
in both), but the head should be level in both.";

/// Arguments of `omokage face`.
#[derive(Args)]
#[command(
    about = "Build a person's head from photos, preview it, export it",
    long_about = "Build a person's head from a front photo (and optionally a side photo) with \
                  hand-marked feature points: the generic head is deformed to the points (RBF \
                  interpolation, paper eq. 2-5) and textured from the photos.",
    after_long_help = POINTS_HELP
)]
pub struct FaceArgs {
    #[command(subcommand)]
    command: FaceCommand,
}

#[derive(Subcommand)]
enum FaceCommand {
    /// Fit the generic head to marked photos and write a person directory.
    #[command(after_long_help = POINTS_HELP)]
    Fit(FitArgs),
    /// Render front and side views, neutral and with a mouth shape, into one PNG.
    Render(RenderArgs),
    /// Export the head as glTF 2.0 binary (.glb) with the mouth shapes as morph targets.
    Export(ExportArgs),
    /// Draw a labelled diagram of where each feature point belongs.
    #[command(after_long_help = POINTS_HELP)]
    Template(TemplateArgs),
    /// Check a marked photo: draw its points next to the aligned generic head's and list the
    /// points farthest from them (misplaced or mislabelled points head the list).
    #[command(after_long_help = POINTS_HELP)]
    Check(CheckArgs),
}

#[derive(Args)]
struct FitArgs {
    /// Front photo (PNG or JPEG).
    #[arg(long, value_name = "PHOTO")]
    front: PathBuf,
    /// Feature points of the front photo (JSON, see `omokage face fit --help`).
    #[arg(long, value_name = "JSON")]
    front_points: PathBuf,
    /// Side photo (a profile), optional.
    #[arg(long, value_name = "PHOTO", requires = "side_points")]
    side: Option<PathBuf>,
    /// Feature points of the side photo.
    #[arg(long, value_name = "JSON", requires = "side")]
    side_points: Option<PathBuf>,
    /// Interpolation constant K of f(r) = exp(-K r), as K x head height [default: 6, so a
    /// point's influence falls to 1/e at a sixth of the head's height].
    #[arg(long, value_name = "K")]
    k: Option<f64>,
    /// The person's name [default: the output directory's name].
    #[arg(long)]
    name: Option<String>,
    /// Side of the square texture in pixels.
    #[arg(long, default_value_t = omokage_person::DEFAULT_TEXTURE_SIZE)]
    texture_size: u32,
    /// Output person directory (person.toml, mesh.bin, texture.png); replaced atomically.
    #[arg(short, long, value_name = "DIR")]
    output: PathBuf,
}

#[derive(Args)]
struct RenderArgs {
    /// Person directory made by `omokage face fit`.
    person: PathBuf,
    /// Output PNG.
    #[arg(short, long, value_name = "PNG")]
    output: PathBuf,
    /// Side of each of the four views in pixels.
    #[arg(long, default_value_t = 512)]
    size: u32,
    /// Mouth shape of the bottom row (rest, a, i, u, e, o, m, N, w, y, f, blink).
    #[arg(long, default_value = "a")]
    shape: String,
}

#[derive(Args)]
struct ExportArgs {
    /// Person directory made by `omokage face fit`.
    person: PathBuf,
    /// Output .glb file.
    #[arg(short, long, value_name = "GLB")]
    output: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
enum ViewArg {
    Front,
    Side,
}

#[derive(Args)]
struct TemplateArgs {
    /// Which photo the diagram is for.
    #[arg(long, value_enum)]
    view: ViewArg,
    /// Output PNG.
    #[arg(short, long, value_name = "PNG")]
    output: PathBuf,
    /// Height of the head in the diagram, pixels (200 to 4096).
    #[arg(long, default_value_t = 800)]
    size: u32,
}

#[derive(Args)]
struct CheckArgs {
    /// The photo (PNG or JPEG).
    photo: PathBuf,
    /// Its feature points (JSON; the view is read from the file).
    #[arg(long, value_name = "JSON")]
    points: PathBuf,
    /// Output PNG: the photo with the marked and the aligned generic points.
    #[arg(short, long, value_name = "PNG")]
    output: PathBuf,
    /// How many of the farthest points to list.
    #[arg(long, default_value_t = 5)]
    top: usize,
}

/// Runs `omokage face`.
pub fn run(args: FaceArgs, quiet: bool) -> Result<()> {
    let say = |m: &str| {
        if !quiet {
            eprintln!("{m}");
        }
    };
    match args.command {
        FaceCommand::Fit(a) => fit(a, &say),
        FaceCommand::Render(a) => render(a, &say),
        FaceCommand::Export(a) => export(a, &say),
        FaceCommand::Template(a) => template_cmd(a, &say),
        FaceCommand::Check(a) => check_cmd(a, &say),
    }
}

/// Starts a PNG output before any long work (refusing a folder, a missing folder, an
/// output that is one of the inputs) and returns it; [`write_png_to`] finishes it.
fn start_output(path: &Path, inputs: &[&Path]) -> Result<OutputFile> {
    omokage_person::files::check_distinct(inputs, &[path])?;
    Ok(OutputFile::create(path)?)
}

/// Encodes RGBA8 pixels as PNG into `out` and commits it (atomically; nothing is left
/// behind on failure).
fn write_png_to(mut out: OutputFile, w: u32, h: u32, rgba: &[u8]) -> Result<()> {
    let png = omokage_render::encode_png(w, h, rgba)
        .with_context(|| format!("could not encode {}", out.path().display()))?;
    out.write_all(&png)
        .with_context(|| format!("could not write {}", out.path().display()))?;
    let shown = out.path().to_path_buf();
    out.commit()
        .with_context(|| format!("could not write {}", shown.display()))?;
    Ok(())
}

fn load_model() -> Result<GenericModel> {
    GenericModel::load().context("loading the embedded generic head")
}

fn fit(a: FitArgs, say: &dyn Fn(&str)) -> Result<()> {
    let t0 = Instant::now();
    if let Some(p) = a.output.parent()
        && !p.as_os_str().is_empty()
        && !p.is_dir()
    {
        bail!(
            "{}: the folder {} does not exist",
            a.output.display(),
            p.display()
        );
    }
    let model = load_model()?;
    let name = a.name.clone().unwrap_or_else(|| {
        a.output
            .file_name()
            .map_or("person".into(), |n| n.to_string_lossy().into_owned())
    });
    let options = BuildOptions {
        name,
        k_times_head_height: a.k,
        affine: true,
        texture_size: a.texture_size,
    };
    let front = ViewPaths {
        photo: a.front.clone(),
        points: a.front_points.clone(),
    };
    let side = a
        .side
        .as_ref()
        .zip(a.side_points.as_ref())
        .map(|(p, j)| ViewPaths {
            photo: p.clone(),
            points: j.clone(),
        });
    let person = build_person(&model, &front, side.as_ref(), &options, &mut |m| say(m))
        .context("could not build the person's head")?;
    person.save(&a.output).with_context(|| {
        format!(
            "could not write the person directory {}",
            a.output.display()
        )
    })?;
    let f = &person.info.front;
    say(&format!(
        "wrote {} (front alignment residual {:.1} px{}; {:.0} % of the skin from the photos; {:.2} s)",
        a.output.display(),
        f.rms_residual_px,
        person.info.side.as_ref().map_or(String::new(), |s| format!(
            ", side {:.1} px",
            s.rms_residual_px
        )),
        100.0 * person.info.fit.photo_coverage,
        t0.elapsed().as_secs_f64()
    ));
    Ok(())
}

/// The files of a person directory (inputs that an output may not overwrite).
fn person_files(dir: &Path) -> Vec<PathBuf> {
    [
        omokage_person::dir::INFO_FILE,
        omokage_person::dir::MESH_FILE,
        omokage_person::dir::TEXTURE_FILE,
    ]
    .iter()
    .map(|f| dir.join(f))
    .collect()
}

/// Borrows a list of paths.
fn refs(paths: &[PathBuf]) -> Vec<&Path> {
    paths.iter().map(PathBuf::as_path).collect()
}

fn load_person(dir: &Path) -> Result<Person> {
    Person::load(dir)
        .with_context(|| format!("could not load the person directory {}", dir.display()))
}

fn render(a: RenderArgs, say: &dyn Fn(&str)) -> Result<()> {
    if !(16..=4096).contains(&a.size) {
        bail!("--size {} is not in 16..=4096", a.size);
    }
    let out = start_output(&a.output, &refs(&person_files(&a.person)))?;
    let person = load_person(&a.person)?;
    say(&format!(
        "rendering {} ({} px views)",
        a.person.display(),
        a.size
    ));
    let (w, h, rgba) = preview::render_preview(&person, a.size, &a.shape)?;
    write_png_to(out, w, h, &rgba)?;
    say(&format!("wrote {} ({w} x {h})", a.output.display()));
    Ok(())
}

fn export(a: ExportArgs, say: &dyn Fn(&str)) -> Result<()> {
    omokage_person::files::check_distinct(&refs(&person_files(&a.person)), &[a.output.as_path()])?;
    let person = load_person(&a.person)?;
    glb::export_glb(&person, &a.output)
        .with_context(|| format!("could not export {}", a.output.display()))?;
    say(&format!(
        "wrote {} ({} vertices, {} triangles, {} morph targets)",
        a.output.display(),
        person.mesh.positions.len(),
        person.mesh.triangles.len(),
        person.mesh.shapes.len()
    ));
    Ok(())
}

fn template_cmd(a: TemplateArgs, say: &dyn Fn(&str)) -> Result<()> {
    let out = start_output(&a.output, &[])?;
    let model = load_model()?;
    let view = match a.view {
        ViewArg::Front => View::Front,
        ViewArg::Side => View::Side,
    };
    let (w, h, rgba, labels) = template::draw_template(&model, view, a.size)?;
    write_png_to(out, w, h, &rgba)?;
    say(&format!(
        "wrote {} ({} points, {w} x {h})",
        a.output.display(),
        labels.len()
    ));
    Ok(())
}

fn check_cmd(a: CheckArgs, say: &dyn Fn(&str)) -> Result<()> {
    let out = start_output(&a.output, &[a.photo.as_path(), a.points.as_path()])?;
    let model = load_model()?;
    let points = read_points(&a.points)?;
    let photo =
        Photo::read(&a.photo).with_context(|| format!("cannot use {}", a.photo.display()))?;
    let fit = omokage_face_fit::align_view(&model, &points, points.view)
        .with_context(|| format!("the points of {}", a.points.display()))?;
    let (w, h, rgba, misfits) = check::draw_check(&model, &photo, &points, &fit)
        .with_context(|| format!("{} with {}", a.photo.display(), a.points.display()))?;
    write_png_to(out, w, h, &rgba)?;
    say(&format!(
        "wrote {} ({:?} view, {} points, alignment residual {:.1} px RMS)",
        a.output.display(),
        points.view,
        misfits.len(),
        fit.rms_residual_px
    ));
    println!("farthest from the aligned generic head (pixels):");
    for m in misfits.iter().take(a.top) {
        println!("{:<16} {:>7.1}", m.name, m.distance_px);
    }
    Ok(())
}
