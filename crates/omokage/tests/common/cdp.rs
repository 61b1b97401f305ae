//! A small synchronous client for Chromium's DevTools protocol (CDP), for the end-to-end
//! tests of the studio: it starts headless Chromium with a throw-away profile, attaches to
//! one page and drives it (navigate, evaluate JavaScript, wait for a condition, take a
//! screenshot), keeping the page's console output for failure messages.
//!
//! Included by the test files as `#[path = "common/cdp.rs"] mod cdp;`, so it stands alone.
//!
//! The protocol is JSON over a WebSocket: a command `{"id", "method", "params"}` is answered
//! by a message with the same `id` (and a `result` or an `error`); messages with a `method`
//! and no `id` are events. Everything here blocks, and every read is bounded: the read
//! timeout of the TCP socket is set to what is left of the operation's deadline before each
//! read.
//!
//! Flags, as checked with Debian's Chromium 156 in a container without GPU or sound card:
//! - WebGL2 works through SwiftShader (ANGLE on its Vulkan back end). Headless Chromium picks
//!   it by itself there, but `--use-gl=angle --use-angle=swiftshader` make it the renderer
//!   also on a machine with a GPU (the same pixels everywhere), and
//!   `--enable-unsafe-swiftshader` is the explicit opt-in to software WebGL that Chromium
//!   asks for since it began phasing out its silent fallback. (`--use-gl=swiftshader`, the
//!   old spelling, leaves WebGL unavailable.)
//! - Audio plays without any flag: with no output device headless Chromium renders into a
//!   fake output stream at real-time pace, so an `AudioContext`'s `currentTime` advances.
//!   `--mute-audio` is left out on purpose, and `--autoplay-policy=no-user-gesture-required`
//!   lets a page start audio without a click.

#![allow(dead_code)]

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, ErrorKind, Read};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::{Value, json};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// How long Chromium may take to start and print its DevTools address.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(30);
/// How long one command (and a navigation, up to its load event) may take.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(30);
/// Pause between two evaluations of a [`Browser::wait_for`] condition.
const POLL_INTERVAL: Duration = Duration::from_millis(100);
/// How many of Chromium's last stderr lines are kept for error messages.
const STDERR_LINES: usize = 40;
/// Largest message accepted from Chromium (a screenshot comes as one base64 string).
const MAX_MESSAGE: usize = 256 << 20;

/// A headless Chromium with a throw-away profile, attached to one page.
///
/// Dropping it kills Chromium (its whole process group) and removes the profile.
pub struct Browser {
    /// Chromium and its profile, ended and removed on drop.
    process: Process,
    /// The WebSocket of the page target.
    page: Connection,
    /// Console messages, exceptions and log entries of the page seen so far.
    console: Vec<String>,
    /// Set when `Page.loadEventFired` arrives; cleared by [`Browser::navigate`].
    loaded: bool,
    /// Chromium's last stderr lines, for error messages.
    stderr: Arc<Mutex<VecDeque<String>>>,
}

impl Browser {
    /// Starts headless Chromium (`chromium` is the binary's path or name), waits (at most
    /// 30 s) for it to print the address of its DevTools endpoint, and attaches to its page
    /// (opening one if there is none), with the `Inspector`, `Page`, `Runtime` and `Log`
    /// domains enabled and a viewport of exactly `width` x `height` CSS pixels at a device
    /// pixel ratio of 1 (the size of `innerWidth` x `innerHeight` and of screenshots).
    pub fn launch(chromium: &str, width: u32, height: u32) -> Result<Browser, String> {
        Self::launch_with_args(chromium, width, height, &[])
    }

