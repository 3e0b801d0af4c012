//! `chapar-host serve`: a machine that lends agents to runs (`docs/hosts.md`). It listens on a
//! zenoh endpoint (authenticated), and for each run it is asked to join: starts its share of the
//! agents as processes of its own, in an iceoryx2 run of its own (its own root and prefix: no
//! shared memory crosses hosts), then for every frame of the world publishes it locally as the
//! world wrote it, collects its agents' answers and sends them back, and reports its agents'
//! deaths. An agent the world has failed is killed before it sees another frame (so
//! `--kill worker:3@400` of a remote agent kills it for real, on its host). When the world's
//! bridge goes, the run is stopped: agents killed, the run's files removed. Runs of several
//! launchers (or an experiment's parallel jobs) are served side by side, a thread each.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use zenoh::Wait;
use zenoh::sample::SampleKind;

use chapar_bus::frame::{BYE_TICK, FrameView};
use chapar_bus::{Behaviour, RunEnv, WorldLink};
use chapar_core::scenario::{AgentRef, Color, Method, Role, Scenario};

use crate::net::{self, Links};
use chapar_bus::host_wire::{self as wire, HostAnswers, StartRun, Started};

/// How long the host waits for a frame before it looks whether the world is still there.
const FRAME_CHECK: Duration = Duration::from_millis(200);

#[derive(Debug, Clone)]
pub struct ServeArgs {
    pub name: String,
    pub listen: String,
    pub credentials: PathBuf,
    /// Serve one run, then exit.
    pub once: bool,
    pub lease: Duration,
}

/// The prefix of this host's local run ids: `h` and 8 hex digits of its name, so that two
/// hosts on one machine (the tests) never share a run's files, and a host can remove what an
/// earlier life of itself left behind.
fn local_prefix(name: &str) -> String {
    // FNV-1a of the name: stable across builds.
    let h = name.bytes().fold(0x811c_9dc5u32, |h, b| (h ^ u32::from(b)).wrapping_mul(0x0100_0193));
    format!("h{h:08x}")
}

fn local_run_id(name: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    format!("{}{:x}{:x}", local_prefix(name), std::process::id() & 0xffff, COUNTER.fetch_add(1, Ordering::Relaxed))
}

/// Remove every run's files an earlier `chapar-host serve` of this name left (killed mid-run).
fn wipe_earlier(name: &str) -> usize {
    let prefix = local_prefix(name);
    let mut ids: Vec<String> = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_prefix("chapar-")).map(str::to_string))
        .filter(|id| id.starts_with(&prefix))
        .collect();
    ids.dedup();
    ids.iter().map(|id| RunEnv::wipe(id)).sum()
}

