//! `nod tune`'s server (axum): the page, the clip's sound, and one WebSocket over which the
//! page sends its requests and gets the head's state (20 a second), the picture of the head
//! (binary PNG frames) and what its edits do to the clip. One page at a time moves the head;
//! a second is told so and closed.
//!
//! Every request must name this server in `Host`, carry the session's token, and a WebSocket
//! must come from the page's own origin ([`nod::web::Guard`]); each connection is served on
//! its own with time limits ([`nod::web::serve`]).

use super::Session;
use super::head::{Head, Mode};
use anyhow::{Context, Result};
use axum::Router;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::{Next, from_fn_with_state};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use bytes::Bytes;
use nod::files::AtomicFile;
use nod::robot::Robot;
use nod::tune::{Preview, Tunables, decimal};
use nod::web::{Guard, Limits, Token};
use nod_core::Axis;
use nod_core::units::Degrees;
use serde_json::{Value, json};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;
use tokio::sync::watch;

/// The page (no build step, no library: it works offline).
const PAGE: &str = include_str!("../../../../assets/tune/index.html");

/// Points per curve the page draws.
pub const PREVIEW_POINTS: usize = 600;

/// How often the page gets the head's state.
const STATE_EVERY: Duration = Duration::from_millis(50);

/// How often the page is pinged, and how long it may stay silent (no pong, no request)
/// before it counts as gone: a page frozen, or a connection dropped without a word, eases
/// the head to neutral as a closed page does.
const PING_EVERY: Duration = Duration::from_secs(1);
const SILENT_LIMIT: Duration = Duration::from_secs(3);

/// The largest message taken from the page.
const MAX_MESSAGE: usize = 64 << 10;

/// What one client may hold: a page needs a handful of connections (the page, its sound, the
/// WebSocket); a stalled one is dropped long before a person would notice.
const LIMITS: Limits = Limits {
    connections: 16,
    headers: Duration::from_secs(5),
    stalled: Duration::from_secs(10),
};

/// What the server is told at start.
pub struct Options {
    /// Address to listen on.
    pub address: std::net::IpAddr,
    /// Port (0: any).
    pub port: u16,
    /// Whether the head is the simulated one.
    pub sim: bool,
    /// Which head, for the page ("the simulated head", "the servos on /dev/ttyUSB0").
    pub head_name: String,
    /// The clip's file, for the page.
    pub clip_name: String,
    /// The clip's WAV file, played by the page while the head plays its motion.
    pub clip_wav: Bytes,
    /// Whether a WebSocket without `Origin` (a script, not a browser) is let in.
    pub allow_no_origin: bool,
}

struct Inner {
    options: Options,
    guard: Guard,
    token: Token,
    session: Mutex<Session>,
    /// The pose the page last asked for.
    pose: Mutex<[f32; 3]>,
    head: Arc<Head>,
    frames: watch::Receiver<Option<Bytes>>,
    page_open: AtomicBool,
}

#[derive(Clone)]
struct App(Arc<Inner>);

/// A request from the page.
#[derive(Debug, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum FromPage {
    /// Move one joint to an angle (degrees), within its limits.
    Jog { joint: String, deg: f32 },
    /// The settings as edited: preview them.
    Edit(Box<Tunables>),
    /// Play the clip's motion, shaped with the edited settings.
    Play,
    /// Back to the neutral pose.
    Neutral,
    /// Save the edited settings into robot.toml.
    Save,
    /// Write the edited settings into the servos and drive the head with them.
    Apply,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn text(v: &Value) -> Message {
    Message::Text(v.to_string().into())
}

