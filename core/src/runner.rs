//! The one tick loop of every runtime (`docs/design.md` "One tick"): sense, hand each live agent
//! its sensors and inbox, take its action, step the world (physics, then the radio), carry out
//! planned kills, record. Where the agents are is the [`AgentSet`]'s business — a `Vec` of
//! controllers in this process ([`Controllers`]), or one OS process each behind the iceoryx2
//! link of the world-server — so the order of a tick exists once, here, and "multi-process
//! equals in-process" does not depend on two copies staying in step.
//!
//! What is not the world's business (pacing, recording, timing, memory samples) comes in
//! through [`Hooks`]; the rule for an agent that answers late in real time is [`Late`].

use std::convert::Infallible;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::controller::Agent;
use crate::crew::{Crew, Pieces, pieces_for};
use crate::metrics::{Detected, Detection, Recorder, RunResult};
use crate::scenario::{Method, Scenario};
use crate::world::{Action, Delivery, Sensors, World};

/// One tick's frame: what the world shows every agent (the agent of index `i` reads
/// `sensors[i]`, `alive[i]` and its inbox in `delivery`).
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    pub tick: u64,
    /// The last frame of the run: agents say goodbye instead of acting.
    pub over: bool,
    pub sensors: &'a [Sensors],
    pub alive: &'a [bool],
    pub delivery: &'a Delivery,
}

/// What the world learns while collecting one tick's actions.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Answers {
    /// Agents found dead (their process is gone), by index.
    pub dead: Vec<usize>,
    /// Agents alive but silent past the reply deadline, by index.
    pub hung: Vec<usize>,
    /// Actions that did not decode (replaced by "do nothing").
    pub invalid: u64,
    /// Agents that had not answered by the deadline (real-time mode), by index.
    pub late: Vec<usize>,
}

/// Where the agents are and how they are asked for their actions.
pub trait AgentSet {
    type Error;

    /// Show every live agent `frame` and put each answer into `actions[i]` (its message buffer
    /// reused), setting `got[i]` for those that answered. With `until` (real time), return
    /// when that instant has passed, whoever has not answered yet.
    fn exchange(
        &mut self,
        frame: &Frame<'_>,
        actions: &mut [Action],
        got: &mut [bool],
        until: Option<Instant>,
    ) -> Result<Answers, Self::Error>;

    /// A planned failure (PAPER F1) after the world has failed agent `i`'s body: its process
    /// dies for real. Returns false when it was already gone. Nothing to do in one process.
    fn kill(&mut self, _i: usize) -> Result<bool, Self::Error> {
        Ok(true)
    }

    /// The run is over: show the last frame (`over`) and wait for every live agent's goodbye.
    fn finish(&mut self, _frame: &Frame<'_>) -> Result<(), Self::Error> {
        Ok(())
    }

    /// Threads of this process the world may sense on (the agents in this process); none by
    /// default.
    fn crew(&self) -> Option<&Crew> {
        None
    }
}

/// What happens around a tick that is not the world's business. Every hook does nothing unless
/// overridden; `()` is the set of no hooks.
pub trait Hooks<E> {
    /// Before tick `tick` is sensed (pacing, memory samples, "is the launcher still there").
    fn before_tick(&mut self, _tick: u64) -> Result<(), E> {
        Ok(())
    }

    /// Right after the world's step, before its events are drained into the metrics: the world
    /// and the radio traffic of the tick (recordings, viewers).
    fn observe(&mut self, _world: &World, _delivery: &Delivery) -> Result<(), E> {
        Ok(())
    }

    /// After the tick is recorded (timing).
    fn after_tick(&mut self, _tick: u64) -> Result<(), E> {
        Ok(())
    }
}

impl<E> Hooks<E> for () {}

/// What an agent that has not answered a tick does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Late {
    /// Lockstep: the world waits for every live agent; one that did not answer (it died, or
    /// its answer did not decode) does nothing this tick.
    Lockstep,
    /// Real time: each tick lasts one control period on the wall clock. An agent that has not
    /// answered by the end of it keeps its last command — its wheels, status, colour and trip
    /// — but says nothing new (no message, no found spot). Not deterministic.
    Realtime { period: Duration },
}