    /// [`Browser::launch`] with `extra` flags added to Chromium's command line after ours
    /// (e.g. `--use-fake-ui-for-media-stream` and `--use-fake-device-for-media-stream`: a
    /// microphone that beeps, allowed without asking).
    pub fn launch_with_args(
        chromium: &str,
        width: u32,
        height: u32,
        extra: &[&str],
    ) -> Result<Browser, String> {
        let profile = fresh_profile_dir()?;
        let mut command = Command::new(chromium);
        command
            // The full browser without a window (the "new" headless mode).
            .arg("--headless")
            // A free port, printed on stderr as "DevTools listening on ws://…".
            .arg("--remote-debugging-port=0")
            .arg(format!("--user-data-dir={}", profile.display()))
            .args([
                // Root in a container has no user namespaces for the sandbox.
                "--no-sandbox",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-background-networking",
                // The studio speaks without waiting for a click.
                "--autoplay-policy=no-user-gesture-required",
                // WebGL2 through SwiftShader (see the module's doc).
                "--use-gl=angle",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
            ])
            .args(extra)
            .arg(format!("--window-size={width},{height}"))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            // Its own process group, so that drop ends the renderer and GPU processes too.
            command.process_group(0);
        }
        let child = command.spawn().map_err(|e| {
            let _ = std::fs::remove_dir_all(&profile);
            format!("cannot start {chromium}: {e}")
        })?;
        // From here on an error drops `process`, which kills Chromium and removes the profile.
        let mut process = Process { child, profile };
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        let (found, address) = mpsc::channel();
        let pipe = process.child.stderr.take().expect("stderr is piped");
        let tail = Arc::clone(&stderr);
        std::thread::spawn(move || watch_stderr(pipe, &tail, found));
        let started = Instant::now();
        let endpoint = loop {
            let why = match address.recv_timeout(Duration::from_millis(100)) {
                Ok(url) => break url,
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    "Chromium closed its stderr before printing its DevTools address".to_string()
                }
                Err(mpsc::RecvTimeoutError::Timeout) => match process.child.try_wait() {
                    Ok(Some(status)) => {
                        format!("Chromium ended ({status}) before printing its DevTools address")
                    }
                    _ if started.elapsed() > STARTUP_TIMEOUT => {
                        "Chromium printed no DevTools address within 30 s".to_string()
                    }
                    _ => continue,
                },
            };
            // Let the stderr reader catch up with the last lines.
            std::thread::sleep(Duration::from_millis(100));
            return Err(format!(
                "{why}; its stderr ended with:\n{}",
                tail_text(&stderr)
            ));
        };
        let (host, page_url) = find_page(&endpoint)?;
        let page = Connection::open(&host, &page_url)?;
        let mut browser = Browser {
            process,
            page,
            console: Vec::new(),
            loaded: false,
            stderr,
        };
        for domain in ["Inspector", "Page", "Runtime", "Log"] {
            browser.call(&format!("{domain}.enable"), json!({}))?;
        }
        // The window keeps room for a browser frame nobody sees and is at least 500 px
        // wide: the page's viewport is made exactly `width` x `height` by emulation.
        let metrics = json!({
            "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false,
        });
        browser.call("Emulation.setDeviceMetricsOverride", metrics)?;
        Ok(browser)
    }

    /// Loads `url` in the page and waits (at most 30 s in all) for its load event
    /// (`Page.loadEventFired`). A navigation that fails (refused connection, unknown host)
    /// is an error; one within the same document (only the fragment changes) has no load
    /// event and returns as soon as Chromium has done it.
    pub fn navigate(&mut self, url: &str) -> Result<(), String> {
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        self.loaded = false;
        let reply = self.call_until("Page.navigate", json!({ "url": url }), deadline)?;
        if let Some(error) = reply.get("errorText").and_then(Value::as_str)
            && !error.is_empty()
        {
            return Err(format!("navigate to {url}: {error}"));
        }
        if reply.get("loaderId").is_none() {
            return Ok(());
        }
        while !self.loaded {
            if self.next_message(deadline)?.is_none() {
                return Err(format!(
                    "navigate to {url}: no load event within {COMMAND_TIMEOUT:?}"
                ));
            }
        }
        Ok(())
    }

    /// Evaluates `js` in the page (`Runtime.evaluate`, at most 30 s) and returns its value
    /// as JSON: a promise is awaited, an object comes back by value, `undefined` as null.
    /// Numbers JSON has no form for come back as null (`NaN`), 0 (`-0`) or their text
    /// (`"Infinity"`); a BigInt as a number where it fits, else as its text (`"…n"`).
    /// A thrown exception or a rejected promise is an `Err` with its message, stack and
    /// line (1-based, in `js`).
    pub fn eval(&mut self, js: &str) -> Result<Value, String> {
        self.evaluate(js, Instant::now() + COMMAND_TIMEOUT)?
    }

    /// Evaluates `js_condition` (as [`Browser::eval`] does) every 100 ms until its value is
    /// truthy as JavaScript judges (not null, false, 0, or an empty string), and returns
    /// that value. A JavaScript exception does not stop the polling (the condition may
    /// look at something that is not there yet); it is in the error message if `timeout`
    /// runs out, as is the last value.
    pub fn wait_for(&mut self, js_condition: &str, timeout: Duration) -> Result<Value, String> {
        let deadline = Instant::now() + timeout;
        let mut last = None;
        loop {
            match self.evaluate(js_condition, deadline.min(Instant::now() + COMMAND_TIMEOUT)) {
                Ok(Ok(value)) if truthy(&value) => return Ok(value),
                Ok(Ok(value)) => last = Some(format!("its last value was {value}")),
                Ok(Err(exception)) => last = Some(format!("its last evaluation threw {exception}")),
                // Any failure of the protocol before the deadline (a lost connection, a
                // command that hangs for 30 s) ends the polling at once.
                Err(e) if Instant::now() < deadline => return Err(e),
                // An evaluation cut off by the deadline: the one before it says more.
                Err(e) => {
                    last.get_or_insert(e);
                }
            }
            if Instant::now() + POLL_INTERVAL > deadline {
                let last = last.unwrap_or_default();
                return Err(format!(
                    "timed out after {timeout:?} waiting for `{js_condition}`: {last}"
                ));
            }
            std::thread::sleep(POLL_INTERVAL);
        }
    }

    /// A PNG screenshot of the page's viewport (`Page.captureScreenshot`).
    pub fn screenshot_png(&mut self) -> Result<Vec<u8>, String> {
        let reply = self.call("Page.captureScreenshot", json!({ "format": "png" }))?;
        let data = reply
            .get("data")
            .and_then(Value::as_str)
            .ok_or("Page.captureScreenshot: no data in the reply")?;
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD
            .decode(data)
            .map_err(|e| format!("Page.captureScreenshot: bad base64: {e}"))
    }

    /// The page's console messages (`Runtime.consoleAPICalled`, as `"log: text"`,
    /// `"error: text"`…), uncaught exceptions (`Runtime.exceptionThrown`) and browser log
    /// entries such as failed loads (`Log.entryAdded`), in the order they arrived, as far
    /// as they were read so far (events are read while waiting for replies).
    pub fn console(&self) -> Vec<String> {
        self.console.clone()
    }

    /// Sends any CDP command to the page and returns its `result` (at most 30 s); a
    /// protocol error is an `Err`. For what the methods above do not cover (input events,
    /// emulation…).
    pub fn call(&mut self, method: &str, params: Value) -> Result<Value, String> {
        self.call_until(method, params, Instant::now() + COMMAND_TIMEOUT)
    }

    /// Evaluates `js` until `deadline`: the outer `Err` is a failure of the protocol (no
    /// reply in time, a closed connection), the inner one a JavaScript exception.
    fn evaluate(&mut self, js: &str, deadline: Instant) -> Result<Result<Value, String>, String> {
        let params = json!({ "expression": js, "awaitPromise": true, "returnByValue": true });
        let mut reply = self.call_until("Runtime.evaluate", params, deadline)?;
        if let Some(details) = reply.get("exceptionDetails") {
            return Ok(Err(exception_text(details)));
        }
        Ok(Ok(remote_value(reply["result"].take())))
    }

    /// Sends a command and reads messages until its reply or `deadline`.
    fn call_until(
        &mut self,
        method: &str,
        params: Value,
        deadline: Instant,
    ) -> Result<Value, String> {
        let id = self.page.send(method, params)?;
        loop {
            let Some(mut message) = self.next_message(deadline)? else {
                return Err(format!("{method}: no reply in time"));
            };
            if message.get("id").and_then(Value::as_u64) != Some(id) {
                // An event (already handled) or the late reply to an abandoned command.
                continue;
            }
            if let Some(error) = message.get("error") {
                let text = error.get("message").and_then(Value::as_str).unwrap_or("");
                let data = error.get("data").and_then(Value::as_str).unwrap_or("");
                return Err(format!("{method}: {text} {data}").trim_end().to_string());
            }
            return Ok(message["result"].take());
        }
    }

    /// The next message from the page, after recording it if it is an event; `None` once
    /// `deadline` has passed.
    fn next_message(&mut self, deadline: Instant) -> Result<Option<Value>, String> {
        let message = self.page.read(deadline).map_err(|e| {
            let exited = match self.process.child.try_wait() {
                Ok(Some(status)) => format!(
                    " (Chromium ended, {status}; its stderr ended with:\n{})",
                    tail_text(&self.stderr)
                ),
                _ => String::new(),
            };
            format!("{e}{exited}")
        })?;
        if let Some(message) = &message {
            self.on_event(message);
        }
        Ok(message)
    }

    /// Keeps what the tests want to know of an event.
    fn on_event(&mut self, message: &Value) {
        let Some(method) = message.get("method").and_then(Value::as_str) else {
            return;
        };
        let params = &message["params"];
        match method {
            "Page.loadEventFired" => self.loaded = true,
            "Runtime.consoleAPICalled" => {
                let args: Vec<String> = params["args"]
                    .as_array()
                    .map(|args| args.iter().map(describe).collect())
                    .unwrap_or_default();
                let kind = params["type"].as_str().unwrap_or("console");
                self.console.push(format!("{kind}: {}", args.join(" ")));
            }
            "Runtime.exceptionThrown" => {
                let text = exception_text(&params["exceptionDetails"]);
                self.console.push(format!("exception: {text}"));
            }
            "Log.entryAdded" => {
                let entry = &params["entry"];
                let level = entry["level"].as_str().unwrap_or("log");
                let text = entry["text"].as_str().unwrap_or("");
                match entry["url"].as_str() {
                    Some(url) if !url.is_empty() => {
                        self.console.push(format!("{level}: {text} ({url})"));
                    }
                    _ => self.console.push(format!("{level}: {text}")),
                }
            }
            "Inspector.targetCrashed" => self.console.push("crash: the page crashed".into()),
            _ => {}
        }
    }
}

