//! The iceoryx2 wiring of one run: the world's side ([`WorldLink`]) and an agent's side
//! ([`AgentLink`]).
//!
//! Services, all under the run's prefix (`config.global.prefix`) and root path, and named
//! `chapar/<run>/...`:
//! - `frame`: publish-subscribe of `[u8]`, the world's one publisher, every agent subscribes.
//!   One sample per tick holds every agent's sensors and inbox and every message once
//!   ([`crate::frame`]); agents read their part in place.
//! - `tick`: event, the world notifies every agent after publishing a frame.
//! - `action/<role>:<id>`: publish-subscribe of `[u8]`, one per agent, the agent publishes, the
//!   world subscribes. The service an action arrives on is the sender's identity.
//! - `ack`: event, agents notify the world after publishing their action.
//!
//! Our own agents are woken, and wake the world, through the run's wake page instead of the
//! two events ([`crate::wake`]: one futex word the world bumps, one the agents count their
//! answers into). An agent whose hello does not say so (an external controller that only
//! knows the events) is served by the events; then every agent notifies `ack` too.
//!
//! Delivery is lossless in lockstep: `enable_safe_overflow(false)`, and a frame is only
//! published once every live agent has answered the last one, so no live agent's buffer is
//! ever full. The publishers use `BackpressureStrategy::DiscardData` so that a dead or stuck
//! subscriber whose buffer has filled can never block the world; the world also cleans up
//! dead nodes as soon as it detects them. Start-up: the world creates every service of the run
//! before any agent starts (an agent killed while creating a service would leave it half made,
//! and nobody could open it again); each agent, once its ports exist and its frame subscriber
//! sees the world's publisher, sends a "hello" action and repeats it, with a growing gap, until
//! the first frame arrives; the world publishes frame 0 only when every agent has said hello or
//! died (a sample sent before a subscriber connects is lost).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use chapar_core::scenario::AgentRef;
use chapar_core::world::Action;

use crate::frame::{
    self, BYE_TICK, FrameLayout, FrameParts, FrameView, HELLO_BRIDGED, HELLO_GONE, HELLO_WAKE_PAGE, Hello,
};
use crate::wake::{Wake, WakeError};

pub(crate) type Svc = ipc::Service;

/// How long the world waits without news before it checks which agents are still alive.
pub const LIVENESS_CHECK: Duration = Duration::from_millis(20);
/// How often the world looks for agents that died while it waits for every agent to join.
pub const STARTUP_CHECK: Duration = Duration::from_millis(200);
/// An agent that is alive but does not answer a tick for this long is declared failed.
pub const REPLY_DEADLINE: Duration = Duration::from_secs(10);
/// How long an agent waits for a frame before it checks that the world is still there.
pub const WORLD_CHECK: Duration = Duration::from_millis(200);
pub(crate) const WORLD_NODE: &str = "world";
const BUFFER: usize = 4;

