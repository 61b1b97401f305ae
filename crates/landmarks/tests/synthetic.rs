//! Ground truth for the automatic points (issue 10): synthetic people (MakeHuman targets,
//! `crates/face-fit/tests/fixtures/people.bin`, all 20) photographed as a phone takes them
//! (`omokage_person::synthetic::photograph_shot`: perspective at 0.6-1.5 m, the head turned
//! up to 5 degrees, room / outdoor / wall backgrounds, varied skin and light, noise, JPEG),
//! one front and one side shot per person (side right and left alternating), each person
//! from its own seed, the long side scaled to 1024 px.
//!
//! 1. Pixel errors of every found point against the exact projection of its vertex, per
//!    group of points, as fractions of the inter-ocular distance (outer eye corners): in a
//!    front photo their true distance in pixels; in a profile the person's 3D distance
//!    in pixels at the depth of the eye corner seen (focal length / distance), which is
//!    the scale of the face's side within a few per cent. Only points the truth marks
//!    `visible` are compared: a hidden vertex (the far cheek's outline vertex in a slightly
//!    turned front photo, the outline vertices just behind a profile's outline) is not
//!    where anyone, person or detector, can mark it; the photographed outline is what both
//!    see. The hidden ones are counted in the table, and so are the optional profile
//!    points the side finder leaves out ("absent"); a required point left out fails.
//! 2. What the automatic points keep of the fit's improvement: each person's head fitted
//!    from the exact points and from the automatic points, both compared with the true head
//!    (mean vertex distance after the best scale + translation), against the generic head.
//!    Asserted on the same shots taken from ten times as far with a ten times longer lens
//!    (the same framing, nearly orthographic) and the head upright, where the exact points'
//!    gain is largest and least a matter of how well the fit's camera solve went; the
//!    random shots' table and mean are printed beside it (since the fit solves each photo's
//!    camera, the exact points gain there too, for the same 10 people).
//!
//! `OMOKAGE_SYNTHETIC_OVERLAYS=<folder>` writes each photo's head with its true (green;
//! blue: hidden) and found (red) points there.
//!
//! The people are bald by default: the generic texture's hair is painted on the skull, so
//! the photo's outline is the skull's. `OMOKAGE_SYNTHETIC_HAIR=1` gives four of every five
//! people 6-24 mm of hair over the scalp ([`hair_of`], `CameraShot::hair_m`), as people
//! have. The bars are not met with it yet (the side photo's points lose most: the mouth's
//! p90 0.064 -> 0.120 and the jaw's 0.135 -> 0.188 inter-ocular distances, found-point
//! fits 2.10 -> 2.18 mm), so it is a measurement, not the default.

mod common;

use std::collections::BTreeMap;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use common::models;
use omokage_face_fit::{FitOptions, PointsFile, fit};
use omokage_generic_model::{GenericModel, mean_distance_after_similarity};
use omokage_landmarks::{
    FRONT_POINT_NAMES, Facing, FrontPoints, Image, LandmarkError, Point, SIDE_OUTLINE_POINT_NAMES,
    SIDE_POINT_NAMES, SidePoints, Warning,
};
use omokage_person::Texture;
use omokage_person::photo::Photo;
use omokage_person::synthetic::{CameraShot, ShotPoint, ShotView, photograph_shot};

/// `writeln!` into a `String` (the tests print their tables whole, so two tests running
/// at once do not interleave them).
macro_rules! say {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        writeln!($out, $($arg)*).unwrap();
    }};
}

/// Long side of every shot, pixels.
const LONG_SIDE_PX: u32 = 1024;
/// Seed of the first person's shots (person `i` uses `FIRST_SEED + i`).
const FIRST_SEED: u64 = 1000;

/// A synthetic person: name and per-vertex positions, metres (the generic topology).
type Person = omokage_generic_model::Variant;

/// The people of `people.bin` (layout in `crates/face-fit/tests/fixtures/people.md`).
fn people(model: &GenericModel) -> Vec<Person> {
    model
        .read_variants(include_bytes!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../face-fit/tests/fixtures/people.bin"
        )))
        .expect("people.bin does not match the asset")
}

fn generic_texture(model: &GenericModel) -> Texture {
    omokage_person::generic_texture(model).unwrap()
}

/// `shot` with its long side `LONG_SIDE_PX` and the same aspect ratio (so the same framing).
fn sized(shot: CameraShot) -> CameraShot {
    let k = LONG_SIDE_PX as f32 / shot.width.max(shot.height) as f32;
    let (w, h) = (shot.width as f32 * k, shot.height as f32 * k);
    shot.with_size(w.round() as u32, h.round() as u32)
}

/// One photo's truth and what the detector found in it.
struct Shot<T> {
    /// The exact points file.
    file: PointsFile,
    /// The truth about every point of the view.
    points: Vec<ShotPoint>,
    /// The shot (view, camera, pose).
    shot: CameraShot,
    /// Focal length, pixels.
    focal_px: f64,
    found: Result<T, LandmarkError>,
    /// Seconds: rendering, detection.
    seconds: [f64; 2],
}

impl<T> Shot<T> {
    fn point(&self, name: &str) -> &ShotPoint {
        self.points.iter().find(|p| p.name == name).unwrap()
    }
}

/// One person's shots: the random ones, and the same from far away with the head upright
/// (for the fit).
struct Session {
    person: Person,
    seed: u64,
    front: Shot<FrontPoints>,
    side: Shot<SidePoints>,
    far_front: Shot<FrontPoints>,
    far_side: Shot<SidePoints>,
}

