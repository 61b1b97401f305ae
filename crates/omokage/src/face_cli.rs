//! `omokage face ...`: the person's head from photos (issue 3): `points` (found
//! automatically, issue 10), `fit`, `render`, `export`, `template`, `check`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use std::io::Write;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use omokage_data::{Cache, Progress};
use omokage_face_fit::PointsFile;
use omokage_generic_model::{GenericModel, View};
use omokage_person::files::OutputFile;
use omokage_person::{
    BuildOptions, MarkedPhoto, Person, Photo, build_person_from, check, glb, preview, read_points,
    template,
};

use crate::face_points::{
    CHECK_BELOW, Finder, Flags, ViewPoints, photo_name_for, print_warnings, view_name, view_points,
};

const POINTS_HELP: &str = "\
Feature points are found automatically in each photo (MediaPipe's face detector, face mesh
and selfie segmentation; fetched into the cache on first use), or marked by hand, or both.
They are stored as JSON:

  { \"photo\": \"front.jpg\", \"image_size\": [1024, 1024], \"view\": \"front\",
    \"points\": { \"eye_l_outer\": [612.0, 401.5], \"nose_tip\": [512.3, 520.0], ... },
    \"confidence\": { \"eye_l_outer\": 0.93, \"nose_tip\": 0.91, ... } }

- image_size: the photo's [width, height] in pixels (checked against the photo).
- view: \"front\" or \"side\". A side photo is a profile; the right profile with the face
  toward the image's right is the reference, a left profile is detected and mirrored.
- points: named points of the view (no unknown one), in pixels: x to the right, y
  downward, (0, 0) the top-left corner. In a front photo the subject's left (`_l_` names)
  is on the image's right. The side view's extra outline points (throat, under_chin, nape,
  occiput_upper, crown, upper_forehead) are optional and used when given.
- confidence (optional): how much each point can be trusted, 0 to 1, as `omokage face
  points` writes it. The fit lets a point under 0.7 pull the head only in part (none
  under 0.2; `face fit --ignore-confidence` treats all as sure); `omokage face check`
  colours the points by it.

`omokage face fit` uses a file with every required point as it is (no models needed). A
file with only some points corrects the automatic ones: the points are found in the photo
and the file's replace those of the same name. Without a file, all are found. So: run
`omokage face points PHOTO -o points.json`, look at `omokage face check PHOTO --points
points.json -o check.png`, move the points that are off (keep only those if you like), and
give the file to `omokage face fit`.

`omokage face template --view front -o front.png` (and --view side) draws where each named
point belongs. Front points: eye/brow corners and tops, nose tip and wings, subnasale,
mouth corners, upper/lower lip, chin, jaw line (3 per side), cheekbones, temples, neck,
head_top. Side points: eye_r_outer, nose_tip, nose_r_wing, subnasale, mouth_r_corner,
upper/lower lip, chin, jaw_r_3, head_top, forehead, nasion, ear_top, ear_bottom, tragus,
back_of_head, neck_front, neck_back.

Photos: PNG or JPEG, at most 8192 px a side and 50 megapixels. The two photos may be taken
at different distances (the side photo's scale comes from the heights of the points marked
in both), but the head should be level in both. For points found automatically the face
should be at least 80 px wide.";

/// What `face check` and `face points` say about the colours of the check overlay.
const CONFIDENCE_COLOURS: &str = "green: confidence 0.7 and up, yellow: 0.4 to 0.7, red: under 0.4";

/// Arguments of `omokage face`.
#[derive(Args)]
#[command(
    about = "Build a person's head from photos, preview it, export it",
    long_about = "Build a person's head from a front photo (and optionally a side photo): the \
                  feature points are found automatically (or marked by hand, or corrected by \
                  hand), the generic head is deformed to the points (RBF interpolation, paper \
                  eq. 2-5) and textured from the photos.",
    after_long_help = POINTS_HELP
)]
pub struct FaceArgs {
    #[command(subcommand)]
    command: FaceCommand,
}

