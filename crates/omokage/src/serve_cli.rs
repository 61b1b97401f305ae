//! `omokage serve`: the studio, a local web page where a person types Japanese and watches
//! and hears their head speak at once.
//!
//! One process: the engine (dictionary + voice) is loaded once per voice and shared by every
//! request; synthesis runs on tokio's blocking threads. The page and its scripts are
//! embedded in the binary (`crates/omokage/web/`), so the studio needs no internet.
//!
//! The server returns audio and the display plan, never video: the page animates the head
//! itself against its audio clock. A text is spoken sentence by sentence (the page asks for
//! the sentences first, then for each one's speech in turn), so playback starts when the
//! first sentence is ready.
//!
//! API (JSON in and out; errors are `{"error": "..."}` with a 4xx/5xx status):
//! - `GET /api/info`: voices, styles (presets and `DATA/styles/*.toml`), people
//!   (`generic` and every person directory in `DATA/people/`).
//! - `POST /api/sentences` `{text, voice}`: `{sentences: [text, ...]}`.
//! - `POST /api/speak` `{text, voice, style, speed}`: `{duration_s, sample_rate_hz,
//!   wav_base64, plan, phonemes}` with `plan` the display-plan JSON at 25 fps (as `say
//!   --display-plan` writes it) and `phonemes` every phoneme's `{symbol, start_s, end_s}`.
//! - `POST /api/speak.bin`: the same in binary, as the page fetches it: a 4-byte little-
//!   endian length, that many bytes of JSON header (as above without `wav_base64`, with
//!   `samples`), then the samples as 16-bit little-endian PCM.
//! - `POST /api/prosody` `{text, voice, style, speed, prosody?}`: the pitch editor's view:
//!   `{style, bounds, sentences: [{text, question, moras: [{kana, tone, start_s, end_s,
//!   phrase}], tones, phrase_starts, fixed_starts, frame_s, f0_hz, duration_s}]}` (times in
//!   seconds from the sentence's start, `f0_hz` the model F0 per frame, 0 when unvoiced;
//!   `fixed_starts`: phrase starts a pause fixes). `speak`, `prosody` and `export` all take
//!   `prosody`, the edits (`omokage say --prosody`'s JSON: tones, phrase starts, style).
//! - `POST /api/export` `{text, voice, style, speed, format, person, size}`: the whole text
//!   as a download: `wav`, `lab` (HTK label), `plan` (display-plan JSON) or `mp4` (the
//!   talking head of `person`, `size` pixels square, H.264 + AAC).
//! - `GET /api/people/NAME/head.glb`: the head with its mouth shapes as morph targets.
//! - `POST /api/people/NAME` `{front?, side?, front_points?, side_points?, replace?}`
//!   (photos as base64 JPEG or PNG; without them, the person's saved photos): the points
//!   found automatically and the head fitted, as `omokage face fit` does, into
//!   `DATA/people/NAME` (photos and the points used kept in `DATA/photos/NAME/`); a points
//!   file given (the saved one with some points moved, say) wins over detection point by
//!   point, as `--front-points` does; `{name, messages}` with what the fit reported.
//! - `GET /api/people/NAME/photos/FILE`: a saved photo (`front.jpg`, `side.png`, ...) or
//!   points file (`front.points.json`, `side.points.json`).

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use axum::Json;
use axum::Router;
use axum::extract::{Path as UrlPath, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use base64::Engine as _;
use clap::Args;
use omokage::prosody::ProsodyEdits;
use omokage::{Engine, SayOptions, styles, talking};
use omokage_accent::{FrontEnd, Text};
use omokage_data::{Cache, StderrProgress, Voice as VoiceId};
use omokage_synth::Voice;
use serde::Deserialize;
use serde_json::{Value, json};

/// The page and its scripts, embedded.
const INDEX_HTML: &str = include_str!("../web/index.html");
const STUDIO_JS: &str = include_str!("../web/studio.js");
const HEAD_JS: &str = include_str!("../web/head.js");
const STYLES_JS: &str = include_str!("../web/styles.js");

/// Longest text one request may speak, characters (the text front end's limit; the page
/// splits texts into sentences first and speaks them one by one).
const MAX_TEXT_CHARS: usize = omokage_accent::MAX_TEXT_CHARS;

/// Largest photo, bytes (as a file, before base64).
pub(crate) const MAX_PHOTO_BYTES: usize = 20 << 20;

/// Largest photo request (two photos in base64, which adds a third, and their points).
const MAX_UPLOAD_BYTES: usize = 2 * MAX_PHOTO_BYTES * 4 / 3 + (1 << 20);

/// Frame rate of the display plans the studio sends, frames per second (the page
/// interpolates between frames).
const PLAN_FPS: f64 = 25.0;

/// Arguments of `omokage serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// Port to listen on (0: any free port; the address is printed either way).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Address to listen on (127.0.0.1: this computer only; 0.0.0.0 opens the studio to
    /// your network, without any password).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// Folder of the studio's people (`people/NAME/`, as `omokage face fit` writes them)
    /// and styles (`styles/NAME.toml`) [default: $OMOKAGE_DATA, else
    /// $XDG_DATA_HOME/omokage, else ~/.local/share/omokage].
    #[arg(long, value_name = "DIR")]
    data: Option<PathBuf>,
    /// Voice loaded before the studio opens (the other is loaded when first asked for).
    #[arg(long, default_value = "mei")]
    voice: String,
}