/// `shot` from `FAR` times the distance with a `FAR` times longer lens (the same framing,
/// nearly orthographic) and the head upright: face fit's own assumptions (weak
/// perspective, a head facing the camera), so what a fit loses from these photos is the
/// points' fault.
fn far(mut shot: CameraShot) -> CameraShot {
    shot.distance_m *= FAR;
    shot.focal_35mm *= FAR;
    shot.yaw_deg = 0.0;
    shot.pitch_deg = 0.0;
    shot.roll_deg = 0.0;
    shot
}

/// Person `i`'s hair over the scalp, metres: none for every fifth person (shaven, or hair
/// pressed flat), else 6 to 24 mm, the same in all their photos. The detector assumes 1 cm
/// (`HAIR_M` in the landmarks crate); people have more or less.
/// Only with `OMOKAGE_SYNTHETIC_HAIR=1` (see the module's documentation).
fn hair_of(i: usize) -> f32 {
    let with_hair = std::env::var("OMOKAGE_SYNTHETIC_HAIR").is_ok_and(|v| v == "1");
    if !with_hair || i.is_multiple_of(5) {
        0.0
    } else {
        0.006 + 0.018 * ((i * 7919) % 97) as f32 / 96.0
    }
}

/// Distance and focal length factor of [`far`].
const FAR: f32 = 10.0;

/// Photographs `shot` of `person`, runs `detect` on it and keeps the truth and the result
/// (the photo itself only in an overlay, when asked for).
fn take<T>(
    model: &GenericModel,
    texture: &Texture,
    person: &Person,
    shot: CameraShot,
    label: &str,
    detect: impl Fn(Image<'_>) -> Result<T, LandmarkError>,
    points_of: impl Fn(&T) -> BTreeMap<&'static str, [f64; 2]>,
) -> Shot<T> {
    let t = Instant::now();
    let (photo, file, truth) = photograph_shot(model, &person.positions, texture, &shot)
        .unwrap_or_else(|e| panic!("{} {label}: {e}", person.name));
    let render = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let found = detect(Image::new(photo.width, photo.height, &photo.rgb).unwrap());
    let seconds = [render, t.elapsed().as_secs_f64()];
    if let Some(dir) = std::env::var_os("OMOKAGE_SYNTHETIC_OVERLAYS") {
        let dir = std::path::PathBuf::from(dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = found.as_ref().map(&points_of).unwrap_or_default();
        overlay(
            &photo,
            &truth.points,
            &f,
            &dir.join(format!("{}_{label}.png", person.name)),
        );
    }
    Shot {
        file,
        points: truth.points,
        focal_px: truth.focal_px,
        shot,
        found,
        seconds,
    }
}

fn front_points(f: &FrontPoints) -> BTreeMap<&'static str, [f64; 2]> {
    f.points.iter().map(|(&n, p)| (n, [p.x, p.y])).collect()
}

fn side_points(f: &SidePoints) -> BTreeMap<&'static str, [f64; 2]> {
    f.points.iter().map(|(&n, p)| (n, [p.x, p.y])).collect()
}

fn session(model: &GenericModel, texture: &Texture, i: usize, person: Person) -> Session {
    let m = models().expect("the face models");
    let seed = FIRST_SEED + i as u64;
    let side_view = if i.is_multiple_of(2) {
        ShotView::SideRight
    } else {
        ShotView::SideLeft
    };
    let hair_m = hair_of(i);
    let front_shot = CameraShot {
        hair_m,
        ..sized(CameraShot::random(seed, ShotView::Front))
    };
    let side_shot = CameraShot {
        hair_m,
        ..sized(CameraShot::random(seed, side_view))
    };
    let front = |img: Image<'_>| m.front(img);
    let side = |img: Image<'_>| m.side(img);
    Session {
        front: take(
            model,
            texture,
            &person,
            front_shot.clone(),
            "front",
            front,
            front_points,
        ),
        side: take(
            model,
            texture,
            &person,
            side_shot.clone(),
            "side",
            side,
            side_points,
        ),
        far_front: take(
            model,
            texture,
            &person,
            far(front_shot),
            "far_front",
            front,
            front_points,
        ),
        far_side: take(
            model,
            texture,
            &person,
            far(side_shot),
            "far_side",
            side,
            side_points,
        ),
        person,
        seed,
    }
}

/// Every person photographed and detected once per test binary (on two threads).
fn sessions() -> &'static [Session] {
    static SESSIONS: OnceLock<Vec<Session>> = OnceLock::new();
    SESSIONS.get_or_init(|| {
        let t = Instant::now();
        let model = GenericModel::load().unwrap();
        let texture = generic_texture(&model);
        let _ = models().expect("the face models");
        let people: Vec<_> = people(&model).into_iter().map(Some).collect();
        let people = std::sync::Mutex::new(people);
        let next = AtomicUsize::new(0);
        let n = people.lock().unwrap().len();
        let mut out: Vec<(usize, Session)> = std::thread::scope(|s| {
            let workers: Vec<_> = (0..2)
                .map(|_| {
                    s.spawn(|| {
                        let mut done = Vec::new();
                        loop {
                            let i = next.fetch_add(1, Ordering::SeqCst);
                            if i >= n {
                                break done;
                            }
                            let p = people.lock().unwrap()[i].take().unwrap();
                            done.push((i, session(&model, &texture, i, p)));
                        }
                    })
                })
                .collect();
            workers
                .into_iter()
                .flat_map(|w| w.join().unwrap())
                .collect()
        });
        out.sort_by_key(|(i, _)| *i);
        let sessions: Vec<Session> = out.into_iter().map(|(_, s)| s).collect();
        let sum = |f: &dyn Fn(&Session) -> [f64; 2]| {
            sessions
                .iter()
                .map(f)
                .fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]])
        };
        let [rf, df] = sum(&|s| {
            [s.front.seconds, s.far_front.seconds]
                .iter()
                .fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]])
        });
        let [rs, ds] = sum(&|s| {
            [s.side.seconds, s.far_side.seconds]
                .iter()
                .fold([0.0; 2], |a, b| [a[0] + b[0], a[1] + b[1]])
        });
        eprintln!(
            "{} people, {} photos rendered and detected in {:.1} s on 2 threads (summed over \
             the threads: rendering {rf:.1} s front + {rs:.1} s side, detection {df:.1} s \
             front + {ds:.1} s side)",
            sessions.len(),
            4 * sessions.len(),
            t.elapsed().as_secs_f64(),
        );
        sessions
    })
}

