//! `mmrl serve`: the task played live in the browser. One simulation per server, on its own
//! thread with a fixed time step (one control step every `motion.step_seconds`, its frames
//! released at the database's frame rate); every page that is open watches it through
//! server-sent events, and any page, or the JSON API, steers it.
//!
//! - `GET /`: the page. `GET /api/stream`: the frames, as SSE (at most [`MAX_STREAMS`]).
//! - `GET /api/state`; `POST /api/goal` `{"x": .., "z": ..}`; the path task: `POST /api/path`
//!   `{"points": [[x, z], ...], "speed": v}` and `GET /api/path`; `POST /api/controller`
//!   `{"controller": "policy" | "scripted"}`; `POST /api/reset`; `POST /api/pause`
//!   `{"paused": true}`.
//!
//! A slow page never slows the simulation: frames go out through a broadcast channel, and a
//! page that falls more than [`STREAM_BUFFER`] frames behind skips ahead.

use crate::cli::commands::{load_database, load_experiment};
use crate::cli::train::task_name;
use crate::cli::{CliError, CliResult, ConfigArgs};
use axum::extract::rejection::JsonRejection;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::StatusCode;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use clap::Args;
use mmrl::config::Experiment;
use mmrl::output::body::{body_of, RestSkeleton};
use mmrl::rl::LoadedPolicy;
use mmrl::tasks::live::{Controller, LiveFrame, LivePathPoints, LiveSim, LiveState, PolicyFn};
use mmrl::tasks::play::ProposalChooser;
use mmrl::tasks::task_env::TaskEnv;
use mmrl::tasks::TaskKind;
use serde::Deserialize;
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, oneshot};
use tokio_stream::wrappers::BroadcastStream;
use tokio_stream::StreamExt;

/// Pages that may watch at once.
pub const MAX_STREAMS: usize = 16;
/// Frames a page may fall behind before it skips ahead.
pub const STREAM_BUFFER: usize = 64;
/// Largest request body (bytes)...
pub const MAX_BODY: usize = 4096;
/// ...but for a path, which may hold up to
/// [`mmrl::tasks::path::shapes::MAX_GIVEN_POINTS`] points.
pub const MAX_PATH_BODY: usize = 512 * 1024;
/// The policy `mmrl serve` drives with when given no `--checkpoint` and no `--scripted`.
const DEFAULT_CHECKPOINT: &str = "checkpoints/pretrained/goal";

#[derive(Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Drive with the policy of this run folder [default: checkpoints/pretrained/goal].
    #[arg(long, value_name = "DIR", conflicts_with = "scripted")]
    pub checkpoint: Option<PathBuf>,
    /// Drive with the scripted controller only (the config's task).
    #[arg(long)]
    pub scripted: bool,
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on; only this machine by default.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Draws the start and the boxes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// A request and where its answer goes.
type Asked = (Request, oneshot::Sender<Result<(), String>>);

/// What a page or script asks of the simulation thread.
enum Request {
    Goal(f32, f32),
    Path(Vec<[f64; 2]>, f64),
    Controller(Controller),
    Reset,
    Pause(bool),
}

struct Shared {
    requests: mpsc::Sender<Asked>,
    state: Mutex<LiveState>,
    /// The path task's path, as `GET /api/path` gives it (`null` for other tasks).
    path: Mutex<Option<LivePathPoints>>,
    frames: broadcast::Sender<Arc<str>>,
    /// The first event of every stream: the skeleton, the task and the boxes' shapes.
    header: Arc<str>,
    streams: AtomicUsize,
    /// Set by Ctrl-C: every stream ends at its next frame, so the server can stop.
    stopping: AtomicBool,
    page: String,
}

