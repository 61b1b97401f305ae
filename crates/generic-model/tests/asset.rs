use std::collections::{HashMap, HashSet};

use omokage_generic_model::{GenericModel, Material, View, triangle_normal};

fn model() -> GenericModel {
    GenericModel::load().expect("embedded asset loads")
}

fn pos(m: &GenericModel, p: &[[f32; 3]], name: &str) -> [f32; 3] {
    let v = m
        .feature_point(name)
        .map(|f| f.vertex)
        .or_else(|| m.marker(name))
        .unwrap_or_else(|| panic!("no point {name}"));
    p[v as usize]
}

fn lip_gap(m: &GenericModel, p: &[[f32; 3]]) -> f32 {
    pos(m, p, "stomion_upper")[1] - pos(m, p, "stomion_lower")[1]
}

fn mouth_width(m: &GenericModel, p: &[[f32; 3]]) -> f32 {
    pos(m, p, "mouth_l_corner")[0] - pos(m, p, "mouth_r_corner")[0]
}

#[test]
fn asset_loads_and_is_small() {
    let m = model();
    let size = GenericModel::embedded_asset_size();
    println!(
        "asset {size} bytes, {} vertices, {} triangles, {} mouth shapes, texture {}x{}",
        m.positions.len(),
        m.triangles.len(),
        m.mouth_shapes.len(),
        m.texture.width,
        m.texture.height
    );
    assert!(size < 5 * 1024 * 1024, "asset is {size} bytes");
    assert!((2000..8000).contains(&m.positions.len()));
    assert_eq!(m.positions.len(), m.uvs.len());
    assert_eq!(m.positions.len(), m.source_vertices.len());
    assert_eq!(m.triangles.len(), m.triangle_materials.len());
    assert!(m.positions.iter().flatten().all(|x| x.is_finite()));
    assert!(m.uvs.iter().flatten().all(|&x| (0.0..=1.0).contains(&x)));
    assert_eq!(
        m.texture.rgba.len(),
        (m.texture.width * m.texture.height * 4) as usize
    );
    for mat in Material::ALL {
        assert!(!m.part(mat).is_empty(), "{mat:?} has no triangles");
    }
    // a head: about 23 cm from chin to crown, about 15 cm wide without the ears
    assert!((0.18..0.30).contains(&m.head_height), "{}", m.head_height);
}

