//! Renders a checker-textured UV sphere of 6,240 triangles covering about half of a
//! 640x640 frame, rotating, and prints milliseconds per frame (clear + draw, one thread).
//!
//! ```text
//! CARGO_TARGET_DIR=/work/target-render cargo run --release -p omokage-render \
//!     --example render_bench -- [--frames 300] [--size 640] [--png sphere.png]
//! ```

use std::time::Instant;

use omokage_render::{Background, Camera, Light, Mesh, Renderer, Texture, transform};

/// A UV sphere of radius 1: `(stacks + 1) * (slices + 1)` vertices (the seam duplicated),
/// `slices * (2 * stacks - 2)` counter-clockwise triangles, v = 0 at the north pole (+y).
/// Positions, texture coordinates, triangles.
type MeshData = (Vec<[f32; 3]>, Vec<[f32; 2]>, Vec<[u32; 3]>);

fn sphere(stacks: u32, slices: u32) -> MeshData {
    let mut pos = Vec::new();
    let mut uv = Vec::new();
    for s in 0..=stacks {
        let theta = std::f32::consts::PI * s as f32 / stacks as f32;
        for k in 0..=slices {
            let phi = std::f32::consts::TAU * k as f32 / slices as f32;
            pos.push([
                theta.sin() * phi.sin(),
                theta.cos(),
                theta.sin() * phi.cos(),
            ]);
            uv.push([k as f32 / slices as f32, s as f32 / stacks as f32]);
        }
    }
    let id = |s: u32, k: u32| s * (slices + 1) + k;
    let mut tris = Vec::new();
    for s in 0..stacks {
        for k in 0..slices {
            let (tl, tr, bl, br) = (id(s, k), id(s, k + 1), id(s + 1, k), id(s + 1, k + 1));
            if s != 0 {
                tris.push([tl, bl, tr]);
            }
            if s != stacks - 1 {
                tris.push([tr, bl, br]);
            }
        }
    }
    (pos, uv, tris)
}

/// A `size x size` checker of `cells x cells` squares, orange and cream.
fn checker(size: u32, cells: u32) -> Texture {
    let mut rgba = Vec::with_capacity((size * size * 4) as usize);
    for y in 0..size {
        for x in 0..size {
            let on = ((x * cells / size) + (y * cells / size)).is_multiple_of(2);
            rgba.extend_from_slice(if on {
                &[230, 120, 40, 255]
            } else {
                &[245, 235, 210, 255]
            });
        }
    }
    Texture::new(size, size, rgba).unwrap()
}

fn main() {
    let mut frames = 300usize;
    let mut size = 640u32;
    let mut png: Option<String> = None;
    let mut smooth = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--frames" => frames = args.next().and_then(|v| v.parse().ok()).unwrap_or(frames),
            "--size" => size = args.next().and_then(|v| v.parse().ok()).unwrap_or(size),
            "--png" => png = args.next(),
            "--smooth-outline" => smooth = true,
            _ => {
                eprintln!(
                    "usage: render_bench [--frames N] [--size PX] [--png FILE] [--smooth-outline]"
                );
                std::process::exit(2);
            }
        }
    }
    let (pos, uv, tris) = sphere(40, 80);
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uv,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let tex = checker(512, 16);
    let fov = 30f32.to_radians();
    // Projected radius 0.8 of the half-height: tan(a) = 0.8 tan(fov / 2), d = 1 / sin(a).
    let d = 1.0 / (0.8 * (fov / 2.0).tan()).atan().sin();
    let camera = Camera::perspective([0.0, 0.0, d], [0.0; 3], [0.0, 1.0, 0.0], fov);
    let light = Light::default();
    let bg = Background::Color([40, 60, 90, 255]);
    let mut r = Renderer::new(size, size).expect("size");

    let mut times = Vec::with_capacity(frames);
    let mut stats = Default::default();
    for f in 0..frames + 10 {
        let model = transform::mul(
            transform::rotate_y(f as f32 * 0.02),
            transform::rotate_x(0.3),
        );
        let t0 = Instant::now();
        r.clear(&bg);
        stats = r.draw(&mesh, &tex, &camera, &light, model).unwrap();
        if smooth {
            r.smooth_outline(&mesh, &bg);
        }
        let dt = t0.elapsed().as_secs_f64() * 1e3;
        if f >= 10 {
            times.push(dt);
        }
    }
    times.sort_by(|a, b| a.total_cmp(b));
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    let covered = r.depth().iter().filter(|z| z.is_finite()).count();
    println!(
        "{size}x{size}, {} triangles ({} drawn, {} culled), {} pixels shaded, {:.1} % of the frame covered",
        tris.len(),
        tris.len() - stats.culled - stats.outside,
        stats.culled,
        stats.pixels,
        100.0 * covered as f64 / (size as f64 * size as f64)
    );
    println!(
        "ms/frame over {} frames: mean {mean:.2}, median {:.2}, min {:.2}, max {:.2}",
        times.len(),
        times[times.len() / 2],
        times[0],
        times[times.len() - 1]
    );
    if let Some(p) = png {
        omokage_render::write_png(&p, size, size, r.image()).unwrap();
        println!("wrote {p}");
    }
}
