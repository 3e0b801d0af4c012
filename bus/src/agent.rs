//! The public API for a controller written outside chapar (`docs/protocol.md`): a program that a
//! scenario names for a role (`[workers] controller = "..."`) is started by the launcher like
//! ours, learns who it is from its environment, and calls [`run`] with its step function.
//!
//! ```no_run
//! use chapar_core::world::{Action, Status};
//! fn main() -> std::process::ExitCode {
//!     chapar_bus::agent::run(|sensors, _inbox| Action {
//!         wheels_rad_s: if sensors.proximity_m[0] < 0.02 { [2.0, -2.0] } else { [3.0, 3.0] },
//!         status: Status::Foraging,
//!         ..Action::default()
//!     })
//! }
//! ```

use std::process::ExitCode;

use chapar_core::scenario::{AgentRef, Color};
use chapar_core::world::{Action, Inbox, Sensors};

use crate::link::{AgentEnd, RunEnv, Speaking, serve_agent_as};

/// Who this agent is in its run, as the launcher says in the environment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Me {
    /// `CHAPAR_AGENT`: `worker:3`, `courier:1`, `station:2`.
    pub agent: AgentRef,
    /// `CHAPAR_INDEX`: its record in every frame.
    pub index: usize,
    /// `CHAPAR_AGENTS`: how many agents the run has.
    pub agents: usize,
    /// `CHAPAR_RUN`: the run's id (names its iceoryx2 resources).
    pub run: String,
    /// `CHAPAR_COLOR`: a worker's initial foraging colour (PAPER W1), `green` or `black`.
    pub color: Option<Color>,
}

impl Me {
    /// Read the launcher's variables; an error names the variable and what is wrong with it.
    pub fn from_env() -> Result<Me, String> {
        let var = |name: &str| {
            std::env::var(name).map_err(|_| format!("{name} is not set (is this agent started by chapar?)"))
        };
        let agent = var("CHAPAR_AGENT")?.parse::<AgentRef>().map_err(|e| format!("CHAPAR_AGENT: {e}"))?;
        let number = |name: &str| -> Result<usize, String> {
            let v = var(name)?;
            v.parse().map_err(|_| format!("{name}: `{v}` is not a whole number"))
        };
        let (index, agents) = (number("CHAPAR_INDEX")?, number("CHAPAR_AGENTS")?);
        if index >= agents {
            return Err(format!("CHAPAR_INDEX {index} is not below CHAPAR_AGENTS {agents}"));
        }
        let color = match std::env::var("CHAPAR_COLOR").ok().as_deref() {
            None | Some("") => None,
            Some("green") => Some(Color::Green),
            Some("black") => Some(Color::Black),
            Some(other) => return Err(format!("CHAPAR_COLOR: `{other}` is neither green nor black")),
        };
        Ok(Me { agent, index, agents, run: var("CHAPAR_RUN")?, color })
    }

    /// Agent `index` of `agents` (the run's agent list) in run `run` of scenario `sc`.
    pub fn in_run(sc: &chapar_core::Scenario, agents: &[AgentRef], index: usize, run: &str) -> Me {
        let agent = agents[index];
        let color = (agent.role == chapar_core::scenario::Role::Worker).then(|| sc.initial_color(agent.id));
        Me { agent, index, agents: agents.len(), run: run.to_string(), color }
    }

    /// The variables the launcher gives an agent (the inverse of [`Me::from_env`]).
    pub fn to_env(&self) -> Vec<(&'static str, String)> {
        let mut v = vec![
            ("CHAPAR_AGENT", self.agent.to_string()),
            ("CHAPAR_INDEX", self.index.to_string()),
            ("CHAPAR_AGENTS", self.agents.to_string()),
            ("CHAPAR_RUN", self.run.clone()),
            ("CHAPAR_IOX2_ROOT", format!("{}/", RunEnv::root_of(&self.run).display())),
            ("CHAPAR_IOX2_PREFIX", RunEnv::prefix_of(&self.run)),
            ("CHAPAR_PROTOCOL", crate::frame::PROTOCOL_VERSION.to_string()),
        ];
        if let Some(c) = self.color {
            v.push(("CHAPAR_COLOR", if c == Color::Green { "green" } else { "black" }.to_string()));
        }
        v
    }
}

/// The command that starts agent `me.agent`: `program` (ours when `ours`: `robot-agent`, which
/// also gets the role, or `chapar-station`; else a controller from outside) with the flags of
/// our agents and the environment of `docs/protocol.md`, and the behaviour flag when it is not
/// the controller's. The caller adds its stdio, the parent's and the world's pids and the
/// process group (the launcher for the world's machine, a host for its own).
pub fn command(
    program: &std::path::Path,
    ours: bool,
    me: &Me,
    scenario: &std::path::Path,
    method: &str,
    seed: u64,
    behaviour: crate::Behaviour,
) -> std::process::Command {
    let a = me.agent;
    let mut c = std::process::Command::new(program);
    if ours && a.role != chapar_core::scenario::Role::Station {
        c.args(["--role", a.role.name()]);
    }
    c.args(["--id", &a.id.to_string(), "--method", method, "--seed", &seed.to_string(), "--run", &me.run]);
    c.arg("--scenario").arg(scenario);
    c.envs(me.to_env());
    if behaviour != crate::Behaviour::Controller {
        c.args(["--behaviour", &behaviour.to_string()]);
    }
    c
}

/// The whole life of an agent program: find out who it is, join the run, then for every frame
/// call `step` with its sensors and inbox and send back the action, until the run is over or
/// the world fails it. Exit 0 then; 2 when the environment is not a chapar run's; 1 when the
/// bus fails (the world gone, another protocol version).
pub fn run(step: impl FnMut(&Sensors, Inbox<'_>) -> Action) -> ExitCode {
    run_as(|_| step)
}

/// [`run`], with the step made from who the agent is (its colour, its id), once it is known.
pub fn run_as<F: FnMut(&Sensors, Inbox<'_>) -> Action>(make: impl FnOnce(&Me) -> F) -> ExitCode {
    crate::process::die_with_parent();
    let me = match Me::from_env() {
        Ok(me) => me,
        Err(e) => {
            eprintln!("agent: error: {e}");
            return ExitCode::from(2);
        }
    };
    let env = match RunEnv::new(&me.run) {
        Ok(env) => env,
        Err(e) => {
            eprintln!("{}: error: {e}", me.agent);
            return ExitCode::from(2);
        }
    };
    let mut step = make(&me);
    match serve_agent_as(env, me.agent, me.index, me.agents, Speaking::OURS, |s, inbox, a| *a = step(s, inbox)) {
        Ok(AgentEnd::Over | AgentEnd::Failed) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{}: error: {e}", me.agent);
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use chapar_core::scenario::Role;

    #[test]
    fn the_environment_reads_back_as_written() {
        let me = Me {
            agent: AgentRef { role: Role::Worker, id: 3 },
            index: 2,
            agents: 10,
            run: "abc1".into(),
            color: Some(Color::Black),
        };
        let env = me.to_env();
        let get = |k: &str| env.iter().find(|(n, _)| *n == k).map(|(_, v)| v.clone());
        assert_eq!(get("CHAPAR_AGENT").as_deref(), Some("worker:3"));
        assert_eq!(get("CHAPAR_IOX2_ROOT").as_deref(), Some("/dev/shm/chapar-abc1/"));
        assert_eq!(get("CHAPAR_IOX2_PREFIX").as_deref(), Some("chpabc1_"));
        assert_eq!(get("CHAPAR_COLOR").as_deref(), Some("black"));
    }
}
