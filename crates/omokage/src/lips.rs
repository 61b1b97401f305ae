//! A photo's painted teeth off the lips. When the front photo shows teeth (a smile), the
//! fit projects them onto the generic head's closed lips; as the mouth opens and closes the
//! lips then carry white patches. [`lip_region`] finds the lips in texture space (the uvs of
//! the generic head's skin triangles round the mouth) and [`clean_painted_teeth`] replaces
//! the texels there that are much lighter and greyer than the lips by the lips' median
//! colour.

use omokage_generic_model::GenericModel;
use omokage_person::Texture;
use omokage_render::RenderError;

/// How much lighter than the lips' median luminance a texel must be to count as teeth.
const LIGHTER: f32 = 1.25;
/// Most saturation ((max - min) / max) a tooth texel has.
const GREY: f32 = 0.2;
/// Texels the lip region is grown by (the photo's teeth reach a little past the generic
/// lips' edge).
const GROW: usize = 2;

/// The lips in texture space: the texels of the generic head's skin triangles around the
/// mouth (between the mouth corners, from 8 mm below the lower lip to 8 mm above the upper
/// lip, in front of the corners), grown by `GROW` texels. Row-major, `width x height`
/// (the head texture's size; the uvs are the generic head's, which every person shares).
pub fn lip_region(generic: &GenericModel, width: u32, height: u32) -> Vec<bool> {
    let (w, h) = (width as usize, height as usize);
    let mut mask = vec![false; w * h];
    let at = |n: &str| {
        generic
            .feature_point(n)
            .map(|f| generic.positions[f.vertex as usize])
    };
    let (Some(l), Some(r), Some(up), Some(lo)) = (
        at("mouth_l_corner"),
        at("mouth_r_corner"),
        at("upper_lip"),
        at("lower_lip"),
    ) else {
        return mask;
    };
    let half = 0.5 * (l[0] - r[0]).abs() + 0.003;
    let (y0, y1) = (lo[1] - 0.008, up[1] + 0.008);
    let z0 = 0.5 * (l[2] + r[2]) - 0.004;
    let near = |p: [f32; 3]| p[0].abs() < half && p[1] > y0 && p[1] < y1 && p[2] > z0;
    let skin = omokage_generic_model::Material::Skin;
    for (t, m) in generic.triangles.iter().zip(&generic.triangle_materials) {
        if *m != skin || !t.iter().all(|&v| near(generic.positions[v as usize])) {
            continue;
        }
        let uv = t.map(|v| generic.uvs[v as usize]);
        let p = uv.map(|q| [q[0] * w as f32, q[1] * h as f32]);
        let xs = p.iter().map(|q| q[0]);
        let ys = p.iter().map(|q| q[1]);
        let (x0, x1) = (
            xs.clone().fold(f32::INFINITY, f32::min),
            xs.fold(f32::NEG_INFINITY, f32::max),
        );
        let (ya, yb) = (
            ys.clone().fold(f32::INFINITY, f32::min),
            ys.fold(f32::NEG_INFINITY, f32::max),
        );
        let edge = |a: [f32; 2], b: [f32; 2], q: [f32; 2]| {
            (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
        };
        let area = edge(p[0], p[1], p[2]);
        if area.abs() < 1e-9 {
            continue;
        }
        let gx0 = (x0.floor().max(0.0) as usize).saturating_sub(GROW);
        let gy0 = (ya.floor().max(0.0) as usize).saturating_sub(GROW);
        let gx1 = ((x1.ceil() as usize) + GROW).min(w.saturating_sub(1));
        let gy1 = ((yb.ceil() as usize) + GROW).min(h.saturating_sub(1));
        for y in gy0..=gy1 {
            for x in gx0..=gx1 {
                // inside the triangle grown by GROW texels: distance to it below GROW
                let q = [x as f32 + 0.5, y as f32 + 0.5];
                let d = [
                    edge(p[0], p[1], q) / area,
                    edge(p[1], p[2], q) / area,
                    edge(p[2], p[0], q) / area,
                ];
                let lens = [
                    ((p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1])).max(1e-6),
                    ((p[2][0] - p[1][0]).hypot(p[2][1] - p[1][1])).max(1e-6),
                    ((p[0][0] - p[2][0]).hypot(p[0][1] - p[2][1])).max(1e-6),
                ];
                // signed distances (texels) to each edge, positive inside
                let ok = (0..3).all(|k| d[k] * area.abs() / lens[k] > -(GROW as f32));
                if ok {
                    mask[y * w + x] = true;
                }
            }
        }
    }
    mask
}

