//! Measured properties of the rasterizer: texel-exact mapping, perspective correctness,
//! depth, near-plane clipping, Lambert shading, the top-left fill rule, errors, the
//! outline's anti-aliasing.

use omokage_render::{
    Background, Camera, DrawOptions, Light, Mesh, RenderError, Renderer, Texture, Wrap,
    linear_to_srgb8, srgb8_to_linear, transform,
};

const BG: [u8; 4] = [1, 2, 3, 255];

/// An orthographic camera for a `w x h` image under which model `(x, y)` lands on pixel
/// coordinates `(x + w/2, h/2 - y)`: one model unit per pixel.
fn pixel_camera(w: u32, h: u32) -> Camera {
    let _ = w;
    Camera::orthographic([0.0, 0.0, 10.0], [0.0; 3], [0.0, 1.0, 0.0], h as f32)
}

/// Pixel coordinates -> model position under [`pixel_camera`].
fn at(w: u32, h: u32, px: f32, py: f32, z: f32) -> [f32; 3] {
    [px - w as f32 / 2.0, h as f32 / 2.0 - py, z]
}

/// Unlit: the output is the texture itself.
fn unlit() -> Light {
    Light::new([0.0, 0.0, 1.0], 0.0, 1.0)
}

fn no_cull() -> DrawOptions {
    DrawOptions {
        cull_back_faces: false,
    }
}

fn pixel(r: &Renderer, x: u32, y: u32) -> [u8; 4] {
    let i = ((y * r.width() + x) * 4) as usize;
    r.image()[i..i + 4].try_into().unwrap()
}

/// A UV sphere of radius 1 (same as the bench).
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

fn checker(size: u32, cells: u32, a: [u8; 4], b: [u8; 4]) -> Texture {
    let mut rgba = Vec::new();
    for y in 0..size {
        for x in 0..size {
            let on = ((x * cells / size) + (y * cells / size)).is_multiple_of(2);
            rgba.extend_from_slice(if on { &a } else { &b });
        }
    }
    Texture::new(size, size, rgba).unwrap()
}

#[test]
fn orthographic_quad_maps_texels_to_exact_pixels() {
    let (w, h) = (32, 16);
    let (tw, th) = (16u32, 8u32);
    let rgba: Vec<u8> = (0..tw * th)
        .flat_map(|i| {
            [
                (i * 37 % 251) as u8,
                (i * 91 % 253) as u8,
                (i * 13) as u8,
                255,
            ]
        })
        .collect();
    let tex = Texture::new(tw, th, rgba.clone()).unwrap();
    // The quad covers pixels [5, 21) x [3, 11): one texel per pixel.
    let (x0, y0) = (5.0, 3.0);
    let pos = [
        at(w, h, x0, y0 + 8.0, 0.0),        // bottom-left
        at(w, h, x0 + 16.0, y0 + 8.0, 0.0), // bottom-right
        at(w, h, x0 + 16.0, y0, 0.0),       // top-right
        at(w, h, x0, y0, 0.0),              // top-left
    ];
    let uvs = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
    let tris = [[0, 1, 2], [0, 2, 3]];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    let stats = r
        .draw(
            &mesh,
            &tex,
            &pixel_camera(w, h),
            &unlit(),
            transform::identity(),
        )
        .unwrap();
    assert_eq!(stats.pixels, 16 * 8);
    for y in 0..h {
        for x in 0..w {
            let got = pixel(&r, x, y);
            let inside = (5..21).contains(&x) && (3..11).contains(&y);
            if inside {
                let i = (((y - 3) * tw + (x - 5)) * 4) as usize;
                assert_eq!(got[..3], rgba[i..i + 3], "pixel ({x}, {y})");
            } else {
                assert_eq!(got, BG, "pixel ({x}, {y}) outside the quad");
            }
        }
    }
}

/// A quad receding in depth (left edge near, right edge far) textured with 7x7 checker
/// cells: along the middle row, each checker edge u = k/7 must appear where the 3-D point
/// projects. Affine interpolation would put the edges several pixels off.
#[test]
fn perspective_correct_checker_edges() {
    let (w, h) = (512u32, 256u32);
    let near_left = [-1.0f32, 0.0, 0.0];
    let far_right = [1.0f32, 0.0, -6.0];
    let pos = [
        [near_left[0], -1.0, near_left[2]],
        [far_right[0], -1.0, far_right[2]],
        [far_right[0], 1.0, far_right[2]],
        [near_left[0], 1.0, near_left[2]],
    ];
    let uvs = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
    let tris = [[0, 1, 2], [0, 2, 3]];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let tex = checker(7 * 16, 7, [0, 0, 0, 255], [255, 255, 255, 255]);
    let fov = 60f32.to_radians();
    let eye = [0.0f32, 0.0, 3.0];
    let camera = Camera::perspective(eye, [0.0, 0.0, -1.0], [0.0, 1.0, 0.0], fov);
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    r.draw_with(
        &mesh,
        &[&tex],
        &camera,
        &unlit(),
        transform::identity(),
        &no_cull(),
    )
    .unwrap();

    let f = 1.0 / (fov / 2.0).tan();
    let aspect = w as f32 / h as f32;
    let project_x = |p: [f32; 3]| {
        let d = eye[2] - p[2];
        ((f / aspect) * (p[0] - eye[0]) / d * 0.5 + 0.5) * w as f32
    };
    let lerp3 = |t: f32| {
        [
            near_left[0] + (far_right[0] - near_left[0]) * t,
            0.0,
            near_left[2] + (far_right[2] - near_left[2]) * t,
        ]
    };
    let (xl, xr) = (project_x(near_left), project_x(far_right));

    // Linear-light intensity along the middle row, and its 0.5 crossings.
    let y = h / 2;
    let lum: Vec<f32> = (0..w)
        .map(|x| srgb8_to_linear(pixel(&r, x, y)[1]))
        .collect();
    let mut crossings = Vec::new();
    for x in (xl.ceil() as usize + 1)..(xr.floor() as usize - 1) {
        let (a, b) = (lum[x], lum[x + 1]);
        if (a - 0.5) * (b - 0.5) < 0.0 {
            // Pixel centres are at x + 0.5.
            crossings.push(x as f32 + 0.5 + (0.5 - a) / (b - a));
        }
    }
    assert_eq!(crossings.len(), 6, "{crossings:?}");
    let mut worst_affine = 0.0f32;
    for (k, &c) in crossings.iter().enumerate() {
        let u = (k + 1) as f32 / 7.0;
        let expected = project_x(lerp3(u));
        assert!(
            (c - expected).abs() < 0.75,
            "edge u={u}: at {c}, projection says {expected}"
        );
        worst_affine = worst_affine.max((c - (xl + (xr - xl) * u)).abs());
    }
    assert!(
        worst_affine > 5.0,
        "the quad is not tilted enough to tell perspective from affine ({worst_affine})"
    );
}

