//! The studio's latency and load benchmark (issue 11), against the release `omokage serve`.
//!
//! ```sh
//! cargo build --release -p omokage
//! cargo run --release -p omokage --example studio_bench -- [--json figures.json]
//! ```
//!
//! 1. Latency, in real headless Chromium driven over its DevTools protocol
//!    (`tests/common/cdp.rs`): from `omokage.speak(text)` (what the Speak button calls) to
//!    the first sound, that is until the audio clock reaches the start the page scheduled
//!    the first sentence's source at, for a one-sentence text, a ten-sentence text starting
//!    with the same sentence, and one long sentence. Each after a warm-up (the very first,
//!    which also creates the page's `AudioContext`, is reported as "cold"). The page is
//!    instrumented from outside (its `fetch`, `createBuffer` and
//!    `AudioBufferSourceNode.start` wrapped), which splits the figure into: the
//!    `/api/sentences` round trip, the first `/api/speak.bin` round trip (synthesis, the
//!    transfer), the header parsed, the samples copied into an audio buffer, and the page's
//!    scheduling margin (`start = max(end, currentTime + 0.04)`). The texts take turns run
//!    by run, so that whatever else the machine does weighs on all alike. Two references:
//!    the same first `/api/speak.bin` sent by this program with the browser idle (synthesis
//!    and transfer alone), and the one-sentence text with the page's animation loop stopped (the head
//!    not drawn: software WebGL competes for the CPUs in headless Chromium).
//! 2. Load: every sentence alone (the baseline), then all of them at once from as many
//!    threads (`POST /api/speak`, voice mei, style default); each must answer 200 with a
//!    WAV that decodes and lasts more than 0 s. Meanwhile another thread fetches the page's
//!    files (`/`, `/studio.js`, `/api/info`, the generic head) again and again, and
//!    Chromium loads the page until its head is ready.
//!
//! The exit code is 1 if a request failed or a page file took longer than `--max-page-ms`
//! (2000) during the load, 2 if the benchmark could not run. The first-sound target
//! (< 300 ms) is reported, not enforced. The system's load average is printed before and
//! after: on a shared machine the figures vary by a factor of two from run to run.

#[path = "../tests/common/cdp.rs"]
mod cdp;

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier, Mutex, mpsc};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use base64::Engine as _;
use serde_json::{Value, json};

/// The first-sound target of issue 11, ms.
const TARGET_MS: f64 = 300.0;

/// The one-sentence text, also the first sentence of the ten-sentence one.
const ONE: &str = "駅前の新しいパン屋は、朝七時から開いています。";

/// A long first sentence: the latency grows with the first sentence's length.
const LONG: &str =
    "東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定です。";

/// Sentences the load uses besides the reading list (`GET /api/script`).
const MORE_LOAD_SENTENCES: &[&str] = &[
    "彼女は毎朝六時に起きて、公園を走ります。",
    "図書館は月曜日が休みなので、火曜日に行きます。",
];

/// The studio's reading list (`GET /api/script`, that of `omokage learn --script`).
fn reading_list(server: &Server) -> Result<Vec<String>> {
    let reply = http(&server.addr, "GET", "/api/script", None)?;
    if reply.status != 200 {
        bail!("GET /api/script: status {}", reply.status);
    }
    let v: Value = serde_json::from_slice(&reply.body).context("/api/script is not JSON")?;
    let list: Vec<String> =
        serde_json::from_value(v["sentences"].clone()).context("/api/script has no sentences")?;
    if list.len() < 10 {
        bail!("/api/script lists {} sentences, 10 are needed", list.len());
    }
    Ok(list)
}

/// What the latency table's columns are.
const LEGEND: &str = "  \
  first sound: omokage.speak(text) called to the audio clock at the first source's start
  observed:    the same, seen by polling the audio clock in the page
  segment:     the call to the first source scheduled (the first segment existing)
  sentences:   the /api/sentences round trip (to its JSON parsed)
  speak:       the first /api/speak.bin round trip (synthesis, transfer, body received)
  parse:       its JSON header parsed; copy: the PCM copied into an audio buffer, scheduled
  other:       before /api/sentences (stop, AudioContext resume), between the requests
  margin:      the page's scheduling lead (start = currentTime + 0.04 s)
  direct:      the same first /api/speak.bin sent by this program, the browser idle
  audio:       the first sentence's duration";

/// The page's files fetched during the load.
const PAGE_PATHS: &[&str] = &[
    "/",
    "/studio.js",
    "/api/info",
    "/api/people/generic/head.glb",
];

const HELP: &str = "\
studio_bench: latency (Speak to first sound, in headless Chromium) and load (concurrent
/api/speak requests) of `omokage serve`.

USAGE:
    cargo build --release -p omokage
    cargo run --release -p omokage --example studio_bench -- [OPTIONS]

OPTIONS:
    --omokage PATH      the omokage binary [default: `omokage` beside the examples folder,
                        i.e. target/release/omokage]
    --chromium PATH     Chromium [default: chromium, chromium-browser or google-chrome on
                        the PATH]
    --runs N            measured runs per text, after one warm-up [default: 5]
    --load N            concurrent speak requests [default: 20]
    --max-page-ms MS    slowest page file allowed during the load [default: 2000]
    --json FILE         also write the figures as JSON
    --no-browser        skip the latency part (no Chromium needed)
    --no-load           skip the load part
    -h, --help          this text

The exit code is 1 if a speak request failed or a page file took longer than --max-page-ms
during the load, 2 if the benchmark could not run; the first-sound target (< 300 ms) is
reported only.";

/// The command line.
struct Options {
    omokage: Option<PathBuf>,
    chromium: Option<String>,
    runs: usize,
    load: usize,
    max_page_ms: f64,
    json: Option<PathBuf>,
    browser: bool,
    load_part: bool,
}