#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("iceoryx2: {0}")]
    Ipc(String),
    #[error("bad run id `{0}`: use 1-24 characters a-z, 0-9")]
    RunId(String),
    #[error("agents never connected within {timeout:?}: {missing}")]
    Startup { timeout: Duration, missing: String },
    #[error("the world-server is gone")]
    WorldGone,
    #[error("malformed frame: {0}")]
    Frame(#[from] frame::WireError),
    #[error("{agent} speaks chapar protocol {got}; this world speaks {want} (docs/protocol.md)")]
    Protocol { agent: String, got: String, want: u16 },
    #[error("wake page: {0}")]
    Wake(#[from] WakeError),
}

pub(crate) fn ipc<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> BusError {
    move |e| BusError::Ipc(format!("{what}: {e:?}"))
}

/// Where one run's iceoryx2 resources live, and how to remove them all.
#[derive(Debug, Clone)]
pub struct RunEnv {
    run_id: String,
    config: Config,
}

impl RunEnv {
    /// Is `run_id` a run id (1 to 24 lowercase letters and digits)? Touches nothing on disk.
    pub fn check_id(run_id: &str) -> Result<(), BusError> {
        let ok = !run_id.is_empty()
            && run_id.len() <= 24
            && run_id.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit());
        if ok { Ok(()) } else { Err(BusError::RunId(run_id.into())) }
    }

    /// The run's environment, its root directory created if it is not there.
    pub fn new(run_id: &str) -> Result<Self, BusError> {
        Self::check_id(run_id)?;
        // iceoryx2's own log: warnings and errors only, unless IOX2_LOG_LEVEL says otherwise.
        set_log_level_from_env_or(LogLevel::Warn);
        let root = Self::root_of(run_id);
        std::fs::create_dir_all(&root).map_err(|e| BusError::Ipc(format!("create {}: {e}", root.display())))?;
        let mut config = Config::default();
        config.global.prefix = FileName::new(Self::prefix_of(run_id).as_bytes()).map_err(ipc("prefix"))?;
        let root_str = format!("{}/", root.display());
        config.global.set_root_path(&Path::new(root_str.as_bytes()).map_err(ipc("root path"))?);
        // iceoryx2 sweeps dead nodes whenever a node is created or a service opened. During a
        // run's start-up that sweep can catch a node that is still being created (its record
        // is not yet complete) and take it for dead. Our world cleans up dead nodes itself, as
        // soon as it detects them, so the automatic sweeps are off.
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        Ok(RunEnv { run_id: run_id.into(), config })
    }

    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The run's root directory (service and node records, event sockets).
    pub fn root_of(run_id: &str) -> PathBuf {
        // On tmpfs: iceoryx2 keeps a file per node and port here, and creating hundreds of
        // them on a disk file system was a large part of a 500-agent start-up.
        PathBuf::from(format!("/dev/shm/chapar-{run_id}"))
    }

    /// The run's wake page ([`crate::wake`]), in its root (removed with it).
    pub fn wake_path(&self) -> PathBuf {
        Self::wake_path_of(&self.run_id)
    }

    /// [`Self::wake_path`] of run `run_id`. Touches nothing on disk.
    pub fn wake_path_of(run_id: &str) -> PathBuf {
        Self::root_of(run_id).join("wake")
    }

    /// The prefix of every shared-memory file of the run in `/dev/shm`.
    pub fn prefix_of(run_id: &str) -> String {
        format!("chp{run_id}_")
    }

    /// Everything the run left on disk: files under `/dev/shm` with its prefix, and its root.
    pub fn leftovers(run_id: &str) -> Vec<PathBuf> {
        let prefix = Self::prefix_of(run_id);
        let mut out: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .map(|e| e.path())
            .collect();
        let root = Self::root_of(run_id);
        if root.exists() {
            out.push(root);
        }
        out
    }

    /// Bytes of memory the run's shared-memory files hold now: their allocated blocks, not
    /// their sizes (a fixed-size frame segment is a sparse file, see `frame_publisher`).
    pub fn shared_memory_bytes(run_id: &str) -> u64 {
        fn held(path: &std::path::Path) -> u64 {
            use std::os::unix::fs::MetadataExt;
            let Ok(meta) = std::fs::symlink_metadata(path) else { return 0 };
            if meta.is_dir() {
                let entries = std::fs::read_dir(path).into_iter().flatten().flatten();
                entries.map(|e| held(&e.path())).sum()
            } else {
                meta.blocks() * 512
            }
        }
        Self::leftovers(run_id).iter().map(|p| held(p)).sum()
    }

    /// Remove everything the run left behind. Call only when none of its processes runs.
    pub fn wipe(run_id: &str) -> usize {
        let left = Self::leftovers(run_id);
        for p in &left {
            let _ = if p.is_dir() { std::fs::remove_dir_all(p) } else { std::fs::remove_file(p) };
        }
        left.len()
    }

    /// Make this run's config iceoryx2's process-wide one too. iceoryx2 falls back to its global
    /// config when it cleans up a node that died while being created (its record is
    /// incomplete); without this it would look for that node's files under the default prefix
    /// and root, and warn that no config file was loaded. Only the world-server cleans up.
    pub fn install_as_global(&self) -> Result<(), BusError> {
        let path = Self::root_of(&self.run_id).join("iceoryx2.toml");
        let text = toml::to_string(&self.config).map_err(|e| BusError::Ipc(format!("config as TOML: {e}")))?;
        std::fs::write(&path, text).map_err(|e| BusError::Ipc(format!("write {}: {e}", path.display())))?;
        let file = FilePath::new(path.to_string_lossy().as_bytes()).map_err(ipc("config path"))?;
        Config::setup_global_config_from_file(&file).map_err(ipc("global config"))?;
        Ok(())
    }

    /// How many nodes of the run `run_id` are alive (any process still attached to it).
    /// Creates nothing: a run whose root is gone has none.
    pub fn alive_nodes(run_id: &str) -> usize {
        if Self::check_id(run_id).is_err() || !Self::root_of(run_id).is_dir() {
            return 0;
        }
        match RunEnv::new(run_id) {
            Ok(env) => env.node_states().0.len(),
            Err(_) => 0,
        }
    }

    fn service(&self, tail: &str) -> Result<ServiceName, BusError> {
        ServiceName::new(&format!("chapar/{}/{tail}", self.run_id)).map_err(ipc("service name"))
    }

    pub(crate) fn node(&self, name: &str) -> Result<Node<Svc>, BusError> {
        NodeBuilder::new()
            .name(&NodeName::new(name).map_err(ipc("node name"))?)
            .config(&self.config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(ipc("node"))
    }

    /// Names of nodes whose process died, and whether a node called `name` is alive.
    fn node_states(&self) -> (Vec<String>, Vec<String>) {
        let (alive, dead, _) = self.node_census();
        (alive, dead)
    }

    /// Names of live and dead nodes, and whether the listing was complete (iceoryx2 reads one
    /// record per node; a record it cannot read makes the list incomplete, and an incomplete
    /// list proves nothing about who is missing from it).
    fn node_census(&self) -> (Vec<String>, Vec<String>, bool) {
        let (mut alive, mut dead) = (Vec::new(), Vec::new());
        let mut complete = true;
        let listed = Node::<Svc>::list(&self.config, |state| {
            match &state {
                NodeState::Alive(v) => match v.details() {
                    Some(d) => alive.push(d.name().to_string()),
                    None => complete = false,
                },
                NodeState::Dead(v) => match v.details() {
                    Some(d) => dead.push(d.name().to_string()),
                    None => complete = false,
                },
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => complete = false,
            }
            CallbackProgression::Continue
        });
        if let Err(e) = listed {
            tracing::debug!("listing the run's nodes failed: {e:?}");
            complete = false;
        }
        (alive, dead, complete)
    }
}

/// The node name of an agent: its one spelling, `worker:3` (`AgentRef`'s).
pub fn node_name(agent: AgentRef) -> String {
    agent.to_string()
}

pub(crate) struct Services {
    pub(crate) frame: PubSubFactory<Svc, [u8], ()>,
    tick: iceoryx2::service::port_factory::event::PortFactory<Svc>,
    ack: iceoryx2::service::port_factory::event::PortFactory<Svc>,
}

/// What a subscriber's full buffer does with one more sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Overflow {
    /// The new sample is not delivered (the publisher's `DiscardData`).
    DropNewest,
    /// The oldest waiting sample makes room.
    DropOldest,
}

fn pubsub(
    node: &Node<Svc>,
    name: &ServiceName,
    publishers: usize,
    subscribers: usize,
    nodes: usize,
    overflow: Overflow,
) -> Result<PubSubFactory<Svc, [u8], ()>, BusError> {
    node.service_builder(name)
        .publish_subscribe::<[u8]>()
        .max_publishers(publishers)
        .max_subscribers(subscribers)
        .max_nodes(nodes)
        .subscriber_max_buffer_size(BUFFER)
        .subscriber_max_borrowed_samples(2)
        .history_size(0)
        .enable_safe_overflow(overflow == Overflow::DropOldest)
        .open_or_create()
        .map_err(ipc("publish-subscribe service"))
}

