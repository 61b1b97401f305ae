//! Overlays for checking the mesh indices by eye (`cargo test -p omokage-landmarks -- --ignored
//! draw_mesh_indices`), written to `$OMOKAGE_LANDMARKS_DEBUG` (default: a folder in the system temporary directory).

use std::path::PathBuf;

use crate::{Image, Models};

const FONT: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

pub(crate) struct Canvas {
    pub w: u32,
    pub h: u32,
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// The region `[x0, x0 + w / zoom) x [y0, ..)` of a photo, enlarged `zoom` times.
    pub fn zoom(img: &Image<'_>, x0: f64, y0: f64, w: u32, h: u32, zoom: f64) -> Canvas {
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for j in 0..h {
            for i in 0..w {
                let x = x0 + (i as f64 + 0.5) / zoom;
                let y = y0 + (j as f64 + 0.5) / zoom;
                let m = crate::sample::Affine {
                    origin: [x - 0.5, y - 0.5],
                    du: [1.0, 0.0],
                    dv: [0.0, 1.0],
                };
                let s =
                    crate::sample::warp(img, 1, 1, &m, crate::sample::Border::Replicate, 1.0, 0.0);
                rgb.extend(s.iter().map(|v| v.round().clamp(0.0, 255.0) as u8));
            }
        }
        Canvas { w, h, rgb }
    }

