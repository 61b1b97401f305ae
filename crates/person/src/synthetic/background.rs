//! Procedural, seeded photo backgrounds: a room, an outdoor scene, a plain wall. Everything
//! behind the subject is out of focus, so shapes have soft edges instead of being blurred.
//! Colours are computed in linear light.

use omokage_render::srgb8_to_linear;

use super::rng::{Rng, hash3};

/// What is behind the person.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BackgroundKind {
    /// A room: walls (sometimes a corner or the ceiling), a light falloff, furniture,
    /// windows, pictures, shelves, lamps, plants, all out of focus.
    Room,
    /// Outdoors: sky, trees, buildings, ground, bokeh, far away and very blurred.
    Outdoor,
    /// A plain wall close behind the person (an ID-photo setting): one colour with a
    /// lighting gradient, a plaster texture and sometimes an object at the edge; the person
    /// casts a soft shadow on it.
    Wall,
}

impl BackgroundKind {
    /// All kinds.
    pub const ALL: [BackgroundKind; 3] = [
        BackgroundKind::Room,
        BackgroundKind::Outdoor,
        BackgroundKind::Wall,
    ];
}

type Rgb = [f32; 3];

fn lin(c: [u8; 3]) -> Rgb {
    c.map(srgb8_to_linear)
}

fn scale(c: Rgb, s: f32) -> Rgb {
    c.map(|v| v * s)
}

