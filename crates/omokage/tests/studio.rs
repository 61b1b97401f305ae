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
use std::process::{Child, Stdio};
use std::time::Duration;

use serde_json::Value;

/// `omokage serve` on a free port, stopped when dropped.
struct Server {
    child: Child,
    url: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the studio with `data` as its folder; waits (up to 10 minutes: the first run
/// fetches the dictionary and the voice) for the address it prints.
fn serve(data: &Path) -> Server {
    // The data must be in the cache first so the wait below is short.
    let _ = common::engine();
    let mut child = common::bin()
        .args(["serve", "--port", "0", "--data"])
        .arg(data)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("omokage serve");
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(rest) = line.split("http://").nth(1) {
                let _ = tx.send(format!(
                    "http://{}",
                    rest.split_whitespace().next().unwrap_or("")
                ));
            }
        }
    });
    let url = rx
        .recv_timeout(Duration::from_secs(600))
        .expect("omokage serve printed no address");
    Server { child, url }
}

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

/// The opening of the mouth in a weights object: the vowel shapes' sum.
const OPENING_JS: &str = "w => ['a','i','u','e','o'].reduce((s, n) => s + (w[n] || 0), 0)";

#[test]
fn the_studio_shows_the_head_and_speaks_in_time_with_the_audio_clock() {
    let chromium = common::find_chromium();
    if !common::tool_available(
        "chromium",
        chromium.is_some(),
        "apt-get install -y chromium",
    ) {
        return;
    }
    let Some(chromium) = chromium else { return };
    let dir = common::tempdir("studio");
    let server = serve(&dir.join("data"));
    let mut b = cdp::Browser::launch(chromium, 900, 700).expect("chromium");
    b.navigate(&server.url).expect("the page loads");
    b.wait_for(
        "window.omokage && window.omokage.ready === true",
        Duration::from_secs(60),
    )
    .unwrap_or_else(|e| panic!("the head did not load: {e}; console: {:?}", b.console()));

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
