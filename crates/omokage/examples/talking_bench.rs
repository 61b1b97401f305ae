//! Where a talking-head frame's time goes, single-threaded: the head's occlusion bake once,
//! then per frame the morph + shading (render) and the outline's anti-aliasing, for the
//! generic head speaking a fixed syllable sequence (no voice needed).
//!
//! ```sh
//! cargo run --release -p omokage --example talking_bench -- [--size WxH] [--frames N]
//!     [--no-occlusion] [--plain-light] [--bust] [--no-outline] [--no-interior]
//! ```

use std::time::Instant;

use omokage::talking::{AmbientOcclusion, FaceRenderer, FrameSize, Framing, Head};
use omokage_display_plan::{DisplayPlan, PhonemeTiming, PlanConfig};
use omokage_render::Background;

fn main() {
    let mut size = FrameSize::square(640);
    let mut frames = 250usize;
    let mut occlusion = true;
    let mut plain = false;
    let mut bust = false;
    let mut outline = true;
    let mut interior = true;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--size" => match args.next().map(|s| s.parse::<FrameSize>()) {
                Some(Ok(s)) => size = s,
                _ => return usage(),
            },
            "--frames" => match args.next().and_then(|s| s.parse().ok()) {
                Some(n) if n > 0 => frames = n,
                _ => return usage(),
            },
            "--no-occlusion" => occlusion = false,
            "--plain-light" => plain = true,
            "--bust" => bust = true,
            "--no-outline" => outline = false,
            "--no-interior" => interior = false,
            _ => return usage(),
        }
    }
    let started = Instant::now();
    let framing = if bust { Framing::Bust } else { Framing::Head };
    let head = match Head::generic_framed(framing) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("talking_bench: {e}");
            std::process::exit(1);
        }
    };
    let load_s = started.elapsed().as_secs_f64();
    let started = Instant::now();
    if let Err(e) = AmbientOcclusion::bake(&head.mesh, head.lips, &head.teeth) {
        eprintln!("talking_bench: {e}");
        std::process::exit(1);
    }
    let bake_s = started.elapsed().as_secs_f64();
    // ka ki ku ke ko ma ... for 10 s: every mouth shape, 100 ms a phoneme
    let syllables = [
        "k", "a", "m", "i", "s", "u", "t", "e", "n", "o", "p", "a", "w", "o",
    ];
    let timings: Vec<PhonemeTiming> = (0..100)
        .map(|k| {
            let t = 0.1 * k as f64;
            PhonemeTiming::new(syllables[k % syllables.len()], t, t + 0.1)
        })
        .collect();
    let plan = match DisplayPlan::new(&timings, &PlanConfig::default()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("talking_bench: {e}");
            std::process::exit(1);
        }
    };
    let mut face = match FaceRenderer::new(&head, size, Background::Color([206, 208, 214, 255])) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("talking_bench: {e}");
            std::process::exit(1);
        }
    };
    face.set_occlusion(occlusion);
    face.set_smooth_outline(outline);
    face.set_smooth_interior(interior);
    if plain {
        face.set_light(omokage_render::Light::default());
    }
    let started = Instant::now();
    for k in 0..frames {
        let f = plan.frame(k as f64 / 25.0 % 10.0);
        if let Err(e) = face.render(&f.weights, &f.head) {
            eprintln!("talking_bench: {e}");
            std::process::exit(1);
        }
    }
    let per = started.elapsed().as_secs_f64() / frames as f64;
    println!(
        "{size} {framing:?}: load (with bake) {:.0} ms, bake {:.0} ms, frame {:.2} ms ({frames} frames, occlusion {}, {} light, outline {}, inner edges {})",
        load_s * 1e3,
        bake_s * 1e3,
        per * 1e3,
        if occlusion { "on" } else { "off" },
        if plain { "key + ambient" } else { "studio" },
        if outline { "smoothed" } else { "aliased" },
        if interior { "smoothed" } else { "aliased" }
    );
}

fn usage() {
    eprintln!(
        "usage: talking_bench [--size WxH] [--frames N] [--no-occlusion] [--plain-light] [--bust] [--no-outline] [--no-interior]"
    );
    std::process::exit(2);
}