fn mix(a: Rgb, b: Rgb, t: f32) -> Rgb {
    std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A palette colour with a little hue and brightness jitter.
fn jitter(rng: &mut Rng, c: [u8; 3], hue: f32, bright: f32) -> Rgb {
    let b = 1.0 + rng.range(-bright, bright);
    let c = lin(c);
    std::array::from_fn(|k| (c[k] * b * (1.0 + rng.range(-hue, hue))).max(0.0))
}

fn pick<T: Copy>(rng: &mut Rng, xs: &[T]) -> T {
    xs[rng.index(xs.len())]
}

/// A jittered colour from a palette.
fn pj(rng: &mut Rng, palette: &[[u8; 3]], hue: f32, bright: f32) -> Rgb {
    let c = pick(rng, palette);
    jitter(rng, c, hue, bright)
}

const WALLS: [[u8; 3]; 14] = [
    [232, 226, 214],
    [240, 238, 232],
    [214, 206, 190],
    [196, 205, 212],
    [200, 210, 196],
    [222, 212, 180],
    [235, 215, 200],
    [205, 190, 175],
    [170, 172, 176],
    [150, 132, 110],
    [120, 128, 140],
    [226, 200, 178],
    [188, 200, 222],
    [208, 186, 190],
];

const PLAIN_WALLS: [[u8; 3]; 10] = [
    [244, 244, 240],
    [228, 230, 232],
    [205, 210, 214],
    [178, 196, 220],
    [225, 214, 196],
    [232, 206, 186],
    [206, 220, 200],
    [160, 165, 170],
    [130, 150, 175],
    [215, 196, 170],
];

const WOODS: [[u8; 3]; 6] = [
    [120, 80, 50],
    [150, 105, 70],
    [90, 60, 40],
    [180, 140, 100],
    [200, 170, 130],
    [60, 45, 35],
];

const FABRICS: [[u8; 3]; 12] = [
    [90, 95, 110],
    [140, 60, 55],
    [60, 80, 60],
    [180, 170, 150],
    [70, 70, 75],
    [40, 60, 100],
    [160, 120, 80],
    [200, 190, 175],
    [110, 90, 120],
    [30, 30, 35],
    [190, 150, 60],
    [100, 140, 150],
];

const BRIGHT: [[u8; 3]; 10] = [
    [200, 60, 50],
    [60, 110, 180],
    [230, 190, 60],
    [70, 150, 90],
    [220, 130, 60],
    [150, 80, 150],
    [240, 240, 235],
    [40, 40, 50],
    [90, 180, 190],
    [210, 120, 140],
];

const GREENS: [[u8; 3]; 6] = [
    [60, 100, 40],
    [90, 130, 50],
    [40, 75, 35],
    [120, 150, 70],
    [70, 110, 80],
    [140, 160, 90],
];

/// A linear RGB image with soft-edged drawing.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<Rgb>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Canvas {
            w,
            h,
            px: vec![[0.0; 3]; w * h],
        }
    }

    fn fill(&mut self, f: impl Fn(f32, f32) -> Rgb) {
        for y in 0..self.h {
            for x in 0..self.w {
                self.px[y * self.w + x] = f(x as f32 + 0.5, y as f32 + 0.5);
            }
        }
    }

    /// Blends `colour(x, y)` with opacity `alpha * coverage(x, y)` over the pixels of the
    /// box `[x0, x1] x [y0, y1]` (pixels).
    fn paint(
        &mut self,
        bbox: [f32; 4],
        alpha: f32,
        coverage: impl Fn(f32, f32) -> f32,
        colour: impl Fn(f32, f32) -> Rgb,
    ) {
        let [x0, y0, x1, y1] = bbox;
        let xa = (x0.floor().max(0.0) as usize).min(self.w);
        let xb = (x1.ceil().max(0.0) as usize).min(self.w);
        let ya = (y0.floor().max(0.0) as usize).min(self.h);
        let yb = (y1.ceil().max(0.0) as usize).min(self.h);
        for y in ya..yb {
            for x in xa..xb {
                let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
                let a = alpha * coverage(fx, fy);
                if a <= 0.0 {
                    continue;
                }
                let c = colour(fx, fy);
                let p = &mut self.px[y * self.w + x];
                *p = mix(*p, c, a.min(1.0));
            }
        }
    }

    /// A rectangle with edges softened over `blur` pixels.
    fn rect(&mut self, r: [f32; 4], blur: f32, alpha: f32, colour: impl Fn(f32, f32) -> Rgb) {
        let b = blur.max(0.5);
        let [x0, y0, x1, y1] = r;
        self.paint(
            [x0 - b, y0 - b, x1 + b, y1 + b],
            alpha,
            |x, y| {
                smoothstep(-b, b, (x - x0).min(x1 - x)) * smoothstep(-b, b, (y - y0).min(y1 - y))
            },
            colour,
        );
    }

    /// An ellipse with its edge softened over `blur` pixels.
    #[allow(clippy::too_many_arguments)]
    fn ellipse(
        &mut self,
        c: [f32; 2],
        rx: f32,
        ry: f32,
        blur: f32,
        alpha: f32,
        colour: impl Fn(f32, f32) -> Rgb,
    ) {
        let b = blur.max(0.5);
        let (rx, ry) = (rx.max(0.5), ry.max(0.5));
        let m = rx.min(ry);
        self.paint(
            [c[0] - rx - b, c[1] - ry - b, c[0] + rx + b, c[1] + ry + b],
            alpha,
            |x, y| {
                let d = (((x - c[0]) / rx).powi(2) + ((y - c[1]) / ry).powi(2)).sqrt();
                smoothstep(b, -b, (d - 1.0) * m)
            },
            colour,
        );
    }

    /// Multiplies every pixel by `f(x, y)`.
    fn modulate(&mut self, f: impl Fn(f32, f32) -> f32) {
        for y in 0..self.h {
            for x in 0..self.w {
                let s = f(x as f32 + 0.5, y as f32 + 0.5);
                let p = &mut self.px[y * self.w + x];
                *p = scale(*p, s);
            }
        }
    }
}

/// Smooth value noise in about `[-1, 1]` with `octaves` octaves, the first with a cell of
/// `cell` pixels.
fn fbm(x: f32, y: f32, cell: f32, octaves: u32, seed: u64) -> f32 {
    let mut sum = 0.0;
    let mut amp = 1.0;
    let mut norm = 0.0;
    let mut c = cell.max(1.0);
    for o in 0..octaves {
        let (u, v) = (x / c, y / c);
        let (i, j) = (u.floor(), v.floor());
        let (fu, fv) = (u - i, v - j);
        let (i, j) = (i as i32, j as i32);
        let s = seed.wrapping_add(o as u64 * 7919);
        let a = hash3(i, j, s);
        let b = hash3(i + 1, j, s);
        let cc = hash3(i, j + 1, s);
        let d = hash3(i + 1, j + 1, s);
        let su = fu * fu * (3.0 - 2.0 * fu);
        let sv = fv * fv * (3.0 - 2.0 * fv);
        let n = a + (b - a) * su + (cc - a) * sv + (a - b - cc + d) * su * sv;
        sum += amp * (2.0 * n - 1.0);
        norm += amp;
        amp *= 0.5;
        c *= 0.5;
    }
    sum / norm
}