#[derive(Subcommand)]
enum FaceCommand {
    /// Find the feature points of a photo automatically and write them as a points file
    /// (with a confidence per point).
    #[command(after_long_help = POINTS_HELP)]
    Points(PointsArgs),
    /// Fit the generic head to the photos' feature points (found automatically unless a
    /// points file gives them) and write a person directory.
    #[command(after_long_help = POINTS_HELP)]
    Fit(FitArgs),
    /// Render front and side views, neutral and with a mouth shape, into one PNG.
    Render(RenderArgs),
    /// Export the head as glTF 2.0 binary (.glb) with the mouth shapes as morph targets.
    Export(ExportArgs),
    /// Draw a labelled diagram of where each feature point belongs.
    #[command(after_long_help = POINTS_HELP)]
    Template(TemplateArgs),
    /// Check a photo's feature points: draw them next to the aligned generic head's and list
    /// the points farthest from them (misplaced or mislabelled points head the list). Points
    /// with confidences (found automatically) are coloured by them: green 0.7 and up,
    /// yellow 0.4 to 0.7, red under 0.4.
    #[command(after_long_help = POINTS_HELP)]
    Check(CheckArgs),
}

#[derive(Args)]
struct PointsArgs {
    /// The photo (PNG or JPEG).
    photo: PathBuf,
    /// What the photo shows [default: judged from the photo]; a photo that shows the other
    /// view is refused.
    #[arg(long, value_enum)]
    view: Option<ViewArg>,
    /// Output points file (JSON; the format of `omokage face fit --help`, with confidences).
    #[arg(short, long, value_name = "JSON")]
    output: PathBuf,
}

#[derive(Args)]
pub(crate) struct FitArgs {
    /// Front photo (PNG or JPEG).
    #[arg(long, value_name = "PHOTO")]
    pub(crate) front: PathBuf,
    /// Feature points of the front photo (JSON, see `omokage face fit --help`) [default:
    /// found automatically]. If the file lacks some points, those are found automatically.
    #[arg(long, value_name = "JSON")]
    pub(crate) front_points: Option<PathBuf>,
    /// Side photo (a profile), optional.
    #[arg(long, value_name = "PHOTO")]
    pub(crate) side: Option<PathBuf>,
    /// Feature points of the side photo [default: found automatically]; as --front-points.
    #[arg(long, value_name = "JSON", requires = "side")]
    pub(crate) side_points: Option<PathBuf>,
    /// Also write the front points used (found and given, merged) to this file, to check
    /// with `omokage face check` and correct by hand.
    #[arg(long, value_name = "JSON")]
    pub(crate) save_front_points: Option<PathBuf>,
    /// Also write the side points used to this file.
    #[arg(long, value_name = "JSON", requires = "side")]
    pub(crate) save_side_points: Option<PathBuf>,
    /// Interpolation constant K of f(r) = exp(-K r), as K x head height [default: 6, so a
    /// point's influence falls to 1/e at a sixth of the head's height].
    #[arg(long, value_name = "K")]
    pub(crate) k: Option<f64>,
    /// The person's name [default: the output directory's name].
    #[arg(long)]
    pub(crate) name: Option<String>,
    /// Side of the square texture in pixels.
    #[arg(long, default_value_t = omokage_person::DEFAULT_TEXTURE_SIZE)]
    pub(crate) texture_size: u32,
    /// Treat every point as certain. By default a point found with little confidence (the
    /// `confidence` of a points file, under 0.7) pulls the head toward itself only in part,
    /// and not at all under 0.2: the generic head's shape fills in where the finder was
    /// unsure. Points without a confidence (marked by hand) always count fully.
    #[arg(long)]
    pub(crate) ignore_confidence: bool,
    /// How the photos are taken to show the head: `perspective` solves each photo's camera
    /// (distance, focal length, the head's turn in it) from the points, as a phone at arm's
    /// length sees a face; `orthographic` is the paper's set-up (an upright head seen from
    /// afar: a scale and a shift per photo).
    #[arg(long, value_enum, default_value = "perspective")]
    pub(crate) projection: ProjectionArg,
    /// How the head meets the points: `smooth` (radial basis functions with a smoothing
    /// term) follows each point as far as its neighbours agree, so a point placed a little
    /// off dents the head less, and moves the head's profile onto a side photo's outline
    /// (and the face's edge onto a front file's `outline`, when it has one); `rbf` is the
    /// paper's interpolation alone, exactly through every point.
    #[arg(long, value_enum, default_value = "smooth")]
    pub(crate) method: MethodArg,
    /// Do not fit the generic head's shape space first. By default (with `--method smooth`)
    /// the head is first moved within a space of plausible head shapes (made from MakeHuman's
    /// CC0 targets: adult gender, age, muscle, weight and ancestry, and the head's parts:
    /// head shape, forehead, brows, eyes, nose, cheeks, mouth, chin, ears, neck) as far as
    /// the points ask, so the region between the points follows them too; the radial basis
    /// functions then carry what remains.
    #[arg(long)]
    pub(crate) no_shape_space: bool,
    /// Project the whole photos into the texture. By default each photo's person is told
    /// from its background first (the face models' selfie segmentation, fetched like the
    /// points' models), so where the fitted head misses the outline the background does not
    /// paint its edge: the other photo or the matched generic skin does.
    #[arg(long)]
    pub(crate) no_matte: bool,
    /// Output person directory (person.toml, mesh.bin, texture.png); replaced atomically.
    #[arg(short, long, value_name = "DIR")]
    pub(crate) output: PathBuf,
}