fn event(
    node: &Node<Svc>,
    name: &ServiceName,
    notifiers: usize,
    listeners: usize,
    nodes: usize,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, BusError> {
    node.service_builder(name)
        .event()
        .max_notifiers(notifiers)
        .max_listeners(listeners)
        .max_nodes(nodes)
        .open_or_create()
        .map_err(ipc("event service"))
}

/// Read-only observers of the frames (viewers, tests) a run admits besides its agents.
pub const OBSERVERS: usize = 2;

pub(crate) fn services(env: &RunEnv, node: &Node<Svc>, agents: usize) -> Result<Services, BusError> {
    let nodes = agents + 1 + OBSERVERS;
    Ok(Services {
        // Two publishers: the world's, and for a moment the one that takes over when a frame
        // outgrows its samples (`WorldLink::publish`).
        frame: pubsub(node, &env.service("frame")?, 2, agents + OBSERVERS, nodes, Overflow::DropNewest)?,
        tick: event(node, &env.service("tick")?, 1, agents.max(1), nodes)?,
        ack: event(node, &env.service("ack")?, agents.max(1), 1, nodes)?,
    })
}

/// The frame publisher, with samples of `cap` bytes in one fixed segment.
///
/// Fixed, not iceoryx2's growing segments: a connection keeps a flag per sample for every
/// segment a publisher may ever have (255 of them when it may grow), and a publisher's samples
/// are `subscribers x (buffer + borrowed)`. With growth that is about 2 MB per agent at 1,339
/// agents, 2.7 GB of touched shared memory, quadratic in the swarm; fixed, it is a byte per
/// sample. The segment's size is virtual (a sparse file): samples are reused last-in first-out,
/// so only the few in flight are ever touched.
pub(crate) fn frame_publisher(
    frame: &PubSubFactory<Svc, [u8], ()>,
    cap: usize,
) -> Result<Publisher<Svc, [u8], ()>, BusError> {
    frame
        .publisher_builder()
        .initial_max_slice_len(cap)
        .allocation_strategy(AllocationStrategy::Static)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(ipc("frame publisher"))
}

/// The frame samples a run starts with: room for twice the header and agent records (the
/// messages of a tick rarely outweigh them), at least 64 KiB.
pub(crate) fn initial_frame_capacity(agents: usize) -> usize {
    (2 * (frame::HEADER + agents * frame::AGENT_REC)).next_power_of_two().max(64 * 1024)
}

/// An agent's action service. A full buffer drops its oldest sample: an agent still waiting
/// for its first frame repeats its hello, and when the world reads the buffer only after the
/// frame went out (hundreds of agents woken at once on two cores), four stale hellos must not
/// make it discard the agent's first action.
fn action_service(env: &RunEnv, node: &Node<Svc>, agent: AgentRef) -> Result<PubSubFactory<Svc, [u8], ()>, BusError> {
    pubsub(node, &env.service(&format!("action/{}", node_name(agent)))?, 1, 1, 3, Overflow::DropOldest)
}

/// An agent's action publisher (ours, or a stand-in's for an agent on another host).
pub(crate) fn action_publisher(
    env: &RunEnv,
    node: &Node<Svc>,
    agent: AgentRef,
) -> Result<Publisher<Svc, [u8], ()>, BusError> {
    action_service(env, node, agent)?
        .publisher_builder()
        .initial_max_slice_len(8 * 1024)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(ipc("action publisher"))
}

/// The world's subscriber to an agent's actions.
pub(crate) fn action_subscriber(
    env: &RunEnv,
    node: &Node<Svc>,
    agent: AgentRef,
) -> Result<Subscriber<Svc, [u8], ()>, BusError> {
    action_service(env, node, agent)?
        .subscriber_builder()
        .buffer_size(BUFFER)
        .create()
        .map_err(ipc("action subscriber"))
}

/// An agent's subscriber to the frames.
pub(crate) fn frame_subscriber(services: &Services) -> Result<Subscriber<Svc, [u8], ()>, BusError> {
    services.frame.subscriber_builder().buffer_size(BUFFER).create().map_err(ipc("frame subscriber"))
}

/// Say hello on `action_pub` (protocol `version`, `flags`) and tell the world by `ack`.
fn say_hello(
    action_pub: &Publisher<Svc, [u8], ()>,
    ack: &Notifier<Svc>,
    version: u16,
    flags: u16,
) -> Result<(), BusError> {
    let mut sample = action_pub.loan_slice(frame::HELLO_LEN).map_err(ipc("loan hello"))?;
    frame::write_hello(sample.payload_mut(), version, flags);
    sample.send().map_err(ipc("send hello"))?;
    ack.notify().map_err(ipc("notify ack"))?;
    Ok(())
}

/// What the world learns while collecting one tick's actions.
pub type Collected = chapar_core::runner::Answers;

/// What one sample waiting in an agent's action buffer is, to a collect.
enum Take {
    /// The answer to this tick.
    Answer,
    /// The answer to an older tick: skipped.
    Old,
    /// Not an action: counted, and the agent's answer is an empty action.
    Invalid,
}

/// A frame that is already encoded, published as it is.
struct Encoded<'a>(&'a [u8]);

impl FrameLayout for Encoded<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }

    fn write(&self, buf: &mut [u8]) {
        buf.copy_from_slice(self.0);
    }
}

/// The world-server's end of the bus.
pub struct WorldLink {
    env: RunEnv,
    node: Node<Svc>,
    agents: Vec<AgentRef>,
    frame_pub: Publisher<Svc, [u8], ()>,
    /// The largest frame `frame_pub`'s samples hold ([`frame_publisher`]).
    frame_cap: usize,
    tick: Notifier<Svc>,
    ack: Listener<Svc>,
    wake: Wake,
    /// Some agent waits on the events, not the wake page: notify `tick`, wait on `ack`.
    events: bool,
    /// Per agent: it runs on another host and a bridge says hello for it ([`HELLO_BRIDGED`]).
    bridged: Vec<bool>,
    actions: Vec<Subscriber<Svc, [u8], ()>>,
    _services: Services,
    pids: Vec<Option<i32>>,
    /// Scratch of `collect`, kept so that a tick allocates nothing: who has not answered yet,
    /// and per agent a spare message buffer.
    pending: Vec<usize>,
    spares: Vec<Vec<u8>>,
    /// How long an alive but silent agent may take to answer a tick before it is failed.
    reply_deadline: Duration,
    /// Waits for answers that ended with nothing arriving for all of LIVENESS_CHECK.
    quiet_waits: u64,
    /// Where the link's wall time went ([`Self::times`]).
    times: LinkTimes,
}

/// Where the world's side of the link spent its wall time, summed over every frame published
/// and every collect so far ([`WorldLink::times`]; the world-server reports it per tick as
/// `perf.split`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkTimes {
    /// Writing each frame into a sample and sending it.
    pub frame: Duration,
    /// The wake-up calls (bump the frame word, wake every agent waiting on it; the events'
    /// notification too when some agent waits on those). Wall time: the world may be off its
    /// core during the call while agents it woke there run.
    pub wake: Duration,
    /// Collecting answers, asleep aside: looking at the ports, decoding, liveness checks.
    pub reading: Duration,
    /// Asleep in a collect, until the last answer is counted or a check is due.
    pub asleep: Duration,
}

impl std::fmt::Debug for WorldLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldLink").field("run", &self.env.run_id).field("agents", &self.agents.len()).finish()
    }
}

impl WorldLink {
    pub fn create(env: RunEnv, agents: &[AgentRef]) -> Result<Self, BusError> {
        Self::create_part(env, agents, agents.len())
    }

    /// [`Self::create`] for `agents`, part of a run of `total` agents whose frames are all
    /// `total` agents' (a host's share of a multi-host run: its agents open the services as
    /// agents of the whole run).
    pub fn create_part(env: RunEnv, agents: &[AgentRef], total: usize) -> Result<Self, BusError> {
        env.install_as_global()?;
        let node = env.node(WORLD_NODE)?;
        let services = services(&env, &node, total.max(agents.len()))?;
        let frame_cap = initial_frame_capacity(agents.len());
        let frame_pub = frame_publisher(&services.frame, frame_cap)?;
        let tick = services.tick.notifier_builder().create().map_err(ipc("tick notifier"))?;
        let ack = services.ack.listener_builder().create().map_err(ipc("ack listener"))?;
        let wake = Wake::create(&env.wake_path())?;
        let mut actions = Vec::with_capacity(agents.len());
        for &a in agents {
            actions.push(action_subscriber(&env, &node, a)?);
        }
        Ok(WorldLink {
            env,
            node,
            agents: agents.to_vec(),
            frame_pub,
            frame_cap,
            tick,
            ack,
            wake,
            events: true,
            bridged: vec![false; agents.len()],
            actions,
            _services: services,
            pids: vec![None; agents.len()],
            pending: Vec::with_capacity(agents.len()),
            spares: vec![Vec::new(); agents.len()],
            reply_deadline: REPLY_DEADLINE,
            quiet_waits: 0,
            times: LinkTimes::default(),
        })
    }