/// The photo with the true points (green), the found ones (red) and a yellow line between.
fn overlay(
    photo: &Photo,
    truth: &[ShotPoint],
    found: &BTreeMap<&str, [f64; 2]>,
    path: &std::path::Path,
) {
    let (w, h) = (photo.width, photo.height);
    let mut img = image::RgbImage::from_raw(w, h, photo.rgb.clone()).unwrap();
    let mut put = |x: f64, y: f64, c: [u8; 3]| {
        if x >= 0.0 && y >= 0.0 && (x as u32) < w && (y as u32) < h {
            img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    for p in truth {
        let [tx, ty] = p.pixel;
        if let Some(&[fx, fy]) = found.get(p.name.as_str()) {
            let n = ((fx - tx).hypot(fy - ty).ceil() as usize).max(1);
            for k in 0..=n {
                let t = k as f64 / n as f64;
                put(tx + (fx - tx) * t, ty + (fy - ty) * t, [255, 255, 0]);
            }
            for d in -4..=4 {
                let d = d as f64;
                put(fx + d, fy + d, [255, 0, 0]);
                put(fx + d, fy - d, [255, 0, 0]);
            }
        }
        let c = if p.visible {
            [0, 255, 0]
        } else {
            [0, 120, 255]
        };
        for d in -4..=4 {
            let d = d as f64;
            put(tx + d, ty, c);
            put(tx, ty + d, c);
        }
    }
    // the head, enlarged (nearest) so its long side is about 800 px
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in truth {
        x0 = x0.min(p.pixel[0]);
        y0 = y0.min(p.pixel[1]);
        x1 = x1.max(p.pixel[0]);
        y1 = y1.max(p.pixel[1]);
    }
    let m = 0.15 * (x1 - x0).max(y1 - y0);
    let (x0, y0) = ((x0 - m).max(0.0) as u32, (y0 - m).max(0.0) as u32);
    let (x1, y1) = (((x1 + m) as u32).min(w), ((y1 + m) as u32).min(h));
    let k = (800 / (x1 - x0).max(y1 - y0)).max(1);
    let crop = image::RgbImage::from_fn((x1 - x0) * k, (y1 - y0) * k, |x, y| {
        *img.get_pixel(x0 + x / k, y0 + y / k)
    });
    crop.save(path).unwrap();
}

/// The group a point belongs to.
fn group(name: &str) -> &'static str {
    match name {
        n if n.starts_with("eye_") => "eyes",
        n if n.starts_with("brow_") => "brows",
        n if n.starts_with("nose_") || n == "subnasale" || n == "nasion" => "nose",
        n if n.starts_with("mouth_") || n.ends_with("_lip") => "mouth",
        n if n == "chin" || n.starts_with("jaw_") => "jaw",
        n if n.starts_with("ear_") || n == "tragus" => "ear",
        n if n.starts_with("cheekbone_")
            || n.starts_with("temple_")
            || n.starts_with("neck_")
            || [
                "head_top",
                "forehead",
                "back_of_head",
                "throat",
                "under_chin",
                "nape",
                "occiput_upper",
                "crown",
                "upper_forehead",
            ]
            .contains(&n) =>
        {
            "outline"
        }
        n => panic!("{n}: no group"),
    }
}

const GROUPS: [&str; 7] = ["eyes", "brows", "nose", "mouth", "jaw", "outline", "ear"];

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let k = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[k]
}

/// What [`errors`] returns: per visible point its name and `[distance, dx, dy]`; the
/// hidden points' names; the names of those not found.
type ShotErrors = (Vec<(String, [f64; 3])>, Vec<String>, Vec<String>);

/// Errors of the visible points of one shot, as fractions of `iod_px`, by name: the
/// distance and the offset `[dx, dy]` (found - true; `dx` toward the face's front in a
/// profile, so `flip` for one facing left); the names of the hidden points; and of those
/// not found.
fn errors(
    truth: &[ShotPoint],
    found: &BTreeMap<&'static str, Point>,
    iod_px: f64,
    flip: bool,
) -> ShotErrors {
    let (mut seen, mut hidden, mut absent) = (Vec::new(), Vec::new(), Vec::new());
    for p in truth {
        let Some(f) = found.get(p.name.as_str()) else {
            absent.push(p.name.clone());
            continue;
        };
        if !p.visible {
            hidden.push(p.name.clone());
            continue;
        }
        let (dx, dy) = ((f.x - p.pixel[0]) / iod_px, (f.y - p.pixel[1]) / iod_px);
        let dx = if flip { -dx } else { dx };
        seen.push((p.name.clone(), [dx.hypot(dy), dx, dy]));
    }
    (seen, hidden, absent)
}