fn quad_at_depth(w: u32, h: u32, x0: f32, y0: f32, size: f32, z: f32) -> Vec<[f32; 3]> {
    vec![
        at(w, h, x0, y0 + size, z),
        at(w, h, x0 + size, y0 + size, z),
        at(w, h, x0 + size, y0, z),
        at(w, h, x0, y0, z),
    ]
}

#[test]
fn nearer_triangle_occludes_farther_in_either_order() {
    let (w, h) = (40u32, 40u32);
    let red = Texture::solid([255, 0, 0, 255]);
    let blue = Texture::solid([0, 0, 255, 255]);
    let uvs = [[0.0, 0.0]; 4];
    let tris = [[0, 1, 2], [0, 2, 3]];
    let near = quad_at_depth(w, h, 5.0, 5.0, 20.0, 1.0);
    let far = quad_at_depth(w, h, 15.0, 15.0, 20.0, -1.0);
    let mesh = |p: &'static [[f32; 3]]| Mesh {
        positions: p,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let near: &'static [[f32; 3]] = Box::leak(near.into_boxed_slice());
    let far: &'static [[f32; 3]] = Box::leak(far.into_boxed_slice());
    let cameras = [
        pixel_camera(w, h),
        Camera::perspective([0.0, 0.0, 60.0], [0.0; 3], [0.0, 1.0, 0.0], 0.7),
    ];
    for camera in &cameras {
        let mut images = Vec::new();
        for order in [[0, 1], [1, 0]] {
            let mut r = Renderer::new(w, h).unwrap();
            r.clear(&Background::Color(BG));
            for i in order {
                let (m, t) = if i == 0 {
                    (mesh(near), &red)
                } else {
                    (mesh(far), &blue)
                };
                r.draw(&m, t, camera, &unlit(), transform::identity())
                    .unwrap();
            }
            images.push(r.image().to_vec());
            // Where both overlap (around pixel (20, 20)) the near red quad wins.
            assert_eq!(pixel(&r, 20, 20), [255, 0, 0, 255]);
            assert_eq!(pixel(&r, 30, 30), [0, 0, 255, 255]);
        }
        assert_eq!(images[0], images[1], "draw order changed the image");
    }
}

/// A floor triangle reaching from behind the camera to far in front: it crosses the near
/// plane, and must cover exactly the lower half of the image (everything below the horizon)
/// and nothing above it (an unclipped vertex behind the eye would project upward).
#[test]
fn triangle_crossing_the_near_plane_covers_the_lower_half() {
    let (w, h) = (64u32, 64u32);
    let pos = [
        [-1.0e4f32, -1.0, 1.0e4],
        [1.0e4, -1.0, 1.0e4],
        [0.0, -1.0, -1.0e4],
    ];
    let uvs = [[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]];
    let tris = [[0, 1, 2]];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let camera = Camera::perspective(
        [0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        [0.0, 1.0, 0.0],
        90f32.to_radians(),
    );
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    let tex = checker(8, 2, [200, 200, 200, 255], [100, 100, 100, 255]).with_wrap(Wrap::Repeat);
    let stats = r
        .draw_with(
            &mesh,
            &[&tex],
            &camera,
            &Light::default(),
            transform::identity(),
            &no_cull(),
        )
        .unwrap();
    assert_eq!(stats.clipped, 1);
    for y in 0..h {
        for x in 0..w {
            let z = r.depth()[(y * w + x) as usize];
            assert!(!z.is_nan());
            if y >= h / 2 {
                assert!(
                    z.is_finite() && (0.0..1.0).contains(&z),
                    "({x}, {y}) below the horizon not covered: {z}"
                );
            } else {
                assert!(z.is_infinite(), "({x}, {y}) above the horizon covered");
                assert_eq!(pixel(&r, x, y), BG);
            }
        }
    }
    assert_eq!(stats.pixels, (w * h / 2) as usize);
}

/// Two white quads lit from the front: one facing the light, one turned 60 degrees away.
/// In linear light the second is cos(60) = 0.5 times as bright.
#[test]
fn lambert_follows_the_cosine() {
    let (w, h) = (64u32, 32u32);
    let a = std::f32::consts::FRAC_PI_3;
    // Quad A faces +z at x in [-28, -4]; quad B is turned 60 degrees about y, centred at
    // x = 16, so it spans 24 * cos(60) = 12 pixels.
    let mut pos = quad_at_depth(w, h, 4.0, 4.0, 24.0, 0.0);
    let half = 12.0f32;
    let (c, s) = (a.cos(), a.sin());
    for (dx, dy) in [(-half, -half), (half, -half), (half, half), (-half, half)] {
        pos.push([16.0 + dx * c, dy, -dx * s]);
    }
    let uvs = [[0.5, 0.5]; 8];
    let tris = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let light = Light::new([0.0, 0.0, 1.0], 1.0, 0.0);
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    r.draw(
        &mesh,
        &Texture::solid([255, 255, 255, 255]),
        &pixel_camera(w, h),
        &light,
        transform::identity(),
    )
    .unwrap();
    let front = srgb8_to_linear(pixel(&r, 16, 16)[0]);
    let turned = srgb8_to_linear(pixel(&r, 48, 16)[0]);
    assert!((front - 1.0).abs() < 0.01, "{front}");
    let ratio = turned / front;
    assert!(
        (ratio - a.cos()).abs() < 0.01,
        "ratio {ratio}, cos(60) = {}",
        a.cos()
    );
    // The same with explicit normals gives the same answer.
    let normals = [
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0],
        [s, 0.0, c],
        [s, 0.0, c],
        [s, 0.0, c],
        [s, 0.0, c],
    ];
    let mesh = Mesh {
        normals: Some(&normals),
        ..mesh
    };
    r.clear(&Background::Color(BG));
    r.draw(
        &mesh,
        &Texture::solid([255, 255, 255, 255]),
        &pixel_camera(w, h),
        &light,
        transform::identity(),
    )
    .unwrap();
    let turned2 = srgb8_to_linear(pixel(&r, 48, 16)[0]);
    assert_eq!(linear_to_srgb8(turned2), linear_to_srgb8(turned));
}

