//! Renders a person directory as its front source photo saw it (flat light), beside the
//! photo: `cargo run -p omokage-person --example as_photo -- PERSON_DIR OUT.png`.

use omokage_generic_model::View;
use omokage_person::{Person, Photo, preview};
use omokage_render::Light;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let person = Person::load(args[0].as_ref()).expect("person");
    let f = &person.info.front;
    let img = preview::render_as_photo(
        &person,
        f,
        View::Front,
        &Light::new([0.0, 0.0, 1.0], 0.0, 1.0),
    )
    .expect("render");
    let photo = Photo::read(f.photo.as_ref()).expect("photo");
    let (w, h) = (photo.width as usize, photo.height as usize);
    let mut out = vec![0u8; 2 * w * h * 4];
    for y in 0..h {
        for x in 0..w {
            let d = (y * 2 * w + x) * 4;
            out[d..d + 4].copy_from_slice(&img[(y * w + x) * 4..(y * w + x) * 4 + 4]);
            let s = (y * w + x) * 3;
            let d = (y * 2 * w + w + x) * 4;
            out[d..d + 3].copy_from_slice(&photo.rgb[s..s + 3]);
            out[d + 3] = 255;
        }
    }
    omokage_render::write_png(&args[1], 2 * w as u32, h as u32, &out).expect("png");
}