fn parse_args() -> Result<Options> {
    let mut o = Options {
        omokage: None,
        chromium: None,
        runs: 5,
        load: 20,
        max_page_ms: 2000.0,
        json: None,
        browser: true,
        load_part: true,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .ok_or_else(|| anyhow!("{name} needs a value (see --help)"))
        };
        match arg.as_str() {
            "-h" | "--help" => {
                println!("{HELP}");
                std::process::exit(0);
            }
            "--omokage" => o.omokage = Some(value("--omokage")?.into()),
            "--chromium" => o.chromium = Some(value("--chromium")?),
            "--runs" => o.runs = value("--runs")?.parse().context("--runs: a number")?,
            "--load" => o.load = value("--load")?.parse().context("--load: a number")?,
            "--max-page-ms" => {
                o.max_page_ms = value("--max-page-ms")?
                    .parse()
                    .context("--max-page-ms: a number")?;
            }
            "--json" => o.json = Some(value("--json")?.into()),
            "--no-browser" => o.browser = false,
            "--no-load" => o.load_part = false,
            other => bail!("unknown argument {other:?} (see --help)"),
        }
    }
    if o.runs == 0 || o.load == 0 {
        bail!("--runs and --load must be at least 1");
    }
    Ok(o)
}

fn main() {
    match run() {
        Ok(true) => {}
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("studio_bench: {e:#}");
            std::process::exit(2);
        }
    }
}

/// The whole benchmark; `Ok(false)` when a check failed.
fn run() -> Result<bool> {
    let options = parse_args()?;
    let omokage = find_omokage(options.omokage.as_deref())?;
    let chromium = if options.browser {
        Some(find_chromium(options.chromium.as_deref())?)
    } else {
        None
    };
    let load_before = load_average();
    let mut server = Server::start(&omokage)?;
    println!(
        "omokage serve: {} (ready {:.1} s after start; {} CPUs, load average {})",
        server.url,
        server.startup_s,
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load_before.as_deref().unwrap_or("unknown")
    );
    let mut figures = json!({
        "omokage": omokage.display().to_string(),
        "server_startup_s": server.startup_s,
        "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
        "target_first_sound_ms": TARGET_MS,
    });
    let mut ok = true;

    let mut browser = None;
    if let Some(chromium) = &chromium {
        let (b, latency) = latency_part(chromium, &server, options.runs)?;
        figures["latency"] = latency;
        browser = Some(b);
    }
    if options.load_part {
        let (load, passed) = load_part(&server, &options, browser.as_mut())?;
        figures["load"] = load;
        ok &= passed;
    }
    let load_after = load_average();
    println!(
        "\nload average (1, 5, 15 min) before: {}, after: {}",
        load_before.as_deref().unwrap_or("unknown"),
        load_after.as_deref().unwrap_or("unknown")
    );
    figures["load_average_before"] = json!(load_before);
    figures["load_average_after"] = json!(load_after);
    figures["passed"] = json!(ok);
    if let Some(path) = &options.json {
        std::fs::write(path, serde_json::to_string_pretty(&figures)? + "\n")
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("\nfigures written to {}", path.display());
    }
    drop(browser);
    server.check_alive()?;
    println!("\n{}", if ok { "PASSED" } else { "FAILED" });
    Ok(ok)
}

/// The system's load average (1, 5 and 15 minutes), where there is `/proc/loadavg`: the
/// figures are only as quiet as the machine.
fn load_average() -> Option<String> {
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(
        text.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" "),
    )
}

// ------------------------------------------------------------------ finding the programs

/// The release `omokage` binary: `--omokage`, else `omokage` in the folder above this
/// example's (`target/release/examples/studio_bench` -> `target/release/omokage`).
fn find_omokage(given: Option<&Path>) -> Result<PathBuf> {
    let path = match given {
        Some(p) => p.to_path_buf(),
        None => {
            let exe = std::env::current_exe().context("cannot find this program's path")?;
            exe.parent()
                .and_then(Path::parent)
                .map(|dir| dir.join(format!("omokage{}", std::env::consts::EXE_SUFFIX)))
                .ok_or_else(|| anyhow!("{} has no grandparent folder", exe.display()))?
        }
    };
    if !path.is_file() {
        bail!(
            "no omokage binary at {}: build it first with `cargo build --release -p omokage` \
             (with the same CARGO_TARGET_DIR), or give --omokage PATH",
            path.display()
        );
    }
    Ok(path)
}

/// Chromium: `--chromium`, else the first of its usual names on the PATH that runs.
fn find_chromium(given: Option<&str>) -> Result<String> {
    let runs = |c: &str| {
        Command::new(c)
            .arg("--version")
            .stdin(Stdio::null())
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if let Some(c) = given {
        if !runs(c) {
            bail!("--chromium {c}: `{c} --version` does not run");
        }
        return Ok(c.to_string());
    }
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| runs(c))
        .map(str::to_string)
        .ok_or_else(|| {
            anyhow!(
                "no Chromium on the PATH (chromium, chromium-browser, google-chrome): install \
                 it (apt-get install chromium), give --chromium PATH, or skip the latency part \
                 with --no-browser"
            )
        })
}

// ------------------------------------------------------------------ the server

/// `omokage serve --port 0` with a throw-away data folder; killed (and the folder removed)
/// when dropped.
struct Server {
    child: Child,
    /// `http://127.0.0.1:PORT/`.
    url: String,
    /// `127.0.0.1:PORT`.
    addr: String,
    data: PathBuf,
    startup_s: f64,
    /// The server's last stderr lines, for error messages.
    stderr: Arc<Mutex<VecDeque<String>>>,
}