/// The background of `kind` for seed `seed`, `w x h` pixels, linear RGB (values may exceed
/// 1 where a window or the sky is overexposed), rows top to bottom.
pub(crate) fn background_linear(kind: BackgroundKind, seed: u64, w: u32, h: u32) -> Vec<Rgb> {
    let mut rng = Rng::new(seed, 0xB6);
    let mut c = Canvas::new(w as usize, h as usize);
    match kind {
        BackgroundKind::Room => room(&mut c, &mut rng),
        BackgroundKind::Outdoor => outdoor(&mut c, &mut rng),
        BackgroundKind::Wall => wall(&mut c, &mut rng),
    }
    c.px
}

/// The background of `kind` for seed `seed` as `w x h` sRGB RGB8 pixels, rows top to
/// bottom: what [`photograph_shot`](super::photograph_shot) puts behind the person (before
/// the person's shadow, lens softness, noise and JPEG).
pub fn background_rgb(kind: BackgroundKind, seed: u64, w: u32, h: u32) -> Vec<u8> {
    background_linear(kind, seed, w, h)
        .iter()
        .flat_map(|p| p.map(omokage_render::linear_to_srgb8))
        .collect()
}

/// Lighting across a scene: a radial falloff from a light position and a vertical
/// gradient.
fn light_falloff(c: &mut Canvas, rng: &mut Rng, strength: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let (lx, ly) = (rng.range(-0.2, 1.2) * w, rng.range(-0.3, 0.6) * h);
    let k = rng.range(0.3, 1.0) * strength;
    let g = rng.range(-0.3, 0.15);
    let diag = (w * w + h * h).sqrt();
    c.modulate(|x, y| {
        let d = ((x - lx).powi(2) + (y - ly).powi(2)).sqrt() / diag;
        (1.0 + k * (1.0 - d).max(0.0).powi(2) - 0.5 * k) * (1.0 + g * (y / h - 0.5))
    });
}

/// Plaster, paint and general low-frequency unevenness, plus a finer grain.
fn texture(c: &mut Canvas, rng: &mut Rng, amp: f32, cell: f32) {
    let s1 = rng.next_u64();
    let s2 = rng.next_u64();
    let fine = rng.range(0.005, 0.02);
    c.modulate(|x, y| {
        1.0 + amp * fbm(x, y, cell, 4, s1) + fine * fbm(x, y, cell * 0.06 + 1.5, 2, s2)
    });
}

fn room(c: &mut Canvas, rng: &mut Rng) {
    let (w, h) = (c.w as f32, c.h as f32);
    let s = w.min(h);
    let wall = pj(rng, &WALLS, 0.05, 0.15);
    let other = mix(
        scale(wall, rng.range(0.6, 0.88)),
        pj(rng, &WALLS, 0.05, 0.1),
        0.3,
    );
    let corner = rng
        .chance(0.55)
        .then(|| (rng.range(0.05, 0.95) * w, rng.chance(0.5)));
    let ceiling = rng
        .chance(0.25)
        .then(|| (rng.range(0.02, 0.14) * h, scale(wall, rng.range(1.0, 1.15))));
    let edge = s * 0.004;
    c.fill(|x, y| {
        let mut col = wall;
        if let Some((xc, left)) = corner {
            let t = smoothstep(-edge, edge, if left { xc - x } else { x - xc });
            col = mix(col, other, t);
        }
        if let Some((yc, cc)) = ceiling {
            col = mix(col, cc, smoothstep(edge, -edge, y - yc));
        }
        col
    });
    let objects = 2 + rng.index(5);
    for _ in 0..objects {
        let blur = s * rng.range(0.004, 0.025);
        match rng.index(8) {
            0 => door(c, rng, blur),
            1 => picture(c, rng, blur),
            2 => window(c, rng, blur),
            3 => shelf(c, rng, blur),
            4 => lamp(c, rng, blur),
            5 => plant(c, rng, blur),
            6 => sofa(c, rng, blur),
            _ => curtain(c, rng, blur),
        }
    }
    light_falloff(c, rng, 0.6);
    let amp = rng.range(0.02, 0.06);
    let cell = s * rng.range(0.15, 0.4);
    texture(c, rng, amp, cell);
}