    /// Stretches the contrast to the full range.
    pub fn stretch(&mut self) {
        let lo = *self.rgb.iter().min().unwrap() as f32;
        let hi = *self.rgb.iter().max().unwrap() as f32;
        for v in &mut self.rgb {
            *v = ((*v as f32 - lo) / (hi - lo).max(1.0) * 255.0) as u8;
        }
    }

    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.w && (y as u32) < self.h {
            let k = ((y as u32 * self.w + x as u32) * 3) as usize;
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    pub fn dot(&mut self, x: f64, y: f64, r: i64, c: [u8; 3]) {
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(x.round() as i64 + dx, y.round() as i64 + dy, c);
                }
            }
        }
    }

    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], c: [u8; 3]) {
        let n = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
        for k in 0..=n {
            let t = k as f64 / n as f64;
            self.put(
                (a[0] + t * (b[0] - a[0])).round() as i64,
                (a[1] + t * (b[1] - a[1])).round() as i64,
                c,
            );
        }
    }

    pub fn text(&mut self, x: f64, y: f64, s: &str, scale: i64, c: [u8; 3]) {
        let (x, y) = (x.round() as i64, y.round() as i64);
        for (n, ch) in s.chars().enumerate() {
            let Some(d) = ch.to_digit(10) else { continue };
            for (row, bits) in FONT[d as usize].iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                self.put(
                                    x + (n as i64 * 4 + col) * scale + sx,
                                    y + row as i64 * scale + sy,
                                    c,
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    pub fn save(&self, name: &str) {
        let dir = PathBuf::from(
            std::env::var_os("OMOKAGE_LANDMARKS_DEBUG")
                .unwrap_or_else(|| std::env::temp_dir().join("omokage-landmarks-debug").into()),
        );
        std::fs::create_dir_all(&dir).unwrap();
        image::save_buffer(
            dir.join(name),
            &self.rgb,
            self.w,
            self.h,
            image::ColorType::Rgb8,
        )
        .unwrap();
    }
}

pub(crate) fn models() -> Models {
    let files = omokage_data::Cache::new(None)
        .and_then(|c| c.face_models(&omokage_data::StderrProgress::new()))
        .unwrap();
    Models::load(&files.detector, &files.mesh, &files.segmentation).unwrap()
}

pub(crate) fn astronaut() -> (u32, u32, Vec<u8>) {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../omokage/tests/data/astronaut.jpg"
    );
    let img = image::open(p).unwrap().to_rgb8();
    (img.width(), img.height(), img.into_raw())
}

#[test]
#[ignore = "writes PNGs for a human to look at"]
fn draw_mesh_indices() {
    let models = models();
    let (w, h, rgb) = astronaut();
    let img = Image::new(w, h, &rgb).unwrap();
    let a = models.analyse(img).unwrap();
    eprintln!("faces {:?}", a.faces);
    eprintln!("presence {}", a.presence);
    // Regions of the face (photo pixels) and zooms.
    let regions = [
        ("mesh_eyes.png", 180.0, 80.0, 90.0, 35.0, 16.0),
        ("mesh_nose.png", 200.0, 105.0, 50.0, 35.0, 24.0),
        ("mesh_mouth.png", 195.0, 130.0, 60.0, 30.0, 20.0),
        ("mesh_lower.png", 170.0, 130.0, 110.0, 70.0, 10.0),
        ("mesh_upper.png", 165.0, 40.0, 120.0, 75.0, 10.0),
        ("chin_plain.png", 170.0, 130.0, 110.0, 85.0, 8.0),
        ("jaw_plain.png", 180.0, 140.0, 60.0, 55.0, 14.0),
    ];
    let hand: std::collections::BTreeMap<String, [f64; 2]> = {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../omokage/tests/data/astronaut.points.json"
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        serde_json::from_value(v["points"].clone()).unwrap()
    };
    for i in [
        1usize, 4, 19, 94, 2, 129, 64, 98, 48, 358, 294, 327, 278, 0, 13, 14, 17, 152, 175, 199,
    ] {
        eprintln!("mesh {i}: {:?}", a.mesh[i]);
    }
    for (name, x0, y0, rw, rh, z) in regions {
        let mut c = Canvas::zoom(&img, x0, y0, (rw * z) as u32, (rh * z) as u32, z);
        c.stretch();
        for p in hand.values() {
            let (x, y) = ((p[0] - x0) * z, (p[1] - y0) * z);
            c.line([x - 8.0, y], [x + 8.0, y], [255, 0, 0]);
            c.line([x, y - 8.0], [x, y + 8.0], [255, 0, 0]);
        }
        let plain = name.contains("plain");
        for (i, p) in a.mesh.iter().enumerate() {
            let (x, y) = ((p[0] - x0) * z, (p[1] - y0) * z);
            if plain {
                if crate::mesh::FACE_OVAL.contains(&i) {
                    c.dot(x, y, 2, [0, 255, 0]);
                }
                continue;
            }
            c.dot(x, y, 2, [0, 255, 0]);
            c.text(x + 3.0, y - 4.0, &i.to_string(), 2, [255, 255, 0]);
        }
        c.save(name);
    }
    // The whole face with the oval as a polyline and the detection keypoints.
    let z = 4.0;
    let (x0, y0) = (130.0, 0.0);
    let mut c = Canvas::zoom(&img, x0, y0, 800, 1000, z);
    let to = |p: [f64; 2]| [(p[0] - x0) * z, (p[1] - y0) * z];
    for k in 0..crate::mesh::FACE_OVAL.len() {
        let a0 = a.mesh[crate::mesh::FACE_OVAL[k]];
        let a1 = a.mesh[crate::mesh::FACE_OVAL[(k + 1) % crate::mesh::FACE_OVAL.len()]];
        c.line(to([a0[0], a0[1]]), to([a1[0], a1[1]]), [0, 255, 255]);
    }
    for (k, kp) in a.face.keypoints.iter().enumerate() {
        let [x, y] = to(*kp);
        c.dot(x, y, 4, [255, 0, 0]);
        c.text(x + 5.0, y, &k.to_string(), 3, [255, 0, 0]);
    }
    for i in [33usize, 263, 454, 234] {
        let p = a.mesh[i];
        let [x, y] = to([p[0], p[1]]);
        c.dot(x, y, 4, [255, 0, 255]);
        c.text(x + 5.0, y, &i.to_string(), 3, [255, 0, 255]);
    }
    // The silhouette's outline.
    for j in 0..1000 {
        for i in 0..800 {
            let (x, y) = (x0 + (i as f64 + 0.5) / z, y0 + (j as f64 + 0.5) / z);
            let m = a.mask.at(x, y);
            let r = a.mask.at(x + 1.0 / z, y);
            let d = a.mask.at(x, y + 1.0 / z);
            if (m - 0.5) * (r - 0.5) < 0.0 || (m - 0.5) * (d - 0.5) < 0.0 {
                c.put(i, j as i64, [255, 128, 0]);
            }
        }
    }
    c.save("mesh_face.png");

    // The named points (green) against the hand-placed ones (red).
    let found = models.front(img).unwrap();
    let mut c = Canvas::zoom(&img, x0, y0, 800, 1000, z);
    for p in hand.values() {
        let [x, y] = to(*p);
        c.line([x - 6.0, y], [x + 6.0, y], [255, 0, 0]);
        c.line([x, y - 6.0], [x, y + 6.0], [255, 0, 0]);
    }
    for p in found.points.values() {
        let [x, y] = to([p.x, p.y]);
        c.dot(x, y, 3, [0, 255, 0]);
    }
    c.save("points_front.png");
    eprintln!("{}", found.to_points_json("astronaut.jpg"));
}