impl Server {
    /// Starts the studio and waits (at most 10 minutes: a first run fetches the dictionary
    /// and the voice) for the address it prints.
    fn start(omokage: &Path) -> Result<Server> {
        let data =
            std::env::temp_dir().join(format!("omokage-studio-bench-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&data);
        std::fs::create_dir_all(&data)
            .with_context(|| format!("cannot make {}", data.display()))?;
        let started = Instant::now();
        let mut child = Command::new(omokage)
            .args(["serve", "--port", "0", "--data"])
            .arg(&data)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {}", omokage.display()))?;
        let pipe = child.stderr.take().expect("stderr is piped");
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        let tail = Arc::clone(&stderr);
        let (tx, rx) = mpsc::channel();
        // Reads the server's stderr to its end (a full pipe would stall the server).
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                if let Some(rest) = line.split("http://").nth(1) {
                    let _ = tx.send(rest.split_whitespace().next().unwrap_or("").to_string());
                }
                let mut tail = tail.lock().unwrap_or_else(|p| p.into_inner());
                if tail.len() == 40 {
                    tail.pop_front();
                }
                tail.push_back(line);
            }
        });
        let mut server = Server {
            child,
            url: String::new(),
            addr: String::new(),
            data,
            startup_s: 0.0,
            stderr,
        };
        let address = loop {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(a) => break a,
                Err(_) if started.elapsed() > Duration::from_secs(600) => {
                    bail!(
                        "omokage serve printed no address within 10 minutes:\n{}",
                        server.tail()
                    )
                }
                Err(_) => {
                    if let Ok(Some(status)) = server.child.try_wait() {
                        std::thread::sleep(Duration::from_millis(100));
                        bail!(
                            "omokage serve ended ({status}) before printing its address:\n{}",
                            server.tail()
                        );
                    }
                }
            }
        };
        server.startup_s = started.elapsed().as_secs_f64();
        server.addr = address.trim_end_matches('/').to_string();
        server.url = format!("http://{}/", server.addr);
        Ok(server)
    }

    fn tail(&self) -> String {
        let tail = self.stderr.lock().unwrap_or_else(|p| p.into_inner());
        Vec::from(tail.clone()).join("\n")
    }

    /// An error if the server has ended.
    fn check_alive(&mut self) -> Result<()> {
        if let Ok(Some(status)) = self.child.try_wait() {
            bail!("omokage serve ended ({status}):\n{}", self.tail());
        }
        Ok(())
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.data);
    }
}

// ------------------------------------------------------------------ a plain HTTP client

/// An HTTP reply: status and body.
struct Reply {
    status: u16,
    body: Vec<u8>,
}