/// Largest accepted median and 90th-percentile error per view and group, inter-ocular
/// distances: what the random shots give (the comments; `found_points_are_near_the_true_ones`
/// prints it) with about a third more room.
fn bars(view: &str, group: &str) -> (f64, f64) {
    match (view, group) {
        // measured 0.013 / 0.022
        ("front", "eyes") => (0.02, 0.035),
        // 0.023 / 0.081
        ("front", "brows") => (0.035, 0.11),
        // 0.045 / 0.079
        ("front", "nose") => (0.06, 0.105),
        // 0.018 / 0.029
        ("front", "mouth") => (0.025, 0.045),
        // 0.036 / 0.092
        ("front", "jaw") => (0.05, 0.125),
        // 0.083 / 0.164
        ("front", "outline") => (0.11, 0.22),
        // 0.076 / 0.147
        ("side", "eyes") => (0.1, 0.2),
        // 0.023 / 0.044
        ("side", "nose") => (0.035, 0.065),
        // 0.019 / 0.058
        ("side", "mouth") => (0.025, 0.075),
        // 0.047 / 0.120
        ("side", "jaw") => (0.065, 0.16),
        // 0.062 / 0.234
        ("side", "outline") => (0.085, 0.31),
        // 0.113 / 0.227
        ("side", "ear") => (0.08, 0.15),
        _ => panic!("no bars for {view} {group}"),
    }
}

/// Most random shots of each view (of 20) in which no points may be found: none now, and
/// one side photo of room (the far profile of `muscular` is taken for a front view).
const MAX_MISSED: [(&str, usize); 2] = [("front", 0), ("side", 1)];