/// Renders each triangle alone and counts, per pixel, how many triangles covered it.
fn coverage_counts(w: u32, h: u32, pts: &[[f32; 2]], tris: &[[u32; 3]]) -> Vec<u32> {
    let pos: Vec<[f32; 3]> = pts.iter().map(|p| at(w, h, p[0], p[1], 0.0)).collect();
    let uvs = vec![[0.0, 0.0]; pts.len()];
    let tex = Texture::solid([255, 255, 255, 255]);
    let mut counts = vec![0u32; (w * h) as usize];
    let mut r = Renderer::new(w, h).unwrap();
    for tri in tris {
        r.clear(&Background::Color(BG));
        let one = [*tri];
        let mesh = Mesh {
            positions: &pos,
            normals: None,
            uvs: &uvs,
            triangles: &one,
            material: None,
            occlusion: None,
            specular: None,
        };
        r.draw_with(
            &mesh,
            &[&tex],
            &pixel_camera(w, h),
            &unlit(),
            transform::identity(),
            &no_cull(),
        )
        .unwrap();
        for (c, p) in counts.iter_mut().zip(r.image().chunks_exact(4)) {
            if p != BG {
                *c += 1;
            }
        }
    }
    counts
}

/// A grid of triangles whose vertices all sit on pixel centres, so that every shared edge
/// (horizontal, vertical, diagonal) and the outer boundary pass through pixel centres: each
/// pixel of the union is covered exactly once, and on the outer boundary the top and left
/// sides are in, the bottom and right sides out.
#[test]
fn top_left_rule_covers_shared_edges_exactly_once() {
    let (w, h) = (64u32, 56u32);
    let (gx, gy, sx, sy) = (10.5f32, 8.5f32, 15.0f32, 13.0f32);
    let mut pts = Vec::new();
    for j in 0..4 {
        for i in 0..4 {
            pts.push([gx + sx * i as f32, gy + sy * j as f32]);
        }
    }
    let id = |i: u32, j: u32| j * 4 + i;
    let mut tris = Vec::new();
    for j in 0..3 {
        for i in 0..3 {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            // Alternate the diagonal; mix windings too (culling is off).
            if (i + j) % 2 == 0 {
                tris.push([a, b, c]);
                tris.push([a, d, c]);
            } else {
                tris.push([b, c, d]);
                tris.push([b, a, d]);
            }
        }
    }
    let counts = coverage_counts(w, h, &pts, &tris);
    // Union: x in [10.5, 55.5], y in [8.5, 47.5]; pixel (x, y) has its centre at x + 0.5.
    for y in 0..h {
        for x in 0..w {
            let c = counts[(y * w + x) as usize];
            let expected = u32::from((10..55).contains(&x) && (8..47).contains(&y));
            assert_eq!(c, expected, "pixel ({x}, {y}) covered {c} times");
        }
    }

    // A fan around a centre on a pixel centre, spokes to pixel centres at odd angles.
    let fan = [
        [32.5, 30.5],
        [10.5, 12.5],
        [40.5, 5.5],
        [60.5, 30.5],
        [50.5, 52.5],
        [20.5, 50.5],
        [4.5, 35.5],
    ];
    let tris: Vec<[u32; 3]> = (1..7).map(|k| [0, k, k % 6 + 1]).collect();
    let counts = coverage_counts(w, h, &fan, &tris);
    let inside = |px: f64, py: f64| {
        // Strictly inside the convex outer polygon (ring 1..=6, clockwise on screen).
        (1..7).all(|k| {
            let a = fan[k];
            let b = fan[k % 6 + 1];
            let e = (b[0] as f64 - a[0] as f64) * (py - a[1] as f64)
                - (b[1] as f64 - a[1] as f64) * (px - a[0] as f64);
            e > 1e-9
        })
    };
    let mut interior = 0;
    for y in 0..h {
        for x in 0..w {
            let c = counts[(y * w + x) as usize];
            assert!(c <= 1, "pixel ({x}, {y}) covered {c} times");
            if inside(x as f64 + 0.5, y as f64 + 0.5) {
                assert_eq!(c, 1, "pixel ({x}, {y}) inside the fan not covered");
                interior += 1;
            }
        }
    }
    assert!(interior > 1000);
}

