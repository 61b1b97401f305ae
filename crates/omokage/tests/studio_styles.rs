//! The studio's style page (`omokage serve`, `web/styles.js`) in real headless Chromium,
//! driven over the DevTools protocol: recordings of reading-list sentences spoken by the CLI
//! in the Osaka preset, given to the page as WAV + .txt files, learn a style that is closer
//! to the Osaka preset than to the Tokyo one where they differ (and the same sentences in
//! the Tokyo preset learn one closer to Tokyo, so the check can fail); the style appears in
//! `/api/info` and in the speak page's style list and speaks; bad requests are refused with
//! clear 4xx errors and leave nothing behind; the page's microphone recording (Chromium's
//! fake microphone) is a valid WAV of the recorded length.

#[path = "common/cdp.rs"]
mod cdp;
mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use base64::Engine as _;
use omokage::styles::{load, osaka_style, tokyo_style};
use omokage_f0model::style::Style;
use serde_json::Value;

/// Reading-list sentences recorded (0-based indices into `omokage learn --script`): short
/// and long, statements and a question, several accent phrases each.
const RECORDED: [usize; 4] = [0, 2, 6, 9];

/// Speaks `sentences` with `omokage say --style STYLE` into `dir/NN.wav`, with `dir/NN.txt`
/// beside each; returns the WAV paths.
fn record_with_cli(dir: &Path, style: &str, sentences: &[String]) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    sentences
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let wav = dir.join(format!("{:02}.wav", i + 1));
            let (ok, err) = common::run(&[
                "-q",
                "say",
                "--style",
                style,
                "-o",
                wav.to_str().unwrap(),
                s,
            ]);
            assert!(ok, "say --style {style} {s}: {err}");
            std::fs::write(wav.with_extension("txt"), s).unwrap();
            wav
        })
        .collect()
}