pub fn serve(args: &ServeArgs) -> CliResult {
    let (exp, policy) = experiment_and_policy(args)?;
    if exp.task.kind == TaskKind::PointMass {
        return Err(CliError::input(
            "task.kind = \"point_mass\" has no character to show; use \"goal\", \"obstacles\" or \"path\"",
        ));
    }
    let (db, search) = load_database(&exp)?;
    let env = TaskEnv::new(db, search, &exp.motion, &exp.task);
    let sim = LiveSim::new(env, policy, exp.scripted, args.seed);
    let header: Arc<str> = header_json(&sim).into();
    let (requests, inbox) = mpsc::channel();
    let (frames, _) = broadcast::channel(STREAM_BUFFER);
    let shared = Arc::new(Shared {
        requests,
        state: Mutex::new(sim.state()),
        path: Mutex::new(sim.path_points()),
        frames: frames.clone(),
        header,
        streams: AtomicUsize::new(0),
        stopping: AtomicBool::new(false),
        page: mmrl::output::html::live_page(),
    });
    let running = Arc::new(AtomicBool::new(true));
    let simulation = {
        let (shared, running) = (shared.clone(), running.clone());
        std::thread::spawn(move || simulate(sim, inbox, &shared, &running))
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| CliError::runtime(format!("cannot start the server: {e}")))?;
    let address = format!("{}:{}", args.host, args.port);
    let served = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(&address)
            .await
            .map_err(|e| CliError::input(format!("--host/--port {address}: cannot listen: {e}")))?;
        let local = listener
            .local_addr()
            .map_err(|e| CliError::runtime(e.to_string()))?;
        eprintln!(
            "serving the {} task: open http://{local}/ (Ctrl-C stops)",
            task_name(exp.task.kind)
        );
        let on_ctrl_c = shared.clone();
        axum::serve(listener, router(shared))
            .with_graceful_shutdown(async move {
                let _ = tokio::signal::ctrl_c().await;
                on_ctrl_c.stopping.store(true, Ordering::Relaxed);
            })
            .await
            .map_err(|e| CliError::runtime(format!("server: {e}")))
    });
    running.store(false, Ordering::Relaxed);
    let _ = simulation.join();
    runtime.shutdown_timeout(Duration::from_millis(200));
    served
}

/// The experiment to serve and the policy to drive it with: a checkpoint's own config (with
/// `--set` on top), or `--config` for `--scripted`.
fn experiment_and_policy(args: &ServeArgs) -> Result<(Experiment, Option<PolicyFn>), CliError> {
    if args.scripted {
        return Ok((load_experiment(&args.config)?, None));
    }
    let dir = args
        .checkpoint
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_CHECKPOINT));
    let (exp, act) = checkpoint_policy(&dir, &args.config.overrides)?;
    Ok((exp, Some(act)))
}

/// The checkpoint in `dir` as a live policy, with the experiment it was trained in (its
/// config, `overrides` on top): what `mmrl serve` and `mmrl bench live` drive. Its proposals
/// are chosen as the config's `[play]` says.
pub(crate) fn checkpoint_policy(
    dir: &std::path::Path,
    overrides: &[String],
) -> Result<(Experiment, PolicyFn), CliError> {
    let policy = mmrl::rl::load_policy(dir)?;
    let origin = format!("{} (its config.toml)", dir.display());
    let exp = Experiment::from_toml_str(&policy.config_toml, &origin, overrides)?;
    let act = played_policy(policy, &exp);
    Ok((exp, act))
}

/// `policy` as the game plays it in experiment `exp`: its proposals chosen as `[play]` says.
pub(crate) fn played_policy(mut policy: LoadedPolicy, exp: &Experiment) -> PolicyFn {
    let (k, a) = (policy.components(), policy.action_size());
    let mut chooser = ProposalChooser::new(&exp.play, &exp.scripted, k);
    if !chooser.looks_ahead() {
        return Box::new(move |_, obs, action| policy.act(obs, action));
    }
    let (mut means, mut log_weights) = (vec![0f32; k * a], vec![0f32; k]);
    Box::new(move |env, obs, action| {
        policy.act_components(obs, &mut means, &mut log_weights);
        chooser.play(env, &means, &log_weights, action);
    })
}

