//! Contact sheets of the talking head, to look at: for each head (`generic` or a person
//! directory) a sheet with one row per framing and view (head / bust, front / three-quarter)
//! and one column per mouth shape (a, i, u, e, o, the m closure, a blink), then the bust in
//! a 1920x1080 and a 1080x1920 frame, scaled down.
//!
//! ```sh
//! cargo run --release -p omokage --example contact_sheet -- OUT_DIR generic PERSON_DIR...
//! ```
//!
//! Writes `OUT_DIR/sheet-<name>.png` per head.

use std::path::Path;

use omokage::talking::{FaceRenderer, FrameSize, Framing, Head};
use omokage_display_plan::{HeadPose, Weights};
use omokage_render::Background;

/// Tile side, pixels.
const TILE: usize = 200;
/// The three-quarter view's turn, degrees.
const THREE_QUARTER_DEG: f32 = 35.0;

fn shapes() -> Vec<(&'static str, Weights)> {
    let w = Weights::default;
    vec![
        ("a", Weights { a: 1.0, ..w() }),
        ("i", Weights { i: 1.0, ..w() }),
        ("u", Weights { u: 1.0, ..w() }),
        ("e", Weights { e: 1.0, ..w() }),
        ("o", Weights { o: 1.0, ..w() }),
        ("m", Weights { m: 1.0, ..w() }),
        ("blink", Weights { blink: 1.0, ..w() }),
    ]
}

/// Box-filters `src` (`sw x sh` RGBA) into a `dw x dh` block of `dst` (`stride` pixels a
/// row) at `(x0, y0)`.
#[allow(clippy::too_many_arguments)]
fn paste_scaled(
    src: &[u8],
    sw: usize,
    sh: usize,
    dst: &mut [u8],
    stride: usize,
    x0: usize,
    y0: usize,
    dw: usize,
    dh: usize,
) {
    for y in 0..dh {
        for x in 0..dw {
            let (ax, bx) = (x * sw / dw, ((x + 1) * sw / dw).max(x * sw / dw + 1));
            let (ay, by) = (y * sh / dh, ((y + 1) * sh / dh).max(y * sh / dh + 1));
            let mut acc = [0u32; 4];
            for sy in ay..by.min(sh) {
                for sx in ax..bx.min(sw) {
                    let p = &src[(sy * sw + sx) * 4..];
                    for k in 0..4 {
                        acc[k] += p[k] as u32;
                    }
                }
            }
            let n = ((by.min(sh) - ay) * (bx.min(sw) - ax)).max(1) as u32;
            let d = ((y0 + y) * stride + x0 + x) * 4;
            for k in 0..4 {
                dst[d + k] = (acc[k] / n) as u8;
            }
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!("usage: contact_sheet OUT_DIR generic|PERSON_DIR...");
        std::process::exit(2);
    }
    let out = Path::new(&args[0]);
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("contact_sheet: {}: {e}", out.display());
        std::process::exit(1);
    }
    for who in &args[1..] {
        if let Err(e) = sheet(out, who) {
            eprintln!("contact_sheet: {who}: {e}");
            std::process::exit(1);
        }
    }
}

fn sheet(out: &Path, who: &str) -> Result<(), Box<dyn std::error::Error>> {
    let load = |f: Framing| {
        if who == "generic" {
            Head::generic_framed(f)
        } else {
            Head::load_framed(Path::new(who), f)
        }
    };
    let shapes = shapes();
    let cols = shapes.len();
    // 4 rows of tiles, then a row with the wide and the tall frame
    let wide_h = TILE * 2;
    let (sw, sh) = (cols * TILE, 4 * TILE + wide_h);
    let mut img = vec![255u8; sw * sh * 4];
    let background = Background::Color([206, 208, 214, 255]);
    let mut row = 0;
    for framing in [Framing::Head, Framing::Bust] {
        let head = load(framing)?;
        for yaw in [0.0, THREE_QUARTER_DEG.to_radians()] {
            let mut face = FaceRenderer::new(
                &head,
                FrameSize::square(2 * TILE as u32),
                background.clone(),
            )?;
            face.set_view_yaw(yaw);
            for (c, (_, w)) in shapes.iter().enumerate() {
                let frame = face.render(w, &HeadPose::default())?;
                paste_scaled(
                    frame,
                    2 * TILE,
                    2 * TILE,
                    &mut img,
                    sw,
                    c * TILE,
                    row * TILE,
                    TILE,
                    TILE,
                );
            }
            row += 1;
        }
    }
    let head = load(Framing::Bust)?;
    let a = &shapes[0].1;
    let mut x = 0;
    for (w, h) in [(1920u32, 1080u32), (1080, 1920)] {
        let mut face = FaceRenderer::new(
            &head,
            FrameSize {
                width: w,
                height: h,
            },
            background.clone(),
        )?;
        let frame = face.render(a, &HeadPose::default())?;
        let dh = wide_h;
        let dw = dh * w as usize / h as usize;
        paste_scaled(
            frame,
            w as usize,
            h as usize,
            &mut img,
            sw,
            x,
            4 * TILE,
            dw,
            dh,
        );
        x += dw + 8;
    }
    let name = Path::new(who)
        .file_name()
        .map_or("generic".into(), |n| n.to_string_lossy().into_owned());
    let path = out.join(format!("sheet-{name}.png"));
    omokage_render::write_png(&path, sw as u32, sh as u32, &img)?;
    println!("wrote {}", path.display());
    Ok(())
}
