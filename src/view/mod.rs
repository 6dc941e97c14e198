//! `stencil view`: the swarm live in a browser (docs/view.md). A mesh listener thread hears the
//! daemons like `stencil status` (the same [`Ground`], signed when the swarm is) and publishes a
//! frame of the swarm ten times a second; an axum server sends the page (HTML, JS and CSS
//! embedded in the binary) and streams the frames over a WebSocket. With a key, the page's
//! buttons send the CLI's own signed commands (`Ground::mode`, `Ground::flight`); without, the
//! page is read-only. In simulation a wind file written by `stencil-sim run --view FILE` adds the
//! true vorticity under the swarm.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde_json::{json, Value};
use tokio::sync::watch;

use crate::config::SwarmFile;
use crate::formation::{Model, Point};
use crate::ground::{Ground, Row};
use crate::mesh::protocol::Request;
use crate::probe::analyze::{pair_range, BINS};
use crate::probe::log::{Line, Writer};
pub use crate::probe::record::SAMPLE_EVERY;
use crate::probe::snapshot::{snapshot, Models, ModelsError};
use crate::probe::structure::Structure;

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("view.js");
const STYLE: &str = include_str!("view.css");

/// Frames per second sent to the browser.
pub const FRAME_HZ: f64 = 10.0;
/// Seconds after a model switch left out of the running S_F (the switch's transient).
pub const SETTLE_S: f64 = 10.0;
/// X(t) history kept for a newly opened page, samples (10 minutes at 2 Hz).
const HISTORY: usize = 1200;

