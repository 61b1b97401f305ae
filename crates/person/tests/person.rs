//! Building a person from synthetic photos, the person directory round trip, and photo
//! errors.

use omokage_generic_model::{GenericModel, View};
use omokage_person::{
    BuildOptions, MarkedPhoto, Person, PersonError, Photo, PhotoError, Texture, build_person_from,
    check, glb, synthetic,
};

fn person(model: &GenericModel) -> Person {
    person_with(model, model.texture.rgba.clone())
}

/// A person built from a front photo of a slightly reshaped generic head painted with
/// `rgba` (the generic texture's layout).
fn person_with(model: &GenericModel, rgba: Vec<u8>) -> Person {
    let tex = Texture::new(model.texture.width, model.texture.height, rgba).unwrap();
    let pos: Vec<[f32; 3]> = model
        .positions
        .iter()
        .map(|p| [p[0] * 0.95, p[1] * 1.04, p[2]])
        .collect();
    let (fp, fpts) = synthetic::photograph(model, &pos, &tex, View::Front, 384).unwrap();
    let front = MarkedPhoto {
        photo: &fp,
        points: &fpts,
        photo_path: "front.png".into(),
        points_path: "front.json".into(),
    };
    let options = BuildOptions {
        texture_size: 256,
        ..BuildOptions::default()
    };
    build_person_from(model, &front, None, &options, &mut |_| {}).unwrap()
}

#[test]
fn person_directory_round_trips_and_is_replaced_atomically() {
    let model = GenericModel::load().unwrap();
    let p = person(&model);
    // the fitted head is narrower and taller than the generic head, like the photographed one
    let width = |ps: &[[f32; 3]]| {
        let xs = ps.iter().map(|p| p[0]);
        xs.clone().fold(f32::MIN, f32::max) - xs.fold(f32::MAX, f32::min)
    };
    let r = width(&p.mesh.positions) / width(&model.positions);
    assert!((r - 0.95).abs() < 0.02, "width ratio {r}");
    let base = std::env::temp_dir().join(format!("omokage-person-rt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    std::fs::create_dir_all(&base).unwrap();
    let dir = base.join("p");
    p.save(&dir).unwrap();
    let mut q = p.clone();
    q.info.name = "second".into();
    q.save(&dir).unwrap();
    let back = Person::load(&dir).unwrap();
    assert_eq!(back.info, q.info);
    assert_eq!(back.mesh, q.mesh);
    assert_eq!(back.texture.rgba(), q.texture.rgba());
    let names: Vec<_> = std::fs::read_dir(&base)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, ["p"], "no temporary leftovers");
    // the glb is a whole number of 4-byte words and says so in its header
    let b = glb::glb_bytes(&back).unwrap();
    assert_eq!(b.len() % 4, 0);
    assert_eq!(
        u32::from_le_bytes(b[8..12].try_into().unwrap()) as usize,
        b.len()
    );
    // a truncated texture is a typed error naming the file
    let tex = dir.join("texture.png");
    let bytes = std::fs::read(&tex).unwrap();
    std::fs::write(&tex, &bytes[..bytes.len() / 2]).unwrap();
    match Person::load(&dir) {
        Err(PersonError::Corrupt { path, .. }) => assert_eq!(path, tex),
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&base).unwrap();
}

/// sRGB colour of a texture at a vertex's UV (nearest texel).
fn colour_at(t: &Texture, uv: [f32; 2]) -> [f32; 3] {
    let (w, h) = (t.width() as usize, t.height() as usize);
    let x = ((uv[0] * w as f32) as usize).min(w - 1);
    let y = ((uv[1] * h as f32) as usize).min(h - 1);
    let i = (y * w + x) * 4;
    std::array::from_fn(|k| t.rgba()[i + k] as f32)
}

fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt()
}

#[test]
fn the_hair_nobody_photographed_takes_the_photo_s_hair_colour() {
    // a fair-haired person: the generic head with its dark scalp painted blond
    let model = GenericModel::load().unwrap();
    let scalp_uv = |name: &str| model.uvs[model.feature_point(name).unwrap().vertex as usize];
    let generic = omokage_person::generic_texture(&model).unwrap();
    let dark = colour_at(&generic, scalp_uv("head_top"));
    let blond = [215u8, 180, 115];
    let rgba: Vec<u8> = model
        .texture
        .rgba
        .chunks_exact(4)
        .flat_map(|c| {
            let col = [c[0] as f32, c[1] as f32, c[2] as f32];
            if distance(col, dark) < 30.0 {
                [blond[0], blond[1], blond[2], 255]
            } else {
                [c[0], c[1], c[2], c[3]]
            }
        })
        .collect();
    let p = person_with(&model, rgba);
    // the back of the head: no front photo sees it
    let back = colour_at(
        &p.texture,
        p.mesh.uvs[model.feature_point("back_of_head").unwrap().vertex as usize],
    );
    let blond = blond.map(|x| x as f32);
    println!(
        "back of the head {back:?}: {:.0} levels from the photo's blond, {:.0} from the generic \
         dark hair",
        distance(back, blond),
        distance(back, dark)
    );
    assert!(distance(back, blond) < 0.3 * distance(back, dark));
}

