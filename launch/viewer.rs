//! The web viewer: one page on 127.0.0.1 that draws the arena (same picture and palette as
//! `chapar render`), live from a running world-server (`chapar run --view`) or from a recording
//! (`chapar view run.mcap`). Everything it needs is served from here: no CDN, no internet.
//!
//! Routes: `/` the page; `/api/scene`, `/api/palette`, `/api/state`; `/api/ticks?from=&to=`
//! (JSON array of snapshots held here); `/api/stream` (server-sent events, one snapshot each,
//! live runs); `POST /api/pace?value=TICKS_PER_S|max` (live runs: 0 pauses the world).

use std::collections::VecDeque;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use anyhow::anyhow;
use axum::extract::{Query, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use tokio::sync::{broadcast, mpsc};
use tokio_stream::StreamExt as _;
use tokio_stream::wrappers::BroadcastStream;

use chapar_view::Recording;
use chapar_view::render::{legend, palette};

use crate::Failure;

const PAGE: &str = include_str!("viewer.html");
/// The most snapshot bytes a live viewer keeps for its slider; older ticks are dropped.
const HISTORY_BYTES: usize = 512 << 20;

/// What the server shows: a scene and the snapshots so far, as the JSON the world wrote.
#[derive(Debug)]
pub struct Hub {
    state: Mutex<HubState>,
    ticks_tx: broadcast::Sender<Arc<str>>,
    pace_tx: Option<mpsc::UnboundedSender<f64>>,
}

#[derive(Debug, Default)]
struct HubState {
    scene: Option<String>,
    ticks: VecDeque<Arc<str>>,
    bytes: usize,
    dropped: usize,
    finished: bool,
    pace: Option<f64>,
    result: Option<String>,
}

impl Hub {
    /// A hub for a live run; the receiver gets the paces the page asks for.
    pub fn live(pace: f64) -> (Arc<Hub>, mpsc::UnboundedReceiver<f64>) {
        let (pace_tx, pace_rx) = mpsc::unbounded_channel();
        let hub = Hub {
            state: Mutex::new(HubState { pace: Some(pace), ..HubState::default() }),
            ticks_tx: broadcast::channel(1024).0,
            pace_tx: Some(pace_tx),
        };
        (Arc::new(hub), pace_rx)
    }

    /// A hub replaying a recording.
    pub fn replay(rec: &Recording) -> Result<Arc<Hub>, Failure> {
        let json = |e: serde_json::Error| Failure::Runtime(anyhow!("recording to JSON: {e}"));
        let mut state = HubState {
            scene: Some(serde_json::to_string(&rec.scene).map_err(json)?),
            finished: true,
            result: rec.result.as_ref().map(|r| r.to_string()),
            ..HubState::default()
        };
        for t in &rec.ticks {
            state.ticks.push_back(serde_json::to_string(t).map_err(json)?.into());
        }
        Ok(Arc::new(Hub { state: Mutex::new(state), ticks_tx: broadcast::channel(1).0, pace_tx: None }))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HubState> {
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    pub fn set_scene(&self, json: &str) {
        self.lock().scene = Some(json.to_string());
    }

    pub fn push_tick(&self, json: &str) {
        let line: Arc<str> = json.into();
        {
            let mut s = self.lock();
            s.bytes += line.len();
            s.ticks.push_back(Arc::clone(&line));
            while s.bytes > HISTORY_BYTES {
                let Some(old) = s.ticks.pop_front() else { break };
                s.bytes -= old.len();
                s.dropped += 1;
            }
        }
        // Nobody watching is fine.
        let _ = self.ticks_tx.send(line);
    }

    pub fn finish(&self, result: Option<String>) {
        let mut s = self.lock();
        s.finished = true;
        s.result = result;
    }
}

/// Serve the page on 127.0.0.1:`port` (0: any free port). Returns the address bound.
pub async fn serve(hub: Arc<Hub>, port: u16) -> Result<SocketAddr, Failure> {
    let listener = tokio::net::TcpListener::bind(("127.0.0.1", port))
        .await
        .map_err(|e| Failure::Input(anyhow!("--port {port}: cannot listen on 127.0.0.1:{port}: {e}")))?;
    let addr = listener.local_addr().map_err(|e| Failure::Runtime(e.into()))?;
    let app = axum::Router::new()
        .route("/", get(page))
        .route("/api/scene", get(scene))
        .route("/api/palette", get(palette_json))
        .route("/api/state", get(state))
        .route("/api/ticks", get(ticks))
        .route("/api/stream", get(stream))
        .route("/api/pace", post(pace))
        .with_state(hub);
    tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::warn!("viewer server stopped: {e}");
        }
    });
    Ok(addr)
}

fn json_response(body: String) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body).into_response()
}

async fn page() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], PAGE).into_response()
}

