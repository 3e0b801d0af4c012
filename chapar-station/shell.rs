//! What every agent binary does once its flags are parsed (shared by `robot-agent` and
//! `chapar-station`).

use std::path::Path;
use std::process::ExitCode;

use chapar_bus::{AgentEnd, Behaviour, RunEnv};
use chapar_core::Scenario;
use chapar_core::controller::Agent;
use chapar_core::scenario::{AgentRef, Method};

pub fn agent_main(
    scenario: &Path,
    method: Method,
    seed: Option<u64>,
    run: &str,
    me: AgentRef,
    behaviour: Behaviour,
) -> ExitCode {
    if behaviour == Behaviour::ExitBeforeJoining {
        return ExitCode::from(1);
    }
    let sc = match Scenario::load(scenario) {
        Ok(sc) => sc.with_overrides(seed, None),
        Err(e) => {
            eprintln!("{me}: error: {e}");
            return ExitCode::from(2);
        }
    };
    let agents = sc.agent_list(method);
    let Some(index) = agents.iter().position(|a| *a == me) else {
        eprintln!("{me}: error: there is no {me} in {} under method {method}", scenario.display());
        return ExitCode::from(2);
    };
    let mut controller = Agent::new(&sc, method, me);
    let env = match RunEnv::new(run) {
        Ok(env) => env,
        Err(e) => {
            eprintln!("{me}: error: {e}");
            return ExitCode::from(2);
        }
    };
    let oversized = sc.radio.max_payload_bytes as usize + 1;
    let step =
        |s: &chapar_core::world::Sensors, inbox: chapar_core::world::Inbox<'_>, a: &mut chapar_core::world::Action| {
            match behaviour {
                Behaviour::Floor => return,
                Behaviour::StopAt(t) if s.tick >= t => {
                    // Alive, silent: the world sees a hung agent.
                    let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGSTOP);
                }
                _ => {}
            }
            controller.step_into(s, inbox, a);
            if behaviour == Behaviour::Hostile {
                // Every other tick a payload that is not a table, in between one over the size cap.
                a.message = Some(if s.tick.is_multiple_of(2) {
                    vec![0xAB; 1 + (s.tick % 50) as usize]
                } else {
                    vec![0; oversized]
                });
            }
        };
    match chapar_bus::link::serve_agent_as(env, me, index, agents.len(), behaviour.speaking(), step) {
        Ok(AgentEnd::Over | AgentEnd::Failed) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{me}: error: {e}");
            ExitCode::from(1)
        }
    }
}