/// One HTTP/1.1 request on a fresh connection (`Connection: close`), with a JSON body if
/// `body` is given; the whole reply read (fixed length or chunked).
fn http(addr: &str, method: &str, path: &str, body: Option<&str>) -> Result<Reply> {
    let mut stream =
        TcpStream::connect(addr).with_context(|| format!("cannot connect to {addr}"))?;
    let timeout = Some(Duration::from_secs(300));
    stream.set_read_timeout(timeout)?;
    stream.set_write_timeout(timeout)?;
    stream.set_nodelay(true)?;
    let body = body.unwrap_or("");
    let mut request =
        format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nAccept: */*\r\n");
    if method == "POST" {
        request += &format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            body.len()
        );
    }
    request += "\r\n";
    request += body;
    stream
        .write_all(request.as_bytes())
        .with_context(|| format!("{method} {path}: cannot send"))?;
    let mut raw = Vec::new();
    stream
        .read_to_end(&mut raw)
        .with_context(|| format!("{method} {path}: cannot read the reply"))?;
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .ok_or_else(|| anyhow!("{method} {path}: no end of headers in the reply"))?;
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut rest = raw[split + 4..].to_vec();
    let mut lines = head.split("\r\n");
    let status: u16 = lines
        .next()
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| anyhow!("{method} {path}: bad status line in {head:?}"))?;
    let mut chunked = false;
    let mut length = None;
    for line in lines {
        let Some((name, value)) = line.split_once(':') else {
            continue;
        };
        let value = value.trim();
        if name.eq_ignore_ascii_case("transfer-encoding") && value.contains("chunked") {
            chunked = true;
        } else if name.eq_ignore_ascii_case("content-length") {
            length = value.parse::<usize>().ok();
        }
    }
    if chunked {
        rest = dechunk(&rest).with_context(|| format!("{method} {path}: bad chunked body"))?;
    } else if let Some(n) = length {
        if rest.len() < n {
            bail!(
                "{method} {path}: the body ends after {} of {n} bytes",
                rest.len()
            );
        }
        rest.truncate(n);
    }
    Ok(Reply { status, body: rest })
}

/// The body of a chunked transfer.
fn dechunk(mut data: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    loop {
        let line_end = data
            .windows(2)
            .position(|w| w == b"\r\n")
            .ok_or_else(|| anyhow!("no chunk size line"))?;
        let size_text = String::from_utf8_lossy(&data[..line_end]);
        let size = usize::from_str_radix(size_text.split(';').next().unwrap_or("").trim(), 16)
            .with_context(|| format!("bad chunk size {size_text:?}"))?;
        data = &data[line_end + 2..];
        if size == 0 {
            return Ok(out);
        }
        if data.len() < size + 2 {
            bail!("a chunk is cut short");
        }
        out.extend_from_slice(&data[..size]);
        data = &data[size + 2..];
    }
}

/// Checks a `/api/speak.bin` reply: 200, a header length within the body, a JSON header
/// whose `samples` is what follows it (16-bit PCM) and more than 0. Returns its duration, s.
fn check_binary_speech(reply: &Reply) -> Result<f64> {
    if reply.status != 200 {
        bail!(
            "status {}: {}",
            reply.status,
            String::from_utf8_lossy(&reply.body)
        );
    }
    let body = &reply.body;
    let len = body
        .get(..4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        .context("the reply is shorter than its header length")?;
    let header = body
        .get(4..4 + len)
        .context("the header runs past the reply")?;
    let v: Value = serde_json::from_slice(header).context("the header is not JSON")?;
    let samples = v["samples"].as_u64().context("no samples")? as usize;
    let pcm = body.len() - 4 - len;
    if samples == 0 || pcm != 2 * samples {
        bail!("{pcm} bytes of PCM for {samples} samples");
    }
    let rate = v["sample_rate_hz"].as_f64().context("no sample_rate_hz")?;
    Ok(samples as f64 / rate.max(1.0))
}

/// Checks a `/api/speak` reply: 200, JSON, a RIFF/WAVE file that decodes and lasts more
/// than 0 s (and as long as `duration_s` says, within 50 ms). Returns its duration, s.
fn check_speech(reply: &Reply) -> Result<f64> {
    if reply.status != 200 {
        bail!(
            "status {}: {}",
            reply.status,
            String::from_utf8_lossy(&reply.body)
        );
    }
    let v: Value = serde_json::from_slice(&reply.body).context("the reply is not JSON")?;
    let wav = base64::engine::general_purpose::STANDARD
        .decode(v["wav_base64"].as_str().context("no wav_base64")?)
        .context("wav_base64 is not base64")?;
    if wav.len() < 44 || &wav[..4] != b"RIFF" || &wav[8..12] != b"WAVE" {
        bail!("wav_base64 is not a RIFF/WAVE file");
    }
    let reader = hound::WavReader::new(std::io::Cursor::new(&wav)).context("bad WAV")?;
    let spec = reader.spec();
    let samples = reader.len() as usize / usize::from(spec.channels.max(1));
    let duration = samples as f64 / f64::from(spec.sample_rate.max(1));
    if duration <= 0.0 {
        bail!("the WAV is empty");
    }
    let said = v["duration_s"].as_f64().context("no duration_s")?;
    if (said - duration).abs() > 0.05 {
        bail!("duration_s says {said:.3} s, the WAV lasts {duration:.3} s");
    }
    if v["plan"].is_null() {
        bail!("no plan");
    }
    Ok(duration)
}

// ------------------------------------------------------------------ figures

/// Order statistics of some latencies, ms.
#[derive(Clone, Copy)]
struct Stats {
    n: usize,
    min: f64,
    p50: f64,
    p95: f64,
    max: f64,
}

impl Stats {
    fn of(values: &[f64]) -> Stats {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return Stats {
                n: 0,
                min: f64::NAN,
                p50: f64::NAN,
                p95: f64::NAN,
                max: f64::NAN,
            };
        }
        let n = v.len();
        // The median (the mean of the middle two for an even count) and the nearest-rank
        // 95th percentile.
        let p50 = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
        Stats {
            n,
            min: v[0],
            p50,
            p95: v[rank - 1],
            max: v[n - 1],
        }
    }

    fn json(&self) -> Value {
        let r = |x: f64| (x.is_finite()).then(|| (x * 10.0).round() / 10.0);
        json!({
            "n": self.n, "min_ms": r(self.min), "p50_ms": r(self.p50),
            "p95_ms": r(self.p95), "max_ms": r(self.max),
        })
    }
}

/// A millisecond figure for the tables.
fn ms(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.0}")
    } else {
        "-".into()
    }
}

// ------------------------------------------------------------------ latency in Chromium

/// Wraps the page's `fetch` (and its replies' `json` / `arrayBuffer`), `createBuffer` and
/// `AudioBufferSourceNode.start` to record when each happened (`window.__bench`), without
/// touching the page's code.
const INSTRUMENT_JS: &str = r#"(() => {
  if (window.__bench) return true;
  const B = window.__bench = {
    fetches: [], decodes: [], starts: [],
    reset() { this.fetches = []; this.decodes = []; this.starts = []; },
  };
  const fetch0 = window.fetch.bind(window);
  window.fetch = async (input, init) => {
    const rec = { url: typeof input === 'string' ? input : input.url, t0: performance.now() };
    B.fetches.push(rec);
    const res = await fetch0(input, init);
    rec.t_headers = performance.now();
    const json = res.json.bind(res);
    res.json = async () => { const v = await json(); rec.t_json = performance.now(); return v; };
    const bytes = res.arrayBuffer.bind(res);
    res.arrayBuffer = async () => {
      const v = await bytes(); rec.t_json = performance.now(); rec.bytes = v.byteLength; return v;
    };
    return res;
  };
  const create0 = BaseAudioContext.prototype.createBuffer;
  BaseAudioContext.prototype.createBuffer = function (...args) {
    B.decodes.push({ t0: performance.now(), samples: args[1] });
    return create0.apply(this, args);
  };
  const start0 = AudioBufferSourceNode.prototype.start;
  AudioBufferSourceNode.prototype.start = function (when = 0, ...rest) {
    B.starts.push({
      t: performance.now(), when, now: this.context.currentTime, ctx: this.context,
      duration: this.buffer ? this.buffer.duration : null,
    });
    return start0.call(this, when, ...rest);
  };
  return true;
})()"#;

/// One speak: calls `omokage.speak(TEXT)` as the Speak button does, waits until the audio
/// clock reaches the first source's start, stops, and returns the instants recorded.
const MEASURE_JS: &str = r#"(async () => {
  const B = window.__bench; B.reset();
  const tick = () => new Promise((r) => setTimeout(r, 0));
  const ctx0 = omokage.ctx;
  const t0 = performance.now();
  const c0 = ctx0 ? ctx0.currentTime : null;
  let error = null;
  const p = omokage.speak(TEXT);
  p.catch((e) => { error = String(e && e.message || e); });
  const deadline = t0 + 120000;
  while (!B.starts.length && error === null && performance.now() < deadline) await tick();
  if (!B.starts.length) throw new Error('nothing was scheduled: ' + (error || 'timed out'));
  const s = B.starts[0];
  const ctx = s.ctx;
  while (ctx.currentTime < s.when && performance.now() < deadline) await tick();
  const t_sound = performance.now();
  omokage.stop();
  await p.catch(() => null);
  const sentences = B.fetches.find((r) => r.url.includes('/api/sentences')) || {};
  const speak = B.fetches.find((r) => r.url.includes('/api/speak')) || {};
  const decode = B.decodes[0] || {};
  return {
    c0, when: s.when, now_at_start: s.now, t0, t_start: s.t, t_sound,
    sentences_t0: sentences.t0, sentences_t1: sentences.t_json,
    speak_t0: speak.t0, speak_headers: speak.t_headers, speak_t1: speak.t_json,
    decode_t0: decode.t0, body_bytes: speak.bytes,
    first_duration_s: s.duration,
    speak_requests: B.fetches.filter((r) => r.url.includes('/api/speak')).length,
    output_latency_ms: 1000 * (ctx.outputLatency || 0),
    base_latency_ms: 1000 * (ctx.baseLatency || 0),
    sample_rate: ctx.sampleRate,
  };
})()"#;

/// One run's figures, ms.
struct Run {
    /// The call to the audio clock reaching the first source's start (by the audio clock;
    /// by the wall clock on the cold run, which has no audio clock yet at the call).
    first_sound: f64,
    /// The same, observed by polling the audio clock with the wall clock.
    observed: f64,
    /// The call to the first source being scheduled (the first segment existing).
    scheduled: f64,
    /// Before `/api/sentences` is sent (stopping, resuming the AudioContext).
    before: f64,
    sentences: f64,
    /// `/api/sentences` answered to the first `/api/speak` sent.
    between: f64,
    speak: f64,
    /// The first `/api/speak.bin`'s headers to its body received (the body's transfer).
    speak_body: f64,
    /// Body received to the audio buffer made (the JSON header parsed).
    parse: f64,
    /// Buffer made to the source started (the PCM copied in, the start scheduled).
    copy: f64,
    /// The source's start ahead of the audio clock when it was started.
    margin: f64,
    first_duration_s: f64,
    body_bytes: f64,
    output_latency: f64,
}

impl Run {
    fn from_page(v: &Value) -> Result<Run> {
        let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        let (t0, when, now) = (f("t0"), f("when"), f("now_at_start"));
        if !when.is_finite() || !t0.is_finite() {
            bail!("the page returned no start time: {v}");
        }
        let margin = 1000.0 * (when - now);
        let scheduled = f("t_start") - t0;
        let first_sound = match v["c0"].as_f64() {
            Some(c0) => 1000.0 * (when - c0),
            None => scheduled + margin,
        };
        Ok(Run {
            first_sound,
            observed: f("t_sound") - t0,
            scheduled,
            before: f("sentences_t0") - t0,
            sentences: f("sentences_t1") - f("sentences_t0"),
            between: f("speak_t0") - f("sentences_t1"),
            speak: f("speak_t1") - f("speak_t0"),
            speak_body: f("speak_t1") - f("speak_headers"),
            parse: f("decode_t0") - f("speak_t1"),
            copy: f("t_start") - f("decode_t0"),
            margin,
            first_duration_s: f("first_duration_s"),
            body_bytes: f("body_bytes"),
            output_latency: f("output_latency_ms"),
        })
    }

    fn json(&self) -> Value {
        let r = |x: f64| x.is_finite().then(|| (x * 10.0).round() / 10.0);
        json!({
            "first_sound_ms": r(self.first_sound),
            "first_sound_observed_ms": r(self.observed),
            "first_segment_ms": r(self.scheduled),
            "before_sentences_ms": r(self.before),
            "sentences_round_trip_ms": r(self.sentences),
            "between_ms": r(self.between),
            "speak_round_trip_ms": r(self.speak),
            "speak_body_ms": r(self.speak_body),
            "parse_ms": r(self.parse),
            "copy_ms": r(self.copy),
            "margin_ms": r(self.margin),
            "first_sentence_duration_s": self.first_duration_s,
            "body_bytes": self.body_bytes,
            "output_latency_ms": r(self.output_latency),
        })
    }
}

/// Loads the studio in headless Chromium and measures Speak to first sound for each text.
/// Returns the browser (the load part loads the page again during its load) and the figures.
fn latency_part(chromium: &str, server: &Server, runs: usize) -> Result<(cdp::Browser, Value)> {
    let mut b = cdp::Browser::launch(chromium, 900, 700).map_err(|e| anyhow!(e))?;
    let loading = Instant::now();
    b.navigate(&server.url).map_err(|e| anyhow!(e))?;
    b.wait_for(
        "window.omokage && window.omokage.ready === true",
        Duration::from_secs(60),
    )
    .map_err(|e| anyhow!("the studio did not load: {e}; console: {:?}", b.console()))?;
    let page_load_ms = loading.elapsed().as_secs_f64() * 1000.0;
    b.eval(INSTRUMENT_JS).map_err(|e| anyhow!(e))?;

    // ONE and the reading list's first nine other sentences.
    let script = reading_list(server)?;
    let ten = std::iter::once(ONE)
        .chain(
            script
                .iter()
                .map(String::as_str)
                .filter(|s| *s != ONE)
                .take(9),
        )
        .collect::<Vec<_>>()
        .join("");
    let cases = [
        ("1 sentence", ONE.to_string(), 1),
        ("10 sentences", ten, 10),
        ("1 long sentence", LONG.to_string(), 1),
    ];
    println!(
        "\nLatency: Speak to first sound, headless Chromium (page loaded to head ready in {:.0} ms)",
        page_load_ms
    );
    println!(
        "  {runs} runs per text after a warm-up, the texts in turn; ms, median / max; the \
         parts are medians"
    );
    println!(
        "  {:<16} {:>13} {:>8} {:>9} | {:>9} {:>7} {:>6} {:>6} {:>6} {:>6} {:>7} {:>6}",
        "text",
        "first sound",
        "observed",
        "segment",
        "sentences",
        "speak",
        "parse",
        "copy",
        "other",
        "margin",
        "direct",
        "audio"
    );
    // One warm-up per text (the very first is the cold one), then the texts in turn, so
    // that whatever else the machine does weighs on all of them alike.
    let scripts: Vec<String> = cases
        .iter()
        .map(|(_, text, _)| Ok(MEASURE_JS.replace("TEXT", &serde_json::to_string(text)?)))
        .collect::<Result<_>>()?;
    let measure = |b: &mut cdp::Browser, k: usize| -> Result<Run> {
        let v = b
            .eval(&scripts[k])
            .map_err(|e| anyhow!("speak {}: {e}; console: {:?}", cases[k].0, b.console()))?;
        Run::from_page(&v)
    };
    let mut warm_ups = Vec::new();
    for k in 0..cases.len() {
        warm_ups.push(measure(&mut b, k)?);
    }
    let mut lists: Vec<Vec<Run>> = cases.iter().map(|_| Vec::new()).collect();
    for _ in 0..runs {
        for (k, list) in lists.iter_mut().enumerate() {
            list.push(measure(&mut b, k)?);
        }
    }
    // A diagnostic: the one-sentence text with the page's drawing stopped (the next
    // requestAnimationFrame of its animation loop made a no-op), which tells the page's own
    // drawing (software WebGL here), competing for the CPUs, from the rest.
    let calls = "window.__bench_raf_calls";
    b.eval(&format!(
        "(async () => {{ {calls} = 0; \
         window.requestAnimationFrame = () => {{ {calls}++; return 0; }}; \
         await new Promise((r) => setTimeout(r, 300)); return {calls}; }})()"
    ))
    .map_err(|e| anyhow!(e))?;
    measure(&mut b, 0)?;
    let mut undrawn = Vec::new();
    for _ in 0..runs {
        undrawn.push(measure(&mut b, 0)?);
    }
    // The loop asked for one more frame at most (the one it was drawing when stopped).
    let loop_stopped = b
        .eval(calls)
        .map_err(|e| anyhow!(e))?
        .as_u64()
        .is_some_and(|n| n <= 1);
    // The first /api/speak of each text without the browser (its page blank, so not
    // drawing): synthesis and transfer alone.
    b.navigate("about:blank").map_err(|e| anyhow!(e))?;
    let mut direct = Vec::new();
    for (_, text, _) in &cases {
        let first = if *text == cases[1].1 {
            ONE
        } else {
            text.as_str()
        };
        let mut v = Vec::new();
        for _ in 0..runs {
            let t = Instant::now();
            let reply = http(
                &server.addr,
                "POST",
                "/api/speak.bin",
                Some(&speak_body(first)),
            )?;
            v.push(t.elapsed().as_secs_f64() * 1000.0);
            check_binary_speech(&reply).with_context(|| format!("speak.bin {first}"))?;
        }
        direct.push(Stats::of(&v));
    }
    let mut out = Vec::new();
    for (((name, text, expected), list), (warm_up, direct)) in
        cases.iter().zip(&lists).zip(warm_ups.iter().zip(&direct))
    {
        let mut case = summarize(name, list, Some(direct));
        case["sentences"] = json!(expected);
        case["chars"] = json!(text.chars().count());
        case["warm_up"] = warm_up.json();
        out.push(case);
    }
    let mut undrawn = summarize("1 sent., no head", &undrawn, None);
    undrawn["animation_loop_stopped"] = json!(loop_stopped);
    if !loop_stopped {
        println!("  (the page's animation loop did not stop: the no-head row is not what it says)");
    }
    undrawn["note"] = json!(
        "diagnostic: the one-sentence text with the page's animation loop stopped \
         (the head not drawn), to tell its software WebGL drawing from the rest"
    );
    let cold = &warm_ups[0];
    println!(
        "  cold (the first Speak after the page loaded): first sound {} ms, segment {} ms",
        ms(cold.first_sound),
        ms(cold.scheduled)
    );
    println!("{LEGEND}");
    println!(
        "  the browser reports an output latency of {:.0} ms on top (not counted)",
        cold.output_latency
    );
    for case in &out {
        let first = &case["first_sound"];
        let (p50, max) = (
            first["p50_ms"].as_f64().unwrap_or(f64::NAN),
            first["max_ms"].as_f64().unwrap_or(f64::NAN),
        );
        let judge = |x: f64| {
            if x < TARGET_MS {
                format!("{} ms, met ({} ms to spare)", ms(x), ms(TARGET_MS - x))
            } else {
                format!("{} ms, MISSED by {} ms", ms(x), ms(x - TARGET_MS))
            }
        };
        let parts = [
            ("the /api/speak round trip", "speak_round_trip"),
            ("the scheduling margin", "margin"),
            ("the PCM copy", "copy"),
            ("the /api/sentences round trip", "sentences_round_trip"),
            ("the header parse", "parse"),
            ("the rest", "other"),
        ];
        let (largest, largest_ms) = parts
            .iter()
            .map(|(label, key)| (*label, case[*key]["p50_ms"].as_f64().unwrap_or(0.0)))
            .fold(("", f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
        println!(
            "  target < {TARGET_MS:.0} ms, {}: median {}; max {};\n    largest part: \
             {largest} ({} ms, {:.0} % of the median; the same request with the browser \
             idle: {} ms)",
            case["text"].as_str().unwrap_or(""),
            judge(p50),
            judge(max),
            ms(largest_ms),
            100.0 * largest_ms / p50,
            ms(case["speak_without_browser"]["p50_ms"]
                .as_f64()
                .unwrap_or(f64::NAN)),
        );
    }
    let figures = json!({
        "page_load_to_head_ready_ms": (page_load_ms * 10.0).round() / 10.0,
        "cold": cold.json(),
        "texts": out,
        "head_not_drawn": undrawn,
    });
    Ok((b, figures))
}

/// Prints a row of the latency table for `list` and returns its figures.
fn summarize(name: &str, list: &[Run], direct: Option<&Stats>) -> Value {
    let st = |f: fn(&Run) -> f64| Stats::of(&list.iter().map(f).collect::<Vec<_>>());
    let first = st(|r| r.first_sound);
    let other = st(|r| r.before + r.between);
    println!(
        "  {:<16} {:>13} {:>8} {:>9} | {:>9} {:>7} {:>6} {:>6} {:>6} {:>6} {:>7} {:>5.2}s",
        name,
        format!("{} / {}", ms(first.p50), ms(first.max)),
        ms(st(|r| r.observed).p50),
        ms(st(|r| r.scheduled).p50),
        ms(st(|r| r.sentences).p50),
        ms(st(|r| r.speak).p50),
        ms(st(|r| r.parse).p50),
        ms(st(|r| r.copy).p50),
        ms(other.p50),
        ms(st(|r| r.margin).p50),
        direct.map_or("-".into(), |d| ms(d.p50)),
        list.first().map_or(f64::NAN, |r| r.first_duration_s),
    );
    json!({
        "text": name,
        "first_sound": first.json(),
        "first_sound_observed": st(|r| r.observed).json(),
        "first_segment": st(|r| r.scheduled).json(),
        "sentences_round_trip": st(|r| r.sentences).json(),
        "speak_round_trip": st(|r| r.speak).json(),
        "speak_body": st(|r| r.speak_body).json(),
        "parse": st(|r| r.parse).json(),
        "copy": st(|r| r.copy).json(),
        "other": other.json(),
        "margin": st(|r| r.margin).json(),
        "speak_without_browser": direct.map(Stats::json),
        "target_met": first.max < TARGET_MS,
        "runs": list.iter().map(Run::json).collect::<Vec<_>>(),
    })
}

// ------------------------------------------------------------------ load

/// One page file fetched: its path, latency (ms) and whether it came back 200 and non-empty.
type PageHit = (&'static str, f64, bool);

/// Fetches every page file once.
fn fetch_page(addr: &str, hits: &mut Vec<PageHit>) {
    for &path in PAGE_PATHS {
        let t = Instant::now();
        let ok = http(addr, "GET", path, None).is_ok_and(|r| r.status == 200 && !r.body.is_empty());
        hits.push((path, t.elapsed().as_secs_f64() * 1000.0, ok));
    }
}

/// A speak request's body.
fn speak_body(text: &str) -> String {
    json!({ "text": text, "voice": "mei", "style": "default", "speed": 1.0 }).to_string()
}

/// Per-path figures of page fetches, printed and as JSON.
fn page_figures(label: &str, hits: &[PageHit]) -> Value {
    let mut out = serde_json::Map::new();
    for &path in PAGE_PATHS {
        let v: Vec<f64> = hits.iter().filter(|h| h.0 == path).map(|h| h.1).collect();
        let failed = hits.iter().filter(|h| h.0 == path && !h.2).count();
        let s = Stats::of(&v);
        println!(
            "  {label:<12} GET {path:<30} {:>4} fetches  p50 {:>5} ms  max {:>5} ms{}",
            s.n,
            ms(s.p50),
            ms(s.max),
            if failed > 0 {
                format!("  {failed} FAILED")
            } else {
                String::new()
            }
        );
        let mut j = s.json();
        j["failed"] = json!(failed);
        out.insert(path.to_string(), j);
    }
    Value::Object(out)
}

/// The load: every sentence alone, then all at once with page fetches meanwhile (and a page
/// load in Chromium, if there is a browser). Returns the figures and whether the checks
/// passed.
fn load_part(
    server: &Server,
    options: &Options,
    browser: Option<&mut cdp::Browser>,
) -> Result<(Value, bool)> {
    let n = options.load;
    let mut sentences = reading_list(server)?;
    sentences.extend(MORE_LOAD_SENTENCES.iter().map(|s| s.to_string()));
    let texts: Vec<String> = (0..n)
        .map(|k| sentences[k % sentences.len()].clone())
        .collect();
    let addr = server.addr.clone();
    let mut passed = true;
    println!("\nLoad: {n} concurrent POST /api/speak (voice mei, style default)");

    // The page with the server idle.
    let mut idle = Vec::new();
    for _ in 0..5 {
        fetch_page(&addr, &mut idle);
    }
    // Every sentence alone.
    let mut alone = Vec::new();
    let mut alone_runs = Vec::new();
    let mut audio_s = 0.0;
    for text in &texts {
        let t = Instant::now();
        let reply = http(&addr, "POST", "/api/speak", Some(&speak_body(text)))?;
        let ms = t.elapsed().as_secs_f64() * 1000.0;
        audio_s += check_speech(&reply).with_context(|| format!("speak {text} (alone)"))?;
        alone.push(ms);
        alone_runs.push(json!({ "text": text, "ms": (ms * 10.0).round() / 10.0 }));
    }
    let alone_total: f64 = alone.iter().sum();

    // A page the browser is not drawing meanwhile (the load's own page load starts blank).
    let mut browser = browser;
    if let Some(b) = browser.as_deref_mut() {
        b.navigate("about:blank").map_err(|e| anyhow!(e))?;
    }

    let barrier = Arc::new(Barrier::new(n + 2));
    let done = Arc::new(AtomicBool::new(false));
    let speakers: Vec<_> = texts
        .iter()
        .map(|text| {
            let (barrier, addr, text) = (Arc::clone(&barrier), addr.clone(), text.clone());
            std::thread::spawn(move || {
                let body = speak_body(&text);
                barrier.wait();
                let t = Instant::now();
                let result = http(&addr, "POST", "/api/speak", Some(&body))
                    .and_then(|reply| check_speech(&reply));
                (
                    text,
                    t.elapsed().as_secs_f64() * 1000.0,
                    result.map_err(|e| format!("{e:#}")),
                    Instant::now(),
                )
            })
        })
        .collect();
    let pages = {
        let (barrier, done, addr) = (Arc::clone(&barrier), Arc::clone(&done), addr.clone());
        std::thread::spawn(move || {
            let mut hits = Vec::new();
            barrier.wait();
            while !done.load(Ordering::Relaxed) {
                fetch_page(&addr, &mut hits);
                std::thread::sleep(Duration::from_millis(20));
            }
            hits
        })
    };
    barrier.wait();
    let started = Instant::now();
    // A real page load in Chromium during the load, to the head ready.
    let mut chromium_load = None;
    if let Some(b) = browser {
        let t = Instant::now();
        let loaded = b.navigate(&server.url).and_then(|()| {
            b.wait_for(
                "window.omokage && window.omokage.ready === true",
                Duration::from_secs(60),
            )
        });
        let ms = t.elapsed().as_secs_f64() * 1000.0;
        chromium_load = Some((ms, loaded.err()));
    }
    let mut results = Vec::new();
    for s in speakers {
        results.push(s.join().map_err(|_| anyhow!("a speak thread panicked"))?);
    }
    // Until the last answer (the Chromium page load may end later).
    let load_wall_ms = results
        .iter()
        .map(|r| r.3.duration_since(started).as_secs_f64() * 1000.0)
        .fold(0.0, f64::max);
    done.store(true, Ordering::Relaxed);
    let hits = pages
        .join()
        .map_err(|_| anyhow!("the page thread panicked"))?;

    let latencies: Vec<f64> = results.iter().map(|r| r.1).collect();
    let failures: Vec<String> = results
        .iter()
        .filter_map(|(text, _, r, _)| r.as_ref().err().map(|e| format!("{text}: {e}")))
        .collect();
    let load = Stats::of(&latencies);
    let alone_stats = Stats::of(&alone);
    println!(
        "  alone        each sentence in turn:  p50 {:>5} ms  p95 {:>5} ms  max {:>5} ms  \
         ({:.1} s of speech in {:.1} s)",
        ms(alone_stats.p50),
        ms(alone_stats.p95),
        ms(alone_stats.max),
        audio_s,
        alone_total / 1000.0
    );
    println!(
        "  concurrent   {n} at once:            p50 {:>5} ms  p95 {:>5} ms  max {:>5} ms  \
         (all done in {:.1} s); {} of {n} succeeded",
        ms(load.p50),
        ms(load.p95),
        ms(load.max),
        load_wall_ms / 1000.0,
        n - failures.len()
    );
    for f in &failures {
        println!("  FAILED: {f}");
    }
    passed &= failures.is_empty();
    let idle_json = page_figures("idle", &idle);
    let load_json = page_figures("during load", &hits);
    let slowest = hits.iter().map(|h| h.1).fold(0.0, f64::max);
    let page_failures = hits.iter().filter(|h| !h.2).count();
    let all_pages = Stats::of(&hits.iter().map(|h| h.1).collect::<Vec<_>>());
    println!(
        "  during load  every page file:  p50 {} ms, max {} ms (limit {:.0} ms)",
        ms(all_pages.p50),
        ms(slowest),
        options.max_page_ms
    );
    if slowest > options.max_page_ms {
        println!(
            "  FAILED: a page file took {} ms during the load (limit {:.0} ms)",
            ms(slowest),
            options.max_page_ms
        );
        passed = false;
    }
    if page_failures > 0 || hits.is_empty() {
        println!(
            "  FAILED: {page_failures} page fetches failed ({} made)",
            hits.len()
        );
        passed = false;
    }
    let chromium_json = match &chromium_load {
        Some((ms_, None)) => {
            println!(
                "  during load  Chromium loaded the page to the head ready in {} ms{}",
                ms(*ms_),
                if *ms_ > load_wall_ms {
                    " (after the load had ended)"
                } else {
                    ""
                }
            );
            json!({ "ms": (ms_ * 10.0).round() / 10.0, "ok": true })
        }
        Some((ms_, Some(e))) => {
            println!("  FAILED: Chromium did not load the page during the load: {e}");
            passed = false;
            json!({ "ms": (ms_ * 10.0).round() / 10.0, "ok": false, "error": e })
        }
        None => Value::Null,
    };
    let figures = json!({
        "requests": n,
        "succeeded": n - failures.len(),
        "failures": failures,
        "alone": alone_stats.json(),
        "alone_speech_s": audio_s,
        "alone_runs": alone_runs,
        "concurrent": load.json(),
        "concurrent_wall_ms": (load_wall_ms * 10.0).round() / 10.0,
        "concurrent_runs": results.iter().map(|(text, ms_, r, _)| json!({
            "text": text, "ms": (ms_ * 10.0).round() / 10.0, "ok": r.is_ok(),
        })).collect::<Vec<_>>(),
        "page_idle": idle_json,
        "page_during_load": load_json,
        "page_during_load_all": all_pages.json(),
        "page_limit_ms": options.max_page_ms,
        "chromium_page_load_during_load": chromium_json,
    });
    Ok((figures, passed))
}