    /// Tell the world each agent's process id (the launcher knows them), so that an agent that
    /// dies before it ever joins the bus is noticed too.
    pub fn set_pid(&mut self, node: &str, pid: i32) {
        if let Some(i) = self.agents.iter().position(|a| node_name(*a) == node) {
            self.pids[i] = Some(pid);
        }
    }

    /// Has agent `i`'s process ended (gone, or a zombie its launcher has not reaped yet)?
    fn process_ended(&self, i: usize) -> bool {
        self.pids[i].is_some_and(crate::process::pid_ended)
    }

    /// Wait until every agent has said hello (its ports exist and it sees our publisher).
    /// Agents whose process ended before they joined are returned (by index): the run starts
    /// without them, and the caller fails them at tick 0.
    pub fn wait_for_agents(
        &mut self,
        timeout: Duration,
        pids: &dyn Fn() -> Vec<(String, i32)>,
    ) -> Result<Vec<usize>, BusError> {
        let start = Instant::now();
        let mut ready = vec![false; self.agents.len()];
        let mut dead = vec![false; self.agents.len()];
        let mut paged = vec![false; self.agents.len()];
        let mut last_check = Instant::now();
        loop {
            for (i, sub) in self.actions.iter().enumerate() {
                while let Some(sample) = sub.receive().map_err(ipc("receive hello"))? {
                    match frame::read_hello(sample.payload()) {
                        Some(Ok(Hello { version: frame::PROTOCOL_VERSION, flags })) if flags & HELLO_GONE != 0 => {
                            dead[i] = true; // died on its host before it joined
                        }
                        Some(Ok(Hello { version: frame::PROTOCOL_VERSION, flags })) => {
                            ready[i] = true;
                            paged[i] = flags & HELLO_WAKE_PAGE != 0;
                            self.bridged[i] = flags & HELLO_BRIDGED != 0;
                        }
                        Some(other) => {
                            let got = match other {
                                Ok(h) => h.version.to_string(),
                                Err(e) => format!("no known version (its hello: {e})"),
                            };
                            let want = frame::PROTOCOL_VERSION;
                            return Err(BusError::Protocol { agent: self.agents[i].to_string(), got, want });
                        }
                        None => {} // an action: not from the start-up
                    }
                }
            }
            // Listing every node costs a file read per node: during start-up, when nothing is
            // waiting on the answer, do it every 200 ms.
            if last_check.elapsed() >= STARTUP_CHECK {
                last_check = Instant::now();
                for (node, pid) in pids() {
                    self.set_pid(&node, pid);
                }
                let (_, dead_nodes) = self.env.node_states();
                for i in 0..self.agents.len() {
                    if !ready[i] && (self.process_ended(i) || dead_nodes.contains(&node_name(self.agents[i]))) {
                        dead[i] = true;
                    }
                }
                if dead.iter().any(|&d| d) {
                    let _ = self.node.try_cleanup_dead_nodes();
                }
            }
            if ready.iter().zip(&dead).all(|(&r, &d)| r || d) {
                self.frame_pub.update_connections().map_err(ipc("connect frame publisher"))?;
                // Events only if some agent that joined needs them.
                self.events = ready.iter().zip(&paged).any(|(&r, &p)| r && !p);
                self.wake.set_events(self.events);
                return Ok((0..self.agents.len()).filter(|&i| dead[i] && !ready[i]).collect());
            }
            if start.elapsed() >= timeout {
                let missing: Vec<String> =
                    self.agents.iter().zip(&ready).filter(|(_, r)| !**r).map(|(a, _)| a.to_string()).collect();
                return Err(BusError::Startup { timeout, missing: missing.join(", ") });
            }
            let _ = self.ack.timed_wait(|_| {}, Duration::from_millis(10)).map_err(ipc("wait for hello"))?;
        }
    }

    /// Publish one frame (written once into shared memory) and wake every agent.
    pub fn publish(&mut self, parts: &FrameParts<'_>) -> Result<(), BusError> {
        // The live agents of the frame answer it (a dead one's flag is off, and it leaves).
        let live = parts.alive.iter().filter(|&&a| a).count();
        self.publish_layout(parts, live)
    }

    /// Publish a frame encoded elsewhere (a host's copy of the world's frame, `docs/hosts.md`),
    /// to be answered by `live` of this link's agents.
    pub fn publish_bytes(&mut self, bytes: &[u8], live: usize) -> Result<(), BusError> {
        self.publish_layout(&Encoded(bytes), live)
    }

    fn publish_layout(&mut self, parts: &impl FrameLayout, live: usize) -> Result<(), BusError> {
        let start = Instant::now();
        let len = parts.len();
        if len > self.frame_cap {
            // A frame that outgrew the samples: a publisher of samples twice its size takes
            // over (the service admits two, so that no agent is ever without one); the old
            // one's samples stay valid for whoever still holds them.
            let cap = (2 * len).next_power_of_two();
            let bigger = frame_publisher(&self._services.frame, cap)?;
            self.frame_pub = bigger;
            self.frame_cap = cap;
            tracing::debug!(bytes = cap, "frame samples enlarged");
        }
        let mut sample = self.frame_pub.loan_slice(len).map_err(ipc("loan frame"))?;
        parts.write(sample.payload_mut());
        self.wake.begin_frame(u32::try_from(live).unwrap_or(u32::MAX));
        sample.send().map_err(ipc("send frame"))?;
        let sent = Instant::now();
        self.wake.frame_published();
        if self.events {
            self.tick.notify().map_err(ipc("notify tick"))?;
        }
        self.times.frame += sent - start;
        self.times.wake += sent.elapsed();
        Ok(())
    }

    /// Collect tick `tick`'s action from every agent with `waiting[i]`: each answer is decoded
    /// into `out[i]` (reusing its buffers) and `got[i]` set. Returns once every such agent has
    /// answered, died, or passed the reply deadline — or, with `until` (real-time mode), when
    /// that instant has passed (the rest are `late`).
    pub fn collect(
        &mut self,
        tick: u64,
        waiting: &[bool],
        out: &mut [Action],
        got: &mut [bool],
        until: Option<Instant>,
    ) -> Result<Collected, BusError> {
        let mut spares = std::mem::take(&mut self.spares);
        let decode = |i: usize, payload: &[u8]| match frame::read_action_into(payload, &mut out[i], &mut spares[i]) {
            Ok(t) if t == tick => Take::Answer,
            Ok(_) => Take::Old,
            Err(_) => {
                out[i] = Action::default();
                Take::Invalid
            }
        };
        let result = self.collect_with(waiting, got, until, decode, || {});
        self.spares = spares;
        result
    }

