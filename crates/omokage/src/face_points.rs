//! Feature points found automatically, for `omokage face points`, `fit` and `check`: the
//! MediaPipe models (fetched into the cache on first use, loaded once per run), the check
//! that a photo shows the view it is given as, and the merge of a points file that names
//! only some points with the points found.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use omokage_data::{Cache, Progress};
use omokage_face_fit::PointsFile;
use omokage_generic_model::{GenericModel, View};
use omokage_landmarks::{
    Facing, FrontPoints, Image, LandmarkError, Models, PhotoView, Point, SidePoints, ViewKind,
    Warning,
};
use omokage_person::{PersonError, Photo};

/// A point found with less confidence than this is listed for checking by hand.
pub const CHECK_BELOW: f64 = 0.5;

/// How the command that asks for the points names the views (for messages that tell the
/// user what to give instead).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flags {
    /// `--view front` / `--view side` (`face points`, `face check`).
    View,
    /// `--front` / `--side` (`face fit`).
    Fit,
}

/// Finds points with the face models, loading them on first use.
pub struct Finder<'a> {
    cache: &'a Cache,
    progress: &'a dyn Progress,
    models: OnceLock<Models>,
}

/// The points found in one photo.
pub enum Found {
    /// A front photo's.
    Front(FrontPoints),
    /// A profile's.
    Side(SidePoints),
}

impl Found {
    /// The view of the points.
    pub fn view(&self) -> View {
        match self {
            Found::Front(_) => View::Front,
            Found::Side(_) => View::Side,
        }
    }

    /// Every point found, by name.
    pub fn points(&self) -> &BTreeMap<&'static str, Point> {
        match self {
            Found::Front(f) => &f.points,
            Found::Side(s) => &s.points,
        }
    }

    /// What the caller should know about the points.
    pub fn warnings(&self) -> &[Warning] {
        match self {
            Found::Front(f) => &f.warnings,
            Found::Side(s) => &s.warnings,
        }
    }

    /// The points file (with confidences) naming `photo`.
    pub fn to_points_json(&self, photo: &str) -> String {
        match self {
            Found::Front(f) => f.to_points_json(photo),
            Found::Side(s) => s.to_points_json(photo),
        }
    }

    /// The points as face fit reads them: exactly what [`Found::to_points_json`] writes
    /// (positions to 0.01 px, confidences to 0.001), not yet validated.
    pub fn to_points_file(&self, photo: &str) -> Result<PointsFile> {
        serde_json::from_str(&self.to_points_json(photo))
            .context("the points found do not make a points file (a bug)")
    }

    /// The points under [`CHECK_BELOW`], least confident first.
    pub fn doubtful(&self) -> Vec<(&'static str, Point)> {
        let mut low: Vec<_> = self
            .points()
            .iter()
            .filter(|(_, p)| p.confidence < CHECK_BELOW)
            .map(|(&n, &p)| (n, p))
            .collect();
        low.sort_by(|a, b| a.1.confidence.total_cmp(&b.1.confidence));
        low
    }
}

/// "a front photo" / "a profile facing right".
fn describe_view(view: PhotoView) -> &'static str {
    match view {
        PhotoView::Front => "a front photo",
        PhotoView::Side(Facing::Right) => "a profile facing right",
        PhotoView::Side(Facing::Left) => "a profile facing left",
    }
}

/// The name of a view as `--view` spells it.
pub fn view_name(view: View) -> &'static str {
    match view {
        View::Front => "front",
        View::Side => "side",
    }
}

impl<'a> Finder<'a> {
    /// A finder that fetches the models into `cache` (reporting to `progress`) when first
    /// needed.
    pub fn new(cache: &'a Cache, progress: &'a dyn Progress) -> Self {
        Finder {
            cache,
            progress,
            models: OnceLock::new(),
        }
    }

    /// The models, fetched (first use of the cache) and loaded on the first call.
    fn models(&self, say: &dyn Fn(&str)) -> Result<&Models> {
        if let Some(m) = self.models.get() {
            return Ok(m);
        }
        let t0 = Instant::now();
        let files = self
            .cache
            .face_models(self.progress)
            .context("cannot get the face models (`omokage fetch` fetches them)")?;
        let models = Models::load(&files.detector, &files.mesh, &files.segmentation).with_context(
            || {
                format!(
                    "cannot load the face models in {} (`omokage fetch --rebuild` builds them again)",
                    files.dir.display()
                )
            },
        )?;
        say(&format!(
            "loaded the face models ({:.1} s)",
            t0.elapsed().as_secs_f64()
        ));
        Ok(self.models.get_or_init(|| models))
    }