impl Late {
    /// Fill in the actions of the agents that did not answer (`got[i]` false).
    pub fn settle(self, actions: &mut [Action], got: &[bool]) {
        for (a, &fresh) in actions.iter_mut().zip(got) {
            if fresh {
                continue;
            }
            match self {
                Late::Lockstep => *a = Action::default(),
                Late::Realtime { .. } => {
                    a.message = None;
                    a.found_spot = false;
                    a.invalid_rx = 0;
                }
            }
        }
    }
}

/// The world, its recorder and the agents, stepped one tick at a time in the one order.
#[derive(Debug)]
pub struct Runner<A> {
    world: World,
    recorder: Recorder,
    agents: A,
    sensors: Vec<Sensors>,
    alive: Vec<bool>,
    actions: Vec<Action>,
    got: Vec<bool>,
    delivery: Delivery,
    late: Late,
    /// Real time: when the first tick began.
    started: Option<Instant>,
    detections: Vec<Detection>,
    doomed: Vec<usize>,
}

impl<A: AgentSet> Runner<A> {
    /// A run of `world` with `agents` (one per body of the world, in its order), in lockstep.
    pub fn with_agents(world: World, agents: A) -> Self {
        let n = world.agents().len();
        Runner {
            recorder: Recorder::new(&world),
            world,
            agents,
            sensors: Vec::with_capacity(n),
            alive: vec![true; n],
            actions: vec![Action::default(); n],
            got: vec![false; n],
            delivery: Delivery::default(),
            late: Late::Lockstep,
            started: None,
            detections: Vec::new(),
            doomed: Vec::with_capacity(n),
        }
    }