    /// [`Self::collect`] without decoding: each answer is handed to `answer` as the agent
    /// sent it (a host passes them on to the world, which decodes and judges them; an answer
    /// the world would count invalid is passed on too, for the world to count), and `flush`
    /// is called after every look that found news, so that the answers travel on while a
    /// silent agent is still awaited.
    pub fn collect_bytes(
        &mut self,
        tick: u64,
        waiting: &[bool],
        got: &mut [bool],
        until: Option<Instant>,
        mut answer: impl FnMut(usize, &[u8]),
        flush: impl FnMut(),
    ) -> Result<Collected, BusError> {
        let mut scratch = (Action::default(), Vec::new());
        let take = |i: usize, payload: &[u8]| {
            let now = match frame::read_action_into(payload, &mut scratch.0, &mut scratch.1) {
                Ok(t) => t == tick,
                Err(_) => true,
            };
            if !now {
                return Take::Old;
            }
            answer(i, payload);
            Take::Answer
        };
        self.collect_with(waiting, got, until, take, flush)
    }

    fn collect_with(
        &mut self,
        waiting: &[bool],
        got: &mut [bool],
        until: Option<Instant>,
        take: impl FnMut(usize, &[u8]) -> Take,
        flush: impl FnMut(),
    ) -> Result<Collected, BusError> {
        let start = Instant::now();
        let asleep = self.times.asleep;
        let mut pending = std::mem::take(&mut self.pending);
        pending.clear();
        pending.extend((0..self.agents.len()).filter(|&i| waiting[i]));
        got.iter_mut().for_each(|g| *g = false);
        let result = self.collect_pending(&mut pending, got, until, take, flush);
        self.pending = pending;
        // All of the collect that was not spent asleep (collect_pending adds that up).
        self.times.reading += start.elapsed().saturating_sub(self.times.asleep - asleep);
        result
    }

    fn collect_pending(
        &mut self,
        pending: &mut Vec<usize>,
        got: &mut [bool],
        until: Option<Instant>,
        mut take: impl FnMut(usize, &[u8]) -> Take,
        mut flush: impl FnMut(),
    ) -> Result<Collected, BusError> {
        let mut done = Collected::default();
        let start = Instant::now();
        let mut last_news = start;
        loop {
            // Read before looking, so that an answer counted after the look ends the wait below.
            let seen = self.wake.answers();
            let before = pending.len();
            let actions = &self.actions;
            pending.retain(|&i| {
                loop {
                    match actions[i].receive() {
                        Ok(Some(sample)) if frame::read_hello(sample.payload()).is_some() => {} // a late hello
                        Ok(Some(sample)) => match take(i, sample.payload()) {
                            Take::Answer => {
                                got[i] = true;
                                return false;
                            }
                            Take::Old => {}
                            Take::Invalid => {
                                done.invalid += 1;
                                got[i] = true;
                                return false;
                            }
                        },
                        Ok(None) | Err(_) => return true,
                    }
                }
            });
            if pending.len() < before {
                flush();
                last_news = Instant::now();
            }
            if pending.is_empty() {
                return Ok(done);
            }
            if until.is_some_and(|u| Instant::now() >= u) {
                done.late.append(pending);
                return Ok(done);
            }
            if last_news.elapsed() >= LIVENESS_CHECK {
                let (alive, dead, complete) = self.env.node_census();
                let ended: Vec<bool> = (0..self.agents.len()).map(|i| self.process_ended(i)).collect();
                pending.retain(|&i| {
                    let name = node_name(self.agents[i]);
                    // Gone: its node is dead, or its process has ended; absent from a complete
                    // list only counts when we do not know its process.
                    let absent = complete && !alive.contains(&name) && self.pids[i].is_none();
                    let gone = dead.contains(&name) || ended[i] || absent;
                    if gone {
                        done.dead.push(i);
                    }
                    !gone
                });
                if !done.dead.is_empty() {
                    // Remove the dead nodes' ports so that nothing waits on them any more.
                    let _ = self.node.try_cleanup_dead_nodes();
                }
                if pending.is_empty() {
                    return Ok(done);
                }
                if start.elapsed() >= self.reply_deadline {
                    done.hung.append(pending);
                    return Ok(done);
                }
                last_news = Instant::now();
            }
            let mut wait = LIVENESS_CHECK;
            if let Some(u) = until {
                wait = wait.min(u.saturating_duration_since(Instant::now()).max(Duration::from_micros(50)));
            }
            let asleep = Instant::now();
            let counted = self.wake.answers();
            let waited = if self.events {
                self.ack.timed_wait(|_| {}, wait).map(|_| ()).map_err(ipc("wait for actions"))
            } else {
                // Asleep until the last answer is counted, not until the count moves: with the
                // count read before the look, every answer counted during a look (all of them,
                // with a thousand agents) sent us straight back to look at every port again,
                // a core taken from the agents still to answer.
                self.wake.wait_all_answers(seen, wait);
                Ok(())
            };
            let slept = asleep.elapsed();
            self.times.asleep += slept;
            waited?;
            // Slept all of a full wait and nothing came: nothing woke us and, on the page, no
            // answer was counted meanwhile (the wait for the last answer sleeps through the
            // others). An events listener may also return early with nothing, so the clock
            // decides, not what the wait returned.
            if wait >= LIVENESS_CHECK && slept >= wait && (self.events || self.wake.answers() == counted) {
                self.quiet_waits += 1;
            }
        }
    }

    /// How many waits for answers ended with nothing arriving for all of [`LIVENESS_CHECK`]
    /// (real-time mode's shorter waits aside). With every agent alive, each is an answer the
    /// wake-up did not bring in time.
    pub fn quiet_waits(&self) -> u64 {
        self.quiet_waits
    }

    /// Where the link's wall time went so far ([`LinkTimes`]).
    pub fn times(&self) -> LinkTimes {
        self.times
    }

    /// How long an alive but silent agent may take to answer before it is failed (default
    /// [`REPLY_DEADLINE`]).
    pub fn set_reply_deadline(&mut self, d: Duration) {
        self.reply_deadline = d;
    }