/// The studio's shared state.
pub(crate) struct Studio {
    /// The cache of dictionary, voices and face models.
    pub(crate) cache: Cache,
    /// The folder of people (`people/`), styles (`styles/`) and uploads (`photos/`).
    pub(crate) data: PathBuf,
    /// Engines by voice, loaded on first use.
    engines: Mutex<HashMap<VoiceId, Arc<Engine>>>,
    /// Held while a voice loads (one at a time), not while engines are looked up.
    loading: Mutex<()>,
}

/// The folder of people and styles.
fn data_dir(arg: Option<PathBuf>) -> Result<PathBuf> {
    if let Some(d) = arg.or_else(|| std::env::var_os("OMOKAGE_DATA").map(PathBuf::from)) {
        return Ok(d);
    }
    if let Some(x) = std::env::var_os("XDG_DATA_HOME").filter(|x| !x.is_empty()) {
        return Ok(PathBuf::from(x).join("omokage"));
    }
    let home = std::env::var_os("HOME")
        .filter(|h| !h.is_empty())
        .context("no --data folder given and $HOME is not set")?;
    Ok(PathBuf::from(home).join(".local/share/omokage"))
}

/// Runs the studio until Ctrl-C.
pub fn run(args: ServeArgs, cache: &Cache, quiet: bool) -> Result<()> {
    let data = data_dir(args.data)?;
    for sub in ["people", "styles"] {
        let d = data.join(sub);
        std::fs::create_dir_all(&d)
            .with_context(|| format!("cannot create the studio's folder {}", d.display()))?;
    }
    let studio = Arc::new(Studio {
        cache: cache.clone(),
        data: data.clone(),
        engines: Mutex::new(HashMap::new()),
        loading: Mutex::new(()),
    });
    let voice = parse_voice(&args.voice).map_err(|e| anyhow::anyhow!(e.1))?;
    let addr: SocketAddr =
        std::net::ToSocketAddrs::to_socket_addrs(&(args.host.as_str(), args.port))
            .ok()
            .and_then(|mut found| found.next())
            .with_context(|| {
                format!(
                    "--host {} --port {}: not an address to listen on (an IP address such as \
                 127.0.0.1 or a host name such as localhost)",
                    args.host, args.port
                )
            })?;
    // Taken before the voice loads, so a port in use fails at once.
    let listener = std::net::TcpListener::bind(addr).with_context(|| {
        format!("cannot listen on {addr} (another program may use the port: try --port)")
    })?;
    listener.set_nonblocking(true)?;
    if !addr.ip().is_loopback() {
        eprintln!(
            "omokage: warning: the studio listens on {addr}, open to other computers on your \
             network; it has no password: anyone who can reach it can use it and read the \
             people and styles in its folder"
        );
    }
    studio
        .engine(voice)
        .map_err(|e| anyhow::anyhow!(e.1))
        .context("loading the voice")?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the server's threads")?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::from_std(listener)?;
        let local = listener.local_addr()?;
        // Always printed (the tests and scripts read the address), even with --quiet.
        eprintln!(
            "omokage studio: http://{local}/ (people and styles in {}; Ctrl-C to stop)",
            data.display()
        );
        if !quiet {
            eprintln!(
                "speak, and fit heads with `omokage face fit ... -o {}/people/NAME`",
                data.display()
            );
        }
        axum::serve(listener, router(studio))
            .with_graceful_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await
            .context("the server stopped")
    })
}