async fn scene(State(hub): State<Arc<Hub>>) -> Response {
    match hub.lock().scene.clone() {
        Some(s) => json_response(s),
        None => (StatusCode::SERVICE_UNAVAILABLE, "the world has not started yet").into_response(),
    }
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

async fn palette_json() -> Response {
    use chapar_core::scenario::Color;
    use chapar_core::world::Status;
    let statuses: serde_json::Map<String, serde_json::Value> = (0..=7u8)
        .filter_map(Status::from_code)
        .map(|s| (chapar_view::render::status_name(s).to_string(), hex(palette::status(s)).into()))
        .collect();
    let body = serde_json::json!({
        "background": hex(palette::BACKGROUND),
        "floor": hex(palette::FLOOR),
        "wall": hex(palette::WALL),
        "obstacle": hex(palette::OBSTACLE),
        "charger": hex(palette::CHARGER),
        "link": hex(palette::LINK),
        "station": hex(palette::STATION),
        "station_range": hex(palette::STATION_RANGE),
        "courier": hex(palette::COURIER),
        "failed": hex(palette::FAILED),
        "heading": hex(palette::HEADING),
        "text": hex(palette::TEXT),
        "spot": { "green": hex(palette::spot(Color::Green)), "black": hex(palette::spot(Color::Black)) },
        "spot_empty": { "green": hex(palette::spot_empty(Color::Green)), "black": hex(palette::spot_empty(Color::Black)) },
        "status": statuses,
        "legend": legend().into_iter().map(|(name, c)| serde_json::json!([name, hex(c)])).collect::<Vec<_>>(),
    });
    json_response(body.to_string())
}

async fn state(State(hub): State<Arc<Hub>>) -> Response {
    let s = hub.lock();
    let body = serde_json::json!({
        "live": hub.pace_tx.is_some(),
        "finished": s.finished,
        "pace": s.pace.map(|p| if p.is_finite() { serde_json::json!(p) } else { serde_json::json!("max") }),
        "ticks": s.ticks.len(),
        "dropped": s.dropped,
        "result": s.result.as_deref().and_then(|r| serde_json::from_str::<serde_json::Value>(r).ok()),
    });
    json_response(body.to_string())
}

#[derive(Debug, Deserialize)]
struct Range {
    from: Option<usize>,
    to: Option<usize>,
}

async fn ticks(State(hub): State<Arc<Hub>>, Query(r): Query<Range>) -> Response {
    let s = hub.lock();
    let to = r.to.unwrap_or(usize::MAX).min(s.ticks.len());
    let from = r.from.unwrap_or(0).min(to);
    let mut body = String::with_capacity(2 + s.ticks.range(from..to).map(|t| t.len() + 1).sum::<usize>());
    body.push('[');
    for (k, t) in s.ticks.range(from..to).enumerate() {
        if k > 0 {
            body.push(',');
        }
        body.push_str(t);
    }
    body.push(']');
    json_response(body)
}

async fn stream(State(hub): State<Arc<Hub>>) -> Sse<impl tokio_stream::Stream<Item = Result<Event, Infallible>>> {
    let rx = hub.ticks_tx.subscribe();
    // A viewer that falls behind skips ticks (it draws the newest anyway).
    let events = BroadcastStream::new(rx).filter_map(|m| m.ok().map(|t| Ok(Event::default().data(&*t))));
    Sse::new(events).keep_alive(KeepAlive::default())
}

#[derive(Debug, Deserialize)]
struct PaceQuery {
    value: String,
}

async fn pace(State(hub): State<Arc<Hub>>, Query(q): Query<PaceQuery>) -> Response {
    let Some(tx) = hub.pace_tx.as_ref() else {
        return (StatusCode::CONFLICT, "a replay has no world to pace").into_response();
    };
    let value = match chapar_view::control::parse_pace(&q.value) {
        Ok(v) => v,
        Err(why) => return (StatusCode::BAD_REQUEST, why).into_response(),
    };
    hub.lock().pace = Some(value);
    let _ = tx.send(value);
    StatusCode::NO_CONTENT.into_response()
}

fn runtime() -> Result<tokio::runtime::Runtime, Failure> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Failure::Runtime(anyhow!("tokio runtime: {e}")))
}

fn announce(addr: SocketAddr, what: &str) {
    use std::io::Write as _;
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "viewer: {what} at http://{addr}/").and_then(|()| err.flush());
}

/// `chapar run --view`: the run, live in the page; afterwards the page replays it until Ctrl-C.
pub fn run_viewed(
    launch: &crate::mp::Launch<'_>,
    port: u16,
    pace: f64,
    print: impl Fn(&chapar_core::metrics::RunResult) -> Result<(), Failure>,
) -> Result<(), Failure> {
    runtime()?.block_on(async {
        let (hub, pace_rx) = Hub::live(pace);
        let addr = serve(Arc::clone(&hub), port).await?;
        announce(addr, "live run");
        let live = crate::mp::Live { hub: Arc::clone(&hub), pace_rx, pace };
        let result = crate::mp::run_async(launch, Some(live)).await?;
        hub.finish(serde_json::to_string(&result).ok());
        print(&result)?;
        announce(addr, "the run is over; its replay stays (Ctrl-C to quit)");
        let _ = tokio::signal::ctrl_c().await;
        Ok(())
    })
}

#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// A recording (`chapar run ... --record run.mcap`).
    pub recording: std::path::PathBuf,
    /// The viewer's port on 127.0.0.1 (0: any free one).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
}

/// `chapar view run.mcap`: replay a recording in the page until Ctrl-C.
pub fn view(args: &ViewArgs) -> Result<(), Failure> {
    let rec = Recording::read(&args.recording).map_err(|e| Failure::Input(e.into()))?;
    if let Some(why) = &rec.truncated {
        eprintln!(
            "warning: {} ends early ({why}); showing the {} ticks before that",
            args.recording.display(),
            rec.ticks.len()
        );
    }
    let hub = Hub::replay(&rec)?;
    runtime()?.block_on(async {
        let addr = serve(hub, args.port).await?;
        announce(addr, &format!("replay of {} ({} ticks)", args.recording.display(), rec.ticks.len()));
        let _ = tokio::signal::ctrl_c().await;
        Ok(())
    })
}