/// `face fit --projection`.
#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum ProjectionArg {
    /// A camera per photo, solved from the points.
    Perspective,
    /// A scale and a shift per photo (the paper's).
    Orthographic,
}

/// `face fit --method`.
#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum MethodArg {
    /// Radial basis functions with a smoothing term.
    Smooth,
    /// The paper's exact radial basis interpolation.
    Rbf,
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
    /// `bust`: the head and, as a second primitive with its own material, the shoulders in
    /// plain clothing (as the videos show them); `head`: the head alone.
    #[arg(long, value_name = "head|bust", default_value = "bust")]
    framing: String,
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
    /// Its feature points (JSON; the view is read from the file) [default: found
    /// automatically]. If the file lacks some points, those are found automatically.
    #[arg(long, value_name = "JSON")]
    points: Option<PathBuf>,
    /// What the photo shows, when there is no --points file [default: judged from the
    /// photo].
    #[arg(long, value_enum, conflicts_with = "points")]
    view: Option<ViewArg>,
    /// Output PNG: the photo with its points (coloured by confidence if the points have
    /// confidences: green 0.7 and up, yellow 0.4 to 0.7, red under 0.4) and the aligned
    /// generic points (blue).
    #[arg(short, long, value_name = "PNG")]
    output: PathBuf,
    /// How many of the farthest points to list.
    #[arg(long, default_value_t = 5)]
    top: usize,
}

/// Runs `omokage face`; the face models are fetched into `cache` (reporting to
/// `progress`) only if points are to be found.
pub fn run(args: FaceArgs, cache: &Cache, progress: &dyn Progress, quiet: bool) -> Result<()> {
    let say = |m: &str| {
        if !quiet {
            eprintln!("{m}");
        }
    };
    let finder = Finder::new(cache, progress);
    match args.command {
        FaceCommand::Points(a) => points_cmd(a, &finder, &say),
        FaceCommand::Fit(a) => fit(a, &finder, &say),
        FaceCommand::Render(a) => render(a, &say),
        FaceCommand::Export(a) => export(a, &say),
        FaceCommand::Template(a) => template_cmd(a, &say),
        FaceCommand::Check(a) => check_cmd(a, &finder, &say),
    }
}

impl ViewArg {
    fn view(self) -> View {
        match self {
            ViewArg::Front => View::Front,
            ViewArg::Side => View::Side,
        }
    }
}

/// Reads a photo, naming it in errors.
fn read_photo(path: &Path) -> Result<Photo> {
    Photo::read(path).with_context(|| format!("cannot use {}", path.display()))
}

/// Prints (to standard output) the points found with a confidence under [`CHECK_BELOW`].
fn print_doubtful(doubtful: &[(String, f64)]) {
    if doubtful.is_empty() {
        return;
    }
    println!("to check by hand (confidence under {CHECK_BELOW}):");
    for (name, c) in doubtful {
        println!("{name:<16} {c:>5.2}");
    }
}