fn router(studio: Arc<Studio>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { page(INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/studio.js",
            get(|| async { page(STUDIO_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/head.js",
            get(|| async { page(HEAD_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/styles.js",
            get(|| async { page(STYLES_JS, "text/javascript; charset=utf-8") }),
        )
        .route("/api/info", get(info))
        .route("/api/sentences", post(sentences))
        .route("/api/speak", post(speak))
        .route("/api/speak.bin", post(speak_binary))
        .route("/api/prosody", post(prosody))
        .route("/api/export", post(export))
        .route("/api/people/{name}/head.glb", get(head_glb))
        .route("/api/people/{name}/photos/{file}", get(person_file))
        .route(
            "/api/people/{name}",
            post(make_person).layer(axum::extract::DefaultBodyLimit::max(MAX_UPLOAD_BYTES)),
        )
        .merge(crate::serve_styles::routes())
        .with_state(studio)
}

/// A JSON request body whose refusal (not JSON, wrong fields, too large) is answered as
/// every other error is: `{"error": ...}` with the status (400, 413, 415 or 422).
pub(crate) struct Body<T>(pub(crate) T);

impl<S: Send + Sync, T: serde::de::DeserializeOwned> axum::extract::FromRequest<S> for Body<T> {
    type Rejection = ApiError;

    async fn from_request(req: axum::extract::Request, state: &S) -> Result<Self, ApiError> {
        match Json::<T>::from_request(req, state).await {
            Ok(Json(value)) => Ok(Body(value)),
            Err(rejection) => {
                let status = rejection.status();
                let message = if status == StatusCode::PAYLOAD_TOO_LARGE {
                    format!(
                        "the request is too large (photos: at most {} MB each; audio: at most \
                         50 MB; text: at most {MAX_TEXT_CHARS} characters)",
                        MAX_PHOTO_BYTES >> 20
                    )
                } else {
                    rejection.body_text()
                };
                Err(ApiError(status, message))
            }
        }
    }
}

fn page(body: &'static str, kind: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

/// An API error: the status and a message for the user.
pub(crate) struct ApiError(pub(crate) StatusCode, pub(crate) String);

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(json!({ "error": self.1 }))).into_response()
    }
}

pub(crate) fn bad(msg: impl Into<String>) -> ApiError {
    ApiError(StatusCode::BAD_REQUEST, msg.into())
}

pub(crate) fn internal(e: impl std::fmt::Display) -> ApiError {
    ApiError(StatusCode::INTERNAL_SERVER_ERROR, e.to_string())
}

pub(crate) fn parse_voice(name: &str) -> Result<VoiceId, ApiError> {
    name.parse::<VoiceId>()
        .map_err(|_| bad(format!("unknown voice {name:?}: use mei or nitech")))
}

impl Studio {
    /// The engine of `voice`, loaded (and fetched, the first time) on first use. A voice
    /// being loaded holds up only the requests that need it.
    pub(crate) fn engine(&self, voice: VoiceId) -> Result<Arc<Engine>, ApiError> {
        let loaded = || -> Result<Option<Arc<Engine>>, ApiError> {
            let engines = self
                .engines
                .lock()
                .map_err(|_| internal("engine lock poisoned"))?;
            Ok(engines.get(&voice).cloned())
        };
        if let Some(e) = loaded()? {
            return Ok(e);
        }
        let _loading = self
            .loading
            .lock()
            .map_err(|_| internal("engine lock poisoned"))?;
        // Another request may have loaded it while this one waited.
        if let Some(e) = loaded()? {
            return Ok(e);
        }
        let progress = StderrProgress::new();
        let dict = self.cache.dictionary(&progress).map_err(internal)?;
        let front = FrontEnd::load(&dict)
            .map_err(|e| internal(format!("cannot load the dictionary: {e}")))?;
        let path = self.cache.voice(voice, &progress).map_err(internal)?;
        let v = Voice::load(&path).map_err(internal)?;
        let engine = Arc::new(Engine::from_parts(front, v));
        self.engines
            .lock()
            .map_err(|_| internal("engine lock poisoned"))?
            .insert(voice, engine.clone());
        Ok(engine)
    }

    /// The options of a request: its style (the edited one if its prosody edits hold one),
    /// speed.
    fn options(&self, req: &SpeakRequest, voice: VoiceId) -> Result<SayOptions, ApiError> {
        let style = match req.prosody.as_ref().and_then(|p| p.style.clone()) {
            Some(edited) => edited,
            None => {
                let style_arg = match self.style_file(&req.style) {
                    Some(p) => p.to_string_lossy().into_owned(),
                    None if styles::PRESETS.contains(&req.style.as_str()) => req.style.clone(),
                    None => return Err(bad(format!("unknown style {:?}", req.style))),
                };
                styles::resolve(Some(&style_arg), voice.name()).map_err(|e| bad(e.to_string()))?
            }
        };
        let options = SayOptions {
            style,
            speed: req.speed,
            pitch_shift_semitones: 0.0,
        };
        options.validate().map_err(|e| bad(e.to_string()))?;
        Ok(options)
    }

    /// A request's text analysed, with its prosody edits applied.
    fn analysed(&self, engine: &Engine, req: &SpeakRequest) -> Result<Text, ApiError> {
        let mut text = engine
            .front_end()
            .analyze(&req.text)
            .map_err(|e| bad(e.to_string()))?;
        if let Some(edits) = &req.prosody {
            edits.validate().map_err(|e| bad(e.to_string()))?;
            edits.apply(&mut text).map_err(|e| bad(e.to_string()))?;
        }
        Ok(text)
    }

    /// Speaks a request's text with its voice, style, speed and prosody edits.
    fn say(&self, req: &SpeakRequest, voice: VoiceId) -> Result<omokage::Speech, ApiError> {
        let options = self.options(req, voice)?;
        let engine = self.engine(voice)?;
        let text = self.analysed(&engine, req)?;
        let plan = engine
            .plan_text(&text, &options)
            .map_err(|e| bad(e.to_string()))?;
        engine.speak(plan).map_err(|e| bad(e.to_string()))
    }

    /// The head of `name`: the generic one, or a person directory of the studio's.
    fn head(&self, name: &str, framing: talking::Framing) -> Result<talking::Head, ApiError> {
        safe_name(name)?;
        let mut head = if name == "generic" {
            talking::Head::generic_unbaked(framing).map_err(internal)?
        } else {
            let dir = self.data.join("people").join(name);
            if !dir.join("person.toml").is_file() {
                return Err(ApiError(
                    StatusCode::NOT_FOUND,
                    format!("no person {name:?} in {}", dir.display()),
                ));
            }
            talking::Head::load_unbaked(&dir, framing).map_err(internal)?
        };
        // baked once per head and kept, as for `say` and `lipsync`
        let kept = self.cache.root().join(crate::OCCLUSION_CACHE_DIR);
        head.bake_occlusion_in(&kept).map_err(internal)?;
        Ok(head)
    }

    /// The style file of a studio style name, if there is one.
    pub(crate) fn style_file(&self, name: &str) -> Option<PathBuf> {
        safe_name(name).ok()?;
        let p = self.data.join("styles").join(format!("{name}.toml"));
        p.is_file().then_some(p)
    }

    /// Names of the studio's own styles.
    pub(crate) fn style_names(&self) -> Vec<String> {
        names_in(&self.data.join("styles"), |p| {
            p.extension().is_some_and(|e| e == "toml") && p.is_file()
        })
    }

    /// Names of the people in the studio's folder.
    fn people(&self) -> Vec<String> {
        names_in(&self.data.join("people"), |p| {
            p.join("person.toml").is_file()
        })
    }
}

/// The file stems in `dir` that pass `keep` and are safe names, sorted.
fn names_in(dir: &Path, keep: impl Fn(&Path) -> bool) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| keep(p))
        .filter_map(|p| p.file_stem()?.to_str().map(str::to_string))
        .filter(|n| safe_name(n).is_ok())
        .collect();
    out.sort();
    out
}

/// A person's or style's name: letters, digits, `-`, `_` and `.` (not leading), at most 64.
pub(crate) fn safe_name(name: &str) -> Result<(), ApiError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(bad(format!(
            "not a name: {name:?} (letters, digits, - _ . only, at most 64)"
        )))
    }
}

async fn info(State(studio): State<Arc<Studio>>) -> Json<Value> {
    let mut styles: Vec<String> = styles::PRESETS.iter().map(|s| s.to_string()).collect();
    styles.extend(studio.style_names());
    let mut people = vec!["generic".to_string()];
    people.extend(studio.people());
    Json(json!({
        "voices": ["mei", "nitech"],
        "styles": styles,
        "people": people,
        "plan_fps": PLAN_FPS,
    }))
}

#[derive(Deserialize)]
struct SentencesRequest {
    text: String,
    #[serde(default = "default_voice")]
    voice: String,
}

fn default_voice() -> String {
    "mei".into()
}

fn default_style() -> String {
    "default".into()
}

fn default_speed() -> f64 {
    1.0
}

pub(crate) fn check_text(text: &str) -> Result<(), ApiError> {
    if text.trim().is_empty() {
        return Err(bad("no text: type some Japanese"));
    }
    if text.chars().count() > MAX_TEXT_CHARS {
        return Err(bad(format!(
            "the text is longer than {MAX_TEXT_CHARS} characters"
        )));
    }
    Ok(())
}

/// Runs blocking work (analysis, synthesis, file reading) off the async threads.
pub(crate) async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| internal(format!("the work stopped: {e}")))?
}