#[test]
fn feature_points_are_valid_and_unique() {
    let m = model();
    let mut names = HashSet::new();
    for f in &m.feature_points {
        assert!((f.vertex as usize) < m.positions.len(), "{}", f.name);
        assert!(names.insert(f.name.clone()), "duplicate {}", f.name);
        assert!(f.front || f.side, "{} is in no view", f.name);
        if let Some(mv) = f.mirror_vertex {
            let (a, b) = (m.positions[f.vertex as usize], m.positions[mv as usize]);
            assert!(
                (a[0] + b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4,
                "{}",
                f.name
            );
        }
    }
    for mk in &m.markers {
        assert!((mk.vertex as usize) < m.positions.len());
        assert!(names.insert(mk.name.clone()), "duplicate {}", mk.name);
    }
    let front: Vec<&str> = m
        .feature_points_in(View::Front)
        .map(|f| f.name.as_str())
        .collect();
    let side: Vec<&str> = m
        .feature_points_in(View::Side)
        .map(|f| f.name.as_str())
        .collect();
    println!("front ({}): {front:?}", front.len());
    println!("side ({}): {side:?}", side.len());
    for n in [
        "eye_l_inner",
        "eye_l_outer",
        "eye_r_inner",
        "eye_r_outer",
        "brow_l_inner",
        "brow_l_top",
        "brow_l_outer",
        "brow_r_inner",
        "brow_r_top",
        "brow_r_outer",
        "nose_tip",
        "nose_l_wing",
        "nose_r_wing",
        "subnasale",
        "mouth_l_corner",
        "mouth_r_corner",
        "upper_lip",
        "lower_lip",
        "chin",
        "jaw_l_1",
        "jaw_r_1",
        "temple_l",
        "temple_r",
        "cheekbone_l",
        "cheekbone_r",
    ] {
        assert!(front.contains(&n), "front view lacks {n}");
    }
    for n in [
        "forehead",
        "nasion",
        "nose_tip",
        "subnasale",
        "upper_lip",
        "lower_lip",
        "chin",
        "ear_top",
        "ear_bottom",
        "tragus",
        "back_of_head",
    ] {
        assert!(side.contains(&n), "side view lacks {n}");
    }
    // distinct vertices within a view (else the interpolation system is singular)
    for view in [View::Front, View::Side] {
        let mut vs = HashSet::new();
        for f in m.feature_points_in(view) {
            assert!(vs.insert(f.vertex), "{} shares a vertex", f.name);
        }
    }
    // left is +x, right is -x; the midline points are on x = 0
    let p = &m.positions;
    for f in &m.feature_points {
        let x = p[f.vertex as usize][0];
        if f.name.contains("_l_") || f.name.ends_with("_l") {
            assert!(x > 0.005, "{} x = {x}", f.name);
        } else if f.name.contains("_r_") || f.name.ends_with("_r") {
            assert!(x < -0.005, "{} x = {x}", f.name);
        }
    }
    for n in [
        "nose_tip",
        "subnasale",
        "upper_lip",
        "lower_lip",
        "chin",
        "nasion",
        "forehead",
    ] {
        assert!(pos(&m, p, n)[0].abs() < 1e-4, "{n} off the midline");
    }
    // vertical order on the face
    let y = |n: &str| pos(&m, p, n)[1];
    assert!(y("brow_l_top") > y("eye_l_inner"));
    assert!(y("eye_l_inner") > y("nose_tip"));
    assert!(y("nose_tip") > y("subnasale"));
    assert!(y("subnasale") > y("upper_lip"));
    assert!(y("upper_lip") > y("lower_lip"));
    assert!(y("lower_lip") > y("chin"));
    assert!(y("ear_top") > y("tragus") && y("tragus") > y("ear_bottom"));
    // the nose tip is the most forward point of the face, the back of the head the last
    let z = |n: &str| pos(&m, p, n)[2];
    assert!(z("nose_tip") > z("subnasale") && z("nose_tip") > z("nasion"));
    assert!(z("back_of_head") < z("tragus"));
}

#[test]
fn mouth_shapes_move_the_lips_as_expected() {
    let m = model();
    let names: Vec<&str> = m.mouth_shapes.iter().map(|s| s.name.as_str()).collect();
    for n in [
        "rest", "a", "i", "u", "e", "o", "m", "N", "w", "y", "f", "blink",
    ] {
        assert!(names.contains(&n), "no mouth shape {n}");
    }
    assert!(m.mouth_shape("rest").unwrap().deltas.is_empty());
    let rest = &m.positions;
    let shaped = |n: &str| m.shaped_positions(m.mouth_shape(n).unwrap(), 1.0);
    let (g0, w0) = (lip_gap(&m, rest), mouth_width(&m, rest));
    let mut report = Vec::new();
    let mut stats: HashMap<&str, (f32, f32, f32)> = HashMap::new();
    for n in &names {
        let p = shaped(n);
        let drop = rest[m.marker("stomion_lower").unwrap() as usize][1]
            - p[m.marker("stomion_lower").unwrap() as usize][1];
        stats.insert(n, (lip_gap(&m, &p), mouth_width(&m, &p), drop));
        report.push(format!(
            "{n}: gap {:.1} mm, width {:.1} mm, lower lip down {:.1} mm",
            lip_gap(&m, &p) * 1e3,
            mouth_width(&m, &p) * 1e3,
            drop * 1e3
        ));
    }
    println!("rest gap {:.1} mm, width {:.1} mm", g0 * 1e3, w0 * 1e3);
    println!("{}", report.join("\n"));
    let s = |n: &str| stats[n];
    // a: jaw and lower lip well down
    assert!(s("a").2 > 0.010 && s("a").0 > 0.010, "{:?}", s("a"));
    assert!(s("o").0 > 0.006 && s("e").0 > 0.005);
    // m/b/p: lips closed
    assert!(s("m").0 <= 0.0005 && s("m").0 <= g0 + 1e-6, "{:?}", s("m"));
    // N: slightly open, less than the vowels a/e/o
    assert!(s("N").0 > 0.001 && s("N").0 < s("e").0);
    // u, w narrower; i, y wider
    assert!(s("u").1 < w0 - 0.003, "{:?}", s("u"));
    assert!(s("w").1 < s("u").1, "{:?}", s("w"));
    assert!(s("i").1 > w0 + 0.003, "{:?}", s("i"));
    assert!(s("y").1 > w0 + 0.003, "{:?}", s("y"));
    // f: lower lip up and back under the upper teeth
    let lv = m.feature_point("lower_lip").unwrap().vertex as usize;
    let f = shaped("f");
    assert!(f[lv][2] < rest[lv][2] - 0.001, "f lower lip not drawn in");
    // blink: the upper lids come down on both sides
    let blink = m.mouth_shape("blink").unwrap();
    for side in [1.0f32, -1.0] {
        let max_down = blink
            .deltas
            .iter()
            .filter(|(v, _)| rest[*v as usize][0] * side > 0.0)
            .map(|(_, d)| -d[1])
            .fold(0.0f32, f32::max);
        assert!(max_down > 0.008, "blink moves a lid by only {max_down}");
    }
    // every shape stays local: nothing moves by more than 5 cm
    for sh in &m.mouth_shapes {
        for (_, d) in &sh.deltas {
            assert!(
                d.iter().map(|x| x * x).sum::<f32>().sqrt() < 0.05,
                "{}",
                sh.name
            );
        }
    }
}

#[test]
fn mesh_is_consistently_oriented_outwards() {
    let m = model();
    let p = &m.positions;
    for mat in Material::ALL {
        let range = m.part(mat);
        // orientation consistency: each directed edge (on the unsplit mesh) used once
        let mut edges = HashSet::new();
        let mut volume = 0.0f64;
        for t in &m.triangles[range.clone()] {
            let s = t.map(|i| m.source_vertices[i as usize]);
            for k in 0..3 {
                assert!(
                    edges.insert((s[k], s[(k + 1) % 3])),
                    "{mat:?}: an edge is used twice in the same direction (flipped triangle)"
                );
            }
            let n = triangle_normal(p, *t);
            let a = p[t[0] as usize];
            volume += (n[0] * a[0] + n[1] * a[1] + n[2] * a[2]) as f64 / 6.0;
            let area2 = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!(area2 > 0.0, "{mat:?}: degenerate triangle");
        }
        println!("{mat:?}: enclosed volume {:.1} cm^3", volume * 1e6);
        assert!(volume > 0.0, "{mat:?} is inside out");
    }
    // the face itself faces the viewer: triangles at the forehead, nose tip and chin
    for name in ["forehead", "nose_tip", "chin", "cheekbone_l", "cheekbone_r"] {
        let v = m.feature_point(name).unwrap().vertex;
        let c = p[v as usize];
        for t in m.triangles.iter().filter(|t| t.contains(&v)) {
            let n = triangle_normal(p, *t);
            let out = [c[0], c[1] + 0.02, c[2] + 0.03]; // from the head's centre
            assert!(
                n[0] * out[0] + n[1] * out[1] + n[2] * out[2] > 0.0,
                "{name}: a triangle faces inwards"
            );
        }
    }
}

#[test]
fn texture_has_lips_and_eyes() {
    let m = model();
    let px = |v: u32| {
        let [u, w] = m.uvs[v as usize];
        let x = ((u * m.texture.width as f32) as u32).min(m.texture.width - 1);
        let y = ((w * m.texture.height as f32) as u32).min(m.texture.height - 1);
        let i = ((y * m.texture.width + x) * 4) as usize;
        [
            m.texture.rgba[i],
            m.texture.rgba[i + 1],
            m.texture.rgba[i + 2],
        ]
    };
    let skin = px(m.feature_point("cheekbone_l").unwrap().vertex);
    let lip = px(m.feature_point("lower_lip").unwrap().vertex);
    println!("skin {skin:?} lip {lip:?}");
    assert!(skin[0] > 150 && skin[0] > skin[2], "skin {skin:?}");
    let redness = |c: [u8; 3]| c[0] as f32 / (c[1] as f32 + 1.0);
    assert!(
        redness(lip) > redness(skin) * 1.15,
        "lips {lip:?} skin {skin:?}"
    );
    // the eyes have white (sclera) and dark (iris/pupil) pixels
    let eyes = m.part(Material::Eyes);
    let lum: Vec<u32> = m.triangles[eyes]
        .iter()
        .flatten()
        .map(|&v| px(v).iter().map(|&c| c as u32).sum())
        .collect();
    assert!(lum.iter().any(|&l| l > 600) && lum.iter().any(|&l| l < 300));
}
