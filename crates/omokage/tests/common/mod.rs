//! Shared set-up of the end-to-end tests: the real dictionary and voices, fetched into the
//! cache on first use, loaded once per test binary.

#![allow(dead_code)]

pub mod texts;

use std::sync::OnceLock;

use omokage::Engine;
use omokage_accent::FrontEnd;
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};
use omokage_synth::Voice;

pub fn cache() -> Cache {
    Cache::new(None).expect("cache folder")
}

pub fn front_end() -> &'static FrontEnd {
    static FRONT: OnceLock<FrontEnd> = OnceLock::new();
    FRONT.get_or_init(|| {
        let dict = cache()
            .dictionary(&StderrProgress::new())
            .expect("dictionary");
        FrontEnd::load(&dict).expect("load dictionary")
    })
}

pub fn voice(id: VoiceId) -> Voice {
    let path = cache().voice(id, &StderrProgress::new()).expect("voice");
    Voice::load(&path).expect("load voice")
}

/// An engine with the Mei voice.
pub fn engine() -> &'static Engine {
    static ENGINE: OnceLock<Engine> = OnceLock::new();
    ENGINE.get_or_init(|| {
        let dict = cache()
            .dictionary(&StderrProgress::new())
            .expect("dictionary");
        Engine::from_parts(
            FrontEnd::load(&dict).expect("dictionary"),
            voice(VoiceId::Mei),
        )
    })
}

/// Path of the built `omokage` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_omokage"))
}

/// Runs `omokage ARGS`: (success, stderr). A panic message in stderr fails the test.
pub fn run(args: &[&str]) -> (bool, String) {
    let out = bin().args(args).output().expect("run omokage");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    (out.status.success(), err)
}

/// A fresh, empty folder under the system's temporary folder for one test.
pub fn tempdir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("omokage-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Asserts that `omokage ARGS` fails, says `message`, does not panic, and leaves neither
/// `output` nor a temporary file (a hidden `.NAME.tmp...`) beside it.
pub fn assert_fails(args: &[&str], message: &str, output: &std::path::Path) {
    let (ok, err) = run(args);
    assert!(!ok, "{args:?} should fail");
    assert!(
        err.contains(message),
        "{args:?}: stderr {err:?} lacks {message:?}"
    );
    assert!(!output.exists(), "{} was written", output.display());
    let Some(Ok(entries)) = output.parent().map(std::fs::read_dir) else {
        return; // the output's folder does not exist (one of the errors tested)
    };
    let leftovers: Vec<_> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

/// Our speech as a "recording": its samples as an [`omokage_pitch::Audio`] and its phoneme
/// times as label-file entries.
pub fn as_recording(
    speech: &omokage::Speech,
) -> (omokage_pitch::Audio, Vec<omokage_align::LabEntry>) {
    let audio = omokage_pitch::Audio::from_samples(
        speech.plan.sample_rate_hz,
        speech.samples.iter().map(|&x| x as f64).collect(),
    );
    let lab = speech
        .plan
        .phonemes
        .iter()
        .map(|p| omokage_align::LabEntry {
            start_s: p.start_s,
            end_s: p.end_s,
            symbol: p.symbol.clone(),
        })
        .collect();
    (audio, lab)
}

/// Whether a test may go on with an external tool (ffmpeg, Chromium, open_jtalk, npm):
/// `found` is whether it was found. Missing on a developer's machine, the check is skipped
/// with a loud notice; missing in CI (`CI` set), the test fails, so a green CI run means
/// every check ran.
pub fn tool_available(tool: &str, found: bool, install: &str) -> bool {
    if found {
        return true;
    }
    if std::env::var_os("CI").is_some() {
        panic!("{tool} is missing in CI, where every check must run: {install}");
    }
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "\n!!!!!!!! SKIPPED: {tool} is not available here, its checks did NOT run ({install}) !!!!!!!!\n"
    );
    false
}

/// The Chromium binary on the PATH (Debian's `chromium`, or another name it goes by).
pub fn find_chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| {
            std::process::Command::new(c)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

/// The Chromium to drive, or `None` when it is missing off CI (reported as skipped; on CI
/// a missing Chromium fails the test).
pub fn chromium() -> Option<&'static str> {
    let found = find_chromium();
    if tool_available("chromium", found.is_some(), "apt-get install -y chromium") {
        found
    } else {
        None
    }
}

/// `omokage serve` on a free port, stopped when dropped.
pub struct Server {
    pub child: std::process::Child,
    /// `http://127.0.0.1:PORT/`, as the server printed it.
    pub url: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts the studio with `data` as its folder; waits (up to 10 minutes: the first run
/// fetches the dictionary and the voice) for the address it prints.
pub fn serve(data: &std::path::Path) -> Server {
    use std::io::{BufRead, BufReader};
    // The data must be in the cache first so the wait below is short.
    let _ = engine();
    let mut child = bin()
        .args(["serve", "--port", "0", "--data"])
        .arg(data)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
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
        .recv_timeout(std::time::Duration::from_secs(600))
        .expect("omokage serve printed no address");
    Server { child, url }
}
