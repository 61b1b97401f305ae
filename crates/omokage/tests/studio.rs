//! The studio (`omokage serve`) in real headless Chromium, driven over the DevTools
//! protocol: the page loads and shows the head; speaking plays audio (the AudioContext
//! clock advances with the wall clock) and the page's own record of the weights it applied
//! against `AudioContext.currentTime` opens the mouth within one 25 fps frame of where the
//! display plan opens it, ahead of each vowel by the plan's lead; a long text starts
//! playing before its last sentence is ready.

#[path = "common/cdp.rs"]
mod cdp;
mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

use serde_json::Value;

/// The share of the region `[x0, y0, x1, y1]` (pixels) of a screenshot that is not the
/// head canvas's background colour.
fn head_share(img: &image::RgbImage, r: [f64; 4]) -> f64 {
    let background = [236i32, 238, 241];
    let (mut face, mut all) = (0, 0);
    for y in r[1] as u32..(r[3] as u32).min(img.height()) {
        for x in r[0] as u32..(r[2] as u32).min(img.width()) {
            let p = img.get_pixel(x, y).0;
            all += 1;
            let d: i32 = (0..3).map(|k| (p[k] as i32 - background[k]).abs()).sum();
            if d > 30 {
                face += 1;
            }
        }
    }
    face as f64 / all.max(1) as f64
}

/// Chromium (a `w x h` window) showing the studio of `server`, its head loaded.
fn open_studio(chromium: &str, server: &common::Server, w: u32, h: u32) -> cdp::Browser {
    let mut b = cdp::Browser::launch(chromium, w, h).expect("chromium");
    b.navigate(&server.url).expect("the page loads");
    b.wait_for(
        "window.omokage && window.omokage.ready === true",
        Duration::from_secs(60),
    )
    .unwrap_or_else(|e| panic!("the studio did not load: {e}; console: {:?}", b.console()));
    b
}

/// The opening of the mouth in a weights object: the vowel shapes' sum.
const OPENING_JS: &str = "w => ['a','i','u','e','o'].reduce((s, n) => s + (w[n] || 0), 0)";