fn points_cmd(a: PointsArgs, finder: &Finder, say: &dyn Fn(&str)) -> Result<()> {
    let t0 = Instant::now();
    let mut out = start_output(&a.output, &[a.photo.as_path()])?;
    let model = load_model()?;
    let photo = read_photo(&a.photo)?;
    let found = finder.find(
        &photo,
        &a.photo,
        a.view.map(ViewArg::view),
        Flags::View,
        say,
    )?;
    let view = found.view();
    print_warnings(&found, &a.photo, say);
    let json = found.to_points_json(&photo_name_for(&a.photo, &a.output));
    // The file should be one face fit takes as it is; if not (two points found on one
    // pixel), it is still written, to be corrected by hand.
    if let Err(e) = PointsFile::from_json(&json).and_then(|p| p.validate_for(&model, view)) {
        say(&format!(
            "warning: {}: the points found do not make a valid points file yet ({e}): correct them by hand",
            a.photo.display()
        ));
    }
    out.write_all(json.as_bytes())
        .and_then(|()| out.write_all(b"\n"))
        .with_context(|| format!("could not write {}", a.output.display()))?;
    let shown = a.output.display().to_string();
    out.commit()
        .with_context(|| format!("could not write {shown}"))?;
    let doubtful: Vec<(String, f64)> = found
        .doubtful()
        .into_iter()
        .map(|(n, p)| (n.to_string(), p.confidence))
        .collect();
    print_doubtful(&doubtful);
    say(&format!(
        "wrote {shown} ({} view, {} points, {} to check; {:.2} s)",
        view_name(view),
        found.points().len(),
        doubtful.len(),
        t0.elapsed().as_secs_f64()
    ));
    say(&format!(
        "check them on the photo: omokage face check {} --points {shown} -o check.png ({CONFIDENCE_COLOURS})",
        a.photo.display()
    ));
    Ok(())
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

pub(crate) fn fit(a: FitArgs, finder: &Finder, say: &dyn Fn(&str)) -> Result<()> {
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
        use_confidence: !a.ignore_confidence,
        projection: match a.projection {
            ProjectionArg::Perspective => omokage_face_fit::Projection::Perspective,
            ProjectionArg::Orthographic => omokage_face_fit::Projection::Orthographic,
        },
        method: match a.method {
            MethodArg::Smooth => omokage_face_fit::Method::Smooth,
            MethodArg::Rbf => omokage_face_fit::Method::Rbf,
        },
        shape_space: !a.no_shape_space,
    };
    let inputs: Vec<&Path> = [
        Some(a.front.as_path()),
        a.front_points.as_deref(),
        a.side.as_deref(),
        a.side_points.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    let saves: Vec<&Path> = [
        a.save_front_points.as_deref(),
        a.save_side_points.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect();
    let person_out = person_files(&a.output);
    let outputs: Vec<&Path> = refs(&person_out)
        .into_iter()
        .chain(saves.iter().copied())
        .collect();
    omokage_person::files::check_distinct(&inputs, &outputs)?;
    // The person directory is replaced as a whole: a file saved into it would be lost.
    if let Ok(dir) = a.output.canonicalize() {
        for save in &saves {
            let folder = match save.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            if folder.canonicalize().is_ok_and(|f| f == dir) {
                bail!(
                    "{}: write the points outside the person directory {}, which is replaced as a whole",
                    save.display(),
                    a.output.display()
                );
            }
        }
    }
    let save_front = a
        .save_front_points
        .as_deref()
        .map(OutputFile::create)
        .transpose()?;
    let save_side = a
        .save_side_points
        .as_deref()
        .map(OutputFile::create)
        .transpose()?;

    // Every points file is read before any photo, so a broken one fails at once.
    let read = |p: &Option<PathBuf>| -> Result<Option<PointsFile>> {
        Ok(p.as_deref().map(read_points).transpose()?)
    };
    let (front_file, side_file) = (read(&a.front_points)?, read(&a.side_points)?);
    let front_in = FitView::prepare(
        &model,
        finder,
        View::Front,
        &a.front,
        front_file.as_ref().zip(a.front_points.as_deref()),
        a.save_front_points.as_deref(),
        say,
    )?;
    let side_in = match &a.side {
        Some(photo) => Some(FitView::prepare(
            &model,
            finder,
            View::Side,
            photo,
            side_file.as_ref().zip(a.side_points.as_deref()),
            a.save_side_points.as_deref(),
            say,
        )?),
        None => None,
    };
    let (front_in, side_in) = if a.no_matte {
        (front_in, side_in)
    } else {
        (
            front_in.with_matte(finder, say)?,
            side_in.map(|v| v.with_matte(finder, say)).transpose()?,
        )
    };
    let front_marked = front_in.marked();
    let side_marked = side_in.as_ref().map(FitView::marked);
    let person = build_person_from(
        &model,
        &front_marked,
        side_marked.as_ref(),
        &options,
        &mut |m| say(m),
    )
    .context("could not build the person's head")?;
    person.save(&a.output).with_context(|| {
        format!(
            "could not write the person directory {}",
            a.output.display()
        )
    })?;
    for (out, v) in [(save_front, Some(&front_in)), (save_side, side_in.as_ref())] {
        if let (Some(out), Some(v)) = (out, v) {
            save_points(out, v, say)?;
        }
    }
    let views = [
        (Some(&front_in), a.save_front_points.as_deref(), "front"),
        (side_in.as_ref(), a.save_side_points.as_deref(), "side"),
    ];
    for (v, saved, view) in views {
        let Some(v) = v.filter(|v| !v.points.doubtful.is_empty()) else {
            continue;
        };
        let list: Vec<String> = v
            .points
            .doubtful
            .iter()
            .map(|(n, c)| format!("{n} {c:.2}"))
            .collect();
        say(&format!(
            "{}: found with confidence under {CHECK_BELOW}: {}",
            v.photo_path.display(),
            list.join(", ")
        ));
        say(&match saved {
            Some(p) => format!(
                "  check them: omokage face check {} --points {} -o check.png; correct the file and fit again with --{view}-points",
                v.photo_path.display(),
                p.display()
            ),
            None => format!(
                "  to check and correct them, write them with --save-{view}-points FILE (then omokage face check)"
            ),
        });
    }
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

/// One view's photo and the points a fit uses.
struct FitView {
    photo: Photo,
    photo_path: PathBuf,
    points: ViewPoints,
    /// What `person.toml` records as the points' file.
    points_path: PathBuf,
}

impl FitView {
    /// Reads the photo and settles its points: the file's if complete, else found (and
    /// corrected by the file's, if any).
    fn prepare(
        model: &GenericModel,
        finder: &Finder,
        view: View,
        photo_path: &Path,
        file: Option<(&PointsFile, &Path)>,
        save: Option<&Path>,
        say: &dyn Fn(&str),
    ) -> Result<FitView> {
        say(&format!("reading {}", photo_path.display()));
        let photo = read_photo(photo_path)?;
        let points = view_points(
            model,
            finder,
            view,
            &photo,
            photo_path,
            file,
            Flags::Fit,
            say,
        )?;
        let points_path = match (save, file) {
            (Some(p), _) => p.to_path_buf(),
            (None, Some((_, p))) => p.to_path_buf(),
            (None, None) => PathBuf::from("automatic"),
        };
        Ok(FitView {
            photo,
            photo_path: photo_path.to_path_buf(),
            points,
            points_path,
        })
    }

    /// The photo with its person matte, if one can be made (a warning, not an error, when
    /// not: the texture then relies on the fitted outline alone).
    fn with_matte(mut self, finder: &Finder, say: &dyn Fn(&str)) -> Result<FitView> {
        match finder.matte(&self.photo, &self.photo_path, say) {
            Ok(m) => {
                self.photo = self
                    .photo
                    .with_matte(m)
                    .with_context(|| format!("{}: the person matte", self.photo_path.display()))?;
            }
            Err(e) => say(&format!(
                "warning: {e:#}: no matte, the texture's edges rely on the fitted outline alone"
            )),
        }
        Ok(self)
    }

    /// The view as the person builder takes it.
    fn marked(&self) -> MarkedPhoto<'_> {
        MarkedPhoto {
            photo: &self.photo,
            points: &self.points.points,
            photo_path: self.photo_path.clone(),
            points_path: self.points_path.clone(),
        }
    }
}

/// Writes the points a fit used (the photo named relative to the file) and commits it.
fn save_points(mut out: OutputFile, v: &FitView, say: &dyn Fn(&str)) -> Result<()> {
    let mut file = v.points.points.clone();
    file.photo = photo_name_for(&v.photo_path, out.path());
    let shown = out.path().display().to_string();
    out.write_all(file.to_json().as_bytes())
        .and_then(|()| out.write_all(b"\n"))
        .with_context(|| format!("could not write {shown}"))?;
    out.commit()
        .with_context(|| format!("could not write {shown}"))?;
    say(&format!(
        "wrote {shown} ({} points{})",
        file.points.len(),
        if v.points.detected {
            ", found automatically where not given"
        } else {
            ""
        }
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
    let framing: omokage::talking::Framing = a
        .framing
        .parse()
        .map_err(|e: String| anyhow::anyhow!("--framing: {e}"))?;
    let person = load_person(&a.person)?;
    let model = load_model()?;
    let mut mesh = person.mesh.clone();
    let mut texture = person.texture.clone();
    // The photo's painted teeth off the lips, as in the videos.
    let region = omokage::lips::lip_region(&model, texture.width(), texture.height());
    omokage::lips::clean_painted_teeth(&mut texture, &region)?;
    let bust = match framing {
        omokage::talking::Framing::Head => None,
        omokage::talking::Framing::Bust => Some(
            omokage::bust::attach_bust(&mut mesh, &texture, &model, person.info.chest_colour)
                .with_context(|| format!("cannot dress {}", a.person.display()))?,
        ),
    };
    let (bust_tris, head_tris): (Vec<_>, Vec<_>) = mesh
        .triangles
        .iter()
        .zip(&mesh.materials)
        .partition(|(_, m)| **m == omokage::bust::BUST_MATERIAL);
    let head_tris: Vec<[u32; 3]> = head_tris.into_iter().map(|(t, _)| *t).collect();
    let bust_tris: Vec<[u32; 3]> = bust_tris.into_iter().map(|(t, _)| *t).collect();
    // the bust's triangles are told apart by their part; as a mesh they are skin
    for m in mesh.materials.iter_mut() {
        if *m == omokage::bust::BUST_MATERIAL {
            *m = omokage_generic_model::Material::Skin.index();
        }
    }
    let mut parts = vec![glb::GlbPart {
        name: "head",
        texture: &texture,
        triangles: &head_tris,
    }];
    if let Some(b) = &bust {
        parts.push(glb::GlbPart {
            name: "bust",
            texture: &b.texture,
            triangles: &bust_tris,
        });
    }
    let bytes = glb::head_glb_bytes_parts(&person.info.name, &mesh, &parts)
        .with_context(|| format!("could not export {}", a.output.display()))?;
    omokage_person::files::write_bytes(&a.output, &bytes)
        .with_context(|| format!("could not write {}", a.output.display()))?;
    say(&format!(
        "wrote {} ({} vertices, {} triangles{}, {} morph targets)",
        a.output.display(),
        mesh.positions.len(),
        mesh.triangles.len(),
        if bust.is_some() { " with the bust" } else { "" },
        mesh.shapes.len()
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

fn check_cmd(a: CheckArgs, finder: &Finder, say: &dyn Fn(&str)) -> Result<()> {
    let inputs: Vec<&Path> = std::iter::once(a.photo.as_path())
        .chain(a.points.as_deref())
        .collect();
    let out = start_output(&a.output, &inputs)?;
    let model = load_model()?;
    let file = a.points.as_deref().map(read_points).transpose()?;
    let photo = read_photo(&a.photo)?;
    let (points, source) = match (&file, &a.points) {
        (Some(f), Some(p)) if [photo.width, photo.height] != f.image_size => bail!(
            "{} with {}: the points are for a {} x {} image, the photo is {} x {}",
            a.photo.display(),
            p.display(),
            f.image_size[0],
            f.image_size[1],
            photo.width,
            photo.height
        ),
        (Some(f), Some(p)) => (
            view_points(
                &model,
                finder,
                f.view,
                &photo,
                &a.photo,
                Some((f, p)),
                Flags::View,
                say,
            )?
            .points,
            p.display().to_string(),
        ),
        _ => {
            let found = finder.find(
                &photo,
                &a.photo,
                a.view.map(ViewArg::view),
                Flags::View,
                say,
            )?;
            print_warnings(&found, &a.photo, say);
            let points = found.to_points_file(&a.photo.to_string_lossy())?;
            points.validate_for(&model, found.view()).with_context(|| {
                format!("the points found automatically in {}", a.photo.display())
            })?;
            (points, "the points found automatically".to_string())
        }
    };
    let fit = omokage_face_fit::align_view(&model, &points, points.view)
        .with_context(|| format!("the points of {source}"))?;
    let (w, h, rgba, misfits) = check::draw_check(&model, &photo, &points, &fit)
        .with_context(|| format!("{} with {source}", a.photo.display()))?;
    write_png_to(out, w, h, &rgba)?;
    say(&format!(
        "wrote {} ({} view, {} points, alignment residual {:.1} px RMS)",
        a.output.display(),
        view_name(points.view),
        misfits.len(),
        fit.rms_residual_px
    ));
    println!("farthest from the aligned generic head (pixels):");
    for m in misfits.iter().take(a.top) {
        println!("{:<16} {:>7.1}", m.name, m.distance_px);
    }
    if !points.confidence.is_empty() {
        let mut by_confidence: Vec<_> = misfits
            .iter()
            .filter_map(|m| Some((m.name.as_str(), m.confidence?)))
            .collect();
        by_confidence.sort_by(|x, y| x.1.total_cmp(&y.1));
        println!("least confident (points coloured by confidence: {CONFIDENCE_COLOURS}):");
        for (name, c) in by_confidence.iter().take(a.top) {
            println!("{name:<16} {c:>7.2}");
        }
    }
    Ok(())
}