#[test]
fn check_overlay_puts_exact_points_on_the_generic_ones_in_either_profile() {
    // the generic head photographed: every marked point is exactly where the aligned
    // generic point lands, for the front, a right profile and a (mirrored) left profile
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    for (view, mirror) in [
        (View::Front, false),
        (View::Side, false),
        (View::Side, true),
    ] {
        let (mut photo, mut points) =
            synthetic::photograph(&model, &model.positions, &tex, view, 400).unwrap();
        if mirror {
            photo = photo.mirrored();
            for q in points.points.values_mut() {
                q[0] = 400.0 - q[0];
            }
        }
        let fit = omokage_face_fit::align_view(&model, &points, view).unwrap();
        assert_eq!(fit.mirrored, mirror);
        let (w, h, rgba, misfits) = check::draw_check(&model, &photo, &points, &fit).unwrap();
        assert_eq!(rgba.len(), (w * h * 4) as usize);
        assert_eq!(misfits.len(), points.points.len());
        let worst = misfits[0].distance_px;
        println!("{view:?} mirrored {mirror}: {w} x {h}, worst misfit {worst:.2e} px");
        assert!(worst < 1e-6, "{view:?} {mirror}: {worst}");
    }
}

#[test]
fn check_overlay_colours_points_by_confidence() {
    let model = GenericModel::load().unwrap();
    let tex = omokage_person::generic_texture(&model).unwrap();
    let (photo, mut points) =
        synthetic::photograph(&model, &model.positions, &tex, View::Front, 400).unwrap();
    let fit = omokage_face_fit::align_view(&model, &points, View::Front).unwrap();
    let count = |rgba: &[u8], c: [u8; 4]| rgba.chunks_exact(4).filter(|p| *p == c).count();
    let green = check::confidence_colour(Some(0.9));
    let yellow = check::confidence_colour(Some(0.5));
    let red = check::confidence_colour(Some(0.1));
    assert_eq!(check::confidence_colour(Some(check::CONFIDENT)), green);
    assert_eq!(check::confidence_colour(Some(check::DOUBTFUL)), yellow);
    assert!(green != yellow && yellow != red && red != green);
    // without confidences: none of those colours
    let (_, _, plain, misfits) = check::draw_check(&model, &photo, &points, &fit).unwrap();
    assert!(misfits.iter().all(|m| m.confidence.is_none()));
    assert_eq!(count(&plain, green) + count(&plain, yellow), 0);
    // every point confident except the nose tip (doubtful) and the chin (low)
    for name in points.points.keys() {
        points.confidence.insert(name.clone(), 0.9);
    }
    points.confidence.insert("nose_tip".into(), 0.5);
    points.confidence.insert("chin".into(), 0.1);
    let (_, _, rgba, misfits) = check::draw_check(&model, &photo, &points, &fit).unwrap();
    let nose = misfits.iter().find(|m| m.name == "nose_tip").unwrap();
    assert_eq!(nose.confidence, Some(0.5));
    let (g, y, r) = (count(&rgba, green), count(&rgba, yellow), count(&rgba, red));
    println!("green {g}, yellow {y}, red {r} pixels");
    let n = points.points.len();
    assert!(g > 5 * (n - 2), "{g}");
    assert!(y > 5 && y < g / 10, "{y}");
    assert!(r > 5 && r < g / 10, "{r}");
}

#[test]
fn photos_are_checked_before_decoding() {
    let p = std::path::Path::new("x.png");
    assert!(matches!(
        Photo::decode(b"GIF89a....", p),
        Err(PhotoError::NotAnImage { .. })
    ));
    // a PNG header claiming 9000 x 9000 pixels: refused from the header alone
    let mut png = vec![0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&9000u32.to_be_bytes());
    ihdr.extend_from_slice(&9000u32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    png.extend_from_slice(&13u32.to_be_bytes());
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&crc32(&ihdr).to_be_bytes());
    // the start of the pixel data only (a 243 MB image would follow)
    for (kind, data) in [(&b"IDAT"[..], &[0x78u8, 0x9c][..]), (b"IEND", &[])] {
        let mut chunk = kind.to_vec();
        chunk.extend_from_slice(data);
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        png.extend_from_slice(&chunk);
        png.extend_from_slice(&crc32(&chunk).to_be_bytes());
    }
    match Photo::decode(&png, p) {
        Err(PhotoError::TooLarge { width, height, .. }) => {
            assert_eq!((width, height), (9000, 9000))
        }
        other => panic!("{other:?}"),
    }
}

fn crc32(b: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &x in b {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}
