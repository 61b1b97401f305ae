//! Front photo or profile, and which way: `Models::view`, and the refusals of a photo given
//! as the other view. Profiles are synthetic shots of the generic head (perspective, a
//! turned head, a room or outdoor background); the front photo is the astronaut.

mod common;

use common::{astronaut, models, view};
use omokage_generic_model::GenericModel;
use omokage_landmarks::{
    Facing, Found, Image, LandmarkError, PhotoView, SIDE_POINT_NAMES, SidePoints, Source, ViewKind,
};
use omokage_person::synthetic::{CameraShot, ShotView, photograph_shot};

/// A photo's RGB, width and height, and its exact points by name.
type Shot = (Vec<u8>, u32, u32, Vec<(String, [f64; 2])>);

/// A random shot of the generic head with its long side `long` px.
fn profile(seed: u64, view: ShotView, long: u32) -> Shot {
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let shot = CameraShot::random(seed, view);
    let k = long as f32 / shot.width.max(shot.height) as f32;
    let (w, h) = (
        (shot.width as f32 * k).round() as u32,
        (shot.height as f32 * k).round() as u32,
    );
    let shot = shot.with_size(w, h);
    let (photo, _, truth) = photograph_shot(&model, &model.positions, &tex, &shot).unwrap();
    let points = truth
        .points
        .iter()
        .map(|p| (p.name.clone(), p.pixel))
        .collect();
    (photo.rgb, photo.width, photo.height, points)
}

fn error_px(found: &SidePoints, truth: &[(String, [f64; 2])], name: &str) -> f64 {
    let p = found.points[name];
    let t = truth.iter().find(|(n, _)| n == name).unwrap().1;
    (p.x - t[0]).hypot(p.y - t[1])
}

#[test]
fn profiles_are_told_from_front_photos_and_their_direction_found() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let guess = models.view(view(&img)).unwrap();
    assert_eq!(guess.view, PhotoView::Front, "{}", guess.reason);
    assert!(guess.yaw_deg.unwrap().abs() < 15.0);
    for (seed, shot_view, facing) in [
        (2, ShotView::SideRight, Facing::Right),
        (3, ShotView::SideLeft, Facing::Left),
        (4, ShotView::SideRight, Facing::Right),
        (5, ShotView::SideLeft, Facing::Left),
    ] {
        let (rgb, w, h, truth) = profile(seed, shot_view, 768);
        let img = Image::new(w, h, &rgb).unwrap();
        let guess = models.view(img).unwrap();
        assert_eq!(
            guess.view,
            PhotoView::Side(facing),
            "seed {seed}: {}",
            guess.reason
        );
        let found = models.side(img).unwrap();
        assert_eq!(found.facing, facing);
        assert!(
            found.is_clear_profile(),
            "seed {seed}: {} mm",
            found.outline_match_mm
        );
        for name in SIDE_POINT_NAMES {
            let p = found.points[name];
            assert!((0.0..=1.0).contains(&p.confidence), "{name}");
            assert!(
                matches!(p.source, Source::Profile | Source::Inside),
                "{name}"
            );
        }
        // the profile's shape points are on the outline: within a few pixels
        let scale = {
            let at = |n: &str| truth.iter().find(|(m, _)| m == n).unwrap().1;
            let (a, b) = (at("nose_tip"), at("back_of_head"));
            (a[0] - b[0]).abs()
        };
        for name in ["nose_tip", "upper_lip", "lower_lip", "chin"] {
            let e = error_px(&found, &truth, name);
            assert!(
                e < 0.05 * scale,
                "seed {seed} {name}: {e:.1} px of a {scale:.0} px head"
            );
        }
        // the file face fit reads
        let file = omokage_face_fit::PointsFile::from_json(&found.to_points_json("s.png")).unwrap();
        let model = GenericModel::load().unwrap();
        file.validate_for(&model, omokage_face_fit::View::Side)
            .unwrap();
    }
}

#[test]
fn a_photo_given_as_the_other_view_is_refused() {
    let Some(models) = models() else { return };
    let img = astronaut();
    match models.side(view(&img)) {
        Err(e @ LandmarkError::FrontAsProfile { .. }) => {
            assert!(e.to_string().contains("front photo"), "{e}")
        }
        other => panic!("expected FrontAsProfile, got {other:?}"),
    }
    let (rgb, w, h, _) = profile(4, ShotView::SideRight, 768);
    match models.front(Image::new(w, h, &rgb).unwrap()) {
        Err(e @ LandmarkError::ProfileAsFront { .. }) => {
            assert!(e.to_string().contains("profile"), "{e}")
        }
        other => panic!("expected ProfileAsFront, got {other:?}"),
    }
}

#[test]
fn no_person_or_a_tiny_head_gives_no_profile() {
    let Some(models) = models() else { return };
    // a plain grey photo
    let rgb = vec![128u8; 400 * 300 * 3];
    let e = models
        .side(Image::new(400, 300, &rgb).unwrap())
        .unwrap_err();
    assert!(
        matches!(
            e,
            LandmarkError::NoProfile { .. } | LandmarkError::FaceTooSmall { .. }
        ),
        "{e}"
    );
    let e = models
        .view(Image::new(400, 300, &rgb).unwrap())
        .unwrap_err();
    assert!(matches!(e, LandmarkError::NoFace { .. }), "{e}");
    // a profile shot 160 px tall: the head is about 60 px deep
    let (rgb, w, h, _) = profile(4, ShotView::SideRight, 160);
    let e = models.side(Image::new(w, h, &rgb).unwrap()).unwrap_err();
    assert!(
        matches!(
            e,
            LandmarkError::FaceTooSmall { .. } | LandmarkError::NoProfile { .. }
        ),
        "{e}"
    );
}

#[test]
fn find_judges_the_view_and_gives_the_same_points_in_one_pass() {
    let Some(models) = models() else { return };
    let img = astronaut();
    let (found, guess) = models.find(view(&img), None).unwrap();
    assert_eq!(guess.unwrap().view, PhotoView::Front);
    let Found::Front(f) = found else {
        panic!("a front photo gave side points")
    };
    assert_eq!(f.points, models.front(view(&img)).unwrap().points);
    assert!(matches!(
        models.find(view(&img), Some(ViewKind::Side)),
        Err(LandmarkError::FrontAsProfile { .. })
    ));
    let (rgb, w, h, _) = profile(3, ShotView::SideLeft, 768);
    let img = Image::new(w, h, &rgb).unwrap();
    let (found, guess) = models.find(img, Some(ViewKind::Side)).unwrap();
    assert_eq!(guess.unwrap().view, PhotoView::Side(Facing::Left));
    let Found::Side(s) = found else {
        panic!("a profile gave front points")
    };
    assert_eq!(s.points, models.side(img).unwrap().points);
    assert!(matches!(
        models.find(img, Some(ViewKind::Front)),
        Err(LandmarkError::ProfileAsFront { .. })
    ));
}