#[test]
fn sphere_covers_its_analytic_silhouette_and_writes_a_png() {
    let (pos, uv, tris) = sphere(40, 80);
    assert_eq!(tris.len(), 6240);
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uv,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let size = 256u32;
    let fov = 30f32.to_radians();
    let d = 5.0f32;
    let camera = Camera::perspective([0.0, 0.0, d], [0.0; 3], [0.0, 1.0, 0.0], fov);
    let mut r = Renderer::new(size, size).unwrap();
    r.clear(&Background::Color([40, 60, 90, 255]));
    let tex = checker(256, 16, [230, 120, 40, 255], [245, 235, 210, 255]);
    let model = transform::mul(transform::rotate_y(0.4), transform::rotate_x(0.3));
    let stats = r
        .draw(&mesh, &tex, &camera, &Light::default(), model)
        .unwrap();
    // Silhouette: a circle of radius tan(asin(1/d)) / tan(fov/2) half-heights.
    let rad = (1.0 / d).asin().tan() / (fov / 2.0).tan() * size as f32 / 2.0;
    let expected = std::f32::consts::PI * rad * rad;
    let covered = r.depth().iter().filter(|z| z.is_finite()).count() as f32;
    // The polygonal sphere is slightly smaller than the true one.
    assert!(
        covered < expected && covered > expected * 0.985,
        "covered {covered}, circle {expected}"
    );
    assert_eq!(
        stats.pixels as f32, covered,
        "a convex mesh has no overdraw"
    );
    assert!(stats.culled > 2900, "about half the triangles face away");
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("sphere.png");
    omokage_render::write_png(&out, size, size, r.image()).unwrap();
    let back = omokage_render::read_png(&out).unwrap();
    assert_eq!(back.rgba(), r.image());
}

#[test]
fn back_faces_are_culled_and_mirrors_keep_front_faces() {
    let (w, h) = (16u32, 16u32);
    let ccw = [
        at(w, h, 2.0, 14.0, 0.0),
        at(w, h, 14.0, 14.0, 0.0),
        at(w, h, 8.0, 2.0, 0.0),
    ];
    let uvs = [[0.0, 0.0]; 3];
    let tex = Texture::solid([255, 255, 255, 255]);
    let draw = |tris: &[[u32; 3]], model, opts: &DrawOptions| {
        let mesh = Mesh {
            positions: &ccw,
            normals: None,
            uvs: &uvs,
            triangles: tris,
            material: None,
            occlusion: None,
            specular: None,
        };
        let mut r = Renderer::new(w, h).unwrap();
        r.draw_with(&mesh, &[&tex], &pixel_camera(w, h), &unlit(), model, opts)
            .unwrap()
    };
    let cull = DrawOptions::default();
    assert!(draw(&[[0, 1, 2]], transform::identity(), &cull).pixels > 40);
    let s = draw(&[[0, 2, 1]], transform::identity(), &cull);
    assert_eq!((s.pixels, s.culled), (0, 1));
    assert!(draw(&[[0, 2, 1]], transform::identity(), &no_cull()).pixels > 40);
    // A mirror (negative determinant) keeps the model's front faces in front.
    let mirror = transform::scale([-1.0, 1.0, 1.0]);
    assert!(draw(&[[0, 1, 2]], mirror, &cull).pixels > 40);
    assert_eq!(draw(&[[0, 2, 1]], mirror, &cull).pixels, 0);
}

#[test]
fn image_sizes_are_checked() {
    for (w, h) in [
        (0, 1),
        (1, 0),
        (0, 0),
        (8193, 1),
        (1, 8193),
        (100_000, 100_000),
    ] {
        assert!(
            matches!(
                Renderer::new(w, h),
                Err(RenderError::InvalidImageSize { width, height }) if (width, height) == (w, h)
            ),
            "{w}x{h}"
        );
    }
    let r = Renderer::new(1, 1).unwrap();
    assert_eq!(r.image(), &[0, 0, 0, 255]);
    let r = Renderer::new(8192, 2).unwrap();
    assert_eq!(r.image().len(), 8192 * 2 * 4);
    assert!(matches!(
        Texture::new(4, 4, vec![0; 63]),
        Err(RenderError::RgbaSizeMismatch {
            expected: 64,
            actual: 63,
            ..
        })
    ));
    assert!(matches!(
        Texture::new(0, 4, vec![]),
        Err(RenderError::InvalidTextureSize { .. })
    ));
    assert!(matches!(
        omokage_render::encode_png(2, 2, &[0; 15]),
        Err(RenderError::RgbaSizeMismatch { .. })
    ));
}