pub fn serve(args: &ServeArgs) -> anyhow::Result<()> {
    if !chapar_bus::hosts::valid_name(&args.name) {
        return Err(anyhow!("--name `{}`: use 1-32 characters a-z, 0-9, -", args.name));
    }
    let wiped = wipe_earlier(&args.name);
    if wiped > 0 {
        tracing::warn!(files = wiped, "removed what an earlier life of this host left behind");
    }
    let links = Links { listen: vec![args.listen.clone()], connect: Vec::new() };
    let session = net::open(&links, Some(&args.credentials), args.lease)?;
    let _alive = session
        .liveliness()
        .declare_token(wire::host_token(&args.name))
        .wait()
        .map_err(|e| anyhow!("liveliness token: {e}"))?;
    let queries =
        session.declare_queryable(wire::start_key(&args.name)).wait().map_err(|e| anyhow!("queryable: {e}"))?;
    // The wire's floor for `chapar bench --hosts`: every message on the echo key comes back at
    // once, as many bytes as its first four ask for (a frame out, the answers back).
    let echoed =
        session.declare_publisher(wire::echoed_key(&args.name)).express(true).wait().map_err(|e| anyhow!("{e}"))?;
    let _echo = session
        .declare_subscriber(wire::echo_key(&args.name))
        .callback(move |s| {
            let bytes = s.payload().to_bytes();
            let want = bytes.get(..4).map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
            let _ = echoed.put(vec![0u8; want.min(wire::MAX_MESSAGE)]).wait();
        })
        .wait()
        .map_err(|e| anyhow!("{e}"))?;
    // Ready: the launcher (or a test) may connect now.
    println!("listening {} as {}", args.listen, args.name);
    // Each run on a thread of its own (an experiment's parallel jobs share the host).
    let mut runs: Vec<std::thread::JoinHandle<()>> = Vec::new();
    loop {
        runs.retain(|r| !r.is_finished());
        let query = match queries.recv_timeout(FRAME_CHECK) {
            Ok(Some(q)) => q,
            Ok(None) => {
                if chapar_bus::process::parent_gone() {
                    return Ok(());
                }
                continue;
            }
            Err(e) => return Err(anyhow!("queryable closed: {e}")),
        };
        let request = query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        let request = match wire::decode::<StartRun>(&request) {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!("a start request that is not one: {e}");
                let refused = Started::Refused { reason: format!("not a start request: {e}") };
                let _ = query.reply(query.key_expr().clone(), wire::encode(&refused)).wait();
                continue;
            }
        };
        let (args_here, session) = (args.clone(), session.clone());
        runs.push(std::thread::spawn(move || serve_run(&args_here, &session, &request, query)));
        if args.once {
            for r in runs {
                let _ = r.join();
            }
            return Ok(());
        }
    }
}

/// One run, from the start request to its end (a thread of its own).
fn serve_run(args: &ServeArgs, session: &zenoh::Session, request: &StartRun, query: zenoh::query::Query) {
    let run = request.run.clone();
    match HostRun::start(args, session, request) {
        Ok((host_run, never_joined)) => {
            let ready = Started::Ready { never_joined };
            if let Err(e) = query.reply(query.key_expr().clone(), wire::encode(&ready)).wait() {
                tracing::warn!(run, "cannot answer the start request: {e}");
                host_run.stop(Duration::ZERO);
                return;
            }
            drop(query);
            let mut host_run = host_run;
            println!("serving {run}: {} agents", host_run.index.len());
            let outcome = host_run.follow();
            // After the last frame the agents leave by themselves (give them a moment); a run
            // stopped otherwise has nobody to wait for.
            host_run.stop(if outcome.is_ok() { Duration::from_secs(2) } else { Duration::ZERO });
            match outcome {
                Ok(()) => tracing::info!(run, "run over"),
                Err(e) => tracing::warn!(run, "run stopped: {e}"),
            }
        }
        Err(e) => {
            tracing::warn!(run, "refused: {e:#}");
            let refused = Started::Refused { reason: format!("{e:#}") };
            let _ = query.reply(query.key_expr().clone(), wire::encode(&refused)).wait();
        }
    }
}

/// One run as a host serves it.
struct HostRun {
    env: RunEnv,
    run: String,
    link: WorldLink,
    /// The global index of each local agent.
    index: Vec<usize>,
    children: Vec<Child>,
    frames: Frames,
    answers: zenoh::pubsub::Publisher<'static>,
    _serving: zenoh::liveliness::LivelinessToken,
    _world_watch: zenoh::pubsub::Subscriber<()>,
    world_gone: Arc<AtomicBool>,
    startup_timeout: Duration,
}

/// The run's frames, as they come.
type Frames = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

fn sibling(name: &str) -> anyhow::Result<PathBuf> {
    chapar_bus::process::sibling(name).map_err(|e| anyhow!(e))
}