impl Drop for Browser {
    /// Kills Chromium and its helpers, waits for it, and removes the profile (the work of
    /// [`Process`]'s drop, which also covers a launch that fails half-way).
    fn drop(&mut self) {
        self.process.stop();
    }
}

/// A running Chromium and its profile folder.
struct Process {
    /// The Chromium process; the leader of its own process group.
    child: Child,
    /// The `--user-data-dir`.
    profile: PathBuf,
}

impl Process {
    /// Kills the process group led by Chromium (its renderer, GPU and other helpers too),
    /// waits for Chromium, and removes the profile. Doing it twice does no harm.
    fn stop(&mut self) {
        #[cfg(unix)]
        if self.child.try_wait().ok().flatten().is_none()
            && let Ok(pid) = libc::pid_t::try_from(self.child.id())
        {
            // SAFETY: kill(2) with a negative pid signals a process group; it touches no
            // memory of ours.
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        // Helpers may still be writing into the profile for a moment after their leader.
        for _ in 0..20 {
            match std::fs::remove_dir_all(&self.profile) {
                Err(e) if e.kind() != ErrorKind::NotFound => {
                    std::thread::sleep(Duration::from_millis(50));
                }
                _ => break,
            }
        }
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        self.stop();
    }
}

/// One WebSocket to a DevTools target.
struct Connection {
    ws: WebSocket<TcpStream>,
    /// The id of the last command sent.
    last_id: u64,
}

impl Connection {
    /// Connects to `url` (`ws://host:port/devtools/…`) on `host` (`host:port`).
    fn open(host: &str, url: &str) -> Result<Connection, String> {
        let address = host
            .to_socket_addrs()
            .map_err(|e| format!("DevTools address {host}: {e}"))?
            .next()
            .ok_or_else(|| format!("DevTools address {host}: no address"))?;
        let stream = TcpStream::connect_timeout(&address, Duration::from_secs(10))
            .map_err(|e| format!("connect to {host}: {e}"))?;
        let timeout = Some(Duration::from_secs(10));
        stream
            .set_read_timeout(timeout)
            .and_then(|()| stream.set_write_timeout(timeout))
            .and_then(|()| stream.set_nodelay(true))
            .map_err(|e| format!("socket to {host}: {e}"))?;
        let config = WebSocketConfig::default()
            .max_message_size(Some(MAX_MESSAGE))
            .max_frame_size(Some(MAX_MESSAGE));
        let (ws, _) = tungstenite::client::client_with_config(url, stream, Some(config))
            .map_err(|e| format!("WebSocket handshake with {url}: {e}"))?;
        Ok(Connection { ws, last_id: 0 })
    }