#[test]
fn bad_meshes_cameras_and_lights_are_errors_and_draw_nothing() {
    let pos = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let uvs = [[0.0, 0.0]; 3];
    const GOOD: &[[u32; 3]] = &[[0, 1, 2]];
    let tex = Texture::solid([255; 4]);
    let cam = Camera::perspective([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 1.0);
    let light = Light::default();
    let id = transform::identity();
    let mut r = Renderer::new(8, 8).unwrap();
    r.clear(&Background::Color(BG));
    let before = r.image().to_vec();
    let mesh = |tris: &'static [[u32; 3]]| Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let e = r.draw(&mesh(&[[0, 1, 2], [0, 3, 1]]), &tex, &cam, &light, id);
    assert!(matches!(
        e,
        Err(RenderError::IndexOutOfRange {
            triangle: 1,
            index: 3,
            vertices: 3
        })
    ));
    let e = r.draw(&mesh(&[[u32::MAX, 1, 2]]), &tex, &cam, &light, id);
    assert!(matches!(e, Err(RenderError::IndexOutOfRange { .. })));
    let short_uvs = Mesh {
        uvs: &uvs[..2],
        ..mesh(&[[0, 1, 2]])
    };
    assert!(matches!(
        r.draw(&short_uvs, &tex, &cam, &light, id),
        Err(RenderError::AttributeLength {
            attribute: "uvs",
            ..
        })
    ));
    let normals = [[0.0, 0.0, 1.0]; 2];
    let short_normals = Mesh {
        normals: Some(&normals),
        ..mesh(&[[0, 1, 2]])
    };
    assert!(matches!(
        r.draw(&short_normals, &tex, &cam, &light, id),
        Err(RenderError::AttributeLength {
            attribute: "normals",
            ..
        })
    ));
    let mat = [1u16];
    let bad_material = Mesh {
        material: Some(&mat),
        occlusion: None,
        specular: None,
        ..mesh(&[[0, 1, 2]])
    };
    assert!(matches!(
        r.draw(&bad_material, &tex, &cam, &light, id),
        Err(RenderError::MaterialOutOfRange {
            material: 1,
            textures: 1,
            ..
        })
    ));
    let opts = DrawOptions::default();
    assert!(matches!(
        r.draw_with(&mesh(&[[0, 1, 2]]), &[], &cam, &light, id, &opts),
        Err(RenderError::MaterialOutOfRange { textures: 0, .. })
    ));
    let cams = [
        Camera::perspective([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0], 1.0),
        Camera::perspective([0.0, 0.0, 3.0], [0.0; 3], [0.0, 0.0, 1.0], 1.0),
        Camera::perspective([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 0.0),
        Camera::perspective([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 3.2),
        Camera::perspective([f32::NAN, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], 1.0),
        Camera::orthographic([0.0, 0.0, 3.0], [0.0; 3], [0.0, 1.0, 0.0], -1.0),
        Camera { near: 0.0, ..cam },
    ];
    for c in &cams {
        assert!(
            matches!(
                r.draw(&mesh(GOOD), &tex, c, &light, id),
                Err(RenderError::InvalidCamera(_))
            ),
            "{c:?}"
        );
    }
    for l in [
        Light::new([0.0; 3], 1.0, 0.0),
        Light::new([0.0, 0.0, f32::INFINITY], 1.0, 0.0),
        Light::new([0.0, 0.0, 1.0], f32::NAN, 0.0),
    ] {
        assert!(matches!(
            r.draw(&mesh(GOOD), &tex, &cam, &l, id),
            Err(RenderError::InvalidLight(_))
        ));
    }
    assert_eq!(
        r.image(),
        &before[..],
        "a failed draw must not touch the image"
    );
}

#[test]
fn non_finite_and_degenerate_input_does_not_panic() {
    let pos = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [f32::NAN, 0.0, 0.0],
        [f32::INFINITY, 1e30, -1e30],
        [0.0, 0.0, 0.0],
    ];
    let uvs = [
        [f32::NAN, f32::INFINITY],
        [1e30, -1e30],
        [0.5, 0.5],
        [0.0, 0.0],
        [0.0, 0.0],
        [0.0, 0.0],
    ];
    let tris = [[0, 1, 2], [0, 1, 3], [0, 4, 2], [0, 5, 5], [0, 0, 0]];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let cam = Camera::perspective([0.3, 0.2, 2.0], [0.3, 0.2, 0.0], [0.0, 1.0, 0.0], 1.0);
    for wrap in [Wrap::Clamp, Wrap::Repeat] {
        let tex = checker(8, 2, [10, 20, 30, 255], [200, 100, 50, 255]).with_wrap(wrap);
        let mut r = Renderer::new(33, 17).unwrap();
        let s = r
            .draw_with(
                &mesh,
                &[&tex],
                &cam,
                &Light::default(),
                transform::identity(),
                &no_cull(),
            )
            .unwrap();
        assert_eq!(s.non_finite, 2);
        assert!(s.pixels > 0);
        assert!(r.depth().iter().all(|z| !z.is_nan()));
        // A non-finite model matrix skips everything.
        let mut bad = transform::identity();
        bad[0][0] = f32::NAN;
        let s = r.draw(&mesh, &tex, &cam, &Light::default(), bad).unwrap();
        assert_eq!(s.pixels, 0);
    }
    // A huge triangle far off-screen in every direction is clipped to the guard band.
    let big = [[-1e7, -1e7, 0.0], [1e7, -1e7, 0.0], [0.0, 1e7, 0.0]];
    let mesh = Mesh {
        positions: &big,
        normals: None,
        uvs: &uvs[..3],
        triangles: &tris[..1],
        material: None,
        occlusion: None,
        specular: None,
    };
    let mut r = Renderer::new(20, 10).unwrap();
    let s = r
        .draw(
            &mesh,
            &Texture::solid([255; 4]),
            &cam,
            &Light::default(),
            transform::identity(),
        )
        .unwrap();
    assert_eq!(s.pixels, 200, "the whole image is inside the triangle");
}

#[test]
fn renderer_reuses_its_buffers_and_backgrounds_fill() {
    let mut r = Renderer::new(4, 4).unwrap();
    let ptr = r.image().as_ptr();
    let (pos, uv, tris) = sphere(6, 8);
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uv,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: None,
    };
    let cam = Camera::perspective([0.0, 0.0, 4.0], [0.0; 3], [0.0, 1.0, 0.0], 0.8);
    // Background image of another size: stretched; corners keep the corner colours.
    let bg = Texture::new(
        2,
        2,
        vec![
            255, 0, 0, 255, 0, 255, 0, 255, //
            0, 0, 255, 255, 255, 255, 255, 128,
        ],
    )
    .unwrap();
    for _ in 0..3 {
        r.clear(&Background::Image(bg.clone()));
        assert_eq!(pixel(&r, 0, 0), [255, 0, 0, 255]);
        assert_eq!(pixel(&r, 3, 0), [0, 255, 0, 255]);
        assert_eq!(pixel(&r, 0, 3), [0, 0, 255, 255]);
        assert_eq!(pixel(&r, 3, 3), [255, 255, 255, 128]);
        r.draw(
            &mesh,
            &Texture::solid([9; 4]),
            &cam,
            &Light::default(),
            transform::identity(),
        )
        .unwrap();
        assert_eq!(r.image().as_ptr(), ptr);
    }
    // Same-size background: copied exactly.
    let same = Texture::new(4, 4, (0..64).collect()).unwrap();
    r.clear(&Background::Image(same.clone()));
    assert_eq!(r.image(), same.rgba());
    assert!(r.depth().iter().all(|z| z.is_infinite()));
}

#[test]
fn materials_select_textures() {
    let (w, h) = (20u32, 10u32);
    let mut pos = quad_at_depth(w, h, 0.0, 0.0, 10.0, 0.0);
    pos.extend(quad_at_depth(w, h, 10.0, 0.0, 10.0, 0.0));
    let uvs = [[0.5, 0.5]; 8];
    let tris = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];
    let mat = [0u16, 0, 1, 1];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: Some(&mat),
        occlusion: None,
        specular: None,
    };
    let (a, b) = (
        Texture::solid([255, 0, 0, 255]),
        Texture::solid([0, 255, 0, 255]),
    );
    // A fully transparent texture is cut out (alpha test).
    let clear = Texture::solid([0, 0, 255, 0]);
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    r.draw_with(
        &mesh,
        &[&a, &b],
        &pixel_camera(w, h),
        &unlit(),
        transform::identity(),
        &DrawOptions::default(),
    )
    .unwrap();
    assert_eq!(pixel(&r, 5, 5), [255, 0, 0, 255]);
    assert_eq!(pixel(&r, 15, 5), [0, 255, 0, 255]);
    r.clear(&Background::Color(BG));
    r.draw_with(
        &mesh,
        &[&a, &clear],
        &pixel_camera(w, h),
        &unlit(),
        transform::identity(),
        &DrawOptions::default(),
    )
    .unwrap();
    assert_eq!(pixel(&r, 15, 5), BG);
    assert!(r.depth()[5 * w as usize + 15].is_infinite());
}