impl HostRun {
    /// Start the run's agents on this host and wait until they have joined; the indices of
    /// those that died before joining are returned with it. On any error nothing of the run is
    /// left: its agents killed, its files removed.
    fn start(args: &ServeArgs, session: &zenoh::Session, req: &StartRun) -> anyhow::Result<(HostRun, Vec<u32>)> {
        if req.protocol != chapar_bus::frame::PROTOCOL_VERSION {
            return Err(anyhow!(
                "the launcher speaks chapar protocol {}, this host {}: run the same chapar on every machine",
                req.protocol,
                chapar_bus::frame::PROTOCOL_VERSION
            ));
        }
        // The launcher's run id names this run here; its files on this host are under `local`'s.
        RunEnv::check_id(&req.run).map_err(|e| anyhow!("run id: {e}"))?;
        let method: Method = req.method.parse().map_err(|e| anyhow!("method: {e}"))?;
        let mut agents = Vec::with_capacity(req.agents.len());
        for p in &req.agents {
            let a: AgentRef = p.agent.parse().map_err(|e| anyhow!("agent `{}`: {e}", p.agent))?;
            let b: Behaviour = p.behaviour.parse().map_err(|e| anyhow!("{a}'s behaviour: {e}"))?;
            if p.index >= req.agents_total {
                return Err(anyhow!("{a}: index {} is not below the {} agents of the run", p.index, req.agents_total));
            }
            let color = match p.color.as_deref() {
                None => None,
                Some("green") => Some(Color::Green),
                Some("black") => Some(Color::Black),
                Some(other) => return Err(anyhow!("{a}: colour `{other}`")),
            };
            agents.push((a, p.index as usize, color, b));
        }
        // The world's token first: a world that goes while the agents start is seen going.
        let world_gone = Arc::new(AtomicBool::new(false));
        let gone = Arc::clone(&world_gone);
        let z = |e: zenoh::Error| anyhow!("zenoh: {e}");
        let world_watch = session
            .liveliness()
            .declare_subscriber(wire::world_token(&req.run))
            .history(true)
            .callback(move |s| {
                if s.kind() == SampleKind::Delete {
                    gone.store(true, Ordering::SeqCst);
                }
            })
            .wait()
            .map_err(z)?;
        let local = local_run_id(&args.name);
        RunEnv::wipe(&local); // what an earlier process of this pid left (ids repeat with pids)
        let mut children = Vec::with_capacity(agents.len());
        let started = Self::start_agents(args, session, req, method, &agents, &local, &mut children, &world_gone);
        match started {
            Ok((link, frames, answers, serving, never)) => {
                let index: Vec<usize> = agents.iter().map(|x| x.1).collect();
                let never_joined = never.iter().map(|&k| index[k] as u32).collect();
                let env = RunEnv::new(&local).map_err(|e| anyhow!("{e}"))?;
                let host_run = HostRun {
                    env,
                    run: req.run.clone(),
                    link,
                    index,
                    children,
                    frames,
                    answers,
                    _serving: serving,
                    _world_watch: world_watch,
                    world_gone,
                    startup_timeout: Duration::from_millis(req.startup_timeout_ms),
                };
                Ok((host_run, never_joined))
            }
            Err(e) => {
                kill_all(&mut children);
                RunEnv::wipe(&local);
                Err(e)
            }
        }
    }