/// Per view and point name, the errors `[distance, dx, dy]` (inter-ocular distances, sorted
/// by distance) of the visible points; per view and group, the hidden points skipped; the
/// shots without points; one line per shot.
struct PixelErrors {
    by_point: BTreeMap<(&'static str, String), Vec<[f64; 3]>>,
    hidden: BTreeMap<(&'static str, &'static str), usize>,
    /// Optional points not given, per view and group.
    absent: BTreeMap<(&'static str, &'static str), usize>,
    /// Required points not given.
    missing: Vec<String>,
    failures: Vec<(&'static str, String)>,
    /// Side photos whose profile was found facing the wrong way.
    wrong_facing: Vec<String>,
    shots: Vec<String>,
}

impl PixelErrors {
    /// Adds one shot's errors (`found`: the points found, and whether the profile faces
    /// left) at the scale `iod_px`.
    fn add<T>(
        &mut self,
        person: &str,
        seed: u64,
        view: &'static str,
        shot: &Shot<T>,
        found: Result<(&BTreeMap<&'static str, Point>, bool), &LandmarkError>,
        iod_px: f64,
    ) {
        let c = &shot.shot;
        let what = format!(
            "{person:<14} {seed} {view:<5} {:>4} x {:<4} {:>4.2} m {:>3.0} mm {:>+5.1} {:>+5.1} {:>+5.1} \
             {:<7} iod {iod_px:>3.0} px",
            c.width,
            c.height,
            c.distance_m,
            c.focal_35mm,
            c.yaw_deg,
            c.pitch_deg,
            c.roll_deg,
            format!("{:?}", c.background),
        );
        match found {
            Ok((points, flip)) => {
                let (seen, h, absent) = errors(&shot.points, points, iod_px, flip);
                let mut e: Vec<f64> = seen.iter().map(|(_, e)| e[0]).collect();
                e.sort_by(f64::total_cmp);
                let worst = seen
                    .iter()
                    .max_by(|a, b| a.1[0].total_cmp(&b.1[0]))
                    .map(|(n, e)| format!("{n} {:.2}", e[0]))
                    .unwrap_or_default();
                self.shots.push(format!(
                    "{what}: median {:.3}, p90 {:.3}, worst {worst}",
                    percentile(&e, 0.5),
                    percentile(&e, 0.9)
                ));
                for (n, e) in seen {
                    self.by_point.entry((view, n)).or_default().push(e);
                }
                for n in h {
                    *self.hidden.entry((view, group(&n))).or_default() += 1;
                }
                for n in absent {
                    if SIDE_OUTLINE_POINT_NAMES.contains(&n.as_str()) {
                        *self.absent.entry((view, group(&n))).or_default() += 1;
                    } else {
                        self.missing.push(format!("{person} {view}: {n}"));
                    }
                }
            }
            Err(e) => {
                self.shots.push(format!("{what}: {e}"));
                self.failures
                    .push((view, format!("{person} {view} ({what}): {e}")));
            }
        }
    }
}

/// The errors of the random shots (`far == false`) or of the far ones.
fn pixel_errors(sessions: &[Session], far: bool) -> PixelErrors {
    let model = GenericModel::load().unwrap();
    let mut out = PixelErrors {
        by_point: BTreeMap::new(),
        hidden: BTreeMap::new(),
        absent: BTreeMap::new(),
        missing: Vec::new(),
        failures: Vec::new(),
        wrong_facing: Vec::new(),
        shots: Vec::new(),
    };
    for s in sessions {
        let (front, side) = if far {
            (&s.far_front, &s.far_side)
        } else {
            (&s.front, &s.side)
        };
        // front: the true outer eye corners' distance in this photo
        let (r, l) = (
            front.point("eye_r_outer").pixel,
            front.point("eye_l_outer").pixel,
        );
        let iod_front = (l[0] - r[0]).hypot(l[1] - r[1]);
        let found = front.found.as_ref().map(|f| (&f.points, false));
        out.add(&s.person.name, s.seed, "front", front, found, iod_front);
        // side: the person's 3D outer-eye distance in pixels at the depth of the eye corner
        // seen (the same scale as the face's side to within a few per cent)
        let vertex = |n: &str| s.person.positions[model.feature_point(n).unwrap().vertex as usize];
        let (r, l) = (vertex("eye_r_outer"), vertex("eye_l_outer"));
        let iod_m = (0..3)
            .map(|k| (l[k] as f64 - r[k] as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        let iod_side = iod_m * side.focal_px / side.point("eye_r_outer").distance_m;
        if let Ok(f) = &side.found {
            let want = match side.shot.view {
                ShotView::SideLeft => Facing::Left,
                _ => Facing::Right,
            };
            if f.facing != want {
                out.wrong_facing.push(format!(
                    "{} side (far: {far}): facing {:?}, the photo is {:?}",
                    s.person.name, f.facing, side.shot.view
                ));
            }
        }
        let found = side
            .found
            .as_ref()
            .map(|f| (&f.points, f.facing == Facing::Left));
        out.add(&s.person.name, s.seed, "side", side, found, iod_side);
    }
    for e in out.by_point.values_mut() {
        e.sort_by(|a, b| a[0].total_cmp(&b[0]));
    }
    out
}

/// Prints the per-group table (with the bars when `bars`) and returns the groups over them.
fn group_table(out: &mut String, errors: &PixelErrors, show_bars: bool) -> Vec<String> {
    say!(
        out,
        "{:<8} {:<5} {:>4} {:>7} {:>7} {:>6} {:>6} {:>9}",
        "group",
        "view",
        "n",
        "median",
        "p90",
        "hidden",
        "absent",
        if show_bars { "bars" } else { "" }
    );
    let mut over = Vec::new();
    for view in ["front", "side"] {
        for g in GROUPS {
            let mut e: Vec<f64> = errors
                .by_point
                .iter()
                .filter(|((v, n), _)| *v == view && group(n) == g)
                .flat_map(|(_, e)| e.iter().map(|e| e[0]))
                .collect();
            let h = errors.hidden.get(&(view, g)).copied().unwrap_or(0);
            let a = errors.absent.get(&(view, g)).copied().unwrap_or(0);
            if e.is_empty() {
                if h + a > 0 {
                    say!(
                        out,
                        "{g:<8} {view:<5} {:>4} {:>7} {:>7} {h:>6} {a:>6}",
                        0,
                        "-",
                        "-"
                    );
                }
                continue;
            }
            e.sort_by(f64::total_cmp);
            let (med, p90) = (percentile(&e, 0.5), percentile(&e, 0.9));
            let (bm, bp) = bars(view, g);
            let b = if show_bars {
                format!("{bm}/{bp}")
            } else {
                String::new()
            };
            say!(
                out,
                "{g:<8} {view:<5} {:>4} {med:>7.3} {p90:>7.3} {h:>6} {a:>6} {b:>9}",
                e.len()
            );
            if med > bm || p90 > bp {
                over.push(format!(
                    "{view} {g}: median {med:.3} (<= {bm}), p90 {p90:.3} (<= {bp})"
                ));
            }
        }
    }
    over
}

/// The per-point table: count, median, p90 and max error, mean offset across and down.
fn point_table(out: &mut String, errors: &PixelErrors) {
    say!(
        out,
        "{:<5} {:<15} {:>3} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "view",
        "point",
        "n",
        "median",
        "p90",
        "max",
        "mean dx",
        "mean dy"
    );
    for ((view, name), e) in &errors.by_point {
        let d: Vec<f64> = e.iter().map(|e| e[0]).collect();
        let mean = |k: usize| e.iter().map(|e| e[k]).sum::<f64>() / e.len() as f64;
        say!(
            out,
            "{view:<5} {name:<15} {:>3} {:>7.3} {:>7.3} {:>7.3} {:>+7.3} {:>+7.3}",
            d.len(),
            percentile(&d, 0.5),
            percentile(&d, 0.9),
            d[d.len() - 1],
            mean(1),
            mean(2)
        );
    }
}

/// The warnings of a shot's result (none when nothing was found).
fn warnings_of<T>(shot: &Shot<T>, of: impl Fn(&T) -> &[Warning]) -> Vec<Warning> {
    shot.found
        .as_ref()
        .map(|f| of(f).to_vec())
        .unwrap_or_default()
}

#[test]
fn no_synthetic_photo_is_called_drawn_or_grey() {
    for s in sessions() {
        let shots = [
            ("front", warnings_of(&s.front, |f| &f.warnings)),
            ("far front", warnings_of(&s.far_front, |f| &f.warnings)),
            ("side", warnings_of(&s.side, |f| &f.warnings)),
            ("far side", warnings_of(&s.far_side, |f| &f.warnings)),
        ];
        for (what, w) in shots {
            assert!(
                !w.iter()
                    .any(|w| matches!(w, Warning::LooksDrawn { .. } | Warning::NoColour)),
                "{} {what}: {w:?}",
                s.person.name
            );
        }
    }
}

#[test]
fn found_points_are_near_the_true_ones() {
    let sessions = sessions();
    assert!(sessions.len() >= 8);
    let mut out = String::new();
    let random = pixel_errors(sessions, false);
    say!(
        out,
        "\nrandom shots (seed, size, distance, 35 mm focal length, yaw / pitch / roll in degrees, \
         background, inter-ocular distance; errors in inter-ocular distances):"
    );
    for line in &random.shots {
        say!(out, "{line}");
    }
    say!(
        out,
        "\nrandom shots, per point (inter-ocular distances; visible points only; mean dx: \
         found - true, toward the image's right in the front view and toward the face in \
         the side view; dy: downward):"
    );
    point_table(&mut out, &random);
    say!(
        out,
        "\nrandom shots, per group (inter-ocular distances; visible points only):"
    );
    let over = group_table(&mut out, &random, true);
    let far = pixel_errors(sessions, true);
    say!(
        out,
        "\nthe same from {FAR} times as far, the head upright (for the fit; no bars):"
    );
    group_table(&mut out, &far, false);
    say!(out, "\nfar shots, per point:");
    point_table(&mut out, &far);
    for (_, f) in &far.failures {
        say!(out, "  far: {f}");
    }
    for f in random.wrong_facing.iter().chain(&far.wrong_facing) {
        say!(out, "  {f}");
    }
    print!("{out}");
    for (view, most) in MAX_MISSED {
        let missed: Vec<_> = random
            .failures
            .iter()
            .filter(|(v, _)| *v == view)
            .map(|(_, f)| f)
            .collect();
        assert!(
            missed.len() <= most,
            "no {view} points in {} photos (at most {most}): {missed:#?}",
            missed.len()
        );
    }
    assert!(random.wrong_facing.is_empty(), "{:#?}", random.wrong_facing);
    assert!(
        random.missing.is_empty(),
        "required points not given: {:#?}",
        random.missing
    );
    assert!(over.is_empty(), "errors over the bars: {over:#?}");
}

/// Smallest improvement of the exact fit over the generic head, mm, for a person to count in
/// the kept fraction: below it the fraction is a ratio of noise (a few tenths of a mm of
/// point noise move a fit that much). `young_heavy` and `muscular` are within 0.4 mm of the
/// generic head and no fit gets them closer; 10 of the 20 people gain more from the far
/// shots, front + side (12 with the exact interpolation, which gains more from exact
/// points and far less from found ones).
const MIN_GAIN_MM: f64 = 0.5;
/// The mean kept fraction issue 10 asks for: 82 % measured (far shots) once the side
/// photo's eye, nose wing and mouth corner are left to the fit (80 % with them; 73 % before
/// the side photo's outline ran round the back of the head and the nape sat at its height
/// below the neck's back; 66 % before the brows' tops were interpolated, 57 % with
/// the exact interpolation, 46 % with the weak-perspective fit); printed beside the
/// measured one.
const TARGET_MEAN_KEPT: f64 = 0.8;
/// Smallest accepted mean kept fraction over the people who count, with face fit's shape
/// space off (as the fit was when the bar was set): a regression bar a little under what the
/// points give now (81 %; 82 % before the side camera's magnification followed the front
/// camera's heights of marked points, which brought the exact fits closer and not the found
/// ones, 80 % after it; the mean of 10 people moves a few points with any change). With
/// the shape space the exact fits gain far more and the found points keep less of it (see
/// the table); the bars below hold those fits.
const MIN_MEAN_KEPT: f64 = 0.77;
/// The shape space must bring the exact fits' mean (all people, front + side) at least this
/// much closer, mm (measured: 2.01 -> 1.18 on the random shots, 2.05 -> 1.35 on the far ones).
const MIN_SPACE_GAIN_MM: f64 = 0.4;
/// ... and may cost the automatic fits' mean at most this much, mm (measured: it gains,
/// 2.28 -> 2.10 on the random shots, 2.17 -> 1.90 on the far ones).
const AUTO_SPACE_TOLERANCE_MM: f64 = 0.03;

/// What one set of shots gives: the kept fractions (front + side) of the people who count
/// (`None`: the automatic fit failed) and the mean front + side vertex
/// distances (mm) over every person of the exact and the automatic fits (a failed fit counts
/// as the generic head).
struct FitSummary {
    kept: Vec<(String, Option<f64>)>,
    mean_exact_mm: f64,
    mean_auto_mm: f64,
}

/// Per person of one set of shots: generic, exact and automatic fits (front only, front +
/// side) with `options`; prints the table.
fn fit_table(
    out: &mut String,
    sessions: &[Session],
    far: bool,
    options: &FitOptions,
) -> FitSummary {
    let model = GenericModel::load().unwrap();
    let fitted = |front: &PointsFile, side: Option<&PointsFile>, truth: &[[f32; 3]]| {
        fit(&model, front, side, options)
            .map(|h| mean_distance_after_similarity(&h.positions, truth) * 1e3)
            .map_err(|e| e.to_string())
    };
    say!(
        out,
        "{:<14} {:>7} | {:>7} {:>7} {:>6} | {:>8} {:>7} {:>6}",
        "person",
        "generic",
        "F exact",
        "F auto",
        "kept",
        "FS exact",
        "FS auto",
        "kept"
    );
    let mut kept = Vec::new();
    let mut problems = Vec::new();
    let (mut sum_exact, mut sum_auto) = (0.0, 0.0);
    for s in sessions {
        let (front, side) = if far {
            (&s.far_front, &s.far_side)
        } else {
            (&s.front, &s.side)
        };
        let truth = &s.person.positions;
        let generic = mean_distance_after_similarity(&model.positions, truth) * 1e3;
        let front_auto = front
            .found
            .as_ref()
            .map_err(|e| e.to_string())
            .and_then(|f| {
                PointsFile::from_json(&f.to_points_json("front.jpg")).map_err(|e| e.to_string())
            });
        let side_auto = side
            .found
            .as_ref()
            .map_err(|e| e.to_string())
            .and_then(|f| {
                PointsFile::from_json(&f.to_points_json("side.jpg")).map_err(|e| e.to_string())
            });
        let exact_f = fitted(&front.file, None, truth);
        let exact_fs = fitted(&front.file, Some(&side.file), truth);
        let auto_f = front_auto.clone().and_then(|f| fitted(&f, None, truth));
        let auto_fs = front_auto.and_then(|f| {
            side_auto
                .clone()
                .and_then(|side| fitted(&f, Some(&side), truth))
        });
        let cell = |r: &Result<f64, String>| match r {
            Ok(v) => format!("{v:.2}"),
            Err(_) => "error".to_string(),
        };
        // kept fraction, if the exact fit gains enough to measure it
        let frac = |exact: &Result<f64, String>, auto: &Result<f64, String>| match exact {
            Ok(e) if generic - e >= MIN_GAIN_MM => {
                Some(auto.as_ref().ok().map(|a| (generic - a) / (generic - e)))
            }
            _ => None,
        };
        let (kf, kfs) = (frac(&exact_f, &auto_f), frac(&exact_fs, &auto_fs));
        let pct = |k: Option<Option<f64>>| match k {
            Some(Some(k)) => format!("{:.0}%", 100.0 * k),
            Some(None) => "0%".to_string(),
            None => "-".to_string(),
        };
        say!(
            out,
            "{:<14} {generic:7.2} | {:>7} {:>7} {:>6} | {:>8} {:>7} {:>6}",
            s.person.name,
            cell(&exact_f),
            cell(&auto_f),
            pct(kf),
            cell(&exact_fs),
            cell(&auto_fs),
            pct(kfs)
        );
        for (what, r) in [
            ("exact front", &exact_f),
            ("exact front + side", &exact_fs),
            ("auto front", &auto_f),
            ("auto front + side", &auto_fs),
        ] {
            if let Err(e) = r {
                problems.push(format!("{} {what}: {e}", s.person.name));
            }
        }
        if let Some(k) = kfs {
            kept.push((s.person.name.clone(), k));
        }
        sum_exact += exact_fs.as_ref().map_or(generic, |&x| x);
        sum_auto += auto_fs.as_ref().map_or(generic, |&x| x);
    }
    for p in &problems {
        say!(out, "  {p}");
    }
    let n = sessions.len().max(1) as f64;
    FitSummary {
        kept,
        mean_exact_mm: sum_exact / n,
        mean_auto_mm: sum_auto / n,
    }
}

#[test]
fn fits_from_found_points_keep_part_of_the_improvement() {
    let sessions = sessions();
    let t = Instant::now();
    let mut out = String::new();
    say!(
        out,
        "\nrandom shots: mean vertex distance to the true head, mm (after the best scale + \
         translation); F: front only, FS: front + side; kept = (generic - auto) / (generic - \
         exact) when the exact fit gains at least {MIN_GAIN_MM} mm"
    );
    let with_space = FitOptions::default();
    let without = FitOptions {
        shape_space: false,
        ..FitOptions::default()
    };
    let near = fit_table(&mut out, sessions, false, &with_space);
    say!(out, "\nthe same from {FAR} times as far, the head upright:");
    let far = fit_table(&mut out, sessions, true, &with_space);
    say!(
        out,
        "\nwithout the shape space (face fit's FitOptions::shape_space), random shots:"
    );
    let near_plain = fit_table(&mut out, sessions, false, &without);
    say!(out, "\nthe same from {FAR} times as far:");
    let far_plain = fit_table(&mut out, sessions, true, &without);
    say!(out, "fits: {:.1} s", t.elapsed().as_secs_f64());
    let mut summary = |what: &str, f: &FitSummary| {
        let kept = &f.kept;
        // each counted at most 100 %: an automatic fit closer than the exact one is luck
        let mean = kept
            .iter()
            .map(|(_, k)| k.unwrap_or(0.0).min(1.0))
            .sum::<f64>()
            / kept.len().max(1) as f64;
        let at_least = kept
            .iter()
            .filter(|(_, k)| k.is_some_and(|k| k >= TARGET_MEAN_KEPT))
            .count();
        say!(
            out,
            "{what}: {} people count, mean kept (front + side, each at most 100 %, a failed \
             fit 0 %) {:.1} %; {at_least} keep at least {:.0} %; mean over all {} people: \
             exact {:.2} mm, automatic {:.2} mm",
            kept.len(),
            100.0 * mean,
            100.0 * TARGET_MEAN_KEPT,
            sessions.len(),
            f.mean_exact_mm,
            f.mean_auto_mm,
        );
        mean
    };
    summary("random shots", &near);
    summary("far shots", &far);
    summary("random shots without the shape space", &near_plain);
    let mean = summary("far shots without the shape space", &far_plain);
    print!("{out}");
    let kept = &far_plain.kept;
    assert!(
        kept.len() >= 8,
        "only {} people count: {kept:?}",
        kept.len()
    );
    assert!(mean >= MIN_MEAN_KEPT, "mean kept {mean:.3}: {kept:?}");
    // The shape space makes the exact fits much closer and must not cost the automatic ones.
    for (what, with, plain) in [("random", &near, &near_plain), ("far", &far, &far_plain)] {
        assert!(
            with.mean_exact_mm < plain.mean_exact_mm - MIN_SPACE_GAIN_MM
                && with.mean_auto_mm <= plain.mean_auto_mm + AUTO_SPACE_TOLERANCE_MM,
            "{what} shots: exact {:.2} mm with the shape space, {:.2} without; automatic \
             {:.2} and {:.2}",
            with.mean_exact_mm,
            plain.mean_exact_mm,
            with.mean_auto_mm,
            plain.mean_auto_mm
        );
    }
}

/// Which points cost the fit most: for each point group, the far shots' front + side fit
/// with that group's points exact and the others found, as the mean kept fraction (the
/// same people as the fit test). For a human to read:
/// `cargo test --release -p omokage-landmarks --test synthetic -- --ignored --nocapture`.
#[test]
#[ignore = "a diagnosis that prints a table, about 30 s in release"]
fn which_points_cost_the_fit_most() {
    let sessions = sessions();
    // OMOKAGE_WHICH_SHOTS=random: the random shots instead of the far ones
    let random = std::env::var("OMOKAGE_WHICH_SHOTS").is_ok_and(|v| v == "random");
    let pick = |s: &'static Session| {
        if random {
            (&s.front, &s.side)
        } else {
            (&s.far_front, &s.far_side)
        }
    };
    let model = GenericModel::load().unwrap();
    let options = FitOptions::default();
    let dist = |front: &PointsFile, side: &PointsFile, truth: &[[f32; 3]]| {
        fit(&model, front, Some(side), &options)
            .ok()
            .map(|h| mean_distance_after_similarity(&h.positions, truth) * 1e3)
    };
    // The people who count, once: their marked and found points (as points files), the
    // generic head's and the exact fit's distances to the truth, mm.
    let counted: Vec<_> = sessions
        .iter()
        .filter_map(|s| {
            let (front, side) = pick(s);
            let (Ok(ff), Ok(fs)) = (&front.found, &side.found) else {
                return None;
            };
            let truth = &s.person.positions;
            let generic = mean_distance_after_similarity(&model.positions, truth) * 1e3;
            let exact = dist(&front.file, &side.file, truth)?;
            let found = [
                PointsFile::from_json(&ff.to_points_json("f")).unwrap(),
                PointsFile::from_json(&fs.to_points_json("s")).unwrap(),
            ];
            let marked = [&front.file, &side.file];
            (generic - exact >= MIN_GAIN_MM).then_some((s, marked, found, generic, exact))
        })
        .collect();
    // Per person, the kept fraction with the found points that `exact(view, name)` picks
    // replaced by the marked ones.
    let kept_with = |exact_point: &dyn Fn(&str, &str) -> bool| -> Vec<f64> {
        counted
            .iter()
            .map(|(s, marked, found, generic, exact)| {
                let mut mixed = found.clone();
                for ((view, marked), p) in ["front", "side"].into_iter().zip(marked).zip(&mut mixed)
                {
                    for (name, at) in &marked.points {
                        if exact_point(view, name) && p.points.contains_key(name) {
                            p.points.insert(name.clone(), *at);
                            p.confidence.remove(name);
                        }
                    }
                }
                let k: f64 = dist(&mixed[0], &mixed[1], &s.person.positions)
                    .map_or(0.0, |a| (generic - a) / (generic - exact));
                k.min(1.0)
            })
            .collect()
    };
    let groups = ["eyes", "brows", "nose", "mouth", "jaw", "outline", "ear"];
    let mut rows: Vec<(String, Vec<f64>)> = Vec::new();
    for exact_group in std::iter::once("none").chain(groups) {
        for which in ["front", "side", "both"] {
            if exact_group == "none" && which != "both" {
                continue;
            }
            let kept = kept_with(&|view, name| {
                (which == "both" || which == view) && group(name) == exact_group
            });
            rows.push((format!("{exact_group} exact ({which})"), kept));
        }
    }
    // the outlines one point at a time (the group that costs most)
    let front_outline = FRONT_POINT_NAMES
        .iter()
        .filter(|n| group(n) == "outline")
        .map(|n| ("front", *n));
    let side_outline = SIDE_POINT_NAMES
        .iter()
        .chain(SIDE_OUTLINE_POINT_NAMES.iter())
        .filter(|n| group(n) == "outline")
        .map(|n| ("side", *n));
    for (which, point) in front_outline.chain(side_outline) {
        let kept = kept_with(&|view, name| view == which && name == point);
        rows.push((format!("{point} exact ({which})"), kept));
    }
    println!(
        "{} shots, front + side, kept with one group's points exact: mean, people keeping \
         {:.0} % or more, per person (the people the fit's tables count, in order)",
        if random { "random" } else { "far" },
        100.0 * TARGET_MEAN_KEPT
    );
    for (what, kept) in rows {
        let mean = kept.iter().sum::<f64>() / kept.len().max(1) as f64;
        let many = kept.iter().filter(|&&k| k >= TARGET_MEAN_KEPT).count();
        let each: Vec<String> = kept.iter().map(|k| format!("{:>4.0}", 100.0 * k)).collect();
        println!(
            "{what:<28} {:>5.0} % {many:>3} |{}",
            100.0 * mean,
            each.join("")
        );
    }
}

/// The finder's mean offsets on the generic head itself (not one of the test's people), in
/// ten random and ten far shots: where `FRONT_OFFSETS` and `SIDE_OFFSETS` come from. For a
/// human to read:
/// `cargo test --release -p omokage-landmarks --test synthetic -- --ignored --nocapture offsets`.
#[test]
#[ignore = "a calibration that prints a table, about 20 s in release"]
fn offsets_on_the_generic_head() {
    let model = GenericModel::load().unwrap();
    let texture = generic_texture(&model);
    let sessions: Vec<Session> = (0..10)
        .map(|i| {
            let person = Person {
                name: format!("generic_{i}"),
                positions: model.positions.clone(),
            };
            session(&model, &texture, 100 + i, person)
        })
        .collect();
    for far in [false, true] {
        let mut out = String::new();
        point_table(&mut out, &pixel_errors(&sessions, far));
        println!(
            "the generic head, {} shots:\n{out}",
            if far { "far" } else { "random" }
        );
    }
}