/// Mean and worst difference, over the pixels the triangle `corners` covers in part,
/// between channel `channel` of the frame (0..1) and the part covered
/// ([`triangle_coverage`]).
fn coverage_error(r: &Renderer, corners: [[f32; 2]; 3], channel: usize) -> (f32, f32) {
    let (mut sum, mut n, mut worst) = (0.0f32, 0, 0.0f32);
    for j in 0..r.height() {
        for i in 0..r.width() {
            let c = triangle_coverage(corners, i, j);
            if c > 0.0 && c < 1.0 {
                let e = (pixel(r, i, j)[channel] as f32 / 255.0 - c).abs();
                sum += e;
                n += 1;
                worst = worst.max(e);
            }
        }
    }
    (sum / n as f32, worst)
}

/// The part of pixel `(i, j)` that the triangle `corners` (pixel coordinates) covers,
/// counted over 16 x 16 samples.
fn triangle_coverage(corners: [[f32; 2]; 3], i: u32, j: u32) -> f32 {
    let inside = |x: f32, y: f32| {
        let e = |a: [f32; 2], b: [f32; 2]| (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
        let s = [
            e(corners[0], corners[1]),
            e(corners[1], corners[2]),
            e(corners[2], corners[0]),
        ];
        s.iter().all(|&v| v >= 0.0) || s.iter().all(|&v| v <= 0.0)
    };
    let n = 16;
    let mut c = 0;
    for a in 0..n {
        for b in 0..n {
            let (x, y) = (
                i as f32 + (a as f32 + 0.5) / n as f32,
                j as f32 + (b as f32 + 0.5) / n as f32,
            );
            c += inside(x, y) as u32;
        }
    }
    c as f32 / (n * n) as f32
}

#[test]
fn a_smoothed_outline_carries_each_edge_pixels_coverage_in_its_alpha() {
    // A white triangle with slanted edges over a transparent background: after
    // `smooth_outline` every pixel's alpha is the part of it the triangle covers (measured
    // by 16 x 16 samples per pixel), within a small error; without it, 0 or 255.
    let (w, h) = (64u32, 48u32);
    let corners = [[6.3f32, 40.7], [57.2, 33.1], [21.9, 4.4]];
    // counter-clockwise as seen (y up), so front-facing
    let positions: Vec<[f32; 3]> = [corners[0], corners[1], corners[2]]
        .iter()
        .map(|p| at(w, h, p[0], p[1], 0.0))
        .collect();
    let uvs = [[0.0, 0.0]; 3];
    let triangles = [[0u32, 1, 2]];
    let mesh = Mesh {
        positions: &positions,
        normals: None,
        uvs: &uvs,
        triangles: &triangles,
        material: None,
        occlusion: None,
        specular: None,
    };
    let bg = Background::Color([0, 0, 0, 0]);
    let mut r = Renderer::new(w, h).unwrap();
    let tex = Texture::solid([255, 255, 255, 255]);
    let error = |r: &Renderer| coverage_error(r, corners, 3);
    r.clear(&bg);
    r.draw_with(
        &mesh,
        &[&tex],
        &pixel_camera(w, h),
        &unlit(),
        transform::identity(),
        &DrawOptions::default(),
    )
    .unwrap();
    let (plain, _) = error(&r);
    r.smooth_outline(&mesh, &bg);
    let (smooth, worst) = error(&r);
    println!("coverage error: {plain:.3} without, {smooth:.3} with (worst {worst:.3})");
    assert!(plain > 0.2, "{plain}");
    // measured: 0.204 without, 0.016 with (worst 0.26, at the corners)
    assert!(
        smooth < 0.04 && worst < 0.35,
        "mean {smooth}, worst {worst}"
    );
    // the colour stays white where the alpha is partial, inside is untouched
    let mid = pixel(&r, 28, 28);
    assert_eq!(mid, [255, 255, 255, 255]);
    for j in 0..h {
        for i in 0..w {
            let p = pixel(&r, i, j);
            if p[3] > 0 {
                assert_eq!(&p[..3], &[255, 255, 255], "({i}, {j})");
            }
        }
    }
}

/// A quad covering the whole `w x h` frame of [`pixel_camera`], facing it: positions
/// (bottom-left, bottom-right, top-right, top-left), uvs, triangles.
type Quad = ([[f32; 3]; 4], [[f32; 2]; 4], [[u32; 3]; 2]);

/// The [`Quad`] filling a `w x h` frame.
fn frame_quad(w: u32, h: u32) -> Quad {
    let (fw, fh) = (w as f32, h as f32);
    (
        [
            at(w, h, 0.0, fh, 0.0),
            at(w, h, fw, fh, 0.0),
            at(w, h, fw, 0.0, 0.0),
            at(w, h, 0.0, 0.0, 0.0),
        ],
        [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]],
        [[0, 1, 2], [0, 2, 3]],
    )
}