async fn sentences(
    State(studio): State<Arc<Studio>>,
    Body(req): Body<SentencesRequest>,
) -> Result<Json<Value>, ApiError> {
    check_text(&req.text)?;
    let voice = parse_voice(&req.voice)?;
    let list = blocking(move || {
        let engine = studio.engine(voice)?;
        let text = engine
            .front_end()
            .analyze(&req.text)
            .map_err(|e| bad(e.to_string()))?;
        Ok(text
            .sentences
            .into_iter()
            .map(|s| s.text)
            .collect::<Vec<_>>())
    })
    .await?;
    Ok(Json(json!({ "sentences": list })))
}

#[derive(Deserialize)]
struct SpeakRequest {
    text: String,
    #[serde(default = "default_voice")]
    voice: String,
    #[serde(default = "default_style")]
    style: String,
    #[serde(default = "default_speed")]
    speed: f64,
    /// Pitch edits (the pitch editor's, as `say --prosody` reads them).
    #[serde(default)]
    prosody: Option<ProsodyEdits>,
}

/// A sentence's speech for the page: the header (duration, sample rate, display plan at
/// [`PLAN_FPS`], phoneme times) and the speech itself.
fn speech_header(speech: &omokage::Speech) -> Result<Value, ApiError> {
    let plan = talking::display_plan(&speech.plan, &Default::default()).map_err(internal)?;
    let plan = plan.export(PLAN_FPS).map_err(internal)?;
    let phonemes: Vec<Value> = speech
        .plan
        .phonemes
        .iter()
        .map(|p| json!({"symbol": p.symbol, "start_s": p.start_s, "end_s": p.end_s}))
        .collect();
    Ok(json!({
        "duration_s": speech.plan.duration_s(),
        "sample_rate_hz": speech.plan.sample_rate_hz,
        "samples": speech.samples.len(),
        "plan": plan,
        "phonemes": phonemes,
    }))
}