    /// Tick on the wall clock instead, one control period per tick ([`Late::Realtime`]).
    pub fn realtime(mut self) -> Self {
        let period = Duration::from_secs_f64(self.world.scenario().framework.control_period_s);
        self.late = Late::Realtime { period };
        self
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    pub fn agent_set(&self) -> &A {
        &self.agents
    }

    pub fn agent_set_mut(&mut self) -> &mut A {
        &mut self.agents
    }

    /// Agent `i` never joined the run (its process ended during start-up): it fails at tick 0.
    pub fn fail_before_joining(&mut self, i: usize) {
        self.world.fail(i, false);
        self.detected(i, Detected::BeforeJoining);
    }

    /// One tick, in the one order.
    pub fn tick(&mut self, hooks: &mut impl Hooks<A::Error>) -> Result<(), A::Error> {
        let tick = self.world.tick();
        hooks.before_tick(tick)?;
        let until = match self.late {
            Late::Lockstep => None,
            Late::Realtime { period } => {
                let start = *self.started.get_or_insert_with(Instant::now);
                Some(start + period * (tick as u32 + 1))
            }
        };
        self.sense();
        let frame = Frame { tick, over: false, sensors: &self.sensors, alive: &self.alive, delivery: &self.delivery };
        let answers = self.agents.exchange(&frame, &mut self.actions, &mut self.got, until)?;
        for &i in &answers.dead {
            tracing::warn!(agent = %self.world.agents()[i].agent, tick, "agent failed (process gone)");
            self.world.fail(i, false);
            self.detected(i, Detected::Dead);
        }
        for &i in &answers.hung {
            tracing::warn!(agent = %self.world.agents()[i].agent, tick, "agent failed (alive, silent past the reply deadline)");
            self.world.fail(i, false);
            self.detected(i, Detected::Silent);
        }
        self.world.count_invalid(answers.invalid);
        self.late.settle(&mut self.actions, &self.got);
        if let Some(u) = until {
            std::thread::sleep(u.saturating_duration_since(Instant::now()));
        }
        self.world.step(&self.actions, &mut self.delivery);
        hooks.observe(&self.world, &self.delivery)?;
        // Planned failures: the world has failed the body this tick; now the process dies for
        // real, before it sees another frame.
        self.doomed.clear();
        self.doomed.extend(self.world.planned_at(tick));
        for k in 0..self.doomed.len() {
            let i = self.doomed[k];
            if !self.agents.kill(i)? {
                tracing::warn!(agent = %self.world.agents()[i].agent, tick, "planned kill: the process was already gone");
            }
        }
        self.recorder.absorb(&mut self.world);
        hooks.after_tick(tick)?;
        Ok(())
    }

    /// Tick until the world's clock reaches `end`.
    pub fn run_until(&mut self, end: u64, hooks: &mut impl Hooks<A::Error>) -> Result<(), A::Error> {
        while self.world.tick() < end {
            self.tick(hooks)?;
        }
        Ok(())
    }

    /// End the run: the last frame says "over" and every live agent leaves. The result's
    /// `perf` holds the failures the world found; its `mode` and the rest of `perf` are the
    /// caller's.
    pub fn finish(&mut self) -> Result<RunResult, A::Error> {
        self.sense();
        let frame = Frame {
            tick: self.world.tick(),
            over: true,
            sensors: &self.sensors,
            alive: &self.alive,
            delivery: &self.delivery,
        };
        self.agents.finish(&frame)?;
        let mut result = self.result();
        result.perf.detections = self.detections.clone();
        Ok(result)
    }

    /// The result so far (`mode` and `perf` are left for the caller).
    pub fn result(&self) -> RunResult {
        self.recorder.finish(&self.world, self.world.method())
    }

    /// Every agent's sensors and whether it is alive, for the frame of this tick.
    fn sense(&mut self) {
        match self.agents.crew() {
            Some(crew) => self.world.sense_all_on(&mut self.sensors, crew),
            None => self.world.sense_all(&mut self.sensors),
        }
        for (a, b) in self.alive.iter_mut().zip(self.world.bodies()) {
            *a = b.alive;
        }
    }

    /// An unplanned failure the world decided now, with the wall-clock time (the one who
    /// killed the process knows when it did: `faults[]` and the bench measure detection).
    fn detected(&mut self, i: usize, how: Detected) {
        let unix_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64() * 1000.0);
        let target = self.world.agents()[i].agent.to_string();
        self.detections.push(Detection { target, tick: self.world.tick(), how, unix_ms });
    }
}

/// The agents in this process: one controller each, stepped in index order — or, with a
/// [`Crew`], in pieces on several threads at once (each agent's step reads only its sensors and
/// inbox and writes only its action, so the results are the same bit for bit).
#[derive(Debug)]
pub struct Controllers {
    pub agents: Vec<Agent>,
    crew: Option<Crew>,
}

/// The fewest agents a thread is handed at a time: below two pieces' worth the agents are
/// stepped on the calling thread alone (at 16 agents a tick lasts about 10 µs, and handing half
/// of it to another core cost more than it saved: `bench --modes in-process,threads`).
const AGENTS_A_PIECE: usize = 16;

impl Controllers {
    pub fn new(agents: Vec<Agent>) -> Self {
        Controllers { agents, crew: None }
    }

    /// Threads the agents are stepped on.
    pub fn threads(&self) -> usize {
        self.crew.as_ref().map_or(1, Crew::threads)
    }
}

/// Agent `i`'s turn of a tick.
fn step_one(frame: &Frame<'_>, i: usize, agent: &mut Agent, action: &mut Action, got: &mut bool) {
    *got = frame.alive[i];
    if frame.alive[i] {
        agent.step_into(&frame.sensors[i], frame.delivery.source(i).inbox(), action);
    }
}

impl AgentSet for Controllers {
    type Error = Infallible;