    /// Kill agent `i`'s process for real (SIGKILL, a planned fault), wait until it is gone and
    /// remove its resources. Returns false when no live process was found for it.
    ///
    /// An agent on another host ([`HELLO_BRIDGED`]) is killed by its host, before it sees
    /// another frame (its flag is off from the next frame on): nothing to do here.
    pub fn kill(&self, i: usize) -> Result<bool, BusError> {
        if self.bridged[i] {
            return Ok(true);
        }
        let name = node_name(self.agents[i]);
        let mut pid = None;
        let _ = Node::<Svc>::list(&self.env.config, |state| {
            if let NodeState::Alive(v) = &state
                && let Some(d) = v.details()
                && d.name().to_string() == name
            {
                pid = Some(d.process_id().value());
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        });
        let Some(pid) = pid else { return Ok(false) };
        nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), nix::sys::signal::Signal::SIGKILL)
            .map_err(|e| BusError::Ipc(format!("kill {name} (pid {pid}): {e}")))?;
        // Wait until the process is gone (a zombie its launcher has not reaped counts as gone:
        // its node's lock is released), then clean up after it.
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if crate::process::pid_ended(pid) {
                let _ = self.node.try_cleanup_dead_nodes();
                return Ok(true);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Err(BusError::Ipc(format!("{name} (pid {pid}) still alive 5 s after SIGKILL")))
    }

    /// Remove the resources of agents whose processes died.
    pub fn cleanup_dead(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }
}

/// A frame received by an agent, read in place in shared memory.
pub struct Frame {
    sample: Sample<Svc, [u8], ()>,
}

impl std::fmt::Debug for Frame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Frame").field("bytes", &self.sample.payload().len()).finish()
    }
}

impl Frame {
    pub fn view(&self) -> Result<FrameView<'_>, BusError> {
        Ok(FrameView::parse(self.sample.payload())?)
    }
}

/// An agent's end of the bus.
pub struct AgentLink {
    env: RunEnv,
    _node: Node<Svc>,
    frame_sub: Subscriber<Svc, [u8], ()>,
    /// How this agent is woken: the run's wake page, or (events-only, like an external
    /// controller that knows only iceoryx2) the `tick` listener.
    wait: AgentWait,
    action_pub: Publisher<Svc, [u8], ()>,
    ack: Notifier<Svc>,
    services: Services,
    stash: Option<Frame>,
    /// Frames received so far (wrapping), to compare with the wake page's frame word, which
    /// the world bumps by one for each frame it publishes.
    received: u32,
    /// How many times it looked for a frame (an iceoryx2 receive), the handshake's included.
    looks: u64,
    expected: u64,
    /// The protocol version its hello says.
    version: u16,
}

impl std::fmt::Debug for AgentLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AgentLink").field("run", &self.env.run_id).field("expected", &self.expected).finish()
    }
}

/// How an agent waits for frames.
enum AgentWait {
    Page(Wake),
    Events(Box<Listener<Svc>>),
}

impl AgentWait {
    /// A token to wait on: read before looking for a frame.
    fn seen(&self) -> u32 {
        match self {
            AgentWait::Page(w) => w.frame_seq(),
            AgentWait::Events(_) => 0,
        }
    }

    /// Does [`Self::seen`] count the frames published (the wake page's frame word)?
    fn counts_frames(&self) -> bool {
        matches!(self, AgentWait::Page(_))
    }

    /// Wait for news after `seen`, at most `timeout`.
    fn wait(&self, seen: u32, timeout: Duration) -> Result<Waited, BusError> {
        match self {
            AgentWait::Page(w) => {
                let woken = w.wait_frame(seen, timeout);
                Ok(if w.frame_seq() != seen {
                    Waited::News
                } else if woken {
                    Waited::Early
                } else {
                    Waited::Whole
                })
            }
            // A listener may return early with nothing, so the clock tells (this path is an
            // external controller's, not the lockstep's).
            AgentWait::Events(l) => {
                let asleep = Instant::now();
                Ok(if l.timed_wait(|_| {}, timeout).map_err(ipc("wait for frame"))? > 0 {
                    Waited::News
                } else if asleep.elapsed() >= timeout {
                    Waited::Whole
                } else {
                    Waited::Early
                })
            }
        }
    }
}

/// What a wait for a frame ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waited {
    /// Something came (look for it).
    News,
    /// Nothing came in all of the timeout.
    Whole,
    /// Nothing came, but the wait ended before its timeout (a signal, a listener's early return).
    Early,
}

/// How an agent process is to be woken (tests: an agent served by the events, as an external
/// controller that knows only iceoryx2 is).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WakeBy {
    /// The run's wake page (ours).
    Page,
    /// The `tick` and `ack` events.
    Events,
}

/// How an agent introduces itself: the protocol version its hello says and how it is woken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Speaking {
    pub version: u16,
    pub by: WakeBy,
}

impl Speaking {
    /// Our agents: this protocol, the wake page.
    pub const OURS: Speaking = Speaking { version: frame::PROTOCOL_VERSION, by: WakeBy::Page };
}

impl AgentLink {
    /// Open the agent's ports and say hello until the world's first frame arrives.
    pub fn connect(env: RunEnv, me: AgentRef, agents: usize, timeout: Duration) -> Result<Self, BusError> {
        Self::connect_speaking(env, me, agents, timeout, Speaking::OURS)
    }

    /// [`Self::connect`], saying hello as `speaking` says (tests: the world's refusal of
    /// another version, an agent served by the events).
    pub fn connect_speaking(
        env: RunEnv,
        me: AgentRef,
        agents: usize,
        timeout: Duration,
        speaking: Speaking,
    ) -> Result<Self, BusError> {
        let node = env.node(&node_name(me))?;
        let services = services(&env, &node, agents)?;
        let frame_sub = frame_subscriber(&services)?;
        let wait = match speaking.by {
            WakeBy::Page => AgentWait::Page(Wake::open(&env.wake_path())?),
            WakeBy::Events => {
                AgentWait::Events(Box::new(services.tick.listener_builder().create().map_err(ipc("tick listener"))?))
            }
        };
        let ack = services.ack.notifier_builder().create().map_err(ipc("ack notifier"))?;
        let action_pub = action_publisher(&env, &node, me)?;
        let mut link = AgentLink {
            env,
            _node: node,
            frame_sub,
            wait,
            action_pub,
            ack,
            services,
            stash: None,
            received: 0,
            looks: 0,
            expected: 0,
            version: speaking.version,
        };
        let start = Instant::now();
        let mut last_hello = None;
        let mut gap = Duration::from_millis(20);
        loop {
            // Hello, repeated with a growing gap: a hello sent before the world's subscriber
            // existed is lost, but hundreds of agents repeating it every few milliseconds would
            // eat the CPU the others need to start.
            if last_hello.is_none_or(|t: Instant| t.elapsed() >= gap) {
                link.frame_sub.update_connections().map_err(ipc("connect frame subscriber"))?;
                if link.services.frame.dynamic_config().number_of_publishers() > 0 {
                    link.hello()?;
                    last_hello = Some(Instant::now());
                    gap = (gap * 2).min(Duration::from_millis(320));
                }
            }
            let seen = link.wait.seen();
            link.looks += 1;
            if let Some(sample) = link.frame_sub.receive().map_err(ipc("receive frame"))? {
                link.stash = Some(Frame { sample });
                link.received = 1;
                return Ok(link);
            }
            // Asleep until the next hello is due, not on a short poll: a thousand agents
            // waking every 20 ms while the rest start took the CPU that start-up needs (a
            // slow start then grew slower, and agents timed out). Frame 0 wakes every agent
            // at once.
            let due = last_hello.map_or(Duration::from_millis(20), |t| gap.saturating_sub(t.elapsed()));
            let nap = due
                .clamp(Duration::from_millis(1), timeout.saturating_sub(start.elapsed()).max(Duration::from_millis(1)));
            link.wait.wait(seen, nap)?;
            if start.elapsed() >= timeout {
                return Err(BusError::Startup { timeout, missing: "the world's first frame".into() });
            }
        }
    }