async fn speak(
    State(studio): State<Arc<Studio>>,
    Body(req): Body<SpeakRequest>,
) -> Result<Json<Value>, ApiError> {
    check_text(&req.text)?;
    let voice = parse_voice(&req.voice)?;
    let body = blocking(move || {
        let speech = studio.say(&req, voice)?;
        let mut body = speech_header(&speech)?;
        let wav = omokage::output::wav_bytes(&speech).map_err(internal)?;
        body["wav_base64"] = Value::String(base64::engine::general_purpose::STANDARD.encode(wav));
        Ok(body)
    })
    .await?;
    Ok(Json(body))
}

/// `/api/speak` for the page, in binary: the header's length (4 bytes, little endian), the
/// header (JSON, as `/api/speak` without `wav_base64`), then the samples as 16-bit
/// little-endian PCM. No base64, no WAV to decode: the page copies the samples into an
/// audio buffer as they are.
async fn speak_binary(
    State(studio): State<Arc<Studio>>,
    Body(req): Body<SpeakRequest>,
) -> Result<Response, ApiError> {
    check_text(&req.text)?;
    let voice = parse_voice(&req.voice)?;
    let bytes = blocking(move || {
        let speech = studio.say(&req, voice)?;
        let header = serde_json::to_vec(&speech_header(&speech)?).map_err(internal)?;
        let pcm = omokage::output::pcm16_bytes(&speech);
        let mut out = Vec::with_capacity(4 + header.len() + pcm.len());
        let len = u32::try_from(header.len()).map_err(internal)?;
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&pcm);
        Ok(out)
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

/// A pitch-editor request: the text with its edits, and one regrouping to make.
#[derive(Deserialize)]
struct ProsodyRequest {
    #[serde(flatten)]
    speak: SpeakRequest,
    /// Move a sentence's accent phrase boundaries (after the edits), as the editor does when
    /// a boundary is added or removed: the phrases that change take the Tokyo pattern of the
    /// accent their current tones show.
    #[serde(default)]
    regroup: Option<Regroup>,
}

/// New accent phrase starts for one sentence.
#[derive(Deserialize)]
struct Regroup {
    /// Index of the sentence in the text.
    sentence: usize,
    /// The first mora of every accent phrase.
    phrase_starts: Vec<usize>,
}

/// Most sentences the pitch editor shows at once (the rest are spoken, not drawn).
const MAX_PITCH_SENTENCES: usize = 20;

/// The bounds of a style's fields, for the editor's sliders.
fn bounds_json(bounds: &[omokage_f0model::Bound]) -> Vec<Value> {
    bounds
        .iter()
        .map(|b| json!({"field": b.field, "min": b.min, "max": b.max, "unit": b.unit}))
        .collect()
}

/// The pitch editor's view of a text: per sentence its moras (reading, tone, times), where
/// its accent phrases start (and which starts a pause fixes) and the model F0; the style in
/// use with its fields' bounds.
async fn prosody(
    State(studio): State<Arc<Studio>>,
    Body(ProsodyRequest {
        speak: req,
        regroup,
    }): Body<ProsodyRequest>,
) -> Result<Json<Value>, ApiError> {
    check_text(&req.text)?;
    let voice = parse_voice(&req.voice)?;
    let body = blocking(move || {
        let options = studio.options(&req, voice)?;
        let engine = studio.engine(voice)?;
        let mut text = studio.analysed(&engine, &req)?;
        if let Some(r) = regroup {
            let total = text.sentences.len();
            text.sentences
                .get_mut(r.sentence)
                .ok_or_else(|| bad(format!("no sentence {} (the text has {total})", r.sentence)))?
                .set_accent_phrase_starts(&r.phrase_starts)
                .map_err(|e| bad(e.to_string()))?;
        }
        let total = text.sentences.len();
        let mut sentences = Vec::with_capacity(total.min(MAX_PITCH_SENTENCES));
        for sentence in text.sentences.iter().take(MAX_PITCH_SENTENCES) {
            let one = Text {
                sentences: vec![sentence.clone()],
            };
            let plan = engine
                .plan_text(&one, &options)
                .map_err(|e| bad(e.to_string()))?;
            let moras: Vec<Value> = plan
                .moras
                .iter()
                .zip(&sentence.moras)
                .map(|(t, m)| {
                    json!({"kana": t.kana, "tone": t.tone.to_string(), "start_s": t.start_s,
                           "end_s": t.end_s, "phrase": m.accent_phrase})
                })
                .collect();
            let fixed: Vec<usize> = sentence
                .breath_groups
                .iter()
                .filter_map(|bg| {
                    Some(
                        sentence
                            .accent_phrases
                            .get(bg.accent_phrases.start)?
                            .moras
                            .start,
                    )
                })
                .collect();
            sentences.push(json!({
                "text": sentence.text,
                "question": sentence.kind == omokage_accent::SentenceKind::Question,
                "moras": moras,
                "tones": sentence.tone_letters(),
                "phrase_starts": sentence.accent_phrase_starts(),
                "fixed_starts": fixed,
                "frame_s": plan.frame_s,
                "f0_hz": plan.f0_hz.iter().map(|f| (f * 10.0).round() / 10.0).collect::<Vec<_>>(),
                "duration_s": plan.duration_s(),
            }));
        }
        Ok(json!({
            "total_sentences": total,
            "style": options.style,
            "bounds": {
                "speaker": bounds_json(&omokage_f0model::SPEAKER_BOUNDS),
                "nonlinguistic": bounds_json(&omokage_f0model::style::NONLINGUISTIC_BOUNDS),
            },
            "sentences": sentences,
        }))
    })
    .await?;
    Ok(Json(body))
}

async fn head_glb(
    State(studio): State<Arc<Studio>>,
    UrlPath(name): UrlPath<String>,
) -> Result<Response, ApiError> {
    let bytes = blocking(move || {
        // The head as fitted (its own eyes, one texture): what the page's renderer draws,
        // not the video renderer's assembled head (finer eyes with their own texture).
        safe_name(&name)?;
        if name == "generic" {
            let model = omokage_generic_model::GenericModel::load().map_err(internal)?;
            let texture = omokage_person::generic_texture(&model).map_err(internal)?;
            let mesh = omokage_person::HeadMesh::generic(&model);
            return omokage_person::glb::head_glb_bytes("generic", &mesh, &texture)
                .map_err(internal);
        }
        let dir = studio.data.join("people").join(&name);
        if !dir.join("person.toml").is_file() {
            return Err(ApiError(
                StatusCode::NOT_FOUND,
                format!("no person {name:?} in {}", dir.display()),
            ));
        }
        let person = omokage_person::Person::load(&dir).map_err(internal)?;
        omokage_person::glb::glb_bytes(&person).map_err(internal)
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "model/gltf-binary")], bytes).into_response())
}