    fn exchange(
        &mut self,
        frame: &Frame<'_>,
        actions: &mut [Action],
        got: &mut [bool],
        _until: Option<Instant>,
    ) -> Result<Answers, Infallible> {
        let n = self.agents.len();
        let cut = self.crew.as_ref().map(|c| (c, pieces_for(n, c.threads(), AGENTS_A_PIECE)));
        match cut {
            Some((crew, pieces)) if pieces > 1 => {
                let size = n.div_ceil(pieces);
                let chunks = self.agents.chunks_mut(size).zip(actions.chunks_mut(size)).zip(got.chunks_mut(size));
                let pieces = Pieces::new(chunks.enumerate());
                crew.run_pieces(&pieces, |(k, ((agents, actions), got))| {
                    let each = agents.iter_mut().zip(actions.iter_mut()).zip(got.iter_mut()).enumerate();
                    for (j, ((agent, action), g)) in each {
                        step_one(frame, k * size + j, agent, action, g);
                    }
                });
            }
            _ => {
                for (i, ((agent, action), g)) in self.agents.iter_mut().zip(actions.iter_mut()).zip(got).enumerate() {
                    step_one(frame, i, agent, action, g);
                }
            }
        }
        Ok(Answers::default())
    }

    fn crew(&self) -> Option<&Crew> {
        self.crew.as_ref()
    }
}

/// A whole run in one process: the reference for the determinism tests and the baseline of
/// the IPC-overhead benchmark.
pub type Simulation = Runner<Controllers>;

/// Hooks of a closure shown the world right after its step ([`Simulation::step_with`]).
struct Observe<F>(Option<F>);

impl<F: FnOnce(&World, &Delivery)> Hooks<Infallible> for Observe<F> {
    fn observe(&mut self, world: &World, delivery: &Delivery) -> Result<(), Infallible> {
        if let Some(f) = self.0.take() {
            f(world, delivery);
        }
        Ok(())
    }
}

impl Runner<Controllers> {
    /// The world of `scenario` under `method` and our controller for each of its agents.
    pub fn new(scenario: Arc<Scenario>, method: Method) -> Self {
        let world = World::new(Arc::clone(&scenario), method);
        let agents = world.agents().iter().map(|a| Agent::new(&scenario, method, a.agent)).collect();
        Runner::with_agents(world, Controllers::new(agents))
    }

    /// Step the agents and sense for them on `threads` threads of this process (1: this one
    /// alone). The results are the same whatever the number.
    pub fn with_threads(mut self, threads: usize) -> std::io::Result<Self> {
        // A crew of one thread would run its jobs as plain calls: none is kept.
        self.agents.crew = Some(Crew::new(threads)?).filter(|c| c.threads() > 1);
        Ok(self)
    }

    /// Threads the agents are stepped on.
    pub fn threads(&self) -> usize {
        self.agents.threads()
    }

    /// Jobs handed to the threads so far: per tick, one for the sensing and one for the
    /// stepping, each only when there are enough bodies or agents to cut in pieces.
    pub fn thread_rounds(&self) -> u64 {
        self.agents.crew.as_ref().map_or(0, Crew::rounds)
    }

    /// One tick.
    pub fn step(&mut self) {
        let Ok(()) = self.tick(&mut ());
    }

    /// [`Self::step`], showing `observe` the world and the radio traffic right after the world's
    /// step, before its events are drained into the metrics (recordings use this).
    pub fn step_with(&mut self, observe: impl FnOnce(&World, &Delivery)) {
        let Ok(()) = self.tick(&mut Observe(Some(observe)));
    }

    /// The controllers, for tests that check what robots believe (metrics never look here).
    pub fn agents(&self) -> &[Agent] {
        &self.agents.agents
    }

    /// Mutable controllers, for tests that set up what a robot believes.
    pub fn agents_mut(&mut self) -> &mut [Agent] {
        &mut self.agents.agents
    }

    /// Run until the scenario's run length (or `ticks`, if given).
    pub fn run(&mut self, ticks: Option<u64>) {
        let end = ticks.unwrap_or(self.world.scenario().framework.run_ticks);
        let Ok(()) = self.run_until(end, &mut ());
    }
}

#[cfg(test)]
mod tests;