    /// The next frame, in order; `None` when the world says the run is over. Blocks (never
    /// spins) until it arrives; fails with [`BusError::WorldGone`] when the world has died.
    pub fn next_frame(&mut self) -> Result<Option<Frame>, BusError> {
        // A wait that passed its whole timeout with nothing is quiet enough by itself; waits
        // that end early with nothing (a signal) are timed from the end of the first of them.
        // So the clock is never read while frames come (after a context switch it is one more
        // cold page a tick).
        let mut quiet_since: Option<Instant> = None;
        loop {
            let seen = self.wait.seen();
            let candidate = match self.stash.take() {
                Some(f) => Some(f),
                // As many frames received as the world has announced: any frame not received
                // yet is one it has not announced, and its bump ends the wait below. So the
                // look that would find nothing, once a tick, is not made.
                None if self.wait.counts_frames() && seen == self.received => None,
                None => {
                    self.looks += 1;
                    let got = self.frame_sub.receive().map_err(ipc("receive frame"))?;
                    self.received = self.received.wrapping_add(u32::from(got.is_some()));
                    got.map(|sample| Frame { sample })
                }
            };
            if let Some(f) = candidate {
                let v = f.view()?;
                if v.over {
                    return Ok(None);
                }
                if v.tick >= self.expected {
                    self.expected = v.tick + 1;
                    return Ok(Some(f));
                }
                continue; // an old frame
            }
            let quiet = match self.wait.wait(seen, WORLD_CHECK)? {
                Waited::News => {
                    quiet_since = None;
                    false
                }
                Waited::Whole => true,
                Waited::Early => quiet_since.get_or_insert_with(Instant::now).elapsed() >= WORLD_CHECK,
            };
            if quiet {
                let gone = match crate::process::world_pid() {
                    Some(pid) => crate::process::pid_ended(pid),
                    None => {
                        let (alive, dead, complete) = self.env.node_census();
                        let world = |names: &[String]| names.iter().any(|n| n == WORLD_NODE);
                        world(&dead) || (complete && !world(&alive))
                    }
                };
                if gone {
                    return Err(BusError::WorldGone);
                }
                quiet_since = None;
            }
        }
    }

    /// How many times this agent has looked for a frame in iceoryx2: during the handshake,
    /// once per hello and once more for frame 0 (it sleeps until the next hello is due; every
    /// 20 ms while the world's frame publisher is not there yet); then, in lockstep on the
    /// wake page, once per frame (it never looks before the world has announced one).
    pub fn looks(&self) -> u64 {
        self.looks
    }

    /// Say hello with this protocol's version.
    fn hello(&mut self) -> Result<(), BusError> {
        let flags = if matches!(self.wait, AgentWait::Page(_)) { HELLO_WAKE_PAGE } else { 0 };
        say_hello(&self.action_pub, &self.ack, self.version, flags)
    }

    /// Publish this agent's action for `tick` and tell the world.
    pub fn send(&mut self, tick: u64, action: &Action) -> Result<(), BusError> {
        let len = frame::action_len(action);
        let mut sample = self.action_pub.loan_slice(len).map_err(ipc("loan action"))?;
        frame::write_action(sample.payload_mut(), tick, action);
        sample.send().map_err(ipc("send action"))?;
        match &self.wait {
            AgentWait::Page(w) => {
                w.answered();
                if w.events() {
                    self.ack.notify().map_err(ipc("notify ack"))?;
                }
            }
            AgentWait::Events(_) => {
                self.ack.notify().map_err(ipc("notify ack"))?;
            }
        }
        Ok(())
    }
}

/// A read-only view of a run's frames (for viewers and tests). It never slows the world: its
/// buffer drops old frames when it falls behind.
pub struct FrameObserver {
    _node: Node<Svc>,
    sub: Subscriber<Svc, [u8], ()>,
    last_tick: Option<u64>,
}

impl std::fmt::Debug for FrameObserver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameObserver").field("last_tick", &self.last_tick).finish()
    }
}

impl FrameObserver {
    /// Observe the run `env` of `agents` agents.
    pub fn open(env: &RunEnv, agents: usize) -> Result<Self, BusError> {
        let node = env.node("observer")?;
        let services = services(env, &node, agents)?;
        let sub =
            services.frame.subscriber_builder().buffer_size(BUFFER).create().map_err(ipc("observer subscriber"))?;
        Ok(FrameObserver { _node: node, sub, last_tick: None })
    }

    /// Drain what has arrived; the tick of the newest frame seen so far.
    pub fn latest_tick(&mut self) -> Result<Option<u64>, BusError> {
        while let Some(sample) = self.sub.receive().map_err(ipc("observer receive"))? {
            if let Ok(v) = FrameView::parse(sample.payload()) {
                self.last_tick = Some(v.tick);
            }
        }
        Ok(self.last_tick)
    }
}

/// The world's host's side of an agent that runs on another host (`docs/hosts.md`): its node,
/// alive exactly as long as the bridge believes the agent is (dropping it is how the world
/// learns of the agent's death: its node leaves the run), and its action publisher, through
/// which the bridge passes on the agent's answers as the agent sent them.
pub struct StandIn {
    _node: Node<Svc>,
    action_pub: Publisher<Svc, [u8], ()>,
    ack: Notifier<Svc>,
}

impl std::fmt::Debug for StandIn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StandIn").finish_non_exhaustive()
    }
}

impl StandIn {
    /// Open `me`'s node and action port in the run `env`, and say hello for it: it is woken by
    /// the run's wake page ([`HELLO_WAKE_PAGE`]) and bridged ([`HELLO_BRIDGED`]); `gone` says
    /// that it died on its host before it joined ([`HELLO_GONE`]).
    pub fn join(env: &RunEnv, me: AgentRef, gone: bool) -> Result<Self, BusError> {
        let node = env.node(&node_name(me))?;
        let ack =
            event(&node, &env.service("ack")?, 1, 1, 1)?.notifier_builder().create().map_err(ipc("ack notifier"))?;
        let action_pub = action_publisher(env, &node, me)?;
        let flags = HELLO_WAKE_PAGE | HELLO_BRIDGED | if gone { HELLO_GONE } else { 0 };
        say_hello(&action_pub, &ack, frame::PROTOCOL_VERSION, flags)?;
        Ok(StandIn { _node: node, action_pub, ack })
    }