#[derive(Deserialize)]
struct ExportRequest {
    #[serde(flatten)]
    speak: SpeakRequest,
    /// `wav`, `lab`, `plan` (display-plan JSON) or `mp4`.
    format: String,
    /// The head of an MP4.
    #[serde(default = "default_person")]
    person: String,
    /// Width and height of an MP4, pixels.
    #[serde(default = "default_video_size")]
    size: u32,
}

fn default_person() -> String {
    "generic".into()
}

fn default_video_size() -> u32 {
    480
}

/// Numbers the temporary files of MP4 exports.
static EXPORTS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

async fn export(
    State(studio): State<Arc<Studio>>,
    Body(req): Body<ExportRequest>,
) -> Result<Response, ApiError> {
    check_text(&req.speak.text)?;
    let voice = parse_voice(&req.speak.voice)?;
    let (kind, name) = match req.format.as_str() {
        "wav" => ("audio/wav", "omokage.wav"),
        "lab" => ("text/plain; charset=utf-8", "omokage.lab"),
        "plan" => ("application/json", "omokage.plan.json"),
        "mp4" => ("video/mp4", "omokage.mp4"),
        f => {
            return Err(bad(format!(
                "unknown export format {f:?}: wav, lab, plan or mp4"
            )));
        }
    };
    let bytes = blocking(move || {
        let speech = studio.say(&req.speak, voice)?;
        match req.format.as_str() {
            "wav" => omokage::output::wav_bytes(&speech).map_err(internal),
            "lab" => Ok(omokage::output::lab_text(&speech.plan).into_bytes()),
            "plan" => talking::display_plan(&speech.plan, &Default::default())
                .and_then(|p| Ok(p.to_json(PLAN_FPS)?))
                .map(String::into_bytes)
                .map_err(internal),
            _ => {
                let head = studio.head(&req.person, talking::Framing::Bust)?;
                let size = talking::FrameSize::square(req.size);
                talking::validate(size, 25).map_err(|e| bad(e.to_string()))?;
                let path = std::env::temp_dir().join(format!(
                    "omokage-studio-{}-{}.mp4",
                    std::process::id(),
                    EXPORTS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
                ));
                let options = talking::VideoOptions {
                    size,
                    ..Default::default()
                };
                let output = talking::VideoOutput::Mp4 {
                    path: path.clone(),
                    audio: Default::default(),
                };
                let made = talking::render_video(&speech, &head, &options, &output, &mut |_, _| {})
                    .map_err(internal)
                    .and_then(|_| std::fs::read(&path).map_err(internal));
                let _ = std::fs::remove_file(&path);
                made
            }
        }
    })
    .await?;
    Ok((
        [
            (header::CONTENT_TYPE, kind.to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{name}\""),
            ),
        ],
        bytes,
    )
        .into_response())
}

