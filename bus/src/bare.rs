//! The run's iceoryx2 ports with nothing of ours around them: `chapar bench`'s `ports` row.
//!
//! The bare barrier (`wake::barrier_member`) plus, each tick, what iceoryx2 does to carry one
//! frame to every agent and one action back from each, on the services and ports a run opens,
//! built by the same functions and so with the same settings ([`crate::link`]). Nothing else:
//! no handshake (the members join by counting on the page, as the barrier's do), no frame
//! layout (a frame is its tick in 8 bytes, and so is an action), no decoding, no liveness
//! beyond the barrier's. So `ports / barrier` is the cost of the zero-copy carrier itself, and
//! `floor / ports` what our link, frames and handshake add to it.

use chapar_core::scenario::{AgentRef, Role};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::link::{
    BusError, RunEnv, Services, Svc, WORLD_NODE, action_publisher, action_subscriber, frame_publisher,
    frame_subscriber, initial_frame_capacity, ipc, node_name, services,
};
use crate::wake::Wake;

/// Member `index`'s agent (workers `worker:1` on, as a run names them).
fn member_agent(index: usize) -> Result<AgentRef, BusError> {
    let id = index.checked_add(1).and_then(|id| u16::try_from(id).ok());
    let id = id.ok_or_else(|| BusError::Ipc(format!("ports: member {index} is past the last agent id")))?;
    Ok(AgentRef { role: Role::Worker, id })
}

/// A frame's or an action's tick: its first 8 bytes.
fn tick_of(payload: &[u8]) -> Option<u64> {
    Some(u64::from_le_bytes(payload.get(..8)?.try_into().ok()?))
}

/// The master's end: the frame publisher and one action subscriber per member.
pub struct BareWorld {
    _node: Node<Svc>,
    _services: Services,
    frame_pub: Publisher<Svc, [u8], ()>,
    actions: Vec<Subscriber<Svc, [u8], ()>>,
}

impl std::fmt::Debug for BareWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BareWorld").field("members", &self.actions.len()).finish()
    }
}

impl BareWorld {
    /// Every service and the master's ports, before any member starts (as the world-server
    /// makes them before its agents start).
    pub fn create(env: &RunEnv, members: usize) -> Result<Self, BusError> {
        let node = env.node(WORLD_NODE)?;
        let services = services(env, &node, members)?;
        let frame_pub = frame_publisher(&services.frame, initial_frame_capacity(members))?;
        let actions =
            (0..members).map(|i| action_subscriber(env, &node, member_agent(i)?)).collect::<Result<Vec<_>, _>>()?;
        Ok(BareWorld { _node: node, _services: services, frame_pub, actions })
    }

    /// Send frame `tick` to every member (before the page announces it).
    pub fn send(&self, tick: u64) -> Result<(), BusError> {
        let mut sample = self.frame_pub.loan_slice(8).map_err(ipc("loan frame"))?;
        sample.payload_mut().copy_from_slice(&tick.to_le_bytes());
        sample.send().map_err(ipc("send frame"))?;
        Ok(())
    }

    /// Receive the actions for `tick` of the members in `pending` that are in, and take those
    /// members out of it.
    pub fn receive(&self, tick: u64, pending: &mut Vec<usize>) -> Result<(), BusError> {
        let mut failed = None;
        pending.retain(|&i| {
            while failed.is_none() {
                match self.actions[i].receive() {
                    Ok(Some(sample)) if tick_of(sample.payload()) == Some(tick) => return false,
                    Ok(Some(_)) => {} // an older tick's
                    Ok(None) => return true,
                    Err(e) => failed = Some(e),
                }
            }
            true // the first failure ends the look
        });
        match failed {
            Some(e) => Err(ipc("receive action")(e)),
            None => Ok(()),
        }
    }
}

/// One member of the `ports` row (`robot-agent barrier-member PAGE --run`): opens run `run_id`'s
/// services as agent `index` of `members`, joins the wake page at `page`, and on every frame it
/// announces receives it, releases it, and sends its tick back as an action before counting its answer;
/// until the master ends the barrier or `parent_gone`.
pub fn bare_member(
    page: &std::path::Path,
    run_id: &str,
    index: usize,
    members: usize,
    parent_gone: impl Fn() -> bool,
) -> Result<(), BusError> {
    let env = RunEnv::new(run_id)?;
    let me = member_agent(index)?;
    let node = env.node(&node_name(me))?;
    let services = services(&env, &node, members)?;
    let frame_sub = frame_subscriber(&services)?;
    let action_pub = action_publisher(&env, &node, me)?;
    let page = Wake::open(page)?;
    crate::wake::serve_barrier(&page, parent_gone, || {
        // The master sends before it bumps the frame word: the frame is there.
        let tick = match frame_sub.receive().map_err(ipc("receive frame"))? {
            Some(frame) => tick_of(frame.payload()),
            None => None,
        };
        let tick = tick.ok_or_else(|| BusError::Ipc("ports: a frame the page announced was not delivered".into()))?;
        let mut action = action_pub.loan_slice(8).map_err(ipc("loan action"))?;
        action.payload_mut().copy_from_slice(&tick.to_le_bytes());
        action.send().map_err(ipc("send action"))?;
        Ok::<(), BusError>(())
    })
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use super::*;

    /// Removes the test run's files however the test ends.
    struct Wiped(String);

    impl Drop for Wiped {
        fn drop(&mut self) {
            RunEnv::wipe(&self.0);
        }
    }

    /// Ends the barrier however the test ends, so that its members leave and the scope joins.
    struct Ended<'a>(&'a Wake);

    impl Drop for Ended<'_> {
        fn drop(&mut self) {
            self.0.end_barrier();
        }
    }

    #[test]
    fn members_carry_each_frame_and_answer_it_with_its_tick() {
        let run = format!("baretest{}", std::process::id());
        let wiped = Wiped(run.clone());
        let env = RunEnv::new(&run).expect("env");
        let page = Wake::create(&env.wake_path()).expect("page");
        let world = BareWorld::create(&env, 2).expect("world");
        page.begin_frame(2);
        let wait = |n: u32| {
            let start = Instant::now();
            while page.answers() < n {
                assert!(start.elapsed() < Duration::from_secs(10), "{} of {n} answers", page.answers());
                page.wait_answers(page.answers(), Duration::from_millis(20));
            }
        };
        std::thread::scope(|s| {
            let ended = Ended(&page);
            let members: Vec<_> = (0..2)
                .map(|i| {
                    s.spawn({
                        let (run, page) = (run.clone(), env.wake_path());
                        move || bare_member(&page, &run, i, 2, || false)
                    })
                })
                .collect();
            wait(2);
            for tick in 0..30 {
                page.begin_frame(2);
                world.send(tick).expect("send");
                page.frame_published();
                wait(2);
                let mut pending = vec![0, 1];
                world.receive(tick, &mut pending).expect("receive");
                assert!(pending.is_empty(), "tick {tick}: no action from {pending:?}");
            }
            // An answer to another tick is not one to this tick.
            page.begin_frame(2);
            world.send(100).expect("send");
            page.frame_published();
            wait(2);
            let mut pending = vec![0, 1];
            world.receive(99, &mut pending).expect("receive");
            assert_eq!(pending, [0, 1]);
            drop(ended);
            for m in members {
                m.join().expect("joined").expect("left cleanly");
            }
        });
        drop(world);
        drop(page);
        drop(wiped);
    }
}