    /// The part of [`Self::start`] whose failure leaves processes and files to remove.
    #[allow(clippy::too_many_arguments, clippy::type_complexity)]
    fn start_agents(
        args: &ServeArgs,
        session: &zenoh::Session,
        req: &StartRun,
        method: Method,
        agents: &[(AgentRef, usize, Option<Color>, Behaviour)],
        local: &str,
        children: &mut Vec<Child>,
        world_gone: &AtomicBool,
    ) -> anyhow::Result<(
        WorldLink,
        Frames,
        zenoh::pubsub::Publisher<'static>,
        zenoh::liveliness::LivelinessToken,
        Vec<usize>,
    )> {
        let env = RunEnv::new(local).map_err(|e| anyhow!("{e}"))?;
        let scenario_path = RunEnv::root_of(local).join("scenario.toml");
        std::fs::write(&scenario_path, &req.scenario_toml).with_context(|| format!("{}", scenario_path.display()))?;
        let sc = Scenario::load(&scenario_path).map_err(|e| anyhow!("the scenario: {e}"))?;
        let list = sc.agent_list(method);
        for (a, index, ..) in agents {
            if list.get(*index) != Some(a) {
                return Err(anyhow!("the scenario has no {a} at index {index} for method {}", method.name()));
            }
        }
        let refs: Vec<AgentRef> = agents.iter().map(|x| x.0).collect();
        let mut link = WorldLink::create_part(env, &refs, req.agents_total as usize).map_err(|e| anyhow!("{e}"))?;
        // The world judges who is silent; the host only stops waiting for one when the world has.
        link.set_reply_deadline(Duration::from_millis(req.reply_deadline_ms));
        spawn_agents(local, req, &scenario_path, agents, children, &mut link)?;
        let timeout = Duration::from_millis(req.startup_timeout_ms.max(100));
        let never = link.wait_for_agents(timeout, &Vec::new).map_err(|e| anyhow!("{e}"))?;
        let z = |e: zenoh::Error| anyhow!("zenoh: {e}");
        let frames = session.declare_subscriber(wire::frame_key(&req.run)).wait().map_err(z)?;
        let answers = session
            .declare_publisher(wire::answers_key(&req.run, &args.name))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(z)?;
        let serving =
            session.liveliness().declare_token(wire::serving_token(&req.run, &args.name)).wait().map_err(z)?;
        // The world may have gone while the agents started (its token gone, or never seen).
        let there = net::wait_for_token(session, &wire::world_token(&req.run), Duration::from_secs(2));
        if !there || world_gone.load(Ordering::SeqCst) {
            return Err(anyhow!("the world of run {} is gone", req.run));
        }
        Ok((link, frames, answers, serving, never))
    }

    /// Follow the world's frames until the last one has been answered (or the world is gone).
    fn follow(&mut self) -> anyhow::Result<()> {
        let n = self.index.len();
        let mut was_alive = vec![true; n];
        let mut alive = vec![false; n];
        let mut got = vec![false; n];
        let batch = std::cell::RefCell::new(Vec::<(u32, Vec<u8>)>::new());
        let mut last_frame = Instant::now();
        let mut first = true;
        loop {
            if self.world_gone.load(Ordering::SeqCst) {
                return Err(anyhow!("the world is gone"));
            }
            let sample = match self.frames.recv_timeout(FRAME_CHECK) {
                Ok(Some(s)) => s,
                Ok(None) => {
                    // A world whose link is cut is noticed by its token's lease (`world_gone`);
                    // one that never sends its first frame, by the start-up timeout.
                    if first && last_frame.elapsed() > self.startup_timeout {
                        return Err(anyhow!("no first frame within {:?}", self.startup_timeout));
                    }
                    if chapar_bus::process::parent_gone() {
                        return Err(anyhow!("our parent is gone"));
                    }
                    continue;
                }
                Err(e) => return Err(anyhow!("frames: {e}")),
            };
            (first, last_frame) = (false, Instant::now());
            let bytes = sample.payload().to_bytes();
            // A frame that is not one cannot be answered: stop, so that the world sees this
            // host go (its token) instead of waiting for its agents every tick.
            let view = FrameView::parse(&bytes).map_err(|e| anyhow!("a frame that is not one: {e}"))?;
            for (k, &g) in self.index.iter().enumerate() {
                alive[k] = view.alive(g).unwrap_or(false);
                // The world failed it (a planned kill, a hang): it dies before this frame.
                if was_alive[k] && !alive[k] {
                    match self.link.kill(k) {
                        Ok(_) => {}
                        Err(e) => tracing::warn!("killing a failed agent: {e}"),
                    }
                }
                was_alive[k] = alive[k];
            }
            let live = alive.iter().filter(|&&a| a).count();
            self.link.publish_bytes(&bytes, live).map_err(|e| anyhow!("{e}"))?;
            let tick = if view.over { BYE_TICK } else { view.tick };
            let header = |last: bool| HostAnswers {
                tick: view.tick,
                over: view.over,
                actions: Vec::new(),
                dead: Vec::new(),
                last,
            };
            let index = &self.index;
            let answers_pub = &self.answers;
            let mut sent = Ok(());
            let answers = self
                .link
                .collect_bytes(
                    tick,
                    &alive,
                    &mut got,
                    None,
                    |k, payload| batch.borrow_mut().push((index[k] as u32, payload.to_vec())),
                    || {
                        // What came in so far travels on now (a silent agent holds back nobody).
                        let msg = HostAnswers { actions: std::mem::take(&mut *batch.borrow_mut()), ..header(false) };
                        if sent.is_ok() {
                            sent = answers_pub.put(wire::encode(&msg)).wait().map_err(|e| anyhow!("answers: {e}"));
                        }
                    },
                )
                .map_err(|e| anyhow!("{e}"))?;
            sent?;
            let mut msg = HostAnswers { actions: std::mem::take(&mut *batch.borrow_mut()), ..header(true) };
            for &k in &answers.dead {
                msg.dead.push(self.index[k] as u32);
                was_alive[k] = false;
            }
            self.answers.put(wire::encode(&msg)).wait().map_err(|e| anyhow!("answers: {e}"))?;
            if view.over {
                return Ok(());
            }
        }
    }