/// Per-vertex occlusion multiplies the lit colour in linear light and is interpolated
/// across the triangle: 0.25 on the left edge, 1 on the right, so the middle column gets
/// the linear colour times 0.625.
#[test]
fn occlusion_darkens_in_linear_light_interpolated_across_a_quad() {
    let (w, h) = (64u32, 16u32);
    let (pos, uvs, tris) = frame_quad(w, h);
    let occ = [0.25, 1.0, 1.0, 0.25];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: Some(&occ),
        specular: None,
    };
    let tex = Texture::solid([200, 200, 200, 255]);
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    r.draw(
        &mesh,
        &tex,
        &pixel_camera(w, h),
        &unlit(),
        transform::identity(),
    )
    .unwrap();
    let lin = srgb8_to_linear(200);
    for x in [0u32, 16, 32, 48, 63] {
        let t = (x as f32 + 0.5) / 64.0;
        let want = linear_to_srgb8(lin * (0.25 + 0.75 * t));
        let got = pixel(&r, x, 8)[0];
        assert!(
            got.abs_diff(want) <= 1,
            "column {x}: {got}, expected {want}"
        );
    }
    // A wrong length is refused, not read past.
    let short = [1.0f32; 3];
    let bad = Mesh {
        occlusion: Some(&short),
        specular: None,
        ..mesh
    };
    assert!(
        r.draw(
            &bad,
            &tex,
            &pixel_camera(w, h),
            &unlit(),
            transform::identity()
        )
        .is_err()
    );
}

/// The fill and rim lights add their Lambert terms, and the highlight adds white light
/// scaled by the mesh's per-vertex specular factor: on a quad facing the camera with every
/// light straight ahead, each pixel is `texture (ambient + key + fill + rim) + k s`.
#[test]
fn fill_rim_and_highlight_add_up_in_linear_light() {
    let (w, h) = (32u32, 16u32);
    let (pos, uvs, tris) = frame_quad(w, h);
    let spec = [0.5f32; 4];
    let mesh = Mesh {
        positions: &pos,
        normals: None,
        uvs: &uvs,
        triangles: &tris,
        material: None,
        occlusion: None,
        specular: Some(&spec),
    };
    let tex = Texture::solid([120, 90, 60, 255]);
    let light = Light {
        fill: [0.1; 3],
        fill_direction: [0.0, 0.0, 2.0],
        rim: [0.05; 3],
        rim_direction: [0.0, 0.0, 1.0],
        specular: 0.2,
        ..Light::new([0.0, 0.0, 1.0], 0.4, 0.2)
    };
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&Background::Color(BG));
    r.draw(
        &mesh,
        &tex,
        &pixel_camera(w, h),
        &light,
        transform::identity(),
    )
    .unwrap();
    let got = pixel(&r, 16, 8);
    for (k, c) in [120u8, 90, 60].into_iter().enumerate() {
        let want = linear_to_srgb8(srgb8_to_linear(c) * (0.2 + 0.4 + 0.1 + 0.05) + 0.2 * 0.5);
        assert!(
            got[k].abs_diff(want) <= 1,
            "channel {k}: {}, expected {want}",
            got[k]
        );
    }
    // Fill and rim from behind add nothing; the key 60 degrees off the normal gives half its
    // light, and the half vector, 30 degrees off, cos^16 30 = 0.1 of the peak highlight.
    let light = Light {
        fill_direction: [0.0, 0.0, -1.0],
        rim_direction: [0.0, 0.0, -1.0],
        direction: [0.0, 3f32.sqrt(), 1.0],
        ..light
    };
    r.clear(&Background::Color(BG));
    r.draw(
        &mesh,
        &tex,
        &pixel_camera(w, h),
        &light,
        transform::identity(),
    )
    .unwrap();
    let got = pixel(&r, 16, 8);
    let half = 30f32.to_radians().cos().powi(16) * 0.2 * 0.5;
    for (k, c) in [120u8, 90, 60].into_iter().enumerate() {
        let want = linear_to_srgb8(srgb8_to_linear(c) * (0.2 + 0.4 * 0.5) + half);
        assert!(
            got[k].abs_diff(want) <= 1,
            "channel {k}: {}, expected {want}",
            got[k]
        );
    }
}