/// The simulation thread: requests between steps, one step whenever the frames of the last
/// have been released, each frame at its time.
fn simulate(mut sim: LiveSim, inbox: mpsc::Receiver<Asked>, shared: &Shared, running: &AtomicBool) {
    let frame_time = Duration::from_secs_f64(1.0 / sim.fps() as f64);
    let mut frames: Vec<LiveFrame> = Vec::new();
    let mut paused = false;
    let mut next = Instant::now();
    while running.load(Ordering::Relaxed) {
        for (request, reply) in inbox.try_iter() {
            let result = match request {
                Request::Goal(x, z) => sim.set_goal(x, z),
                Request::Path(points, speed) => sim.set_path(&points, speed),
                Request::Controller(c) => sim.set_controller(c),
                Request::Reset => {
                    sim.reset();
                    Ok(())
                }
                Request::Pause(p) => {
                    paused = p;
                    Ok(())
                }
            };
            *shared.state.lock().expect("state lock") = sim.state();
            *shared.path.lock().expect("path lock") = sim.path_points();
            let _ = reply.send(result);
        }
        if paused {
            std::thread::sleep(frame_time);
            next = Instant::now();
            continue;
        }
        frames.clear();
        sim.step(&mut frames);
        let state = sim.state();
        let boxes = box_centers(&sim);
        let overlay = sim.overlay();
        for (i, frame) in frames.iter().enumerate() {
            next += frame_time;
            if let Some(wait) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            } else if next + frame_time * 10 < Instant::now() {
                next = Instant::now(); // far behind (a stall): catch up, do not rush
            }
            let last = i + 1 == frames.len();
            let event = json!({
                "frame": frame,
                "state": if last { Some(&state) } else { None },
                "boxes": if last { boxes.as_ref() } else { None },
                "overlay": if i == 0 { Some(overlay) } else { None },
            });
            // No receivers is fine: nobody watches.
            let _ = shared.frames.send(event.to_string().into());
        }
        *shared.state.lock().expect("state lock") = state;
    }
}

/// The boxes' centres now (obstacle task).
fn box_centers(sim: &LiveSim) -> Option<Vec<[f32; 2]>> {
    let e = sim.env().obstacles()?;
    Some(e.boxes.iter().map(|b| b.center.to_array()).collect())
}

/// What a page needs once: skeleton and the body drawn on it, frame rate, task, goal radius, the boxes' shapes.
fn header_json(sim: &LiveSim) -> String {
    let g = sim.env().goal_env();
    let sk = &g.matcher.db.skeleton;
    let obstacles = sim.env().obstacles().map(|e| {
        json!({
            "half_extents": e.boxes.iter().map(|b| b.half_extents.to_array()).collect::<Vec<_>>(),
            "axes": e.boxes.iter().map(|b| b.axis.to_array()).collect::<Vec<_>>(),
            "area_center": e.origin.to_array(),
            "area_size": e.inner.config.area_size,
            "character_radius_m": e.inner.config.character_radius_m,
        })
    });
    json!({
        "task": sim.env().kind(),
        "fps": g.matcher.db.fps,
        "joints": sk.names,
        "parents": sk.parents,
        "hips": sk.roles.hips,
        "body": body_of(&RestSkeleton {
            names: &sk.names,
            parents: &sk.parents,
            offsets: &sk.offsets,
            hips: sk.roles.hips,
        }),
        "success_radius_m": g.config.success_radius_m,
        "has_policy": sim.has_policy(),
        "obstacles": obstacles,
    })
    .to_string()
}

fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/api/state", get(state))
        .route("/api/stream", get(stream))
        .route("/api/goal", post(goal))
        .route(
            "/api/path",
            post(path)
                .get(path_points)
                .layer(DefaultBodyLimit::max(MAX_PATH_BODY)),
        )
        .route("/api/controller", post(controller))
        .route("/api/reset", post(reset))
        .route("/api/pause", post(pause))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such route") })
        .layer(DefaultBodyLimit::max(MAX_BODY))
        .with_state(shared)
}

fn error(status: StatusCode, message: impl Into<String>) -> Response {
    (status, Json(json!({ "error": message.into() }))).into_response()
}

/// A JSON body, or a 400 (413 past the size limit) that says what is wrong with it.
fn body<T>(parsed: Result<Json<T>, JsonRejection>) -> Result<T, Response> {
    parsed.map(|Json(v)| v).map_err(|e| {
        let status = match e.status() {
            StatusCode::PAYLOAD_TOO_LARGE => StatusCode::PAYLOAD_TOO_LARGE,
            _ => StatusCode::BAD_REQUEST,
        };
        error(status, e.body_text())
    })
}