/// Serves the page until Ctrl-C.
pub fn run(
    options: Options,
    session: Session,
    head: Arc<Head>,
    frames: watch::Receiver<Option<Bytes>>,
) -> Result<()> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the page's server")?;
    let neutral = session.applied.shaper.neutral.map(|d| d.0);
    let (address, port) = (options.address, options.port);
    let token = Token::random().context("drawing the page's token from the OS")?;
    let served = rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind((address, port))
            .await
            .with_context(|| format!("listening on {address}:{port}"))?;
        let guard = Guard::new(listener.local_addr()?, options.allow_no_origin);
        if let Some(warning) = guard.exposure() {
            eprintln!("nod tune: warning: {warning}");
        }
        println!(
            "nod tune: {} at {} (Ctrl-C eases the head to neutral and stops)",
            options.head_name,
            guard.url(&format!("/?token={}", token.as_str()))
        );
        std::io::stdout().flush()?;
        let app = App(Arc::new(Inner {
            options,
            guard,
            token,
            session: Mutex::new(session),
            pose: Mutex::new(neutral),
            head,
            frames,
            page_open: AtomicBool::new(false),
        }));
        let router = Router::new()
            .route("/", get(page))
            .route("/clip.wav", get(clip))
            .route("/ws", get(socket))
            .layer(from_fn_with_state(app.clone(), admit))
            .with_state(app);
        tokio::select! {
            () = nod::web::serve(listener, router, LIMITS) => Ok(()),
            r = tokio::signal::ctrl_c() => {
                r.context("waiting for Ctrl-C")?;
                eprintln!("nod tune: Ctrl-C: easing the head to neutral");
                Ok(())
            }
        }
    });
    rt.shutdown_timeout(Duration::from_secs(5));
    served
}

