//! Faces that are not a person's photo: an animal (scikit-image's cat photo), drawings (a
//! flat cartoon, a shaded cartoon saved as JPEG, a line drawing made from the astronaut
//! photo) and a black-and-white photo. Each must end in a refusal or a warning, never in
//! points handed on silently; the real photos must not be warned about.

mod common;

use common::{astronaut, models, test_photo};
use omokage_landmarks::{Found, Image, LandmarkError, Warning};

/// scikit-image's `chelsea` (a cat, CC0), as RGB.
fn cat() -> image::RgbImage {
    test_photo("chelsea.jpg")
}

/// Fills the ellipse with centre `c` and half-axes `r` (pixels), with `shade(u, v)` giving
/// the colour at the ellipse's own coordinates (-1..1).
fn ellipse(
    img: &mut image::RgbImage,
    c: [f32; 2],
    r: [f32; 2],
    shade: impl Fn(f32, f32) -> [u8; 3],
) {
    let (w, h) = img.dimensions();
    for y in 0..h {
        for x in 0..w {
            let u = (x as f32 + 0.5 - c[0]) / r[0];
            let v = (y as f32 + 0.5 - c[1]) / r[1];
            if u * u + v * v <= 1.0 {
                img.put_pixel(x, y, image::Rgb(shade(u, v)));
            }
        }
    }
}

/// A cartoon face, 512 x 512: hair, skin, eyes with whites and pupils, brows, a nose and a
/// mouth, on a light background. `tones` > 1 shades the skin in that many flat bands (cel
/// shading).
fn cartoon(tones: u32) -> image::RgbImage {
    let mut img = image::RgbImage::from_pixel(512, 512, image::Rgb([232, 238, 244]));
    let skin = [250.0f32, 214.0, 180.0];
    let band = move |u: f32, _v: f32| {
        let k = if tones > 1 {
            let t = ((u + 1.0) / 2.0 * tones as f32)
                .floor()
                .min(tones as f32 - 1.0);
            1.0 - 0.12 * t
        } else {
            1.0
        };
        skin.map(|c| (c * k) as u8)
    };
    ellipse(&mut img, [256.0, 460.0], [130.0, 60.0], |_, _| {
        [60, 90, 160]
    });
    ellipse(&mut img, [256.0, 400.0], [34.0, 60.0], band);
    ellipse(&mut img, [256.0, 236.0], [132.0, 162.0], |_, _| {
        [60, 40, 30]
    });
    ellipse(&mut img, [256.0, 236.0], [128.0, 158.0], band);
    ellipse(&mut img, [256.0, 140.0], [136.0, 80.0], |_, _| [90, 55, 30]);
    for x in [200.0, 312.0] {
        ellipse(&mut img, [x, 230.0], [30.0, 20.0], |_, _| [255, 255, 255]);
        ellipse(&mut img, [x, 231.0], [11.0, 13.0], |_, _| [70, 50, 30]);
        ellipse(&mut img, [x - 3.0, 226.0], [3.0, 3.0], |_, _| {
            [255, 255, 255]
        });
        ellipse(&mut img, [x, 192.0], [32.0, 5.0], |_, _| [70, 45, 25]);
    }
    ellipse(&mut img, [256.0, 292.0], [10.0, 6.0], |_, _| {
        [200, 140, 120]
    });
    ellipse(&mut img, [256.0, 336.0], [44.0, 12.0], |_, _| [170, 50, 50]);
    ellipse(&mut img, [256.0, 332.0], [40.0, 6.0], |_, _| [120, 30, 40]);
    img
}

/// Through JPEG at `quality`, as a drawing saved by a phone or a web page would be.
fn jpeg(img: &image::RgbImage, quality: u8) -> image::RgbImage {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality)
        .encode_image(img)
        .unwrap();
    image::load_from_memory(&bytes).unwrap().to_rgb8()
}