fn door(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let dw = rng.range(0.18, 0.32) * w;
    let x0 = rng.range(-0.1, 0.95) * w;
    let y0 = rng.range(0.02, 0.25) * h;
    let col = if rng.chance(0.5) {
        pj(rng, &WOODS, 0.05, 0.15)
    } else {
        jitter(rng, [235, 233, 228], 0.03, 0.1)
    };
    let frame = scale(col, 0.85);
    c.rect(
        [x0 - 0.02 * w, y0 - 0.02 * w, x0 + dw + 0.02 * w, h * 1.1],
        blur,
        1.0,
        |_, _| frame,
    );
    c.rect([x0, y0, x0 + dw, h * 1.1], blur, 1.0, |_, _| col);
    // panels
    let inset = 0.03 * w;
    let ph = (h - y0) * 0.35;
    for k in 0..2 {
        let py = y0 + inset + k as f32 * (ph + inset);
        c.rect(
            [x0 + inset, py, x0 + dw - inset, py + ph],
            blur,
            0.5,
            |_, _| scale(col, 0.88),
        );
    }
    let hx = if rng.chance(0.5) {
        x0 + 0.85 * dw
    } else {
        x0 + 0.15 * dw
    };
    let metal = jitter(rng, [180, 175, 160], 0.05, 0.2);
    c.ellipse(
        [hx, y0 + 0.55 * (h - y0)],
        0.012 * w,
        0.012 * w,
        blur,
        1.0,
        |_, _| metal,
    );
}

fn picture(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let pw = rng.range(0.1, 0.3) * w;
    let ph = pw * rng.range(0.6, 1.4);
    let x0 = rng.range(-0.05, 0.95) * w;
    let y0 = rng.range(0.02, 0.5) * h;
    let frame = if rng.chance(0.5) {
        pj(rng, &WOODS, 0.05, 0.2)
    } else {
        pj(
            rng,
            &[[30, 30, 30], [240, 240, 236], [190, 160, 90]],
            0.03,
            0.1,
        )
    };
    c.rect([x0, y0, x0 + pw, y0 + ph], blur, 1.0, |_, _| frame);
    let m = 0.08 * pw;
    let a = pj(rng, &BRIGHT, 0.1, 0.2);
    let b = pj(rng, &BRIGHT, 0.1, 0.2);
    let (ix0, iy0, ix1, iy1) = (x0 + m, y0 + m, x0 + pw - m, y0 + ph - m);
    c.rect([ix0, iy0, ix1, iy1], blur, 1.0, |x, y| {
        mix(
            a,
            b,
            ((x - ix0) / (ix1 - ix0) * 0.5 + (y - iy0) / (iy1 - iy0) * 0.5).clamp(0.0, 1.0),
        )
    });
    let d = pj(rng, &BRIGHT, 0.1, 0.2);
    let r = rng.range(0.1, 0.3) * pw;
    c.ellipse(
        [rng.range(ix0, ix1), rng.range(iy0, iy1)],
        r,
        r * rng.range(0.5, 1.5),
        blur,
        0.8,
        |_, _| d,
    );
}