#[test]
fn smoothed_interior_edges_blend_each_pixel_by_its_coverage() {
    // A white triangle in front of a black quad that fills the frame (so its edges are
    // inside the drawing, not its outline): after `smooth_interior_edges` each pixel the
    // triangle's edges cross is grey by the part of it the triangle covers (16 x 16
    // samples per pixel), within a small error; without it, black or white. The outline
    // pass leaves these edges alone.
    let (w, h) = (64u32, 48u32);
    let corners = [[6.3f32, 40.7], [57.2, 33.1], [21.9, 4.4]];
    let mut positions: Vec<[f32; 3]> = corners.iter().map(|p| at(w, h, p[0], p[1], 1.0)).collect();
    for p in [[-4.0, 52.0], [68.0, 52.0], [68.0, -4.0], [-4.0, -4.0]] {
        positions.push(at(w, h, p[0], p[1], 0.0));
    }
    let uvs = [[0.5, 0.5]; 7];
    let triangles = [[0u32, 1, 2], [3, 4, 5], [3, 5, 6]];
    let material = [0u16, 1, 1];
    let mesh = Mesh {
        positions: &positions,
        normals: None,
        uvs: &uvs,
        triangles: &triangles,
        material: Some(&material),
        occlusion: None,
        specular: None,
    };
    let bg = Background::Color([0, 0, 255, 255]);
    let white = Texture::solid([255, 255, 255, 255]);
    let black = Texture::solid([0, 0, 0, 255]);
    let error = |r: &Renderer| coverage_error(r, corners, 0);
    let mut r = Renderer::new(w, h).unwrap();
    r.clear(&bg);
    r.draw_with(
        &mesh,
        &[&white, &black],
        &pixel_camera(w, h),
        &unlit(),
        transform::identity(),
        &DrawOptions::default(),
    )
    .unwrap();
    let (plain, _) = error(&r);
    r.smooth_outline(&mesh, &bg);
    assert_eq!(
        error(&r).0,
        plain,
        "the outline pass changed an interior edge"
    );
    r.smooth_interior_edges(&mesh);
    let (smooth, worst) = error(&r);
    println!("coverage error: {plain:.3} without, {smooth:.3} with (worst {worst:.3})");
    assert!(plain > 0.2, "{plain}");
    // measured: 0.204 without, 0.016 with (worst 0.26, at the corners)
    assert!(
        smooth < 0.04 && worst < 0.35,
        "mean {smooth}, worst {worst}"
    );
    // grey, not coloured; the triangle's middle and the quad's far corner untouched
    for j in 0..h {
        for i in 0..w {
            let p = pixel(&r, i, j);
            assert!(
                p[0] == p[1] && p[1] == p[2] && p[3] == 255,
                "({i}, {j}): {p:?}"
            );
        }
    }
    assert_eq!(pixel(&r, 28, 28), [255, 255, 255, 255]);
    assert_eq!(pixel(&r, 62, 2), [0, 0, 0, 255]);
}

#[test]
fn frames_restored_from_a_kept_layer_match_frames_drawn_whole() {
    // A still backdrop drawn once and kept, a sphere moving across it: each frame restores
    // the layer (copying back only what the last frame drew on) and draws the sphere, and
    // must equal a frame cleared and drawn whole, anti-aliased edges included.
    let (w, h) = (160u32, 96u32);
    let (sphere_pos, sphere_uv, sphere_tris) = sphere(12, 16);
    let n = sphere_pos.len() as u32;
    let mut uvs = sphere_uv;
    uvs.extend([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]]);
    let backdrop = [[n, n + 2, n + 1], [n, n + 3, n + 2]];
    let all: Vec<[u32; 3]> = sphere_tris.iter().chain(&backdrop).copied().collect();
    let texture = checker(64, 8, [200, 40, 40, 255], [30, 160, 90, 255]);
    let bg = Background::Color([10, 20, 30, 255]);
    let camera = pixel_camera(w, h);
    let light = Light::new([0.3, 0.4, 1.0], 0.3, 0.7);
    let draw = |r: &mut Renderer, positions: &[[f32; 3]], triangles: &[[u32; 3]]| {
        let mesh = Mesh {
            positions,
            normals: None,
            uvs: &uvs,
            triangles,
            material: None,
            occlusion: None,
            specular: None,
        };
        r.draw_with(
            &mesh,
            &[&texture],
            &camera,
            &light,
            transform::identity(),
            &DrawOptions::default(),
        )
        .unwrap();
    };
    let smooth = |r: &mut Renderer, positions: &[[f32; 3]]| {
        let mesh = Mesh {
            positions,
            normals: None,
            uvs: &uvs,
            triangles: &all,
            material: None,
            occlusion: None,
            specular: None,
        };
        r.smooth_interior_edges(&mesh);
        r.smooth_outline(&mesh, &bg);
    };
    let scene = |k: usize| {
        let (cx, cy) = (20.0 + 30.0 * k as f32, 30.0 + 9.0 * k as f32);
        let mut p: Vec<[f32; 3]> = sphere_pos
            .iter()
            .map(|v| at(w, h, cx + 14.0 * v[0], cy - 14.0 * v[1], 4.0 * v[2]))
            .collect();
        // the backdrop: a card behind, off the frame's right and bottom edges
        for q in [[60.3, 10.6], [170.0, 6.2], [170.0, 100.0], [52.7, 100.0]] {
            p.push(at(w, h, q[0], q[1], -30.0));
        }
        p
    };
    let mut kept = Renderer::new(w, h).unwrap();
    kept.clear(&bg);
    draw(&mut kept, &scene(0), &backdrop);
    let layer = kept.layer();
    for k in 0..5 {
        let positions = scene(k);
        kept.restore(&layer).unwrap();
        draw(&mut kept, &positions, &sphere_tris);
        smooth(&mut kept, &positions);
        let mut whole = Renderer::new(w, h).unwrap();
        whole.clear(&bg);
        draw(&mut whole, &positions, &all);
        smooth(&mut whole, &positions);
        let differ = kept
            .image()
            .chunks_exact(4)
            .zip(whole.image().chunks_exact(4))
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(differ, 0, "frame {k}: {differ} pixels differ");
        // the sphere is in the frame, over the backdrop where they cross
        let drawn = whole.depth().iter().filter(|d| d.is_finite()).count();
        assert!(drawn > 1500, "frame {k}: {drawn} pixels drawn");
        assert!(
            kept.depth() == whole.depth(),
            "frame {k}: the depths differ"
        );
    }
}