/// Every request names this server and carries the token; what is served is not cached,
/// framed by another page, or sent on as a referrer (the URL holds the token).
async fn admit(State(app): State<App>, request: Request, next: Next) -> Response {
    let host = request
        .headers()
        .get(header::HOST)
        .and_then(|v| v.to_str().ok());
    if let Err(why) = app
        .0
        .guard
        .check_host(host)
        .and_then(|()| app.0.token.check(request.uri().query()))
    {
        eprintln!(
            "nod tune: refused {} {}: {why}",
            request.method(),
            request.uri().path()
        );
        return (StatusCode::FORBIDDEN, why.to_string()).into_response();
    }
    let mut response = next.run(request).await;
    nod::web::harden(response.headers_mut());
    response
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

async fn clip(State(app): State<App>) -> Response {
    (
        [(header::CONTENT_TYPE, "audio/wav")],
        app.0.options.clip_wav.clone(),
    )
        .into_response()
}

/// The WebSocket only for the page nod served: its `Origin` must be this server (`admit`
/// checked the `Host` it is compared with).
async fn socket(ws: WebSocketUpgrade, headers: HeaderMap, State(app): State<App>) -> Response {
    let value = |name| {
        headers
            .get(name)
            .and_then(|v: &HeaderValue| v.to_str().ok())
    };
    let host = value(header::HOST).unwrap_or("");
    if let Err(why) = app.0.guard.check_origin(value(header::ORIGIN), host) {
        eprintln!("nod tune: refused a WebSocket: {why}");
        return (StatusCode::FORBIDDEN, why.to_string()).into_response();
    }
    // The page's largest message is an edit of a few hundred bytes.
    ws.max_message_size(MAX_MESSAGE)
        .max_frame_size(MAX_MESSAGE)
        .on_upgrade(move |s| talk(s, app))
}

/// Sends within the page's silence limit: a page that stops reading is gone as one that
/// stops answering.
async fn send(socket: &mut WebSocket, message: Message) -> bool {
    matches!(
        tokio::time::timeout(SILENT_LIMIT, socket.send(message)).await,
        Ok(Ok(()))
    )
}

async fn talk(mut socket: WebSocket, app: App) {
    if app.0.page_open.swap(true, Ordering::SeqCst) {
        let busy = json!({"error": "another page is tuning this head: close it first"});
        let _ = send(&mut socket, text(&busy)).await;
        return;
    }
    eprintln!("nod tune: a page connected");
    if send(&mut socket, text(&app.hello())).await {
        app.converse(&mut socket).await;
    }
    // However the page went (closed, reloaded, its connection lost, after a flood): the loop
    // drops what it left queued and eases the head to neutral.
    app.0.head.remote().release();
    *lock(&app.0.pose) = lock(&app.0.session).applied.shaper.neutral.map(|d| d.0);
    eprintln!("nod tune: the page went away: easing the head to neutral");
    app.0.page_open.store(false, Ordering::SeqCst);
}

impl App {
    async fn converse(&self, socket: &mut WebSocket) {
        let mut tick = tokio::time::interval(STATE_EVERY);
        let mut frames = self.0.frames.clone();
        let mut pictures = true;
        let mut ping = tokio::time::interval(PING_EVERY);
        let mut heard = tokio::time::Instant::now();
        loop {
            tokio::select! {
                msg = socket.recv() => {
                    heard = tokio::time::Instant::now();
                    let msg = match msg {
                        Some(Ok(Message::Text(t))) => t,
                        Some(Ok(Message::Close(_)) | Err(_)) | None => return,
                        Some(Ok(_)) => continue,
                    };
                    let reply = self.handle(msg.as_str()).await;
                    // Not the page's silence: a request (Write into the servos) took a while.
                    heard = tokio::time::Instant::now();
                    if !send(socket, text(&reply)).await {
                        return;
                    }
                }
                _ = tick.tick() => {
                    if !send(socket, text(&self.state())).await {
                        return;
                    }
                }
                _ = ping.tick() => {
                    if heard.elapsed() > SILENT_LIMIT {
                        eprintln!("nod tune: the page has been silent for {SILENT_LIMIT:?}");
                        return;
                    }
                    if !send(socket, Message::Ping(Bytes::new())).await {
                        return;
                    }
                }
                changed = frames.changed(), if pictures => {
                    if changed.is_err() {
                        pictures = false;
                        continue;
                    }
                    let frame = frames.borrow_and_update().clone();
                    if let Some(f) = frame
                        && !send(socket, Message::Binary(f)).await
                    {
                        return;
                    }
                }
            }
        }
    }

    fn hello(&self) -> Value {
        let s = lock(&self.0.session);
        let o = &self.0.options;
        json!({"hello": {
            "head": o.head_name,
            "sim": o.sim,
            "view": cfg!(feature = "sim"),
            "robot": s.applied.source.as_ref().map_or("the built-in default".to_string(), |p| p.display().to_string()),
            "save_to": s.save_to.display().to_string(),
            "clip": o.clip_name,
            "tunables": s.tunables.to_json(),
            "limits": limits(&s.applied),
            "preview": s.preview_json,
        }})
    }

    fn state(&self) -> Value {
        let status = self.0.head.remote().status();
        let (mode, fault) = match self.0.head.mode() {
            Mode::Running => ("running", None),
            Mode::Applying => ("applying", None),
            Mode::Fault(why) => ("fault", Some(why)),
        };
        json!({"state": {
            "present_deg": status.present_deg,
            "setpoint_deg": status.setpoint_deg,
            "playing": status.playing,
            "mode": mode,
            "fault": fault,
        }})
    }

    async fn handle(&self, msg: &str) -> Value {
        let request: FromPage = match serde_json::from_str(msg) {
            Ok(r) => r,
            Err(e) => return json!({"error": format!("not understood: {e}")}),
        };
        match request {
            FromPage::Jog { joint, deg } => self.jog(&joint, deg),
            FromPage::Edit(t) => self.edit(*t),
            FromPage::Play => self.play(),
            FromPage::Neutral => self.neutral(),
            FromPage::Save => self.save(),
            FromPage::Apply => self.apply().await,
        }
    }

    fn neutral(&self) -> Value {
        let neutral = lock(&self.0.session).applied.shaper.neutral.map(|d| d.0);
        self.pose(neutral)
    }

    fn pose(&self, pose: [f32; 3]) -> Value {
        *lock(&self.0.pose) = pose;
        match self.0.head.remote().pose(pose) {
            Ok(()) => json!({"pose": pose}),
            Err(e) => json!({"error": e.to_string()}),
        }
    }

    fn jog(&self, joint: &str, deg: f32) -> Value {
        let Some(i) = Axis::ALL.iter().position(|a| a.name() == joint) else {
            return json!({"error": format!("unknown joint `{joint}`: pitch, yaw or roll")});
        };
        if !deg.is_finite() {
            return json!({"error": format!("{deg} is not an angle")});
        }
        let j = lock(&self.0.session).applied.shaper.joints[i];
        let mut pose = *lock(&self.0.pose);
        pose[i] = j.clamp(Degrees(deg)).0;
        self.pose(pose)
    }

    fn edit(&self, t: Tunables) -> Value {
        let mut s = lock(&self.0.session);
        s.tunables = t;
        match t.apply_to(&s.base, Some(&s.save_to)) {
            Ok((text, robot)) => {
                s.preview = Preview::new(&s.clip, &robot);
                s.preview_json = s.preview.to_json(&robot, PREVIEW_POINTS);
                s.edited = Ok((text, robot));
                json!({"preview": s.preview_json})
            }
            Err(e) => {
                s.edited = Err(e.to_string());
                json!({"invalid": e.to_string()})
            }
        }
    }

    fn play(&self) -> Value {
        let s = lock(&self.0.session);
        if let Err(why) = &s.edited {
            return json!({"error": format!("not played: {why}")});
        }
        let setpoints: Arc<[[f32; 3]]> = s.preview.shaped.setpoints.iter().copied().collect();
        let dt = 1.0 / f64::from(s.applied.shaper.control_rate_hz);
        let duration_s = setpoints.len() as f64 * dt;
        if let Some(&last) = setpoints.last() {
            *lock(&self.0.pose) = last;
        }
        match self.0.head.remote().play(setpoints) {
            Ok(()) => json!({"playing": {"duration_s": duration_s}}),
            Err(e) => json!({"error": e.to_string()}),
        }
    }

    fn save(&self) -> Value {
        let mut s = lock(&self.0.session);
        let text = match &s.edited {
            Ok((text, _)) => text.clone(),
            Err(why) => return json!({"error": format!("not saved: {why}")}),
        };
        match AtomicFile::write_whole(&s.save_to, text.as_bytes()) {
            Ok(()) => {
                s.base = text;
                eprintln!("nod tune: saved {}", s.save_to.display());
                json!({"saved": s.save_to.display().to_string()})
            }
            Err(e) => json!({"error": format!("not saved: {e}")}),
        }
    }

    async fn apply(&self) -> Value {
        let robot = match &lock(&self.0.session).edited {
            Ok((_, robot)) => robot.clone(),
            Err(why) => return json!({"error": format!("not applied: {why}")}),
        };
        let head = Arc::clone(&self.0.head);
        let r = robot.clone();
        let done = tokio::task::spawn_blocking(move || head.apply(r)).await;
        match done {
            Ok(Ok(())) => {
                let neutral = robot.shaper.neutral.map(|d| d.0);
                *lock(&self.0.pose) = neutral;
                let limits = limits(&robot);
                lock(&self.0.session).applied = robot;
                eprintln!("nod tune: wrote the settings into the servos");
                json!({"applied": {"limits": limits}})
            }
            Ok(Err(why)) => json!({"error": format!("not applied: {why}")}),
            Err(e) => json!({"error": format!("not applied: {e}")}),
        }
    }
}

/// Each joint's commanded range, neutral and hard range (the frame's, read-only on the page),
/// for the page's sliders and settings.
fn limits(robot: &Robot) -> Value {
    let joints: serde_json::Map<String, Value> = Axis::ALL
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let (j, n, (lo, hi)) = (
                robot.shaper.joints[k],
                robot.shaper.neutral[k],
                robot.hard[k],
            );
            (
                a.name().to_string(),
                json!({"min_deg": decimal(j.min.0), "max_deg": decimal(j.max.0),
                       "neutral_deg": decimal(n.0),
                       "hard_min_deg": decimal(lo.0), "hard_max_deg": decimal(hi.0)}),
            )
        })
        .collect();
    Value::Object(joints)
}