#[test]
fn the_studio_shows_the_head_and_speaks_in_time_with_the_audio_clock() {
    let Some(chromium) = common::chromium() else {
        return;
    };
    let dir = common::tempdir("studio");
    let server = common::serve(&dir.join("data"));
    let mut b = open_studio(chromium, &server, 900, 700);

    // Nothing in the page is wider than the window (no sideways scrolling at 900 px; a
    // long pitch curve scrolls inside its own box).
    let wide = b
        .eval(
            "(() => { const w = document.documentElement.clientWidth; \
               return [...document.querySelectorAll('body *')] \
                 .filter(e => !e.parentElement.closest('#pitch-sentences')) \
                 .filter(e => e.getBoundingClientRect().right > w + 1) \
                 .map(e => e.tagName + '#' + e.id); })()",
        )
        .unwrap();
    assert_eq!(wide, serde_json::json!([]), "wider than the window");

    // The head is drawn: the canvas's middle is mostly not the background.
    let rect = b
        .eval(
            "(() => { const r = document.getElementById('head').getBoundingClientRect(); \
               return [r.left, r.top, r.width, r.height, devicePixelRatio]; })()",
        )
        .unwrap();
    let r: Vec<f64> = serde_json::from_value(rect).unwrap();
    let png = b.screenshot_png().unwrap();
    let img = image::load_from_memory(&png).unwrap().to_rgb8();
    let (x0, y0) = ((r[0] + 0.35 * r[2]) * r[4], (r[1] + 0.25 * r[3]) * r[4]);
    let (x1, y1) = ((r[0] + 0.65 * r[2]) * r[4], (r[1] + 0.75 * r[3]) * r[4]);
    let share = head_share(&img, [x0, y0, x1, y1]);
    eprintln!("head pixels in the canvas's middle: {:.0} %", 100.0 * share);
    assert!(
        share > 0.6,
        "the head is not drawn: {:.0} % of the middle differs from the background",
        100.0 * share
    );

    // The mouth shapes can be looked at while silent: "a" opens the mouth.
    b.eval(
        "(async () => { const s = document.getElementById('shape'); s.value = 'a'; \
           await new Promise(r => setTimeout(r, 500)); })()",
    )
    .unwrap();
    let open_png = image::load_from_memory(&b.screenshot_png().unwrap())
        .unwrap()
        .to_rgb8();
    b.eval("document.getElementById('shape').value = 'rest'")
        .unwrap();
    let mut opened = 0;
    for y in y0 as u32..(y1 as u32).min(img.height()) {
        for x in x0 as u32..(x1 as u32).min(img.width()) {
            let (p, q) = (img.get_pixel(x, y).0, open_png.get_pixel(x, y).0);
            if (0..3)
                .map(|k| (p[k] as i32 - q[k] as i32).abs())
                .sum::<i32>()
                > 40
            {
                opened += 1;
            }
        }
    }
    eprintln!("shape a: {opened} pixels of the canvas's middle changed");
    assert!(
        opened > 200,
        "the shape picker did not open the mouth ({opened} px)"
    );

    // One sentence: the record against the audio clock.
    let segments = b
        .eval("omokage.speak('こんにちは、今日はいい天気ですね。')")
        .unwrap_or_else(|e| panic!("speak: {e}; console: {:?}", b.console()));
    let segments = segments.as_array().expect("segments").clone();
    assert_eq!(segments.len(), 1, "{segments:?}");
    let record = b
        .eval(&format!(
            "(() => {{ const open = {OPENING_JS}; \
             return omokage.record.map(r => [r.t, r.wall, r.local, open(r.weights)]); }})()"
        ))
        .unwrap();
    let record: Vec<[f64; 4]> = serde_json::from_value(record).unwrap();
    let seg = &segments[0];
    let (start, end) = (seg["start"].as_f64().unwrap(), seg["end"].as_f64().unwrap());
    let lead = seg["anticipation_s"].as_f64().unwrap();
    eprintln!(
        "{} animation frames over {:.2} s of speech (audio clock {start:.3} to {end:.3})",
        record.len(),
        end - start
    );
    assert!(
        record.len() as f64 > 5.0 * (end - start),
        "too few frames: {}",
        record.len()
    );
    // The audio clock ran with the wall clock: the sound really played.
    let (first, last) = (record[0], record[record.len() - 1]);
    let rate = (last[0] - first[0]) / (last[1] - first[1]);
    assert!(
        (rate - 1.0).abs() < 0.05,
        "the audio clock ran at {rate:.3} x the page's clock"
    );
    assert!(
        last[2] > 0.9 * (end - start),
        "the record stops at {:.2} s",
        last[2]
    );

    // The page applies the plan at the audio clock: at every frame it drew, the opening it
    // set is the plan's at that instant of the sound.
    let plan: Vec<f64> = serde_json::from_value(
        b.eval(&format!(
            "(() => {{ const open = {OPENING_JS}; \
             return omokage.segments[0].plan.frames.map(f => open(f.weights)); }})()"
        ))
        .unwrap(),
    )
    .unwrap();
    let fps = 25.0;
    let plan_at = |t: f64| {
        let x = (t * fps).clamp(0.0, (plan.len() - 1) as f64);
        let i = x.floor() as usize;
        let k = x - i as f64;
        plan[i] * (1.0 - k) + plan[(i + 1).min(plan.len() - 1)] * k
    };
    let worst = record
        .iter()
        .map(|r| (r[3] - plan_at(r[2])).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.02,
        "the page's mouth differs from the plan by {worst:.3}"
    );

    // ... and the plan opens the mouth ahead of every vowel by its lead, within one 25 fps
    // frame: the half-open crossing, on a 1 ms grid.
    let phonemes = seg["phonemes"].as_array().unwrap();
    let frame_s = 1.0 / fps;
    let mut checked = 0;
    for (k, p) in phonemes.iter().enumerate() {
        let sym = p["symbol"].as_str().unwrap();
        let after_closure = k.checked_sub(1).is_some_and(|j| {
            matches!(
                phonemes[j]["symbol"].as_str().unwrap(),
                "k" | "t"
                    | "ch"
                    | "sh"
                    | "s"
                    | "n"
                    | "m"
                    | "pau"
                    | "sil"
                    | "N"
                    | "cl"
                    | "ts"
                    | "h"
                    | "b"
                    | "p"
                    | "d"
                    | "g"
            )
        });
        if !(matches!(sym, "a" | "i" | "u" | "e" | "o") && after_closure) {
            continue;
        }
        let onset = p["start_s"].as_f64().unwrap();
        let grid: Vec<(f64, f64)> = (0..=200)
            .map(|ms| {
                let t = onset - lead - 0.1 + ms as f64 / 1000.0;
                (t, plan_at(t))
            })
            .collect();
        let lo = grid.iter().map(|g| g.1).fold(f64::INFINITY, f64::min);
        let hi = grid.iter().map(|g| g.1).fold(f64::NEG_INFINITY, f64::max);
        if hi - lo < 0.2 {
            continue;
        }
        let half = (lo + hi) / 2.0;
        let Some(cross) = grid.windows(2).find(|w| w[0].1 < half && w[1].1 >= half) else {
            continue;
        };
        let error = cross[1].0 - (onset - lead);
        eprintln!(
            "{sym} at {onset:.3} s: half open at {:.3} s ({:+.0} ms from onset - lead)",
            cross[1].0,
            1000.0 * error
        );
        assert!(
            error.abs() <= frame_s,
            "{sym} at {onset:.3} s: the mouth half open {:.0} ms from {:.3} s",
            1000.0 * error,
            onset - lead
        );
        checked += 1;
    }
    assert!(checked >= 3, "only {checked} vowel onsets checked");

    // A long text: playing starts before the last sentence is ready.
    let text = "朝ごはんを食べました。大きな犬が走っています。青い空がきれいです。\
                明日は雨が降るそうです。駅まで歩いて十分かかります。今日はありがとうございました。";
    let segments = b
        .eval(&format!("omokage.speak({})", Value::String(text.into())))
        .unwrap_or_else(|e| panic!("speak: {e}; console: {:?}", b.console()));
    let segments = segments.as_array().unwrap();
    assert_eq!(segments.len(), 6);
    let first_start = segments[0]["start"].as_f64().unwrap();
    let last_ready = segments[5]["ready"].as_f64().unwrap();
    eprintln!(
        "first sentence played at {first_start:.2} s, the last was ready at {last_ready:.2} s"
    );
    assert!(
        first_start < last_ready,
        "playing waited for the whole text"
    );
    for w in segments.windows(2) {
        let gap = w[1]["start"].as_f64().unwrap() - w[0]["end"].as_f64().unwrap();
        assert!(gap.abs() < 0.2, "a {gap:.2} s gap between sentences");
    }

    // Exports: each file as the CLI writes it.
    let exports = b
        .eval(
            "(async () => { const out = {}; \
               for (const format of ['wav', 'lab', 'plan', 'mp4']) { \
                 const r = await fetch('/api/export', { method: 'POST', \
                   headers: { 'Content-Type': 'application/json' }, \
                   body: JSON.stringify({ text: 'こんにちは。', format, size: 160 }) }); \
                 const bytes = new Uint8Array(await r.arrayBuffer()); \
                 out[format] = [r.status, bytes.length, \
                   String.fromCharCode(...bytes.slice(0, 12)), r.headers.get('content-type')]; } \
               const g = new Uint8Array(await (await fetch('/api/people/generic/head.glb')).arrayBuffer()); \
               out.glb = [200, g.length, String.fromCharCode(...g.slice(0, 12)), '']; \
               out.page = await omokage.exportAs('wav'); \
               return out; })()",
        )
        .unwrap_or_else(|e| panic!("exports: {e}; console: {:?}", b.console()));
    eprintln!("exports: {exports}");
    let magic = |f: &str| exports[f][2].as_str().unwrap().to_string();
    for f in ["wav", "lab", "plan", "mp4", "glb"] {
        assert_eq!(exports[f][0], 200, "{f}: {exports}");
        assert!(exports[f][1].as_u64().unwrap() > 100, "{f}: {exports}");
    }
    assert!(magic("wav").starts_with("RIFF") && magic("wav").ends_with("WAVE"));
    assert!(magic("lab").starts_with("0 "), "{}", magic("lab"));
    assert!(magic("plan").starts_with("{\""), "{}", magic("plan"));
    assert_eq!(&magic("mp4")[4..8], "ftyp");
    assert!(magic("glb").starts_with("glTF"));
    assert!(exports["page"].as_u64().unwrap() > 1000, "{exports}");
    let refused = b
        .eval(
            "(async () => { const r = await fetch('/api/export', { method: 'POST', \
               headers: { 'Content-Type': 'application/json' }, \
               body: JSON.stringify({ text: 'こんにちは。', format: 'avi' }) }); \
               return [r.status, (await r.json()).error]; })()",
        )
        .unwrap();
    assert_eq!(refused[0], 400, "{refused}");
    assert!(refused[1].as_str().unwrap().contains("avi"), "{refused}");

    // A person from a photo: the points found, the head fitted into the studio's folder
    // (where the CLI sees it too) and shown.
    common::cache()
        .face_models(&omokage_data::StderrProgress::new())
        .unwrap_or_else(|e| panic!("fetching the face models: {e}"));
    let photo =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/astronaut.jpg"))
            .unwrap();
    use base64::Engine as _;
    let b64 = base64::engine::general_purpose::STANDARD.encode(&photo);
    let messages = b
        .eval(&format!(
            "(async () => {{ const s = atob('{b64}'); const u = new Uint8Array(s.length); \
               for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i); \
               return omokage.makePerson('astronaut', u.buffer); }})()"
        ))
        .unwrap_or_else(|e| panic!("makePerson: {e}; console: {:?}", b.console()));
    eprintln!("fit: {messages}");
    assert!(dir.join("data/people/astronaut/person.toml").is_file());
    assert!(dir.join("data/photos/astronaut/front.jpg").is_file());
    assert!(
        dir.join("data/photos/astronaut/front.points.json")
            .is_file()
    );
    let shown = b.eval("document.getElementById('person').value").unwrap();
    assert_eq!(shown, "astronaut");
    let png = b.screenshot_png().unwrap();
    let after = image::load_from_memory(&png).unwrap().to_rgb8();
    // The astronaut's head is drawn in place of the generic one: the canvas's middle
    // changed.
    let (mut changed, mut all) = (0, 0);
    for y in y0 as u32..(y1 as u32).min(after.height()) {
        for x in x0 as u32..(x1 as u32).min(after.width()) {
            let (p, q) = (img.get_pixel(x, y).0, after.get_pixel(x, y).0);
            all += 1;
            if (0..3)
                .map(|k| (p[k] as i32 - q[k] as i32).abs())
                .sum::<i32>()
                > 40
            {
                changed += 1;
            }
        }
    }
    let share = changed as f64 / all.max(1) as f64;
    eprintln!(
        "the canvas's middle changed by {:.0} % with the astronaut's head",
        100.0 * share
    );
    assert!(
        head_share(&after, [x0, y0, x1, y1]) > 0.6,
        "the astronaut's head is not drawn"
    );
    if let Some(out) = std::env::var_os("OMOKAGE_STUDIO_SHOTS") {
        std::fs::write(Path::new(&out).join("studio_astronaut.png"), &png).unwrap();
    }
    assert!(
        share > 0.2,
        "the astronaut's head is not shown ({:.0} % changed)",
        100.0 * share
    );
    // The points editor shows the found points; a point moved there wins in the next fit.
    let chin = b
        .eval(
            "(() => { if (document.getElementById('points-panel').hidden) return null; \
               const f = omokage.editor.files.front; \
               return [f.points.chin, f.confidence.chin, \
                 document.querySelectorAll('#points-svg circle').length]; })()",
        )
        .unwrap();
    eprintln!("points editor: chin {chin}");
    let [x, y]: [f64; 2] =
        serde_json::from_value(chin[0].clone()).expect("the editor shows the points");
    assert!(chin[1].as_f64().is_some(), "{chin}");
    assert_eq!(chin[2], 32, "{chin}");
    let moved = [x + 6.0, y + 3.0];
    b.eval(&format!(
        "(async () => {{ omokage.movePoint('front', 'chin', {}, {}); return omokage.refit(); }})()",
        moved[0], moved[1]
    ))
    .unwrap_or_else(|e| panic!("refit: {e}; console: {:?}", b.console()));
    let saved: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("data/photos/astronaut/front.points.json")).unwrap(),
    )
    .unwrap();
    let got: [f64; 2] = serde_json::from_value(saved["points"]["chin"].clone()).unwrap();
    assert!(
        (got[0] - moved[0]).abs() < 0.01 && (got[1] - moved[1]).abs() < 0.01,
        "the fit used chin {got:?}, not the moved {moved:?}"
    );
    assert!(
        saved["confidence"].get("chin").is_none(),
        "{}",
        saved["confidence"]
    );
    assert!(
        saved["confidence"].get("nose_tip").is_some(),
        "{}",
        saved["confidence"]
    );

    // A second person of the same name is refused; a bad photo is named.
    let refused = b
        .eval(
            "(async () => { const r = await fetch('/api/people/astronaut', { method: 'POST', \
               headers: { 'Content-Type': 'application/json' }, \
               body: JSON.stringify({ front: btoa('not a photo') }) }); \
               const r2 = await fetch('/api/people/other', { method: 'POST', \
               headers: { 'Content-Type': 'application/json' }, \
               body: JSON.stringify({ front: btoa('not a photo') }) }); \
               return [r.status, (await r.json()).error, r2.status, (await r2.json()).error]; })()",
        )
        .unwrap();
    assert_eq!(refused[0], 409, "{refused}");
    assert_eq!(refused[2], 400, "{refused}");
    assert!(
        refused[3].as_str().unwrap().contains("not a JPEG or PNG"),
        "{refused}"
    );
    drop(b);
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn serve_refuses_a_bad_address_or_a_port_in_use_at_once() {
    let dir = common::tempdir("studio-bad");
    let data = dir.join("data");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    for (args, needle) in [
        (vec!["--host", "not-a-host"], "not an address to listen on"),
        (vec!["--port", port.as_str()], "cannot listen on"),
        (vec!["--voice", "robot"], "unknown voice"),
    ] {
        let started = std::time::Instant::now();
        let o = common::bin()
            .arg("serve")
            .args(&args)
            .arg("--data")
            .arg(&data)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        eprintln!(
            "{args:?}: {} ({:.1} s)",
            err.trim(),
            started.elapsed().as_secs_f64()
        );
    }
    drop(taken);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Clicks the centre of the first element matching `selector` with real mouse events.
fn click(b: &mut cdp::Browser, selector: &str) {
    let at = b
        .eval(&format!(
            "(() => {{ const el = document.querySelector({selector:?}); \
               el.scrollIntoView({{block: 'center', inline: 'center'}}); \
               const r = el.getBoundingClientRect(); \
               return [r.left + r.width / 2, r.top + r.height / 2]; }})()"
        ))
        .unwrap_or_else(|e| panic!("no {selector}: {e}"));
    let [x, y]: [f64; 2] = serde_json::from_value(at).unwrap();
    for kind in ["mousePressed", "mouseReleased"] {
        b.call(
            "Input.dispatchMouseEvent",
            serde_json::json!({"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}),
        )
        .unwrap();
    }
}

/// Median F0 (Hz, tracked by WORLD Harvest) of `audio` over `[t0, t1]` seconds.
fn tracked_median(audio: &omokage_pitch::Audio, t0: f64, t1: f64) -> f64 {
    let track = omokage_pitch::extract_f0(audio, &Default::default()).expect("tracking");
    let mut v: Vec<f64> = (0..track.len())
        .filter(|&k| (t0..=t1).contains(&track.time_s(k)))
        .map(|k| track.f0_hz[k])
        .filter(|&f| f > 0.0)
        .collect();
    assert!(v.len() >= 3, "too few voiced frames in {t0:.3}..{t1:.3} s");
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The vowel's span (seconds) of mora `m` in a `--timings` JSON.
fn vowel_span(timings: &Value, m: usize) -> (f64, f64) {
    let p = timings["phonemes"]
        .as_array()
        .unwrap()
        .iter()
        .rfind(|p| p["mora"].as_u64() == Some(m as u64))
        .unwrap_or_else(|| panic!("no phoneme of mora {m}"));
    let (a, b) = (p["start_s"].as_f64().unwrap(), p["end_s"].as_f64().unwrap());
    // The middle, where the tone has been reached (rise and fall take time).
    (a + 0.3 * (b - a), b)
}

#[test]
fn a_high_low_flip_in_the_pitch_editor_moves_the_spoken_f0_that_way() {
    let Some(chromium) = common::chromium() else {
        return;
    };
    let dir = common::tempdir("studio-pitch");
    let server = common::serve(&dir.join("data"));
    let mut b = open_studio(chromium, &server, 1100, 900);
    // 雨が降っています: ア メ ガ | フ ッ テ | イ マ ス, HLL HLL LHL.
    let text = "雨が降っています。";
    let view = b
        .eval(&format!(
            "(async () => {{ document.getElementById('pitch-play').checked = false; \
               document.getElementById('text').value = {text:?}; \
               await omokage.resetPitch(); return omokage.pitch.view; }})()"
        ))
        .unwrap();
    let before = view["sentences"][0].clone();
    let tones = before["tones"].as_str().unwrap().to_string();
    eprintln!(
        "{text}: {tones}, phrases start at {}",
        before["phrase_starts"]
    );
    assert_eq!(tones, "HLLHLLLHL");
    // Flip メ (Low -> High) and フ (High -> Low) by clicking them.
    click(&mut b, "g.mora[data-sentence='0'][data-mora='1'] rect");
    b.wait_for(
        "omokage.pitch.view.sentences[0].tones[1] === 'H'",
        Duration::from_secs(20),
    )
    .unwrap_or_else(|e| panic!("the flip did not take: {e}; console: {:?}", b.console()));
    click(&mut b, "g.mora[data-sentence='0'][data-mora='3'] rect");
    b.wait_for(
        "omokage.pitch.view.sentences[0].tones[3] === 'L'",
        Duration::from_secs(20),
    )
    .unwrap();
    let after = b.eval("omokage.pitch.view.sentences[0]").unwrap();
    assert_eq!(after["tones"].as_str().unwrap(), "HHLLLLLHL");
    let png = b.screenshot_png().unwrap();
    std::fs::write(dir.join("pitch.png"), &png).unwrap();

    // The model curve the page draws moved: up on メ, down on フ.
    let curve_mean = |s: &Value, m: usize| {
        let mora = &s["moras"][m];
        let frame = s["frame_s"].as_f64().unwrap();
        let (a, b) = (
            mora["start_s"].as_f64().unwrap(),
            mora["end_s"].as_f64().unwrap(),
        );
        let v: Vec<f64> = s["f0_hz"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .filter(|(k, _)| (a + 0.3 * (b - a)..=b).contains(&(*k as f64 * frame)))
            .map(|(_, f)| f.as_f64().unwrap())
            .filter(|&f| f > 0.0)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    for (m, up) in [(1, true), (3, false)] {
        let (x, y) = (curve_mean(&before, m), curve_mean(&after, m));
        eprintln!("model F0 of mora {m}: {x:.1} -> {y:.1} Hz");
        assert!(
            if up { y > x * 1.06 } else { y < x / 1.06 },
            "the curve of mora {m} went {x:.1} -> {y:.1} Hz"
        );
    }

    // The saved edits, spoken by the CLI (`say --prosody`, the file's own text) and by the
    // studio's export: the tracked F0 of each flipped mora's vowel moved that way.
    let edits_path = dir.join("edits.json");
    let edits = b.eval("omokage.prosodyJson()").unwrap();
    std::fs::write(&edits_path, edits.as_str().unwrap()).unwrap();
    let plain_wav = dir.join("plain.wav");
    let edited_wav = dir.join("edited.wav");
    let timings = dir.join("plain.json");
    let (ok, err) = common::run(&[
        "say",
        text,
        "-o",
        plain_wav.to_str().unwrap(),
        "--timings",
        timings.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, err) = common::run(&[
        "say",
        "--prosody",
        edits_path.to_str().unwrap(),
        "-o",
        edited_wav.to_str().unwrap(),
    ]);
    assert!(ok, "say --prosody: {err}");
    let exported = b
        .eval(&format!(
            "(async () => {{ const r = await fetch('/api/export', {{method: 'POST', \
               headers: {{'Content-Type': 'application/json'}}, body: JSON.stringify({{ \
               text: {text:?}, format: 'wav', prosody: omokage.pitch.edits }}) }}); \
               const u = new Uint8Array(await r.arrayBuffer()); let s = ''; \
               for (const x of u) s += String.fromCharCode(x); return btoa(s); }})()"
        ))
        .unwrap();
    let exported_wav = dir.join("exported.wav");
    {
        use base64::Engine as _;
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(exported.as_str().unwrap())
            .unwrap();
        std::fs::write(&exported_wav, bytes).unwrap();
    }
    let timings: Value = serde_json::from_slice(&std::fs::read(&timings).unwrap()).unwrap();
    let plain = omokage_pitch::read_wav(&plain_wav).unwrap();
    for (name, path) in [
        ("say --prosody", &edited_wav),
        ("studio export", &exported_wav),
    ] {
        let edited = omokage_pitch::read_wav(path).unwrap();
        for (m, up) in [(1, true), (3, false)] {
            let (t0, t1) = vowel_span(&timings, m);
            let (x, y) = (
                tracked_median(&plain, t0, t1),
                tracked_median(&edited, t0, t1),
            );
            let moved = omokage_pitch::cents(y, x);
            eprintln!("{name}: mora {m} tracked {x:.1} -> {y:.1} Hz ({moved:+.0} cents)");
            assert!(
                if up { moved > 100.0 } else { moved < -100.0 },
                "{name}: mora {m} moved {moved:+.0} cents, asked {}",
                if up { "up" } else { "down" }
            );
        }
    }

    // A new accent phrase boundary before マ (a click between イ and マ): the phrases now
    // start there too and the phrase reset lifts マ's curve.
    let start_before = curve_mean(&after, 7);
    click(&mut b, "rect.gap[data-sentence='0'][data-gap='7']");
    b.wait_for(
        "omokage.pitch.view.sentences[0].phrase_starts.includes(7)",
        Duration::from_secs(20),
    )
    .unwrap();
    let split = b.eval("omokage.pitch.view.sentences[0]").unwrap();
    let start_after = curve_mean(&split, 7);
    eprintln!(
        "phrases {} -> {}; model F0 of マ {start_before:.1} -> {start_after:.1} Hz",
        after["phrase_starts"], split["phrase_starts"]
    );
    assert!(start_after > start_before, "the new phrase did not reset");
    // The edits survive a reload of the page.
    b.navigate(&server.url).unwrap();
    b.wait_for(
        "window.omokage && window.omokage.ready === true",
        Duration::from_secs(60),
    )
    .unwrap();
    let kept = b.eval("omokage.pitch.view.sentences[0]").unwrap();
    assert_eq!(kept["tones"], split["tones"]);
    assert_eq!(kept["phrase_starts"], split["phrase_starts"]);
}

/// One HTTP/1.1 request on its own connection: (status, body). `raw` is sent as is after
/// the request line and a `Host` header (more headers, a blank line, the body).
fn http(url: &str, request_line: &str, raw: &[u8]) -> (u16, String) {
    request(url, request_line, raw, false)
}

/// [`http`], closing the sending side after `raw` when `cut`.
fn request(url: &str, request_line: &str, raw: &[u8], cut: bool) -> (u16, String) {
    let (status, body) = request_bytes(url, request_line, raw, cut);
    (status, String::from_utf8_lossy(&body).into_owned())
}

/// [`request`] with the body as bytes.
fn request_bytes(url: &str, request_line: &str, raw: &[u8], cut: bool) -> (u16, Vec<u8>) {
    use std::io::{Read, Write};
    let host = url.trim_start_matches("http://").trim_end_matches('/');
    let mut s = std::net::TcpStream::connect(host).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let head = format!("{request_line} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n");
    // A server that refuses early may close before the whole body is sent.
    let _ = s.write_all(head.as_bytes()).and_then(|_| s.write_all(raw));
    if cut {
        // The rest of the body never comes: the client gives up its side.
        let _ = s.shutdown(std::net::Shutdown::Write);
    }
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let split = out.windows(4).position(|w| w == b"\r\n\r\n");
    let head = String::from_utf8_lossy(&out[..split.unwrap_or(out.len())]).into_owned();
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = split.map_or(Vec::new(), |i| out[i + 4..].to_vec());
    (status, body)
}

/// A JSON POST.
fn post(url: &str, path: &str, body: &str) -> (u16, String) {
    http(
        url,
        &format!("POST {path}"),
        format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        )
        .as_bytes(),
    )
}

/// Every entry under `dir`, as paths relative to it, sorted.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            out.push(p.strip_prefix(dir).unwrap().display().to_string());
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn the_binary_speech_the_page_plays_is_the_json_speech_sample_for_sample() {
    use base64::Engine as _;
    let dir = common::tempdir("studio-speak-bin");
    let server = common::serve(&dir.join("data"));
    let body = r#"{"text":"今日は良い天気ですね。","voice":"mei","style":"tokyo"}"#;
    let (status, json) = post(&server.url, "/api/speak", body);
    assert_eq!(status, 200, "{json}");
    let json: Value = serde_json::from_str(&json).unwrap();
    let wav = base64::engine::general_purpose::STANDARD
        .decode(json["wav_base64"].as_str().unwrap())
        .unwrap();
    let mut reader = hound::WavReader::new(std::io::Cursor::new(wav)).unwrap();
    let rate = reader.spec().sample_rate;
    let from_wav: Vec<i16> = reader.samples::<i16>().map(Result::unwrap).collect();

    let raw = format!(
        "Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    let (status, bin) = request_bytes(&server.url, "POST /api/speak.bin", raw.as_bytes(), false);
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&bin));
    let len = u32::from_le_bytes(bin[..4].try_into().unwrap()) as usize;
    let header: Value = serde_json::from_slice(&bin[4..4 + len]).unwrap();
    let pcm: Vec<i16> = bin[4 + len..]
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]))
        .collect();
    assert_eq!(bin[4 + len..].len() % 2, 0, "an odd byte after the samples");
    assert_eq!(header["sample_rate_hz"].as_u64(), Some(u64::from(rate)));
    assert_eq!(header["samples"].as_u64(), Some(pcm.len() as u64));
    assert!(
        pcm.len() > rate as usize,
        "{} samples: under a second",
        pcm.len()
    );
    assert_eq!(pcm, from_wav, "the binary samples differ from the WAV's");
    assert_eq!(
        header["plan"], json["plan"],
        "the binary header's plan differs"
    );
    assert_eq!(header["phonemes"], json["phonemes"]);
    assert!(header.get("wav_base64").is_none());

    // Errors come as JSON, as from /api/speak.
    let bad = r#"{"text":"","voice":"mei"}"#;
    let raw = format!(
        "Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{bad}",
        bad.len()
    );
    let (status, err) = request_bytes(&server.url, "POST /api/speak.bin", raw.as_bytes(), false);
    assert_eq!(status, 400);
    let err: Value = serde_json::from_slice(&err).unwrap();
    assert!(
        err["error"].as_str().is_some_and(|e| !e.is_empty()),
        "{err}"
    );
}

#[test]
fn the_studio_refuses_hostile_requests_and_stays_up() {
    use base64::Engine as _;
    let b64 = |bytes: &[u8]| base64::engine::general_purpose::STANDARD.encode(bytes);
    let dir = common::tempdir("studio-hostile");
    let data = dir.join("data");
    let server = common::serve(&data);
    let url = server.url.clone();
    let ok = |what: &str| {
        let (status, body) = http(&url, "GET /api/info", b"\r\n");
        assert_eq!(
            status, 200,
            "the server stopped answering after {what}: {body}"
        );
    };
    let json_error = |status: u16, body: &str, want: u16, said: &str, what: &str| {
        assert_eq!(status, want, "{what}: {status} {body}");
        let v: Value = serde_json::from_str(body)
            .unwrap_or_else(|_| panic!("{what}: the error is not JSON: {body}"));
        let msg = v["error"].as_str().unwrap_or_default();
        assert!(msg.contains(said), "{what}: {msg:?} lacks {said:?}");
    };
    let astronaut =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/astronaut.jpg"))
            .unwrap();
    let cat = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/chelsea.jpg"))
        .unwrap();
    let front = format!(r#"{{"front": "{}"}}"#, b64(&astronaut));

    // Names that would leave the folder, or are not names at all.
    let long = "a".repeat(300);
    for name in [
        "..",
        "..%2F..%2Fescaped",
        "%2Ftmp%2Fescaped",
        "a%00b",
        long.as_str(),
        ".hidden",
        "a%20b",
        "generic",
    ] {
        let (status, body) = post(&url, &format!("/api/people/{name}"), &front);
        assert!(
            (400..500).contains(&status),
            "person name {name:?}: {status} {body}"
        );
        if name == "generic" {
            continue; // the generic head is there to be read
        }
        let (status, _) = http(&url, &format!("GET /api/people/{name}/head.glb"), b"\r\n");
        assert!((400..500).contains(&status), "head of {name:?}: {status}");
        let (status, _) = http(
            &url,
            &format!("GET /api/people/{name}/photos/front.jpg"),
            b"\r\n",
        );
        assert!((400..500).contains(&status), "photo of {name:?}: {status}");
    }
    let (status, _) = http(&url, "GET /api/people/a/photos/..%2F..%2Fpeople", b"\r\n");
    assert_eq!(status, 404);
    assert!(!dir.join("escaped").exists());
    assert!(!Path::new("/tmp/escaped").exists());
    ok("bad names");

    // Uploads are sniffed, and limited.
    let (status, body) = post(
        &url,
        "/api/people/text",
        &format!(
            r#"{{"front": "{}"}}"#,
            b64(b"GIF89a, or any text named front.jpg")
        ),
    );
    json_error(
        status,
        &body,
        400,
        "not a JPEG or PNG",
        "a GIF as the front photo",
    );
    let mut big = vec![0xFF, 0xD8, 0xFF, 0xE0];
    big.resize(21 << 20, 0);
    let (status, body) = post(
        &url,
        "/api/people/big",
        &format!(r#"{{"front": "{}"}}"#, b64(&big)),
    );
    json_error(status, &body, 413, "at most 20 MB", "a 21 MB photo");
    let huge = format!(r#"{{"front": "{}"}}"#, "A".repeat(70 << 20));
    let (status, body) = post(&url, "/api/people/huge", &huge);
    json_error(status, &body, 413, "too large", "a 70 MB request");
    let long_text = format!(r#"{{"text": "{}"}}"#, "あ".repeat(100_001));
    for path in ["/api/sentences", "/api/speak", "/api/prosody"] {
        let (status, body) = post(&url, path, &long_text);
        json_error(status, &body, 400, "longer than 100000", path);
    }
    ok("oversized uploads");

    // Malformed requests: each answered with a JSON error, none takes the server down.
    for (what, path, body, want) in [
        ("not JSON", "/api/speak", "{text: 'x'", 400),
        ("no text", "/api/speak", "{}", 422),
        ("a number as text", "/api/speak", r#"{"text": 5}"#, 422),
        (
            "an unknown voice",
            "/api/speak",
            r#"{"text": "あ", "voice": "x"}"#,
            400,
        ),
        (
            "speed 0",
            "/api/speak",
            r#"{"text": "あ", "speed": 0}"#,
            400,
        ),
        (
            "speed 1e308",
            "/api/speak",
            r#"{"text": "あ", "speed": 1e308}"#,
            400,
        ),
        (
            "an unknown style",
            "/api/speak",
            r#"{"text": "あ", "style": "../../x"}"#,
            400,
        ),
        (
            "a broken edit",
            "/api/speak",
            r#"{"text": "雨", "prosody": {"omokage_prosody": 1, "sentences": [{"text": "雨", "tones": "Q"}]}}"#,
            400,
        ),
        (
            "a style out of range",
            "/api/prosody",
            r#"{"text": "雨", "prosody": {"omokage_prosody": 1, "style": {"speaker": {"rise_force": -3}}}}"#,
            400,
        ),
        (
            "a regrouping past the end",
            "/api/prosody",
            r#"{"text": "雨", "regroup": {"sentence": 4, "phrase_starts": [0]}}"#,
            400,
        ),
        (
            "an export format",
            "/api/export",
            r#"{"text": "あ", "format": "exe"}"#,
            400,
        ),
        (
            "an MP4 of size 0",
            "/api/export",
            r#"{"text": "あ", "format": "mp4", "size": 0}"#,
            400,
        ),
        (
            "points without a photo",
            "/api/people/nobody",
            r#"{"front_points": {}}"#,
            400,
        ),
    ] {
        let (status, got) = post(&url, path, body);
        json_error(status, &got, want, "", what);
    }
    let (status, _) = http(
        &url,
        "POST /api/speak",
        b"Content-Type: text/plain\r\nContent-Length: 2\r\n\r\nhi",
    );
    assert_eq!(status, 415, "a text/plain body");
    let (status, _) = http(
        &url,
        "POST /api/speak",
        b"Content-Type: application/json\r\nContent-Length: 4\r\n\r\n\xff\xfe\x00{",
    );
    assert!(
        (400..500).contains(&status),
        "bytes that are not UTF-8: {status}"
    );
    // A body that never comes: the connection is closed early.
    let (status, _) = request(
        &url,
        "POST /api/speak",
        b"Content-Type: application/json\r\nContent-Length: 1000\r\n\r\n{\"te",
        true,
    );
    assert!(
        status == 0 || (400..500).contains(&status),
        "a cut body: {status}"
    );
    let (status, _) = http(&url, "GARBAGE / nonsense", b"\r\n");
    assert!(
        status == 0 || status >= 400,
        "a garbage request line: {status}"
    );
    ok("malformed requests");

    // A photo that is no face (a cat): refused, and nothing is left of the attempt.
    let (status, body) = post(
        &url,
        "/api/people/cat",
        &format!(r#"{{"front": "{}"}}"#, b64(&cat)),
    );
    json_error(status, &body, 400, "", "a cat as the front photo");
    assert!(
        !data.join("people/cat").exists(),
        "a refused fit left a person"
    );
    assert!(
        !data.join("photos/cat").exists(),
        "a refused fit left its photos"
    );
    // A person made, then a failed replacement: the person and its photos stay as they were.
    let (status, body) = post(&url, "/api/people/astro", &front);
    assert_eq!(status, 200, "{body}");
    let before: Vec<(String, Vec<u8>)> = tree(&data)
        .into_iter()
        .filter(|p| data.join(p).is_file())
        .map(|p| {
            let bytes = std::fs::read(data.join(&p)).unwrap();
            (p, bytes)
        })
        .collect();
    let (status, body) = post(
        &url,
        "/api/people/astro",
        &format!(r#"{{"front": "{}", "replace": true}}"#, b64(&cat)),
    );
    json_error(status, &body, 400, "", "replacing a person with a cat");
    assert!(
        !body.contains(".staging"),
        "the error names the staging folder: {body}"
    );
    let after: Vec<(String, Vec<u8>)> = tree(&data)
        .into_iter()
        .filter(|p| data.join(p).is_file())
        .map(|p| {
            let bytes = std::fs::read(data.join(&p)).unwrap();
            (p, bytes)
        })
        .collect();
    assert_eq!(
        before.iter().map(|x| &x.0).collect::<Vec<_>>(),
        after.iter().map(|x| &x.0).collect::<Vec<_>>(),
        "a failed fit changed the files"
    );
    assert!(before == after, "a failed fit changed a file's bytes");
    assert!(
        tree(&data)
            .iter()
            .all(|p| !p.contains(".staging") && !p.contains(".tmp")),
        "left behind: {:?}",
        tree(&data)
    );
    // The page still loads.
    let (status, body) = http(&url, "GET /", b"\r\n");
    assert_eq!(status, 200);
    assert!(body.contains("omokage studio"));
    ok("the failed fits");
}

#[test]
fn serve_warns_when_it_listens_beyond_this_computer() {
    let dir = common::tempdir("studio-host");
    let mut child = common::bin()
        .args(["serve", "--port", "0", "--host", "0.0.0.0", "--data"])
        .arg(dir.join("data"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("omokage serve");
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines().map_while(Result::ok);
    let warning = lines.by_ref().take(20).find(|l| l.contains("warning"));
    let _ = child.kill();
    let _ = child.wait();
    let warning = warning.expect("no warning for --host 0.0.0.0");
    assert!(warning.contains("no password"), "{warning}");
}