/// The files in the studio's styles folder, hidden ones too.
fn style_files(data: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(data.join("styles"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// The scratch folders of the server with process id `pid` left in the temporary folder.
fn scratch_left(pid: u32) -> Vec<String> {
    let prefix = format!("omokage-style-{pid}-");
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&prefix))
        .collect()
}

/// The parameters where the Osaka and Tokyo presets differ clearly (at least 0.06 apart,
/// 0.05 log-Hz or 5 /s): (name, value) of a style.
fn distinctive(s: &Style) -> [(&'static str, f64); 4] {
    [
        ("fall_force", s.speaker.fall_force),
        ("fall_rate", s.speaker.fall_rate),
        ("accent_phrase_reset", s.nonlinguistic.accent_phrase_reset),
        ("final_lowering", s.nonlinguistic.final_lowering),
    ]
}

/// Where `learned` lies between `far` and `near` on each distinctive parameter: (name,
/// learned value, position) with position 0 at `far`'s value, 1 at `near`'s (above 1: past
/// it), and whether it is clearly nearer `near`: at most half as far from it as from `far`.
fn between(learned: &Style, near: &Style, far: &Style) -> Vec<(&'static str, f64, f64, bool)> {
    distinctive(learned)
        .into_iter()
        .zip(distinctive(near))
        .zip(distinctive(far))
        .map(|(((name, l), (_, n)), (_, f))| {
            (
                name,
                l,
                (l - f) / (n - f),
                (l - n).abs() < 0.5 * (l - f).abs(),
            )
        })
        .collect()
}

/// A JavaScript expression of the bytes of `path` (a `Uint8Array`, from base64).
fn js_bytes(path: &Path) -> String {
    let b64 = base64::engine::general_purpose::STANDARD.encode(std::fs::read(path).unwrap());
    format!("Uint8Array.from(atob('{b64}'), c => c.charCodeAt(0))")
}

/// Runs `omokageStyles.learn(ARGS)` (`args` is JavaScript) in the page and waits for it (a
/// learn may take longer than one evaluation may): `[status, answer or error]`, status 200
/// for a success.
fn learn_in_page(b: &mut cdp::Browser, args: &str) -> Value {
    b.eval(&format!(
        "window.__learned = null; \
         (async () => {{ try {{ window.__learned = [200, await omokageStyles.learn({args})]; }} \
           catch (e) {{ window.__learned = [e.status ?? 0, e.message]; }} }})(); true"
    ))
    .unwrap_or_else(|e| {
        panic!(
            "learn({}...): {e}",
            args.chars().take(40).collect::<String>()
        )
    });
    b.wait_for("window.__learned", Duration::from_secs(600))
        .unwrap_or_else(|e| panic!("learn: {e}; console: {:?}", b.console()))
}

#[test]
fn the_style_page_learns_a_style_that_the_speak_page_offers() {
    let Some(chromium) = common::chromium() else {
        return;
    };
    let dir = common::tempdir("studio-styles");
    let data = dir.join("data");
    let server = common::serve(&data);
    let pid = server.child.id();
    let mut b = cdp::Browser::launch_with_args(
        chromium,
        1000,
        800,
        &[
            "--use-fake-ui-for-media-stream",
            "--use-fake-device-for-media-stream",
        ],
    )
    .expect("chromium");
    b.navigate(&server.url).expect("the page loads");
    b.wait_for(
        "window.omokage?.ready === true && window.omokageStyles?.ready === true",
        Duration::from_secs(60),
    )
    .unwrap_or_else(|e| panic!("the page did not load: {e}; console: {:?}", b.console()));

    // The reading list: the page shows `omokage learn --script`'s sentences, each with a
    // Record button.
    let out = common::bin().args(["learn", "--script"]).output().unwrap();
    let cli_script: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| l.split('\t').nth(1).map(str::to_string))
        .collect();
    let shown = b
        .eval(
            "[omokageStyles.script, [...document.querySelectorAll('#style-script li')] \
               .map(li => li.querySelector('button.style-record') ? li.textContent : null)]",
        )
        .unwrap();
    let script: Vec<String> = serde_json::from_value(shown[0].clone()).unwrap();
    assert_eq!(script, cli_script);
    let items: Vec<Option<String>> = serde_json::from_value(shown[1].clone()).unwrap();
    assert_eq!(items.len(), script.len());
    for (item, sentence) in items.iter().zip(&script) {
        assert!(
            item.as_deref()
                .is_some_and(|t| t.contains(sentence.as_str())),
            "{item:?} lacks {sentence} or a Record button"
        );
    }

    // Recordings with a known style: the CLI speaks four reading-list sentences in the
    // Osaka preset (and, for the control, in the Tokyo one).
    let sentences: Vec<String> = RECORDED.iter().map(|&i| script[i].clone()).collect();
    let osaka_wavs = record_with_cli(&dir.join("osaka"), "osaka", &sentences);
    let tokyo_wavs = record_with_cli(&dir.join("tokyo"), "tokyo", &sentences);

    // Through the page's own controls: the WAV + .txt files in the file input (paired by
    // stem), a name, "Learn the style".
    let input = b
        .call(
            "Runtime.evaluate",
            serde_json::json!({ "expression": "document.getElementById('style-files')" }),
        )
        .unwrap();
    let object_id = input["result"]["objectId"]
        .as_str()
        .expect("the file input");
    let mut files: Vec<String> = osaka_wavs
        .iter()
        .flat_map(|w| [w.clone(), w.with_extension("txt")])
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    files.reverse();
    b.call(
        "DOM.setFileInputFiles",
        serde_json::json!({ "files": files, "objectId": object_id }),
    )
    .unwrap();
    let pairs = b
        .wait_for(
            "omokageStyles.files.length === 4 && document.getElementById('style-pairs').textContent",
            Duration::from_secs(10),
        )
        .unwrap();
    eprintln!("file input: {pairs}");
    assert!(
        pairs.as_str().unwrap().contains("01, 02, 03, 04"),
        "{pairs}"
    );
    let started = Instant::now();
    b.eval(
        "document.getElementById('style-name').value = 'learned'; \
         document.getElementById('style-learn').click()",
    )
    .unwrap();
    let answer = b
        .wait_for(
            "omokageStyles.last && !document.getElementById('style-learn').disabled \
               && omokageStyles.last",
            Duration::from_secs(600),
        )
        .unwrap_or_else(|e| panic!("learn: {e}; console: {:?}", b.console()));
    let page_s = started.elapsed().as_secs_f64();
    eprintln!("learned from the Osaka recordings in {page_s:.1} s (server: {answer})");
    assert!(answer.get("error").is_none(), "{answer}");
    assert_eq!(answer["name"], "learned");
    assert_eq!(answer["sentences"], 4, "{answer}");
    assert_eq!(answer["skipped"].as_array().unwrap().len(), 0, "{answer}");
    let (fit, cv) = (
        answer["fit_pct"].as_f64().unwrap(),
        answer["cv_pct"].as_f64().unwrap(),
    );
    assert!(fit < 5.0 && cv < 6.0, "fit {fit:.2} %, CV {cv:.2} %");
    let per: Vec<Value> = serde_json::from_value(answer["per_recording"].clone()).unwrap();
    assert_eq!(per.len(), 4);
    for (r, wav) in per.iter().zip(&osaka_wavs) {
        let stem = wav.file_stem().unwrap().to_str().unwrap();
        assert_eq!(r["name"], stem, "{r}");
        assert_eq!(r["sentences"], 1, "{r}");
        assert!(r["fit_pct"].as_f64().unwrap() < 6.0, "{r}");
    }
    let shown = b
        .eval(
            "[document.getElementById('style-status').textContent, \
               document.getElementById('style-result').textContent]",
        )
        .unwrap();
    eprintln!("the page says: {shown}");
    assert!(
        shown[0].as_str().unwrap().contains("learned \"learned\""),
        "{shown}"
    );
    assert!(shown[1].as_str().unwrap().contains("cross-validated"));

    // The style is the studio's: in /api/info, in the speak page's list (chosen), and on disk.
    let listed = b
        .wait_for(
            "(async () => { const info = await (await fetch('/api/info')).json(); \
               const sel = document.getElementById('style'); \
               return info.styles.includes('learned') && sel.value === 'learned' \
                 && [info.styles, [...sel.options].map(o => o.value)]; })()",
            Duration::from_secs(10),
        )
        .unwrap_or_else(|e| panic!("the style is not listed: {e}"));
    eprintln!("styles: {listed}");
    assert_eq!(style_files(&data), ["learned.toml"]);
    let osaka = osaka_style("mei");
    let tokyo = tokyo_style("mei");
    let learned = load(&data.join("styles/learned.toml")).expect("a valid style file");
    assert_eq!(learned.name, "learned");
    for (name, value, at, _) in between(&learned, &osaka, &tokyo) {
        let (o, t) = (
            distinctive(&osaka).iter().find(|p| p.0 == name).unwrap().1,
            distinctive(&tokyo).iter().find(|p| p.0 == name).unwrap().1,
        );
        eprintln!(
            "from Osaka speech: {name} = {value:.4} (osaka {o}, tokyo {t}): {:.0} % of the \
             way from tokyo to osaka",
            100.0 * at
        );
    }
    // Fall force and the accent-phrase reset are what the Osaka preset changes most and a
    // fit measures well: each must come out clearly nearer Osaka's value than Tokyo's.
    let checked = |learned: &Style, near: &Style, far: &Style| {
        between(learned, near, far)
            .into_iter()
            .filter(|(n, ..)| matches!(*n, "fall_force" | "accent_phrase_reset"))
            .collect::<Vec<_>>()
    };
    for (name, value, at, nearer) in checked(&learned, &osaka, &tokyo) {
        assert!(
            nearer,
            "{name} = {value:.4} learned from Osaka speech is not near Osaka's ({:.0} % of \
             the way from Tokyo's)",
            100.0 * at
        );
    }

    // A second learn of that name is refused unless it replaces; replacing it with the
    // Tokyo recordings (the control) moves those parameters to Tokyo's.
    let tokyo_js: Vec<String> = tokyo_wavs
        .iter()
        .zip(&sentences)
        .map(|(w, s)| {
            format!(
                "{{ wav: {}, text: {} }}",
                js_bytes(w),
                Value::from(s.as_str())
            )
        })
        .collect();
    let tokyo_js = format!("[{}]", tokyo_js.join(", "));
    let refused = learn_in_page(&mut b, &format!("'learned', {tokyo_js}, false"));
    assert_eq!(refused[0], 409, "{refused}");
    assert!(refused[1].as_str().unwrap().contains("exists"), "{refused}");
    let started = Instant::now();
    let answer = learn_in_page(&mut b, &format!("'learned', {tokyo_js}, true"));
    let control_s = started.elapsed().as_secs_f64();
    eprintln!(
        "learned from the Tokyo recordings in {control_s:.1} s: {}",
        answer[1]
    );
    assert_eq!(answer[0], 200, "{answer}");
    let control = load(&data.join("styles/learned.toml")).unwrap();
    for (name, value, at, _) in between(&control, &tokyo, &osaka) {
        eprintln!(
            "from Tokyo speech: {name} = {value:.4}: {:.0} % of the way from osaka to tokyo",
            100.0 * at
        );
    }
    for (name, value, at, nearer) in checked(&control, &tokyo, &osaka) {
        assert!(
            nearer,
            "{name} = {value:.4} learned from Tokyo speech is not near Tokyo's ({:.0} % of \
             the way from Osaka's)",
            100.0 * at
        );
    }
    assert_eq!(style_files(&data), ["learned.toml"]);

    // The learned style speaks in the speak page.
    let spoken = b
        .eval(
            "(async () => { const r = await fetch('/api/speak', { method: 'POST', \
               headers: { 'Content-Type': 'application/json' }, \
               body: JSON.stringify({ text: 'こんにちは。', style: 'learned' }) }); \
               const d = await r.json(); return [r.status, d.duration_s ?? d.error]; })()",
        )
        .unwrap();
    assert_eq!(spoken[0], 200, "{spoken}");

    // Refused, with clear 4xx errors, leaving nothing behind.
    let wav0 = js_bytes(&osaka_wavs[0]);
    let text0 = Value::from(sentences[0].as_str());
    let other = Value::from(script[11].as_str());
    let cases = [
        (
            "a WAV that is not one",
            format!(
                "'notwav', [{{ wav: new TextEncoder().encode('OggS' + 'x'.repeat(400)), text: {text0} }}]"
            ),
            400,
            "not a WAV file",
        ),
        (
            "a name out of the folder",
            format!("'../x', [{{ wav: {wav0}, text: {text0} }}]"),
            400,
            "not a name",
        ),
        (
            "a preset's name",
            format!("'osaka', [{{ wav: {wav0}, text: {text0} }}]"),
            400,
            "built-in",
        ),
        (
            "another preset's name",
            format!("'tokyo', [{{ wav: {wav0}, text: {text0} }}]"),
            400,
            "built-in",
        ),
        (
            "no recordings",
            "'empty', []".to_string(),
            400,
            "no recordings",
        ),
        (
            "an empty transcript",
            format!("'notext', [{{ wav: {wav0}, text: '  ' }}]"),
            400,
            "no transcript",
        ),
        (
            "a recording that does not say its transcript",
            format!("'wrong', [{{ wav: {wav0}, text: {other} }}]"),
            400,
            "nothing to learn from",
        ),
        (
            "a transcript over 100,000 characters",
            format!("'long', [{{ wav: {wav0}, text: 'あ'.repeat(100001) }}]"),
            400,
            "100000",
        ),
        (
            "more than 50 MB of audio (52.5 MB once decoded)",
            "'big', [{ wav: new Uint8Array(52500000) }]".to_string(),
            413,
            "50 MB",
        ),
    ];
    for (what, args, status, needle) in &cases {
        let started = Instant::now();
        let got = learn_in_page(&mut b, args);
        eprintln!(
            "{what}: {} {} ({:.1} s)",
            got[0],
            got[1],
            started.elapsed().as_secs_f64()
        );
        assert_eq!(got[0], *status, "{what}: {got}");
        assert!(got[1].as_str().unwrap().contains(needle), "{what}: {got}");
        assert_eq!(style_files(&data), ["learned.toml"], "{what}");
        assert!(
            scratch_left(pid).is_empty(),
            "{what}: {:?}",
            scratch_left(pid)
        );
    }
    // A body over the limit (80 MiB) is refused as JSON too, and a body that is not JSON.
    let raw = b
        .eval(
            "(async () => { const out = []; \
               for (const body of ['{\"recordings\": [{\"wav\": \"' + 'A'.repeat(80 << 20) + '\"}]}', 'nope']) { \
                 const r = await fetch('/api/styles/raw', { method: 'POST', \
                   headers: { 'Content-Type': 'application/json' }, body }); \
                 out.push([r.status, (await r.json()).error]); } \
               return out; })()",
        )
        .unwrap();
    eprintln!("raw bodies: {raw}");
    assert_eq!(raw[0][0], 413, "{raw}");
    assert!(raw[0][1].as_str().unwrap().contains("50 MB"), "{raw}");
    assert_eq!(raw[1][0], 400, "{raw}");
    assert!(raw[1][1].as_str().unwrap().contains("not JSON"), "{raw}");
    assert_eq!(style_files(&data), ["learned.toml"]);

    // The microphone: Chromium's fake one (a beep), recorded for 2 s, is a 16-bit mono WAV
    // of about that length, with sound in it.
    let take = b
        .eval(
            "(async () => { const t = await omokageStyles.recordFor(1, 2.0); \
               const u = new Uint8Array(t.wav); let s = ''; \
               for (let i = 0; i < u.length; i += 0x8000) \
                 s += String.fromCharCode(...u.subarray(i, i + 0x8000)); \
               return [btoa(s), t.duration_s, t.sample_rate_hz]; })()",
        )
        .unwrap_or_else(|e| panic!("recording: {e}; console: {:?}", b.console()));
    let wav = base64::engine::general_purpose::STANDARD
        .decode(take[0].as_str().unwrap())
        .unwrap();
    let path = dir.join("mic.wav");
    std::fs::write(&path, &wav).unwrap();
    let reader = hound::WavReader::open(&path).expect("the take is a WAV file");
    let spec = reader.spec();
    assert_eq!((spec.channels, spec.bits_per_sample), (1, 16), "{spec:?}");
    assert_eq!(f64::from(spec.sample_rate), take[2].as_f64().unwrap());
    let audio = omokage_pitch::read_wav(&path).expect("omokage reads the take");
    let peak = audio.samples.iter().fold(0.0f64, |m, s| m.max(s.abs()));
    eprintln!(
        "microphone: {:.2} s at {} Hz recorded in 2 s, peak {peak:.2}",
        audio.duration_s(),
        audio.sample_rate_hz
    );
    assert!(
        (1.7..=2.4).contains(&audio.duration_s()),
        "{:.2} s recorded in 2 s",
        audio.duration_s()
    );
    assert!(peak > 0.05, "the take is silent (peak {peak})");
    // The Record / Stop buttons of the list: a take, shown with its length and a player.
    let ui = b
        .eval(
            "(async () => { const b = document.querySelector('#style-script li[data-index=\"2\"] button'); \
               b.click(); \
               await new Promise(r => { const w = () => omokageStyles.recording ? r() : setTimeout(w, 20); w(); }); \
               const during = b.textContent; \
               await new Promise(r => setTimeout(r, 1000)); b.click(); \
               await new Promise(r => { const w = () => omokageStyles.takes.has(2) ? r() : setTimeout(w, 20); w(); }); \
               const li = b.closest('li'); \
               return [during, b.textContent, omokageStyles.takes.get(2).duration_s, \
                 !!li.querySelector('audio'), li.querySelector('.style-take').textContent]; })()",
        )
        .unwrap_or_else(|e| panic!("the Record button: {e}; console: {:?}", b.console()));
    eprintln!("the Record button: {ui}");
    assert_eq!(ui[0], "Stop", "{ui}");
    assert_eq!(ui[1], "Record again", "{ui}");
    let d = ui[2].as_f64().unwrap();
    assert!((0.7..=1.4).contains(&d), "{d:.2} s recorded in 1 s");
    assert_eq!(ui[3], true, "{ui}");
    // Beeps do not say the sentence: the page's takes are read by the server (the refusal is
    // the alignment's, not the WAV reader's) and refused.
    let beep = learn_in_page(&mut b, "'beeps', [...omokageStyles.takes.values()]");
    eprintln!("learning from the beeps: {beep}");
    assert_eq!(beep[0], 400, "{beep}");
    let message = beep[1].as_str().unwrap();
    assert!(
        !message.contains("not a WAV") && !message.contains("cannot use"),
        "{beep}"
    );
    assert_eq!(style_files(&data), ["learned.toml"]);
    assert!(scratch_left(pid).is_empty(), "{:?}", scratch_left(pid));

    // The server still answers.
    let info = b
        .eval("(async () => { const r = await fetch('/api/info'); return [r.status, (await r.json()).styles]; })()")
        .unwrap();
    assert_eq!(info[0], 200, "{info}");
    assert!(
        info[1]
            .as_array()
            .unwrap()
            .contains(&Value::from("learned"))
    );
    drop(b);
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}