fn window(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let ww = rng.range(0.2, 0.45) * w;
    let wh = rng.range(0.3, 0.55) * h;
    let x0 = rng.range(-0.1, 0.9) * w;
    let y0 = rng.range(0.0, 0.3) * h;
    let frame = jitter(rng, [236, 236, 232], 0.03, 0.1);
    let fm = 0.025 * ww.min(wh);
    c.rect(
        [x0 - fm, y0 - fm, x0 + ww + fm, y0 + wh + fm],
        blur,
        1.0,
        |_, _| frame,
    );
    let bright = rng.range(1.1, 2.2);
    let sky = scale(jitter(rng, [205, 222, 240], 0.05, 0.05), bright);
    let green = scale(pj(rng, &GREENS, 0.1, 0.2), bright * 0.9);
    let horizon = rng.range(0.4, 1.2);
    c.rect([x0, y0, x0 + ww, y0 + wh], blur, 1.0, |_, y| {
        let t = (y - y0) / wh;
        mix(sky, green, smoothstep(horizon - 0.15, horizon + 0.15, t))
    });
    if rng.chance(0.7) {
        let bar = fm * 0.8;
        let mx = x0 + ww / 2.0;
        c.rect([mx - bar, y0, mx + bar, y0 + wh], blur, 1.0, |_, _| frame);
        if rng.chance(0.5) {
            let my = y0 + wh * rng.range(0.35, 0.5);
            c.rect([x0, my - bar, x0 + ww, my + bar], blur, 1.0, |_, _| frame);
        }
    }
    if rng.chance(0.5) {
        // a curtain beside it
        let cw = ww * rng.range(0.2, 0.35);
        let col = pj(rng, &FABRICS, 0.05, 0.2);
        let cx = if rng.chance(0.5) {
            x0 - cw * 0.6
        } else {
            x0 + ww - cw * 0.4
        };
        let f = rng.range(0.05, 0.15);
        c.rect(
            [cx, y0 - fm * 2.0, cx + cw, y0 + wh * 1.3],
            blur,
            1.0,
            |x, _| scale(col, 0.85 + 0.15 * (x * f).sin()),
        );
    }
}

fn shelf(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let sw = rng.range(0.2, 0.5) * w;
    let x0 = rng.range(-0.2, 0.9) * w;
    let y0 = rng.range(0.05, 0.5) * h;
    let rows = 2 + rng.index(4);
    let rh = rng.range(0.08, 0.14) * h;
    let wood = pj(rng, &WOODS, 0.05, 0.2);
    let back = scale(wood, 0.55);
    let y1 = y0 + rows as f32 * rh;
    c.rect([x0, y0, x0 + sw, y1], blur, 1.0, |_, _| back);
    let t = 0.012 * h;
    for r in 0..rows {
        let by = y0 + (r + 1) as f32 * rh;
        let mut x = x0 + t;
        while x < x0 + sw - t {
            let bw = rng.range(0.008, 0.03) * w;
            let bh = rh * rng.range(0.55, 0.9);
            if rng.chance(0.85) {
                let col = pj(rng, &BRIGHT, 0.1, 0.35);
                let col = scale(col, 0.7);
                c.rect(
                    [x, by - bh, (x + bw).min(x0 + sw - t), by],
                    blur * 0.6,
                    1.0,
                    |_, _| col,
                );
            }
            x += bw;
        }
        c.rect(
            [x0, by - t * 0.5, x0 + sw, by + t * 0.5],
            blur * 0.6,
            1.0,
            |_, _| wood,
        );
    }
    c.rect([x0, y0 - t, x0 + sw, y0], blur, 1.0, |_, _| wood);
}

fn lamp(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let s = w.min(h);
    let x = rng.range(0.0, 1.0) * w;
    let y = rng.range(0.1, 0.6) * h;
    let warm = jitter(rng, [255, 226, 180], 0.03, 0.0);
    let r = rng.range(0.08, 0.2) * s;
    let glow = rng.range(0.3, 0.7);
    c.paint(
        [x - 2.0 * r, y - 2.0 * r, x + 2.0 * r, y + 2.0 * r],
        1.0,
        |px, py| {
            let d2 = ((px - x).powi(2) + (py - y).powi(2)) / (r * r);
            glow * (-d2).exp()
        },
        |_, _| scale(warm, 1.6),
    );
    let shade = jitter(rng, [235, 220, 190], 0.05, 0.1);
    let sw = rng.range(0.04, 0.08) * s;
    c.rect(
        [x - sw, y - sw * 0.7, x + sw, y + sw * 0.7],
        blur,
        1.0,
        |_, _| scale(shade, 1.3),
    );
    let pole = jitter(rng, [60, 55, 50], 0.05, 0.2);
    c.rect(
        [x - 0.004 * s, y + sw * 0.7, x + 0.004 * s, h * 1.1],
        blur,
        1.0,
        |_, _| pole,
    );
}