/// A line drawing of the astronaut: the brightness gradient's magnitude (Sobel) in dark
/// ink on white paper, thresholded softly.
fn line_drawing(img: &image::RgbImage) -> image::RgbImage {
    let (w, h) = img.dimensions();
    let l = |x: u32, y: u32| {
        let p = img.get_pixel(x.clamp(0, w - 1), y.clamp(0, h - 1)).0;
        0.3 * p[0] as f32 + 0.59 * p[1] as f32 + 0.11 * p[2] as f32
    };
    image::RgbImage::from_fn(w, h, |x, y| {
        let (xm, ym) = (x.saturating_sub(1), y.saturating_sub(1));
        let gx = l(x + 1, ym) + 2.0 * l(x + 1, y) + l(x + 1, y + 1)
            - l(xm, ym)
            - 2.0 * l(xm, y)
            - l(xm, y + 1);
        let gy = l(xm, y + 1) + 2.0 * l(x, y + 1) + l(x + 1, y + 1)
            - l(xm, ym)
            - 2.0 * l(x, ym)
            - l(x + 1, ym);
        let ink = ((gx.hypot(gy) - 60.0) / 120.0).clamp(0.0, 1.0);
        let v = (255.0 * (1.0 - ink)) as u8;
        image::Rgb([v, v, v])
    })
}

/// The astronaut in black and white.
fn grey(img: &image::RgbImage) -> image::RgbImage {
    image::RgbImage::from_fn(img.width(), img.height(), |x, y| {
        let p = img.get_pixel(x, y).0;
        let v = (0.3 * p[0] as f32 + 0.59 * p[1] as f32 + 0.11 * p[2] as f32) as u8;
        image::Rgb([v, v, v])
    })
}

/// What the models make of a photo: the error, or the warnings of the points found.
fn outcome(img: &image::RgbImage) -> Result<Vec<Warning>, LandmarkError> {
    let models = models().expect("models");
    let img = Image::new(img.width(), img.height(), img.as_raw()).unwrap();
    models.find(img, None).map(|(found, _)| match found {
        Found::Front(f) => f.warnings,
        Found::Side(s) => s.warnings,
    })
}

#[test]
fn an_animal_is_refused() {
    match outcome(&cat()) {
        Err(e @ (LandmarkError::NotAFace { .. } | LandmarkError::NoFace { .. })) => {
            eprintln!("cat: {e}")
        }
        other => panic!("the cat photo: expected no face, got {other:?}"),
    }
}

#[test]
fn drawings_are_refused_or_warned_about() {
    for (what, img) in [
        ("flat cartoon", cartoon(1)),
        ("cel-shaded cartoon, JPEG 80", jpeg(&cartoon(3), 80)),
        ("line drawing", line_drawing(&astronaut())),
    ] {
        match outcome(&img) {
            Err(e) => eprintln!("{what}: refused: {e}"),
            Ok(w) => {
                let drawn = w.iter().find(|w| matches!(w, Warning::LooksDrawn { .. }));
                assert!(
                    drawn.is_some(),
                    "{what}: points found without a warning: {w:?}"
                );
                eprintln!("{what}: {}", drawn.unwrap());
            }
        }
    }
}

#[test]
fn photos_are_not_called_drawn_and_grey_ones_are_named() {
    let photo = astronaut();
    let w = outcome(&photo).unwrap();
    assert!(
        w.iter()
            .all(|w| !matches!(w, Warning::LooksDrawn { .. } | Warning::NoColour)),
        "{w:?}"
    );
    // Smaller and more compressed, as photos sent by a messenger are.
    let small = image::imageops::resize(&photo, 300, 300, image::imageops::FilterType::Triangle);
    let w = outcome(&jpeg(&small, 60)).unwrap();
    assert!(
        w.iter().all(|w| !matches!(w, Warning::LooksDrawn { .. })),
        "{w:?}"
    );
    let w = outcome(&grey(&photo)).unwrap();
    assert!(w.contains(&Warning::NoColour), "{w:?}");
}
