//! The labelled diagram of where each feature point belongs (`omokage face template`): the
//! generic head rendered orthographically from the front or the side, every feature point of
//! that view as a dot, joined by a thin line to its name in the margin.

use omokage_generic_model::{GenericModel, View};
use omokage_render::{Background, Light, Mesh, Renderer};

use crate::PersonError;
use crate::font::{Canvas, text_width};
use crate::preview::{framing, view_camera};

const INK: [u8; 4] = [20, 20, 30, 255];
const DOT: [u8; 4] = [220, 30, 40, 255];
const LEAD: [u8; 4] = [90, 110, 160, 255];

/// One placed label (for tests and callers that want the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    pub name: String,
    /// Dot position in the diagram, pixels.
    pub dot: [f32; 2],
    /// Top-left corner of the label text.
    pub text_at: [i64; 2],
}

/// Draws the template of `view` with a head `head_px` pixels high. Returns
/// `(width, height, rgba, labels)`.
pub fn draw_template(
    model: &GenericModel,
    view: View,
    head_px: u32,
) -> Result<(u32, u32, Vec<u8>, Vec<Label>), PersonError> {
    if !(200..=4096).contains(&head_px) {
        return Err(PersonError::Invalid(format!(
            "template size {head_px} is not in 200..=4096"
        )));
    }
    let scale: i64 = if head_px >= 600 { 2 } else { 1 };
    let h = head_px as usize;
    let fps: Vec<_> = model.feature_points_in(view).collect();
    let margin = fps
        .iter()
        .map(|f| text_width(&label(f), scale))
        .max()
        .unwrap_or(0) as usize
        + 30 * scale as usize;
    let title_h = 24 * scale as usize;
    let foot_h = 44 * scale as usize;
    let (w, total_h) = (h + 2 * margin, h + title_h + foot_h);
    let mut c = Canvas::new(w, total_h, [250, 250, 250, 255]);

    let tex = crate::texture::generic_texture(model)?;
    let mesh = Mesh {
        positions: &model.positions,
        normals: None,
        uvs: &model.uvs,
        triangles: &model.triangles,
        material: None,
        occlusion: None,
        specular: None,
    };
    let f = framing(&model.positions);
    let mut r = Renderer::new(head_px, head_px)?;
    r.clear(&Background::Color([235, 236, 240, 255]));
    r.draw(
        &mesh,
        &tex,
        &view_camera(view, &f),
        &Light::new([-0.4, 0.5, 1.0], 0.6, 0.5),
        omokage_render::transform::identity(),
    )?;
    c.blit(margin, title_h, h, h, r.image());

    let hp = head_px as f32;
    let project = |p: [f32; 3]| -> [f32; 2] {
        let a = match view {
            View::Front => p[0] - f.centre[0],
            View::Side => p[2] - f.centre[2],
        };
        let b = p[1] - f.centre[1];
        [
            margin as f32 + (a / f.extent + 0.5) * hp,
            title_h as f32 + (0.5 - b / f.extent) * hp,
        ]
    };
    let mut left = Vec::new();
    let mut right = Vec::new();
    let mid = margin as f32 + hp / 2.0;
    let mut midline_left = true;
    for fp in &fps {
        let d = project(model.positions[fp.vertex as usize]);
        let on_left = if (d[0] - mid).abs() < 2.0 {
            midline_left = !midline_left;
            !midline_left
        } else {
            d[0] < mid
        };
        if on_left {
            left.push((label(fp), d));
        } else {
            right.push((label(fp), d));
        }
    }
    let line_h = 10 * scale;
    let mut labels = Vec::new();
    for (side_left, mut list) in [(true, left), (false, right)] {
        list.sort_by(|a, b| a.1[1].total_cmp(&b.1[1]));
        let mut next_free = title_h as i64;
        for (name, d) in list {
            let y = (d[1] as i64 - 3 * scale).max(next_free);
            next_free = y + line_h;
            let tw = text_width(&name, scale);
            let x = if side_left {
                margin as i64 - 12 * scale - tw
            } else {
                (margin + h) as i64 + 12 * scale
            };
            let anchor = if side_left {
                [(x + tw + 3) as f32, (y + 3 * scale) as f32]
            } else {
                [(x - 3) as f32, (y + 3 * scale) as f32]
            };
            c.line(anchor, d, LEAD);
            c.text(x, y, &name, scale, INK);
            labels.push(Label {
                name,
                dot: d,
                text_at: [x, y],
            });
        }
    }
    for l in &labels {
        c.disc(l.dot[0], l.dot[1], 2.5 * scale as f32, [255, 255, 255, 255]);
        c.disc(l.dot[0], l.dot[1], 1.6 * scale as f32, DOT);
    }
    let title = match view {
        View::Front => "front view: the subject's left (_l_) is on the image's right",
        View::Side => "side view: right profile, face toward the image's right",
    };
    c.text(8 * scale, 8 * scale, title, scale, INK);
    let foot_y = (title_h + h) as i64 + 8 * scale;
    c.text(
        8 * scale,
        foot_y,
        "points json: {photo, image_size: [w, h], view, points: {name: [x, y]}}",
        scale,
        INK,
    );
    c.text(
        8 * scale,
        foot_y + 14 * scale,
        if fps.iter().any(|f| f.optional) {
            "pixels: x right, y down, (0, 0) the top-left corner. points marked (+) are optional."
        } else {
            "pixels: x right, y down, (0, 0) the top-left corner. every point is required."
        },
        scale,
        INK,
    );
    Ok((w as u32, total_h as u32, c.rgba, labels))
}

/// A point's name on the template; optional points carry a `(+)`.
fn label(f: &omokage_generic_model::FeaturePoint) -> String {
    if f.optional {
        format!("{} (+)", f.name)
    } else {
        f.name.clone()
    }
}