fn plant(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let s = w.min(h);
    let x = rng.range(0.0, 1.0) * w;
    let base = rng.range(0.6, 1.0) * h;
    let size = rng.range(0.1, 0.25) * s;
    let pot = pj(
        rng,
        &[[170, 90, 60], [230, 230, 225], [60, 60, 65]],
        0.05,
        0.1,
    );
    c.rect(
        [x - size * 0.35, base, x + size * 0.35, base + size * 0.8],
        blur,
        1.0,
        |_, _| pot,
    );
    let leaves = 8 + rng.index(14);
    for _ in 0..leaves {
        let g = pj(rng, &GREENS, 0.08, 0.3);
        let a = rng.range(-2.6, -0.5);
        let d = rng.range(0.2, 1.0) * size;
        let (cx, cy) = (x + d * a.cos() * 1.2, base + d * a.sin());
        let rl = rng.range(0.15, 0.35) * size;
        c.ellipse([cx, cy], rl, rl * rng.range(0.35, 0.7), blur, 1.0, |_, _| g);
    }
}

fn sofa(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let col = pj(rng, &FABRICS, 0.05, 0.2);
    let y0 = rng.range(0.62, 0.85) * h;
    let x0 = rng.range(-0.3, 0.4) * w;
    let x1 = x0 + rng.range(0.5, 1.2) * w;
    let r = 0.04 * w;
    c.rect([x0, y0 + r, x1, h * 1.1], blur, 1.0, |_, y| {
        scale(col, 1.0 - 0.25 * ((y - y0) / h).clamp(0.0, 1.0))
    });
    c.ellipse(
        [(x0 + x1) / 2.0, y0 + r],
        (x1 - x0) / 2.0,
        r,
        blur,
        1.0,
        |_, _| scale(col, 1.05),
    );
}

fn curtain(c: &mut Canvas, rng: &mut Rng, blur: f32) {
    let (w, h) = (c.w as f32, c.h as f32);
    let cw = rng.range(0.12, 0.3) * w;
    let x0 = if rng.chance(0.5) {
        rng.range(-0.1, 0.15) * w
    } else {
        rng.range(0.7, 0.95) * w
    };
    let col = pj(rng, &FABRICS, 0.05, 0.2);
    let f = rng.range(0.04, 0.12) * 256.0 / w.min(h);
    c.rect([x0, -0.1 * h, x0 + cw, h * 1.1], blur, 1.0, |x, _| {
        scale(col, 0.82 + 0.18 * (x * f).sin())
    });
}