/// Hands `request` to the simulation and waits for its answer: the state after it, or why
/// not.
async fn ask(shared: &Shared, request: Request) -> Response {
    let (reply, answer) = oneshot::channel();
    if shared.requests.send((request, reply)).is_err() {
        return error(
            StatusCode::SERVICE_UNAVAILABLE,
            "the simulation has stopped",
        );
    }
    match tokio::time::timeout(Duration::from_secs(5), answer).await {
        Ok(Ok(Ok(()))) => Json(shared.state.lock().expect("state lock").clone()).into_response(),
        Ok(Ok(Err(reason))) => error(StatusCode::BAD_REQUEST, reason),
        _ => error(
            StatusCode::SERVICE_UNAVAILABLE,
            "the simulation did not answer",
        ),
    }
}

/// [`ask`] with the request a JSON body describes (or the body's error).
async fn ask_with<T>(
    shared: &Shared,
    parsed: Result<Json<T>, JsonRejection>,
    request: impl FnOnce(T) -> Request,
) -> Response {
    match body(parsed) {
        Ok(b) => ask(shared, request(b)).await,
        Err(e) => e,
    }
}

async fn page(State(shared): State<Arc<Shared>>) -> Html<String> {
    Html(shared.page.clone())
}

async fn state(State(shared): State<Arc<Shared>>) -> Json<LiveState> {
    Json(shared.state.lock().expect("state lock").clone())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalBody {
    x: f32,
    z: f32,
}

async fn goal(
    State(shared): State<Arc<Shared>>,
    b: Result<Json<GoalBody>, JsonRejection>,
) -> Response {
    ask_with(&shared, b, |g| Request::Goal(g.x, g.z)).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PathBody {
    points: Vec<[f64; 2]>,
    speed: f64,
}

async fn path(
    State(shared): State<Arc<Shared>>,
    b: Result<Json<PathBody>, JsonRejection>,
) -> Response {
    ask_with(&shared, b, |p| Request::Path(p.points, p.speed)).await
}

async fn path_points(State(shared): State<Arc<Shared>>) -> Json<Option<LivePathPoints>> {
    Json(shared.path.lock().expect("path lock").clone())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerBody {
    controller: Controller,
}

async fn controller(
    State(shared): State<Arc<Shared>>,
    b: Result<Json<ControllerBody>, JsonRejection>,
) -> Response {
    ask_with(&shared, b, |c| Request::Controller(c.controller)).await
}

async fn reset(State(shared): State<Arc<Shared>>) -> Response {
    ask(&shared, Request::Reset).await
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PauseBody {
    paused: bool,
}

async fn pause(
    State(shared): State<Arc<Shared>>,
    b: Result<Json<PauseBody>, JsonRejection>,
) -> Response {
    ask_with(&shared, b, |p| Request::Pause(p.paused)).await
}

/// Releases a stream's place when the page goes away.
struct StreamSlot(Arc<Shared>);

impl Drop for StreamSlot {
    fn drop(&mut self) {
        self.0.streams.fetch_sub(1, Ordering::Relaxed);
    }
}

async fn stream(State(shared): State<Arc<Shared>>) -> Response {
    let open = shared.streams.fetch_add(1, Ordering::Relaxed);
    let slot = StreamSlot(shared.clone());
    if open >= MAX_STREAMS {
        return error(
            StatusCode::SERVICE_UNAVAILABLE,
            format!("{MAX_STREAMS} pages are watching already; close one and reload"),
        );
    }
    let header = Event::default().event("header").data(&*shared.header);
    let stopping = shared.clone();
    let frames = BroadcastStream::new(shared.frames.subscribe())
        .take_while(move |_| !stopping.stopping.load(Ordering::Relaxed))
        .filter_map(move |frame| {
            let _slot = &slot;
            // A page that fell behind skips the frames it missed.
            frame
                .ok()
                .map(|f| Ok::<_, std::convert::Infallible>(Event::default().data(&*f)))
        });
    let events = tokio_stream::once(Ok(header)).chain(frames);
    Sse::new(events)
        .keep_alive(KeepAlive::default())
        .into_response()
}