    /// Sends a command and returns its id.
    fn send(&mut self, method: &str, params: Value) -> Result<u64, String> {
        self.last_id += 1;
        let text = json!({ "id": self.last_id, "method": method, "params": params }).to_string();
        self.ws
            .send(Message::text(text))
            .map_err(|e| format!("{method}: cannot send: {e}"))?;
        Ok(self.last_id)
    }

    /// The next JSON message, or `None` once `deadline` has passed.
    fn read(&mut self, deadline: Instant) -> Result<Option<Value>, String> {
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            // A zero timeout would mean none: at least a millisecond.
            self.ws
                .get_ref()
                .set_read_timeout(Some(left.max(Duration::from_millis(1))))
                .map_err(|e| format!("DevTools socket: {e}"))?;
            match self.ws.read() {
                Ok(Message::Text(text)) => {
                    return serde_json::from_str(text.as_str())
                        .map(Some)
                        .map_err(|e| format!("DevTools sent bad JSON ({e}): {text}"));
                }
                Ok(Message::Close(_)) => return Err("DevTools closed the connection".into()),
                // Pings are answered by tungstenite; CDP sends no binary messages.
                Ok(_) => {}
                // The read timed out; a partly read frame stays buffered for the next read.
                Err(tungstenite::Error::Io(e))
                    if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(format!("DevTools connection: {e}")),
            }
        }
    }
}