    /// End the run on this host: its agents gone (after at most `grace` to leave by
    /// themselves), its files removed.
    fn stop(mut self, grace: Duration) {
        let start = Instant::now();
        while start.elapsed() < grace && self.children.iter_mut().any(|c| matches!(c.try_wait(), Ok(None))) {
            std::thread::sleep(Duration::from_millis(10));
        }
        kill_all(&mut self.children);
        let run_id = self.env.run_id().to_string();
        drop(self.link);
        RunEnv::wipe(&run_id);
        tracing::debug!(run = self.run, "stopped");
    }
}

fn spawn_agents(
    local: &str,
    req: &StartRun,
    scenario_path: &Path,
    agents: &[(AgentRef, usize, Option<Color>, Behaviour)],
    children: &mut Vec<Child>,
    link: &mut WorldLink,
) -> anyhow::Result<()> {
    let robot = sibling("robot-agent")?;
    let station = sibling("chapar-station")?;
    let me_pid = std::process::id().to_string();
    let seed = req.seed.to_string();
    for &(a, index, color, behaviour) in agents {
        let mut c = match a.role {
            Role::Worker | Role::Courier => {
                let mut c = Command::new(&robot);
                c.args(["--role", a.role.name()]);
                c
            }
            Role::Station => Command::new(&station),
        };
        c.args(["--id", &a.id.to_string(), "--method", &req.method, "--seed", &seed, "--run", local])
            .arg("--scenario")
            .arg(scenario_path)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .env("CHAPAR_PARENT_PID", &me_pid)
            .env("CHAPAR_WORLD_PID", &me_pid);
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        if behaviour != Behaviour::Controller {
            c.args(["--behaviour", &behaviour.to_string()]);
        }
        let me = chapar_bus::agent::Me { agent: a, index, agents: req.agents_total as usize, run: local.into(), color };
        c.envs(me.to_env());
        let child = c.spawn().with_context(|| format!("cannot start {a}"))?;
        link.set_pid(&chapar_bus::link::node_name(a), child.id() as i32);
        children.push(child);
    }
    Ok(())
}

fn kill_all(children: &mut [Child]) {
    for c in children.iter_mut() {
        if matches!(c.try_wait(), Ok(None)) {
            let _ = c.kill();
        }
    }
    for c in children.iter_mut() {
        let _ = c.wait();
    }
}