/// Replaces the tooth-coloured texels of `texture` inside `region` (from [`lip_region`]
/// of a texture of the same size) by the lips' median colour. Returns how many it
/// replaced; a texture of another size is left alone (0).
pub fn clean_painted_teeth(texture: &mut Texture, region: &[bool]) -> Result<usize, RenderError> {
    let (w, h) = (texture.width() as usize, texture.height() as usize);
    if region.len() != w * h {
        return Ok(0);
    }
    let px = texture.rgba();
    let lum = |i: usize| {
        0.2126 * px[i * 4] as f32 + 0.7152 * px[i * 4 + 1] as f32 + 0.0722 * px[i * 4 + 2] as f32
    };
    let sat = |i: usize| {
        let c = &px[i * 4..i * 4 + 3];
        let (mx, mn) = (
            c.iter().max().copied().unwrap_or(0),
            c.iter().min().copied().unwrap_or(0),
        );
        (mx - mn) as f32 / (mx as f32).max(1.0)
    };
    let inside: Vec<usize> = (0..w * h).filter(|&i| region[i]).collect();
    if inside.is_empty() {
        return Ok(0);
    }
    let mut l: Vec<f32> = inside.iter().map(|&i| lum(i)).collect();
    l.sort_by(f32::total_cmp);
    let median_lum = l[l.len() / 2];
    let teeth: Vec<usize> = inside
        .iter()
        .copied()
        .filter(|&i| lum(i) > LIGHTER * median_lum && sat(i) < GREY)
        .collect();
    if teeth.is_empty() {
        return Ok(0);
    }
    // Fill them from their neighbours, ring by ring inward (the lips' own colours there,
    // pale or dark), so no flat patch shows.
    let mut rgba = px.to_vec();
    let mut done = vec![true; w * h];
    for &i in &teeth {
        done[i] = false;
    }
    omokage_person::texture::fill_from_neighbours(&mut rgba, w, h, &mut done, usize::MAX);
    *texture = Texture::new(w as u32, h as u32, rgba)?;
    Ok(teeth.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_painted_on_the_lips_is_replaced_and_nothing_else_changes() {
        let model = omokage_generic_model::GenericModel::load().unwrap();
        let t = &model.texture;
        let region = lip_region(&model, t.width, t.height);
        let n = region.iter().filter(|&&r| r).count();
        assert!(n > 3_000, "{n} lip texels");
        // Paint every 7th lip texel white (teeth), and one skin texel.
        let mut rgba = t.rgba.clone();
        let lips: Vec<usize> = (0..region.len()).filter(|&i| region[i]).collect();
        let painted: Vec<usize> = lips.iter().copied().step_by(7).collect();
        for &i in &painted {
            rgba[i * 4..i * 4 + 3].copy_from_slice(&[235, 232, 225]);
        }
        let skin = (0..region.len())
            .find(|&i| !region[i] && rgba[i * 4] > 150)
            .unwrap();
        rgba[skin * 4..skin * 4 + 3].copy_from_slice(&[235, 232, 225]);
        let mut person = Texture::new(t.width, t.height, rgba.clone()).unwrap();
        let replaced = clean_painted_teeth(&mut person, &region).unwrap();
        assert_eq!(replaced, painted.len());
        let out = person.rgba();
        for &i in &painted {
            // filled from the lips (or skin) round it: coloured, not grey-white
            let c = &out[i * 4..i * 4 + 3];
            let (mx, mn) = (
                *c.iter().max().unwrap() as f32,
                *c.iter().min().unwrap() as f32,
            );
            assert!((mx - mn) / mx > 0.15, "texel {i} still {c:?}");
        }
        assert_eq!(&out[skin * 4..skin * 4 + 3], &[235, 232, 225]);
        // a clean texture is left as it is
        let mut clean = Texture::new(t.width, t.height, t.rgba.clone()).unwrap();
        assert_eq!(clean_painted_teeth(&mut clean, &region).unwrap(), 0);
    }
}