fn outdoor(c: &mut Canvas, rng: &mut Rng) {
    let (w, h) = (c.w as f32, c.h as f32);
    let s = w.min(h);
    let horizon = rng.range(0.35, 0.72) * h;
    let overcast = rng.chance(0.3);
    let (top, low) = if overcast {
        (
            jitter(rng, [200, 205, 214], 0.03, 0.1),
            jitter(rng, [228, 230, 234], 0.02, 0.05),
        )
    } else {
        (
            jitter(rng, [80, 138, 210], 0.06, 0.1),
            jitter(rng, [190, 212, 236], 0.03, 0.05),
        )
    };
    let sky_bright = rng.range(1.0, 1.6);
    let ground = pj(
        rng,
        &[
            [95, 130, 60],
            [150, 146, 136],
            [190, 175, 140],
            [120, 120, 118],
        ],
        0.06,
        0.2,
    );
    c.fill(|_, y| {
        if y < horizon {
            scale(mix(top, low, (y / horizon).powf(0.7)), sky_bright)
        } else {
            scale(ground, 1.0 - 0.3 * ((y - horizon) / (h - horizon + 1.0)))
        }
    });
    let blur = s * rng.range(0.01, 0.035);
    // buildings
    for _ in 0..rng.index(4) {
        let bw = rng.range(0.15, 0.5) * w;
        let x0 = rng.range(-0.2, 1.0) * w;
        let y0 = rng.range(0.05, 0.9) * horizon;
        let col = pj(
            rng,
            &[
                [200, 190, 170],
                [170, 170, 175],
                [160, 100, 80],
                [225, 220, 210],
            ],
            0.05,
            0.2,
        );
        c.rect([x0, y0, x0 + bw, horizon + 0.02 * h], blur, 1.0, |_, _| col);
        let win = scale(jitter(rng, [90, 110, 130], 0.1, 0.2), 0.8);
        let (gx, gy) = (rng.range(0.04, 0.08) * w, rng.range(0.05, 0.1) * h);
        let mut y = y0 + gy * 0.5;
        while y + gy * 0.5 < horizon {
            let mut x = x0 + gx * 0.3;
            while x + gx * 0.5 < x0 + bw {
                c.rect([x, y, x + gx * 0.5, y + gy * 0.5], blur, 0.9, |_, _| win);
                x += gx;
            }
            y += gy;
        }
    }
    // trees
    for _ in 0..2 + rng.index(4) {
        let cx = rng.range(-0.1, 1.1) * w;
        let cy = horizon - rng.range(0.0, 0.5) * horizon;
        let size = rng.range(0.12, 0.35) * s;
        let trunk = jitter(rng, [70, 55, 40], 0.05, 0.2);
        c.rect(
            [cx - 0.04 * size, cy, cx + 0.04 * size, horizon + 0.05 * h],
            blur,
            1.0,
            |_, _| trunk,
        );
        let base = pick(rng, &GREENS);
        for _ in 0..10 + rng.index(20) {
            let g = jitter(rng, base, 0.08, 0.35);
            let (dx, dy) = (rng.normal() * size * 0.5, rng.normal() * size * 0.4);
            let r = rng.range(0.15, 0.4) * size;
            c.ellipse(
                [cx + dx, cy + dy],
                r,
                r * rng.range(0.7, 1.2),
                blur,
                1.0,
                |_, _| g,
            );
        }
    }
    // a path or a road
    if rng.chance(0.4) {
        let col = jitter(rng, [170, 165, 155], 0.04, 0.15);
        let x = rng.range(0.2, 0.8) * w;
        c.paint(
            [0.0, horizon, w, h],
            1.0,
            |px, py| {
                let t = (py - horizon) / (h - horizon + 1.0);
                let half = (0.02 + 0.4 * t) * w;
                smoothstep(-blur, blur, half - (px - x).abs())
            },
            |_, _| col,
        );
    }
    // bokeh
    for _ in 0..rng.index(9) {
        let r = rng.range(0.01, 0.04) * s;
        let col = scale(jitter(rng, [255, 245, 220], 0.05, 0.0), rng.range(1.0, 2.0));
        let a = rng.range(0.2, 0.5);
        c.ellipse(
            [rng.range(0.0, w), rng.range(0.0, horizon * 1.1)],
            r,
            r,
            r * 0.15,
            a,
            |_, _| col,
        );
    }
    light_falloff(c, rng, 0.3);
    let amp = rng.range(0.05, 0.12);
    let cell = s * rng.range(0.08, 0.2);
    texture(c, rng, amp, cell);
}

fn wall(c: &mut Canvas, rng: &mut Rng) {
    let (w, h) = (c.w as f32, c.h as f32);
    let s = w.min(h);
    let col = pj(rng, &PLAIN_WALLS, 0.04, 0.12);
    c.fill(|_, _| col);
    let blur = s * rng.range(0.003, 0.012);
    if rng.chance(0.5) {
        match rng.index(3) {
            0 => {
                // a door frame or a wall edge at one side
                let x = if rng.chance(0.5) {
                    rng.range(0.0, 0.12) * w
                } else {
                    rng.range(0.88, 1.0) * w
                };
                let trim = pj(rng, &[[240, 240, 236], [150, 110, 75]], 0.03, 0.1);
                c.rect(
                    [x - 0.015 * w, -1.0, x + 0.015 * w, h + 1.0],
                    blur,
                    1.0,
                    |_, _| trim,
                );
            }
            1 => {
                // a light switch
                let sw = jitter(rng, [238, 236, 230], 0.02, 0.05);
                let x = pick(rng, &[0.08f32, 0.9]) * w;
                let y = rng.range(0.55, 0.8) * h;
                c.rect([x, y, x + 0.04 * s, y + 0.06 * s], blur, 1.0, |_, _| sw);
            }
            _ => picture(c, rng, blur),
        }
    }
    light_falloff(c, rng, 0.9);
    let amp = rng.range(0.015, 0.05);
    let cell = s * rng.range(0.1, 0.3);
    texture(c, rng, amp, cell);
}