    /// Pass on an answer, as its agent encoded it, and count it on the wake page.
    pub fn send_bytes(&mut self, bytes: &[u8], wake: &Wake) -> Result<(), BusError> {
        let mut sample = self.action_pub.loan_slice(bytes.len()).map_err(ipc("loan action"))?;
        sample.payload_mut().copy_from_slice(bytes);
        sample.send().map_err(ipc("send action"))?;
        wake.answered();
        if wake.events() {
            self.ack.notify().map_err(ipc("notify ack"))?;
        }
        Ok(())
    }
}

/// The frames of a run as the bridge on the world's host reads them, to pass them on to the
/// other hosts: one subscriber woken by the run's wake page, like an agent.
pub struct FrameTap {
    _node: Node<Svc>,
    sub: Subscriber<Svc, [u8], ()>,
    wake: Wake,
    services: Services,
}

impl std::fmt::Debug for FrameTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameTap").finish_non_exhaustive()
    }
}

impl FrameTap {
    /// Subscribe to the frames of run `env` of `agents` agents, as the node `bridge`.
    pub fn open(env: &RunEnv, agents: usize) -> Result<Self, BusError> {
        let node = env.node("bridge")?;
        let services = services(env, &node, agents)?;
        let sub = services.frame.subscriber_builder().buffer_size(BUFFER).create().map_err(ipc("bridge subscriber"))?;
        let wake = Wake::open(&env.wake_path())?;
        let tap = FrameTap { _node: node, sub, wake, services };
        Ok(tap)
    }

    /// Wait until the subscriber is connected to the world's frame publisher (before anyone
    /// says hello: a frame sent before the connection is lost), at most `timeout`.
    pub fn connect(&mut self, timeout: Duration) -> Result<(), BusError> {
        let start = Instant::now();
        loop {
            self.sub.update_connections().map_err(ipc("connect bridge subscriber"))?;
            if self.services.frame.dynamic_config().number_of_publishers() > 0 {
                return Ok(());
            }
            if start.elapsed() >= timeout {
                return Err(BusError::Startup { timeout, missing: "the world's frame publisher".into() });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The next frame, or `None` when none came within `timeout` (the caller checks that the
    /// world is still there). Blocks on the wake page, never spins.
    pub fn next(&mut self, timeout: Duration) -> Result<Option<Frame>, BusError> {
        let start = Instant::now();
        loop {
            let seen = self.wake.frame_seq();
            if let Some(sample) = self.sub.receive().map_err(ipc("receive frame"))? {
                return Ok(Some(Frame { sample }));
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Ok(None);
            }
            self.wake.wait_frame(seen, left);
        }
    }
}

impl Frame {
    /// The frame's bytes, as the world wrote them.
    pub fn bytes(&self) -> &[u8] {
        self.sample.payload()
    }
}

/// How an agent's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentEnd {
    /// The world said the run is over.
    Over,
    /// The world marked this agent failed.
    Failed,
}

/// How long an agent waits for the world's first frame.
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(60);

/// The whole life of an agent process (`docs/style.md` 2): connect, then for every frame read the
/// agent's sensors and inbox in place, step the controller, send the action.
pub fn serve_agent(
    env: RunEnv,
    me: AgentRef,
    agents: &[AgentRef],
    step: impl FnMut(&chapar_core::world::Sensors, chapar_core::world::Inbox<'_>, &mut Action),
) -> Result<AgentEnd, BusError> {
    let index =
        agents.iter().position(|a| *a == me).ok_or_else(|| BusError::Ipc(format!("{me} is not part of this run")))?;
    serve_agent_as(env, me, index, agents.len(), Speaking::OURS, step)
}

/// [`serve_agent`] for the agent of record `index` of a run of `agents` agents, introducing
/// itself as `speaking` says (ours: [`Speaking::OURS`]; another one only in tests).
pub fn serve_agent_as(
    env: RunEnv,
    me: AgentRef,
    index: usize,
    agents: usize,
    speaking: Speaking,
    mut step: impl FnMut(&chapar_core::world::Sensors, chapar_core::world::Inbox<'_>, &mut Action),
) -> Result<AgentEnd, BusError> {
    let mut link = AgentLink::connect_speaking(env, me, agents, STARTUP_TIMEOUT, speaking)?;
    // One action, refilled every tick: its message buffer goes back to the controller.
    let mut action = Action::default();
    while let Some(frame) = link.next_frame()? {
        if frame.view()?.over {
            break;
        }
        let tick = {
            let v = frame.view()?;
            if !v.alive(index)? {
                return Ok(AgentEnd::Failed);
            }
            let sensors = v.sensors(index)?;
            let inbox = v.inbox(index)?;
            step(&sensors, chapar_core::world::Inbox::new(&inbox), &mut action);
            v.tick
        };
        drop(frame);
        link.send(tick, &action)?;
    }
    link.send(BYE_TICK, &Action::default())?;
    Ok(AgentEnd::Over)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, Ordering};

    #[test]
    fn a_wait_for_a_frame_tells_news_from_a_whole_quiet_timeout_and_from_an_early_end() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("wake");
        let world = Wake::create(&path).expect("created");
        let wait = AgentWait::Page(Wake::open(&path).expect("opened"));
        let seen = wait.seen();
        let start = Instant::now();
        assert_eq!(wait.wait(seen, Duration::from_millis(30)).expect("waited"), Waited::Whole);
        assert!(start.elapsed() >= Duration::from_millis(30), "the whole timeout passed");
        // Woken with the word unchanged (as a signal would): early, not quiet enough by itself.
        let done = AtomicBool::new(false);
        std::thread::scope(|s| {
            s.spawn(|| {
                while !done.load(Ordering::SeqCst) {
                    world.wake_frame_waiters();
                    std::thread::sleep(Duration::from_millis(5));
                }
            });
            let start = Instant::now();
            let got = wait.wait(seen, Duration::from_secs(10)).expect("waited");
            done.store(true, Ordering::SeqCst);
            assert_eq!(got, Waited::Early);
            assert!(start.elapsed() < Duration::from_secs(10));
        });
        world.frame_published();
        assert_eq!(wait.wait(seen, Duration::from_secs(10)).expect("waited"), Waited::News, "a frame since `seen`");
        assert_eq!(wait.wait(wait.seen(), Duration::from_millis(10)).expect("waited"), Waited::Whole);
    }
}