#[derive(Deserialize)]
struct PersonRequest {
    /// The front photo, base64 (JPEG or PNG); `None`: the saved one.
    #[serde(default)]
    front: Option<String>,
    /// The profile, base64; `None`: the saved one, if any.
    #[serde(default)]
    side: Option<String>,
    /// A points file (face fit's format; some points are enough) for the front photo.
    #[serde(default)]
    front_points: Option<Value>,
    /// The same for the profile.
    #[serde(default)]
    side_points: Option<Value>,
    /// Replace a person of that name.
    #[serde(default)]
    replace: bool,
}

/// The photo's file extension from its first bytes.
fn photo_extension(bytes: &[u8], which: &str) -> Result<&'static str, ApiError> {
    if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Ok("jpg")
    } else if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Ok("png")
    } else {
        Err(bad(format!("the {which} photo is not a JPEG or PNG file")))
    }
}

async fn make_person(
    State(studio): State<Arc<Studio>>,
    UrlPath(name): UrlPath<String>,
    Body(req): Body<PersonRequest>,
) -> Result<Json<Value>, ApiError> {
    safe_name(&name)?;
    if name == "generic" {
        return Err(bad(
            "\"generic\" is the generic head's name: choose another",
        ));
    }
    let made = name.clone();
    let messages = blocking(move || {
        let people = studio.data.join("people");
        let out = people.join(&name);
        if out.exists() && !req.replace {
            return Err(ApiError(
                StatusCode::CONFLICT,
                format!("a person {name:?} exists already"),
            ));
        }
        // The photos and points of this fit are gathered in a staging folder and take the
        // saved ones' place only when the fit succeeded: a failed fit changes nothing.
        let all_photos = studio.data.join("photos");
        let photos = all_photos.join(&name);
        let staging = all_photos.join(format!(
            ".{name}.staging-{}-{}",
            std::process::id(),
            STAGINGS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&staging).map_err(internal)?;
        // Messages name the photos where they are kept, not the staging folder.
        let (from, to) = (staging.display().to_string(), photos.display().to_string());
        let fitted = fit_person(&studio, &req, &name, &photos, &staging, &out);
        let messages = match fitted {
            Ok(m) => m,
            Err(ApiError(status, message)) => {
                let _ = std::fs::remove_dir_all(&staging);
                return Err(ApiError(status, message.replace(&from, &to)));
            }
        };
        let old = all_photos.join(format!(".{name}.old-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&old);
        if photos.exists() {
            std::fs::rename(&photos, &old).map_err(internal)?;
        }
        std::fs::rename(&staging, &photos).map_err(internal)?;
        let _ = std::fs::remove_dir_all(&old);
        Ok(messages
            .into_iter()
            .map(|m| m.replace(&from, &to))
            .collect::<Vec<_>>())
    })
    .await?;
    Ok(Json(json!({ "name": made, "messages": messages })))
}

/// Numbers the staging folders of fits.
static STAGINGS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Fits `name` from the request's photos (or the ones saved in `photos`), gathering photos
/// and points in `staging`; the person directory `out` is written atomically by the fit.
fn fit_person(
    studio: &Studio,
    req: &PersonRequest,
    name: &str,
    photos: &Path,
    staging: &Path,
    out: &Path,
) -> Result<Vec<String>, ApiError> {
    let mut paths: [Option<PathBuf>; 2] = [None, None];
    for (k, which, data) in [(0, "front", &req.front), (1, "side", &req.side)] {
        paths[k] = match data {
            Some(data) => {
                let bytes = base64::engine::general_purpose::STANDARD
                    .decode(data.trim())
                    .map_err(|e| bad(format!("the {which} photo is not base64: {e}")))?;
                if bytes.len() > MAX_PHOTO_BYTES {
                    return Err(ApiError(
                        StatusCode::PAYLOAD_TOO_LARGE,
                        format!(
                            "the {which} photo has {:.1} MB; at most {} MB are accepted",
                            bytes.len() as f64 / (1 << 20) as f64,
                            MAX_PHOTO_BYTES >> 20
                        ),
                    ));
                }
                let ext = photo_extension(&bytes, which)?;
                let path = staging.join(format!("{which}.{ext}"));
                std::fs::write(&path, &bytes).map_err(internal)?;
                Some(path)
            }
            None => match saved_photo(photos, which) {
                Some(saved) => {
                    let path = staging.join(saved.file_name().unwrap_or_default());
                    std::fs::copy(&saved, &path).map_err(internal)?;
                    Some(path)
                }
                None => None,
            },
        };
    }
    let [Some(front), side] = paths else {
        return Err(bad(format!(
            "no front photo given, and {name:?} has none saved"
        )));
    };
    let mut points_files: [Option<PathBuf>; 2] = [None, None];
    for (k, which, file) in [
        (0, "front", &req.front_points),
        (1, "side", &req.side_points),
    ] {
        let Some(file) = file else { continue };
        if k == 1 && side.is_none() {
            return Err(bad("side points without a side photo"));
        }
        let path = staging.join(format!("{which}.edited.json"));
        let text = serde_json::to_string_pretty(file).map_err(internal)?;
        std::fs::write(&path, text).map_err(internal)?;
        points_files[k] = Some(path);
    }
    let [front_points, side_points] = points_files;
    let args = crate::face_cli::FitArgs {
        front,
        front_points,
        save_side_points: side.as_ref().map(|_| staging.join("side.points.json")),
        side,
        side_points,
        save_front_points: Some(staging.join("front.points.json")),
        k: None,
        name: Some(name.to_string()),
        texture_size: omokage_person::DEFAULT_TEXTURE_SIZE,
        ignore_confidence: false,
        projection: crate::face_cli::ProjectionArg::Perspective,
        method: crate::face_cli::MethodArg::Smooth,
        no_shape_space: false,
        no_matte: false,
        output: out.to_path_buf(),
    };
    let said = std::sync::Mutex::new(Vec::<String>::new());
    let say = |m: &str| {
        if let Ok(mut v) = said.lock() {
            v.push(m.to_string());
        }
    };
    let progress = StderrProgress::new();
    let finder = crate::face_points::Finder::new(&studio.cache, &progress);
    crate::face_cli::fit(args, &finder, &say).map_err(|e| {
        // The chain of causes, as the CLI prints it: the photo and what is wrong.
        let text: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        bad(text.join(": "))
    })?;
    Ok(said.into_inner().unwrap_or_default())
}

/// The saved photo `which` (`front` or `side`) of a person's photo folder.
fn saved_photo(photos: &Path, which: &str) -> Option<PathBuf> {
    ["jpg", "png"]
        .iter()
        .map(|e| photos.join(format!("{which}.{e}")))
        .find(|p| p.is_file())
}

async fn person_file(
    State(studio): State<Arc<Studio>>,
    UrlPath((name, file)): UrlPath<(String, String)>,
) -> Result<Response, ApiError> {
    safe_name(&name)?;
    let kind = match file.as_str() {
        "front.jpg" | "side.jpg" => "image/jpeg",
        "front.png" | "side.png" => "image/png",
        "front.points.json" | "side.points.json" => "application/json",
        _ => {
            return Err(ApiError(
                StatusCode::NOT_FOUND,
                format!("no such file {file:?}"),
            ));
        }
    };
    let path = studio.data.join("photos").join(&name).join(&file);
    let bytes = blocking(move || {
        std::fs::read(&path)
            .map_err(|e| ApiError(StatusCode::NOT_FOUND, format!("{name} has no {file}: {e}")))
    })
    .await?;
    Ok((
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        bytes,
    )
        .into_response())
}