    /// The person matte of `photo` (read from `path`, which messages name): per pixel, 0
    /// the background to 255 the person.
    pub fn matte(&self, photo: &Photo, path: &Path, say: &dyn Fn(&str)) -> Result<Vec<u8>> {
        let models = self.models(say)?;
        let shown = path.display();
        let image = Image::new(photo.width, photo.height, &photo.rgb)
            .with_context(|| format!("{shown}: the decoded photo"))?;
        let t0 = Instant::now();
        let matte = models
            .matte(image)
            .with_context(|| format!("{shown}: the person matte"))?;
        let person = matte.alpha.iter().filter(|&&a| a >= 128).count() as f64;
        say(&format!(
            "told the person from the background in {shown}: {:.0} % of the photo ({:.2} s)",
            100.0 * person / matte.alpha.len().max(1) as f64,
            t0.elapsed().as_secs_f64()
        ));
        Ok(matte.alpha)
    }

    /// Finds the feature points of `photo` (read from `path`, which messages name).
    ///
    /// `wanted`: the view the user gave, or `None` to judge it from the photo (saying what
    /// was decided and why). A photo given as one view that shows the other is refused;
    /// when the view cannot be judged, the given view is trusted.
    pub fn find(
        &self,
        photo: &Photo,
        path: &Path,
        wanted: Option<View>,
        flags: Flags,
        say: &dyn Fn(&str),
    ) -> Result<Found> {
        let models = self.models(say)?;
        let shown = path.display();
        let image = Image::new(photo.width, photo.height, &photo.rgb)
            .with_context(|| format!("{shown}: the decoded photo"))?;
        say(&format!("finding the feature points of {shown} ..."));
        let t0 = Instant::now();
        let kind = wanted.map(|w| match w {
            View::Front => ViewKind::Front,
            View::Side => ViewKind::Side,
        });
        let (found, guess) = models
            .find(image, kind)
            .map_err(|e| mismatch(e, flags, path))?;
        let found = match found {
            omokage_landmarks::Found::Front(f) => Found::Front(f),
            omokage_landmarks::Found::Side(s) => Found::Side(s),
        };
        if let (None, Some(guess)) = (wanted, guess) {
            say(&format!(
                "{shown}: {} ({}); give --view to decide yourself",
                describe_view(guess.view),
                guess.reason
            ));
        }
        let view = found.view();
        say(&format!(
            "found {} {} points in {shown} ({:.1} s)",
            found.points().len(),
            view_name(view),
            t0.elapsed().as_secs_f64()
        ));
        Ok(found)
    }
}

/// The error with the photo named; a photo of the other view is explained in the words of
/// the command's options.
fn mismatch(e: LandmarkError, flags: Flags, path: &Path) -> anyhow::Error {
    let shown = path.display();
    match (&e, flags) {
        (LandmarkError::ProfileAsFront { reason }, Flags::Fit) => anyhow!(
            "{shown} looks like a profile, not a front photo ({reason}): give it with --side, \
             and a photo facing the camera with --front"
        ),
        (LandmarkError::FrontAsProfile { yaw_deg }, Flags::Fit) => anyhow!(
            "{shown} looks like a front photo, not a profile (the face mesh sees both eyes, \
             head turned {yaw_deg:.0} degrees): give it with --front, and a photo taken from \
             the person's side with --side"
        ),
        _ => anyhow!(e).context(format!("finding the feature points of {shown}")),
    }
}

/// Prints each warning as "warning: PHOTO: ...".
pub fn print_warnings(found: &Found, path: &Path, say: &dyn Fn(&str)) {
    for w in found.warnings() {
        say(&format!("warning: {}: {w}", path.display()));
    }
}

/// `photo` as a points file at `output` names it: relative to the output's folder (with
/// `..` where needed) when both can be resolved, else as given.
pub fn photo_name_for(photo: &Path, output: &Path) -> String {
    let as_given = || photo.to_string_lossy().into_owned();
    let dir = match output.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let (Ok(dir), Ok(photo)) = (dir.canonicalize(), photo.canonicalize()) else {
        return as_given();
    };
    let (d, p): (Vec<Component>, Vec<Component>) =
        (dir.components().collect(), photo.components().collect());
    let common = d.iter().zip(&p).take_while(|(a, b)| a == b).count();
    // only the root in common (another drive, or /): the absolute path says more
    if common <= 1 {
        return photo.to_string_lossy().into_owned();
    }
    let mut rel = PathBuf::new();
    for _ in common..d.len() {
        rel.push("..");
    }
    for c in &p[common..] {
        rel.push(c.as_os_str());
    }
    match rel.to_str() {
        Some(s) if !s.is_empty() => s.replace('\\', "/"),
        _ => as_given(),
    }
}