/// Reads Chromium's stderr to its end: sends the DevTools address (the `ws://` URL of
/// "DevTools listening on ws://…") once, and keeps the last lines in `tail` (but for the
/// noise about a missing D-Bus).
fn watch_stderr(pipe: impl Read, tail: &Mutex<VecDeque<String>>, found: mpsc::Sender<String>) {
    let mut reader = BufReader::new(pipe);
    let mut line = Vec::new();
    let mut found = Some(found);
    loop {
        line.clear();
        match reader.read_until(b'\n', &mut line) {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        let text = String::from_utf8_lossy(&line).trim_end().to_string();
        // Without a D-Bus (as in a container) Chromium complains of it at every turn.
        if text.contains(":ERROR:dbus/") {
            continue;
        }
        if let Some(url) = text.split("DevTools listening on ").nth(1)
            && let Some(sender) = found.take()
        {
            let _ = sender.send(url.trim().to_string());
        }
        let mut tail = tail.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        if tail.len() == STDERR_LINES {
            tail.pop_front();
        }
        tail.push_back(text);
    }
}

/// The kept stderr lines, one string.
fn tail_text(tail: &Mutex<VecDeque<String>>) -> String {
    let tail = tail.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    Vec::from(tail.clone()).join("\n")
}

/// Finds (or opens) a page target through the browser endpoint `endpoint`
/// (`ws://host:port/devtools/browser/…`); returns `host:port` and the page's WebSocket URL.
fn find_page(endpoint: &str) -> Result<(String, String), String> {
    let host = endpoint
        .strip_prefix("ws://")
        .and_then(|rest| rest.split('/').next())
        .filter(|host| !host.is_empty())
        .ok_or_else(|| format!("unexpected DevTools address {endpoint}"))?
        .to_string();
    let mut browser = Connection::open(&host, endpoint)?;
    let call = |browser: &mut Connection, method: &str, params: Value| {
        let id = browser.send(method, params)?;
        let deadline = Instant::now() + COMMAND_TIMEOUT;
        loop {
            let Some(mut message) = browser.read(deadline)? else {
                return Err(format!("{method}: no reply in time"));
            };
            if message.get("id").and_then(Value::as_u64) == Some(id) {
                if let Some(error) = message.get("error") {
                    return Err(format!("{method}: {error}"));
                }
                return Ok(message["result"].take());
            }
        }
    };
    // The page of the command line's about:blank may take a moment to be listed.
    let mut target = None;
    for _ in 0..20 {
        let targets = call(&mut browser, "Target.getTargets", json!({}))?;
        target = targets["targetInfos"]
            .as_array()
            .into_iter()
            .flatten()
            .find(|info| info["type"] == "page")
            .and_then(|info| info["targetId"].as_str())
            .map(str::to_string);
        if target.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let target = match target {
        Some(target) => target,
        None => call(
            &mut browser,
            "Target.createTarget",
            json!({ "url": "about:blank" }),
        )?["targetId"]
            .as_str()
            .ok_or("Target.createTarget: no targetId in the reply")?
            .to_string(),
    };
    let _ = browser.ws.close(None);
    let page_url = format!("ws://{host}/devtools/page/{target}");
    Ok((host, page_url))
}

/// A fresh, empty folder for Chromium's profile under the system's temporary folder.
fn fresh_profile_dir() -> Result<PathBuf, String> {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let name = format!(
        "omokage-chromium-{}-{}-{nanos}",
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    );
    let dir = std::env::temp_dir().join(name);
    std::fs::create_dir_all(&dir)
        .map_err(|e| format!("cannot make the profile folder {}: {e}", dir.display()))?;
    Ok(dir)
}

/// The text of a CDP `ExceptionDetails`: "Uncaught" or "Uncaught (in promise)", the
/// exception's description (message and stack) or value, and where it was thrown: 1-based
/// line and column, from the top of its stack where there is one (the details' own
/// position is off for rejected promises), and the script's URL if it has one.
fn exception_text(details: &Value) -> String {
    let exception = &details["exception"];
    let text = details["text"].as_str().unwrap_or("Uncaught");
    let what = exception["description"]
        .as_str()
        .map(str::to_string)
        .or_else(|| exception.get("value").map(describe_value));
    let head = match what {
        // `text` repeats the message after "Uncaught (in promise)" ("Uncaught" alone else).
        Some(what) => match ["Uncaught (in promise)", "Uncaught"]
            .into_iter()
            .find(|prefix| text.starts_with(prefix))
        {
            Some(prefix) => format!("{prefix} {what}"),
            None => format!("{text}: {what}"),
        },
        None => text.to_string(),
    };
    let top = &details["stackTrace"]["callFrames"][0];
    let at = if top.is_object() { top } else { details };
    let line = at["lineNumber"].as_u64().unwrap_or(0) + 1;
    let column = at["columnNumber"].as_u64().unwrap_or(0) + 1;
    match at["url"].as_str().or(details["url"].as_str()) {
        Some(url) if !url.is_empty() => format!("{head} (at {url}, line {line}, column {column})"),
        _ => format!("{head} (at line {line}, column {column})"),
    }
}

/// The JSON value of a CDP `RemoteObject` fetched by value (see [`Browser::eval`]).
fn remote_value(mut object: Value) -> Value {
    if let Some(value) = object.get_mut("value") {
        return value.take();
    }
    match object["unserializableValue"].as_str() {
        None | Some("NaN") => Value::Null,
        Some("-0") => json!(0),
        Some(text) => match text.strip_suffix('n') {
            Some(digits) => digits
                .parse::<i64>()
                .map(Value::from)
                .or_else(|_| digits.parse::<u64>().map(Value::from))
                .unwrap_or_else(|_| Value::String(text.to_string())),
            None => Value::String(text.to_string()),
        },
    }
}

/// A console argument (a `RemoteObject`) as text: a string as it is, another primitive as
/// JSON, an error by its description (message and stack), another object by the preview
/// Chromium sends of its first properties (`{k: 1, s: "x"}`, `[1, 2]`, `Map(1) {…}`).
fn describe(object: &Value) -> String {
    if let Some(value) = object.get("value") {
        return describe_value(value);
    }
    let preview = &object["preview"];
    if object["subtype"] != "error"
        && let Some(properties) = preview["properties"].as_array()
    {
        let mut items: Vec<String> = properties
            .iter()
            .map(|property| {
                let value = property["value"].as_str().unwrap_or("");
                let value = if property["type"] == "string" {
                    format!("{value:?}")
                } else {
                    value.to_string()
                };
                if preview["subtype"] == "array" {
                    value
                } else {
                    format!("{}: {value}", property["name"].as_str().unwrap_or(""))
                }
            })
            .collect();
        if preview["overflow"] == true {
            items.push("…".into());
        }
        let items = items.join(", ");
        return match preview["description"].as_str() {
            _ if preview["subtype"] == "array" => format!("[{items}]"),
            Some("Object") | None => format!("{{{items}}}"),
            Some(class) => format!("{class} {{{items}}}"),
        };
    }
    for key in ["unserializableValue", "description", "type"] {
        if let Some(text) = object[key].as_str() {
            return text.to_string();
        }
    }
    String::new()
}

/// A JSON value as text, strings without their quotes.
fn describe_value(value: &Value) -> String {
    match value {
        Value::String(text) => text.clone(),
        other => other.to_string(),
    }
}

/// Whether JavaScript would take this value as true.
fn truthy(value: &Value) -> bool {
    match value {
        Value::Null => false,
        Value::Bool(b) => *b,
        Value::Number(n) => n.as_f64().is_some_and(|x| x != 0.0),
        Value::String(s) => !s.is_empty(),
        Value::Array(_) | Value::Object(_) => true,
    }
}