/// Options of `stencil view`.
#[derive(Clone, Debug)]
pub struct Options {
    pub listen: SocketAddr,
    /// A wind file (`stencil-sim run --view FILE`) to draw under the swarm.
    pub wind: Option<PathBuf>,
    /// Record the flight log here (docs/view.md).
    pub record: Option<PathBuf>,
    /// Stop after this many seconds.
    pub duration: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Models(#[from] ModelsError),
    #[error("{0}: no [mesh] section: the view hears the swarm's mesh")]
    NoMesh(PathBuf),
    #[error("cannot open the ground station's socket: {0}")]
    Socket(std::io::Error),
    #[error("cannot listen on {0}: {1}")]
    Listen(SocketAddr, std::io::Error),
    #[error(transparent)]
    Log(#[from] crate::probe::log::LogError),
    #[error("the HTTP server: {0}")]
    Serve(std::io::Error),
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// What the server shares between the listener thread and the request handlers.
struct Shared {
    frames: watch::Sender<Arc<String>>,
    history: Mutex<VecDeque<[Option<f64>; 4]>>,
    /// Present when the swarm is signed: the page shows the buttons.
    commander: Option<Commander>,
    /// A per-run token the page sends with every command (a page of another origin cannot
    /// read it, so it cannot make this browser command the swarm).
    token: String,
    last_command: Mutex<Option<Value>>,
    recorder: Mutex<Option<Writer>>,
}

/// Sends the CLI's commands, each from its own ground station (its own link id), like a
/// separate `stencil mode` run.
#[derive(Clone)]
struct Commander {
    daemons: Vec<SocketAddr>,
    roster: Vec<u8>,
    key: [u8; 32],
}

impl Commander {
    fn run(&self, command: &str) -> Result<(bool, Value), CommandError> {
        let mut g =
            Ground::new(self.daemons.clone(), self.roster.clone(), Some(self.key)).map_err(CommandError::Socket)?;
        match command {
            "floppy" | "rigid" => {
                let model = if command == "rigid" { Model::Rigid } else { Model::Floppy };
                let r = g.mode(model, None, Duration::from_secs(5));
                Ok((r.missing.is_empty(), serde_json::to_value(&r).unwrap_or_default()))
            }
            "land" => {
                let r = g.flight(Request::Land, Duration::from_secs(3));
                Ok((r.accepted.len() == self.roster.len(), serde_json::to_value(&r).unwrap_or_default()))
            }
            other => Err(CommandError::Unknown(other.to_string())),
        }
    }
}

/// Why a command from the page was not sent.
#[derive(Debug, thiserror::Error)]
enum CommandError {
    #[error("socket: {0}")]
    Socket(std::io::Error),
    #[error("unknown command {0:?} (floppy, rigid, land)")]
    Unknown(String),
}

/// Serves the view until Ctrl-C (or `shutdown` resolves).
pub fn run(
    file: SwarmFile,
    opts: Options,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<(), ViewError> {
    let models = Models::new(&file)?;
    let mesh = file.mesh.as_ref().ok_or_else(|| ViewError::NoMesh(file.path.clone()))?;
    let key = file.mesh_key()?;
    let ground = Ground::new(mesh.send_to.clone(), models.roster.clone(), key).map_err(ViewError::Socket)?;
    let recorder = match &opts.record {
        Some(p) => Some(Writer::create(p, &file, &models.roster, key.is_some(), unix_now())?),
        None => None,
    };
    let (tx, _) = watch::channel(Arc::new(String::from("{}")));
    let shared = Arc::new(Shared {
        frames: tx,
        history: Mutex::new(VecDeque::new()),
        commander: key.map(|key| Commander { daemons: mesh.send_to.clone(), roster: models.roster.clone(), key }),
        token: format!("{:04x}{:04x}{:04x}{:04x}", random(), random(), random(), random()),
        last_command: Mutex::new(None),
        recorder: Mutex::new(recorder),
    });
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let listener = {
        let (shared, stop, wind) = (shared.clone(), stop.clone(), opts.wind.clone());
        std::thread::Builder::new()
            .name("mesh".into())
            .spawn(move || listen(ground, models, wind, &shared, &stop))
            .map_err(ViewError::Serve)?
    };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(ViewError::Serve)?;
    let result = rt.block_on(async {
        let app = Router::new()
            .route("/", get(page))
            .route("/view.js", get(|| async { ([(header::CONTENT_TYPE, "text/javascript")], SCRIPT) }))
            .route("/view.css", get(|| async { ([(header::CONTENT_TYPE, "text/css")], STYLE) }))
            .route("/ws", get(ws))
            .route("/api/frame", get(frame))
            .route("/api/command", post(command))
            .with_state(shared.clone());
        let sock = tokio::net::TcpListener::bind(opts.listen).await.map_err(|e| ViewError::Listen(opts.listen, e))?;
        let addr = sock.local_addr().map_err(ViewError::Serve)?;
        println!(
            "stencil view: http://{addr}/ ({})",
            if shared.commander.is_some() {
                "signed swarm: the page has the floppy/rigid/land buttons"
            } else {
                "read-only: no swarm key"
            }
        );
        use std::io::Write;
        let _ = std::io::stdout().flush();
        tracing::info!(%addr, controls = shared.commander.is_some(), "view listening");
        let duration = opts.duration;
        let until = async move {
            match duration {
                Some(d) => {
                    tokio::select! { _ = shutdown => {}, _ = tokio::time::sleep(Duration::from_secs_f64(d)) => {} }
                }
                None => shutdown.await,
            }
        };
        axum::serve(sock, app).with_graceful_shutdown(until).await.map_err(ViewError::Serve)
    });
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = listener.join();
    result
}

fn random() -> u16 {
    crate::ground::random_u16()
}

async fn page(State(s): State<Arc<Shared>>) -> Html<String> {
    let controls = if s.commander.is_some() {
        r#"<div id="controls"><button id="btn-floppy" data-cmd="floppy">floppy (Model A)</button><button id="btn-rigid" data-cmd="rigid">rigid (Model B)</button><button id="btn-land" data-cmd="land">land</button><span id="cmd-result"></span></div>"#
    } else {
        r#"<div id="controls" class="readonly">read-only: the swarm file names no key, so this view sends no commands</div>"#
    };
    Html(PAGE.replace("<!--CONTROLS-->", controls).replace("{{TOKEN}}", &s.token))
}

async fn frame(State(s): State<Arc<Shared>>) -> Response {
    let f = s.frames.borrow().clone();
    ([(header::CONTENT_TYPE, "application/json")], f.as_str().to_owned()).into_response()
}

async fn ws(State(s): State<Arc<Shared>>, up: WebSocketUpgrade) -> Response {
    up.on_upgrade(move |sock| stream(sock, s))
}

async fn stream(mut sock: WebSocket, s: Arc<Shared>) {
    let history: Vec<[Option<f64>; 4]> = s.history.lock().map(|h| h.iter().copied().collect()).unwrap_or_default();
    let first = json!({ "type": "history", "points": history }).to_string();
    if sock.send(Message::Text(first.into())).await.is_err() {
        return;
    }
    let mut rx = s.frames.subscribe();
    loop {
        tokio::select! {
            changed = rx.changed() => {
                if changed.is_err() { return; }
                let f = rx.borrow_and_update().clone();
                if sock.send(Message::Text(f.as_str().to_owned().into())).await.is_err() { return; }
            }
            msg = sock.recv() => match msg {
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                _ => {}
            }
        }
    }
}

#[derive(serde::Deserialize)]
struct CommandBody {
    command: String,
}

async fn command(State(s): State<Arc<Shared>>, headers: HeaderMap, Json(body): Json<CommandBody>) -> Response {
    let Some(c) = s.commander.clone() else {
        return (StatusCode::FORBIDDEN, "read-only view: the swarm file names no key").into_response();
    };
    if headers.get("x-stencil-token").and_then(|v| v.to_str().ok()) != Some(s.token.as_str()) {
        return (StatusCode::FORBIDDEN, "missing or wrong x-stencil-token").into_response();
    }
    let cmd = body.command.clone();
    tracing::info!(command = %cmd, "view: command");
    let r = tokio::task::spawn_blocking(move || c.run(&cmd)).await;
    let (ok, detail) = match r {
        Ok(Ok(v)) => v,
        Ok(Err(e)) => return (StatusCode::BAD_REQUEST, e.to_string()).into_response(),
        Err(e) => return (StatusCode::INTERNAL_SERVER_ERROR, e.to_string()).into_response(),
    };
    let unix = unix_now();
    let v = json!({ "command": body.command, "ok": ok, "detail": detail, "unix": unix });
    if let Ok(mut l) = s.last_command.lock() {
        *l = Some(v.clone());
    }
    if let Ok(mut rec) = s.recorder.lock() {
        if let Some(w) = rec.as_mut() {
            let line = Line::Command { unix, command: body.command.clone(), ok, detail: detail.clone() };
            if let Err(e) = w.line(&line) {
                tracing::warn!(error = %e, "flight log");
            }
        }
    }
    (if ok { StatusCode::OK } else { StatusCode::GATEWAY_TIMEOUT }, Json(v)).into_response()
}

/// Rounds for the wire (the page draws pixels, not digits).
fn round(v: f64, digits: i32) -> f64 {
    let k = 10f64.powi(digits);
    (v * k).round() / k
}

/// The wind file, re-read when it changed.
struct WindFile {
    path: PathBuf,
    modified: Option<SystemTime>,
    value: Value,
}

impl WindFile {
    fn poll(&mut self) {
        let Ok(m) = std::fs::metadata(&self.path).and_then(|m| m.modified()) else { return };
        if Some(m) == self.modified {
            return;
        }
        if let Some(v) = std::fs::read_to_string(&self.path).ok().and_then(|t| serde_json::from_str::<Value>(&t).ok()) {
            self.value = v;
            self.modified = Some(m);
        }
    }
}

/// The mesh listener: hears the swarm, samples the probe and the recording at 2 Hz, publishes
/// a frame at [`FRAME_HZ`].
/// What the page's samples have gathered so far: the two models' force structure functions,
/// the last model seen and switch, and the X history's newest point.
struct Samples {
    sf: [Structure; 2],
    last_model: Option<String>,
    last_switch: Option<Value>,
    sample_id: u64,
    last_point: Option<[Option<f64>; 4]>,
}

impl Samples {
    fn new(models: &Models) -> Self {
        let (lo, hi) = pair_range(models);
        let sf = [Structure::new(lo, hi, BINS), Structure::new(lo, hi, BINS)];
        Self { sf, last_model: None, last_switch: None, sample_id: 0, last_point: None }
    }

    /// One sample at `t` s: logs the table, notes a switch, adds the settled formation's forces
    /// to S_F and the X point to the history.
    fn take(&mut self, t: f64, rows: Vec<Row>, models: &Models, s: &Shared) {
        if let Ok(mut rec) = s.recorder.lock() {
            if let Some(w) = rec.as_mut() {
                if let Err(e) = w.line(&Line::Status { unix: unix_now(), rows: rows.clone() }) {
                    tracing::warn!(error = %e, "flight log");
                }
            }
        }
        let snap = snapshot(models, &rows, None);
        if snap.model != self.last_model {
            if let (Some(m), Some(_)) = (&snap.model, &self.last_model) {
                let seq = rows.iter().filter_map(|r| r.model_seq).max();
                self.last_switch = Some(json!({ "t": round(t, 2), "model": m, "seq": seq, "unix": unix_now() }));
            }
            self.last_model.clone_from(&snap.model);
        }
        let formation = snap.slots.iter().filter(|x| !x.stale && x.phase.as_deref() == Some("formation")).count();
        let settled = self.last_switch.as_ref().and_then(|v| v["t"].as_f64()).is_none_or(|ts| t - ts >= SETTLE_S);
        if snap.model.is_some() && formation == models.len() && settled {
            let k = usize::from(snap.model.as_deref() == Some("rigid"));
            let pos: Vec<Option<Point<2>>> =
                snap.slots.iter().map(|x| x.pos.map(|p| Point::<2>::new(p[0], p[1]))).collect();
            let f: Vec<Option<Point<2>>> =
                snap.slots.iter().map(|x| x.force.map(|p| Point::<2>::new(p[0], p[1]))).collect();
            self.sf[k].add(&pos, &f);
        }
        let point = [Some(round(t, 2)), snap.x_floppy, snap.x_rigid, snap.x_daemons];
        if snap.x_floppy.is_some() || snap.x_daemons.is_some() {
            self.sample_id += 1;
            self.last_point = Some(point);
            if let Ok(mut h) = s.history.lock() {
                h.push_back(point);
                while h.len() > HISTORY {
                    h.pop_front();
                }
            }
        }
    }

    /// The page's frame at `t` s.
    fn frame(&self, t: f64, g: &mut Ground, models: &Models, s: &Shared, wind: Option<&WindFile>) -> Value {
        let rows = g.table();
        let snap = snapshot(models, &rows, Some(0.5));
        let last_command = s.last_command.lock().ok().and_then(|l| l.clone());
        json!({
            "type": "frame",
            "t": round(t, 2),
            "bots": models.len(),
            "signed": g.signed(),
            "controls": s.commander.is_some(),
            "model": snap.model,
            "last_switch": self.last_switch,
            "slots": snap.slots,
            "affine": snap.affine,
            "x": { "floppy": snap.x_floppy, "rigid": snap.x_rigid, "daemons": snap.x_daemons },
            "sample": { "id": self.sample_id, "point": self.last_point },
            "sf": { "floppy": self.sf[0].estimate(), "rigid": self.sf[1].estimate() },
            "wind": wind.map(|w| &w.value),
            "refused_frames": g.refused_frames(),
            "last_command": last_command,
        })
    }
}

fn listen(mut g: Ground, models: Models, wind: Option<PathBuf>, s: &Shared, stop: &std::sync::atomic::AtomicBool) {
    let t0 = Instant::now();
    let mut samples = Samples::new(&models);
    let mut wind = wind.map(|path| WindFile { path, modified: None, value: Value::Null });
    let (mut next_frame, mut next_sample) = (t0, t0);
    let frame_every = Duration::from_secs_f64(1.0 / FRAME_HZ);
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        g.listen(Duration::from_millis(10));
        let now = Instant::now();
        let t = (now - t0).as_secs_f64();
        if now >= next_sample {
            next_sample += SAMPLE_EVERY;
            samples.take(t, g.table(), &models, s);
            if let Some(w) = wind.as_mut() {
                w.poll();
            }
        }
        if now >= next_frame {
            next_frame += frame_every;
            if next_frame < now {
                next_frame = now + frame_every;
            }
            let f = samples.frame(t, &mut g, &models, s, wind.as_ref());
            let _ = s.frames.send(Arc::new(f.to_string()));
        }
    }
}
