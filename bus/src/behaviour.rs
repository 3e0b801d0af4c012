//! What an agent process does with its frames: run its controller (always, in a real run), or
//! something else for the bench and the tests that check how the world copes.

use std::fmt;
use std::str::FromStr;

use crate::link::{Speaking, WakeBy};

/// An agent process's behaviour (the hidden `--behaviour` flag of the agent binaries).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Behaviour {
    /// Its controller: every real run.
    #[default]
    Controller,
    /// The IPC floor of `chapar bench`: an empty action per frame, no controller.
    Floor,
    /// Broadcast garbage and oversized payloads instead of its table (receivers and the world
    /// must drop and count them).
    Hostile,
    /// Exit before joining the bus: a death during start-up.
    ExitBeforeJoining,
    /// Stop itself (SIGSTOP) when the frame of this tick arrives: alive but silent, a hung agent.
    StopAt(u64),
    /// Say hello as an agent of another protocol version (the world must refuse it).
    HelloVersion(u16),
    /// Be woken, and answer, by the iceoryx2 events alone, as an external controller that
    /// knows nothing of the wake page (the world must serve it beside the others).
    EventsOnly,
}

/// A test hook, `AGENT=BEHAVIOUR` (`worker:3=hostile`): the `--hook` flag of `chapar run` and
/// of the bridge it starts.
pub fn parse_hook(s: &str) -> Result<(chapar_core::scenario::AgentRef, Behaviour), String> {
    let (who, what) = s.split_once('=').ok_or_else(|| format!("`{s}` is not AGENT=BEHAVIOUR (worker:3=hostile)"))?;
    Ok((who.parse()?, what.parse()?))
}

impl Behaviour {
    /// What agent `a` does in a run: the IPC floor's empty answers for `chapar bench`'s floor,
    /// else the behaviour a test hook gives it, else its controller.
    pub fn of(
        a: chapar_core::scenario::AgentRef,
        floor: bool,
        hooks: &[(chapar_core::scenario::AgentRef, Behaviour)],
    ) -> Behaviour {
        if floor {
            return Behaviour::Floor;
        }
        hooks.iter().find(|(who, _)| *who == a).map_or(Behaviour::Controller, |h| h.1)
    }

    /// How the agent introduces itself to the world.
    pub fn speaking(self) -> Speaking {
        match self {
            Behaviour::HelloVersion(version) => Speaking { version, ..Speaking::OURS },
            Behaviour::EventsOnly => Speaking { by: WakeBy::Events, ..Speaking::OURS },
            _ => Speaking::OURS,
        }
    }
}

impl FromStr for Behaviour {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "controller" => Behaviour::Controller,
            "floor" => Behaviour::Floor,
            "hostile" => Behaviour::Hostile,
            "exit-before-joining" => Behaviour::ExitBeforeJoining,
            "events-only" => Behaviour::EventsOnly,
            _ => match (s.strip_prefix("stop-at="), s.strip_prefix("hello-version=")) {
                (Some(t), _) => Behaviour::StopAt(t.parse().map_err(|_| format!("`{t}` is not a tick"))?),
                (_, Some(v)) => Behaviour::HelloVersion(v.parse().map_err(|_| format!("`{v}` is not a version"))?),
                _ => {
                    return Err(format!(
                        "unknown behaviour `{s}` (controller, floor, hostile, exit-before-joining, events-only, stop-at=TICK, hello-version=N)"
                    ));
                }
            },
        })
    }
}

impl fmt::Display for Behaviour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Behaviour::Controller => f.write_str("controller"),
            Behaviour::Floor => f.write_str("floor"),
            Behaviour::Hostile => f.write_str("hostile"),
            Behaviour::ExitBeforeJoining => f.write_str("exit-before-joining"),
            Behaviour::StopAt(t) => write!(f, "stop-at={t}"),
            Behaviour::HelloVersion(v) => write!(f, "hello-version={v}"),
            Behaviour::EventsOnly => f.write_str("events-only"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn behaviours_read_back_as_written() {
        for b in [
            Behaviour::Controller,
            Behaviour::Floor,
            Behaviour::Hostile,
            Behaviour::ExitBeforeJoining,
            Behaviour::StopAt(50),
            Behaviour::HelloVersion(1),
            Behaviour::EventsOnly,
        ] {
            assert_eq!(b.to_string().parse::<Behaviour>(), Ok(b));
        }
        assert_eq!(Behaviour::Controller.speaking(), Speaking::OURS);
        assert_eq!(Behaviour::HelloVersion(1).speaking(), Speaking { version: 1, by: WakeBy::Page });
        assert_eq!(Behaviour::EventsOnly.speaking(), Speaking { version: Speaking::OURS.version, by: WakeBy::Events });
        assert!("stop-at=x".parse::<Behaviour>().is_err());
        assert!("sleepy".parse::<Behaviour>().err().is_some_and(|e| e.contains("stop-at=TICK")));
    }
}