/// One view's points for a fit or a check: the file's (if any) and, when it lacks required
/// points, the ones found.
pub struct ViewPoints {
    /// The points, validated for the view (every required point, known names only).
    pub points: PointsFile,
    /// Whether any point was found automatically.
    pub detected: bool,
    /// The points found with little confidence and not replaced by the file's, least
    /// confident first.
    pub doubtful: Vec<(String, f64)>,
}

/// The points of one view: a points file that has every required point is used as it is
/// (no models needed); otherwise the points are found in the photo and the file's points
/// (if any) replace those of the same name. `file` was read from `file_path` and parsed;
/// this checks its view, names and image size.
#[allow(clippy::too_many_arguments)]
pub fn view_points(
    model: &GenericModel,
    finder: &Finder,
    view: View,
    photo: &Photo,
    photo_path: &Path,
    file: Option<(&PointsFile, &Path)>,
    flags: Flags,
    say: &dyn Fn(&str),
) -> Result<ViewPoints> {
    if let Some((f, p)) = file {
        f.validate_partial_for(model, view)
            .with_context(|| format!("{}", p.display()))?;
        if [photo.width, photo.height] != f.image_size {
            return Err(PersonError::PhotoSizeMismatch {
                points: p.to_path_buf(),
                photo: photo_path.to_path_buf(),
                points_size: f.image_size,
                photo_size: [photo.width, photo.height],
            }
            .into());
        }
        let missing = f.missing_for(model, view);
        if missing.is_empty() {
            return Ok(ViewPoints {
                points: f.clone(),
                detected: false,
                doubtful: Vec::new(),
            });
        }
        say(&format!(
            "{} has {} of the {} required {} points: finding the other {} in {}",
            p.display(),
            f.points.len(),
            model.required_points_in(view).count(),
            view_name(view),
            missing.len(),
            photo_path.display()
        ));
    }
    let found = finder.find(photo, photo_path, Some(view), flags, say)?;
    print_warnings(&found, photo_path, say);
    let mut merged = found.to_points_file("")?;
    if let Some((f, p)) = file {
        for (name, &at) in &f.points {
            merged.points.insert(name.clone(), at);
            match f.confidence.get(name) {
                Some(&c) => merged.confidence.insert(name.clone(), c),
                None => merged.confidence.remove(name),
            };
        }
        if !f.outline.is_empty() {
            merged.outline = f.outline.clone(); // the file's outline wins too
        }
        let names: Vec<&str> = f.points.keys().map(String::as_str).collect();
        say(&format!(
            "{}: {} point{} from {} ({}), {} found automatically",
            photo_path.display(),
            names.len(),
            if names.len() == 1 { "" } else { "s" },
            p.display(),
            names.join(", "),
            merged.points.len() - names.len()
        ));
    }
    merged
        .validate_for(model, view)
        .with_context(|| match file {
            Some((_, p)) => format!(
                "the points of {} ({} with the ones found automatically)",
                photo_path.display(),
                p.display()
            ),
            None => format!("the points found automatically in {}", photo_path.display()),
        })?;
    let doubtful = found
        .doubtful()
        .into_iter()
        .filter(|(n, _)| file.is_none_or(|(f, _)| !f.points.contains_key(*n)))
        .map(|(n, p)| (n.to_string(), p.confidence))
        .collect();
    Ok(ViewPoints {
        points: merged,
        detected: true,
        doubtful,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn photo_names_are_relative_to_the_output_folder() {
        let dir = std::env::temp_dir().join(format!("omokage-photo-name-{}", std::process::id()));
        let sub = dir.join("points");
        std::fs::create_dir_all(&sub).unwrap();
        let photo = dir.join("front.jpg");
        std::fs::write(&photo, b"x").unwrap();
        assert_eq!(photo_name_for(&photo, &dir.join("a.json")), "front.jpg");
        assert_eq!(photo_name_for(&photo, &sub.join("a.json")), "../front.jpg");
        // an output folder that does not exist: the photo as given
        let nowhere = dir.join("nope/a.json");
        assert_eq!(
            photo_name_for(&photo, &nowhere),
            photo.to_string_lossy().as_ref()
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
