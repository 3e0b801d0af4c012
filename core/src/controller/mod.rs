//! Controllers: plain functions of their inputs (`docs/style.md` 1). Each agent process, and the
//! in-process runner, holds one [`Agent`] and calls [`Agent::step`] once per tick.
//!
//! # Layout
//! - [`walk`]: the random walk with avoidance (PAPER W2).
//! - [`nav`]: exact turns and goal-seeking with avoidance.
//! - [`survey`]: how a blind robot measures a new spot (PAPER M2, PAPER E3).
//! - [`worker`]: methods 1 and 2, and the workers of 3 and 4 (PAPER W1, PAPER W2, PAPER W3,
//!   PAPER W4, PAPER W5, PAPER W6, PAPER W7, PAPER W8, PAPER D1, PAPER C3).
//! - [`courier`]: the Chapar (PAPER C2, PAPER K2).
//! - [`station`]: the Chapar station (PAPER C1, PAPER K1).

pub mod courier;
pub mod nav;
pub mod station;
pub mod survey;
pub mod walk;
pub mod worker;

use serde::{Deserialize, Serialize};

use crate::rng::{Rng, stream};
use crate::scenario::{AgentRef, Method, Role, Scenario};
use crate::table::Table;
use crate::world::{Action, Inbox, Sensors};

pub use courier::{Courier, CourierParams};
pub use station::{Station, StationParams};
pub use walk::RandomWalk;
pub use worker::{Worker, WorkerParams};

/// What an inbox brought.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Heard {
    /// Rows new to our table (PAPER M3).
    pub added: usize,
    /// Rows of ours replaced by newer ones (PAPER M3).
    pub replaced: usize,
    /// Whether a station was among the senders.
    pub from_station: bool,
    /// Whether some sender's table lacks a row of ours or holds an older one (worked out only
    /// when [`Listen::differences`] asks for it, and once per table heard and state of ours).
    pub stale: bool,
}

/// How an agent takes in what it hears.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Listen {
    /// The hop count a replaced row gets (PAPER M3).
    pub hops: crate::table::HopRule,
    /// Work out whether a sender's table lacks something of ours ([`Heard::stale`]): a station
    /// answers a message that is not similar to its table (PAPER K1).
    pub differences: bool,
}

/// The last table each neighbour sent us, as a digest (its length and a 64-bit hash of its
/// bytes, [`crate::radio::digest`], which the world takes once for all receivers). Merging a
/// table a second time changes nothing (PAPER M3: its missing rows were appended the first
/// time, rows are never removed, and no row of it is newer than ours any more), so a payload
/// with the same digest from the same sender is skipped without decoding it (a station that
/// must tell what a sender lacks decodes it again when its own table changed since). Only
/// payloads that decoded are remembered. (Two different tables from one sender with
/// the same digest would make us skip the second: a 2^-64 event, and harmless to a hostile
/// sender, who can send garbage anyway.)
///
/// With each digest it keeps the sender's claim (the spot it says it works in, resolved from
/// its own row), so that a repeated table still tells who works where.
///
/// It also keeps the agent's radio buffers between ticks — the rows of a message being merged
/// and the bytes of the last outgoing table — so that a steady-state tick allocates nothing.
/// They are not what the agent knows: two agents that heard the same are equal whatever their
/// buffers hold.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct LastHeard {
    /// Every sender heard ([`sender_key`]), in ascending order, so that it is found by halves
    /// in a few cache lines: the keys apart from what they sent, which is in `last` at the same
    /// index. Only the senders heard take room (a record per agent of the swarm would make the
    /// swarm's memory grow with its square).
    from: Vec<u32>,
    /// What each of `from` sent last: the length and digest of its table and its claim then.
    last: Vec<LastTable>,
    /// The senders heard in the last merge, with their claims, in sender order.
    #[serde(skip)]
    claims: Vec<(AgentRef, Option<SpotClaim>)>,
    #[serde(skip)]
    rows: Vec<crate::table::Row>,
    /// Scratch of [`Table::lacks`].
    #[serde(skip)]
    covered: Vec<bool>,
    #[serde(skip)]
    spare: Vec<u8>,
    /// What the message last sent holds (the table's edit count and the claim) and where it
    /// is (the address and length of its bytes), and what `spare` holds since that very buffer
    /// came back: an unchanged table with the same claim is the same bytes, which a flood sends
    /// again without encoding them.
    #[serde(skip)]
    sending: Option<(Holds, (usize, usize))>,
    #[serde(skip)]
    spare_holds: Option<Holds>,
    /// Tables encoded so far (floods that sent bytes again are not counted).
    #[serde(skip)]
    encoded: u64,
    /// Debug builds encode a table sent again once more, here, and check the bytes are the same
    /// (so that a change the edit count missed fails every test that floods).
    #[serde(skip)]
    check: Vec<u8>,
}

/// A sender's last table as heard: its length in bytes, its digest, and the sender's claim.
/// In process also the sender's message it was (its number in the sender's
/// [`crate::table::History`]) and our table's count of moves before we merged it, for
/// [`Table::merge_changed`] the next time: how it was merged, not what was heard, so neither
/// compared nor serialized (a record read back merges the next table whole).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct LastTable {
    len: usize,
    digest: u64,
    claim: Option<SpotClaim>,
    #[serde(skip)]
    merged: Option<Merged>,
    /// Our table's edit count when we last worked out whether that table lacked something of
    /// ours ([`Heard::stale`]). The same table again while ours has not changed is not stale
    /// again: our answer then said all we know, and a sender that cannot take it (a full
    /// table, an answer lost or too large to deliver) would otherwise be answered every time
    /// it floods, forever. Not what was heard (a record read back works it out again), so
    /// neither compared nor serialized.
    #[serde(skip)]
    judged: Option<u64>,
}

/// See [`LastTable`]: the sender's history ([`crate::table::History::id`]) and message number
/// there, and our count of moves before the merge.
#[derive(Debug, Clone, Copy)]
struct Merged {
    history: u64,
    seq: u64,
    moves: u64,
}

impl PartialEq for LastTable {
    fn eq(&self, other: &Self) -> bool {
        (self.len, self.digest, self.claim) == (other.len, other.digest, other.claim)
    }
}

/// What the bytes of a table sent hold: the table's edit count and the claim.
type Holds = (u64, Option<crate::table::Claim>);

impl PartialEq for LastHeard {
    fn eq(&self, other: &Self) -> bool {
        self.from == other.from && self.last == other.last && self.claims == other.claims
    }
}

/// A sender as one number, ordered by role, then id.
fn sender_key(a: AgentRef) -> u32 {
    (a.role as u32) << 16 | u32::from(a.id)
}

/// A neighbour's claim to work in a spot (see [`crate::table::Claim`]): the spot as the
/// sender's row describes it, and since when.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpotClaim {
    pub color: crate::scenario::Color,
    pub center: [f64; 2],
    pub since: u64,
}

impl LastHeard {
    /// `table` (with the sender's claim, if it works in a spot) encoded into the spare buffer
    /// (PAPER M4's flood).
    pub fn encode(&mut self, table: &Table, claim: Option<crate::table::Claim>) -> Vec<u8> {
        let mut bytes = std::mem::take(&mut self.spare);
        let now = (table.edits(), claim);
        if self.spare_holds.take() == Some(now) {
            if cfg!(debug_assertions) {
                table.encode_into(&mut self.check, claim);
                assert_eq!(bytes, self.check, "the table changed and its edit count did not");
            }
        } else {
            table.encode_into(&mut bytes, claim);
            self.encoded += 1;
        }
        self.sending = Some((now, (bytes.as_ptr() as usize, bytes.len())));
        bytes
    }

    /// The senders heard in the last merge and their claims, in sender order.
    pub fn claims(&self) -> &[(AgentRef, Option<SpotClaim>)] {
        &self.claims
    }

    /// Room for every one of `agents` as a sender, so that a neighbour heard for the first
    /// time costs no allocation.
    fn reserve_senders(&mut self, agents: &[AgentRef]) {
        self.from.reserve(agents.len());
        self.last.reserve(agents.len());
        self.claims.reserve(agents.len());
    }

    /// Room to decode and encode tables of `rows` rows without allocating (a row is at most
    /// 40 bytes on the wire).
    fn reserve_rows(&mut self, rows: usize) {
        self.rows.reserve(rows);
        self.covered.reserve(rows);
        self.spare.reserve(16 + 40 * rows);
        if cfg!(debug_assertions) {
            self.check.reserve(16 + 40 * rows);
        }
    }

    /// Tables encoded so far: floods that sent an unchanged table again are not counted.
    pub fn encoded(&self) -> u64 {
        self.encoded
    }

    /// Keep a message's buffer for the next flood, and its bytes if it is the one last sent
    /// (a caller that put other bytes in the action, as the hostile test agent does, gets them
    /// encoded over).
    fn recycle(&mut self, bytes: Vec<u8>) {
        let sent = self.sending.take();
        if bytes.capacity() > self.spare.capacity() {
            let here = (bytes.as_ptr() as usize, bytes.len());
            self.spare_holds = sent.filter(|&(_, at)| at == here).map(|(holds, _)| holds);
            self.spare = bytes;
        }
    }

    /// What `from` sent last, if we heard it.
    fn last_of(&self, from: AgentRef) -> Option<LastTable> {
        self.from.binary_search(&sender_key(from)).ok().map(|i| self.last[i])
    }

    fn remember(&mut self, from: AgentRef, table: LastTable) {
        let key = sender_key(from);
        match self.from.binary_search(&key) {
            Ok(i) => self.last[i] = table,
            Err(i) => {
                self.from.insert(i, key);
                self.last.insert(i, table);
            }
        }
    }
}

/// PAPER M3: merge every table in `inbox` into `table`, in sender order, by the paper's hop
/// rule. Payloads that do not decode are counted in `invalid` and otherwise ignored.
pub fn merge_inbox(table: &mut Table, inbox: Inbox<'_>, last: &mut LastHeard, invalid: &mut u16) -> Heard {
    merge_inbox_with(table, inbox, last, invalid, Listen::default())
}

/// [`merge_inbox`] as `listen` says: with its hop rule, and telling whether a sender's table
/// lacks something of ours.
pub fn merge_inbox_with(
    table: &mut Table,
    inbox: Inbox<'_>,
    last: &mut LastHeard,
    invalid: &mut u16,
    listen: Listen,
) -> Heard {
    let mut heard = Heard::default();
    last.claims.clear();
    for m in inbox.iter() {
        let (len, digest) = (m.bytes.len(), m.digest);
        let before = last.last_of(m.from);
        // A table heard before is passed over, unless we must tell whether it lacks something
        // of ours and our table changed since we last judged it (see `LastTable::judged`).
        if let Some(t) = before.filter(|t| (t.len, t.digest) == (len, digest))
            && (!listen.differences || t.judged == Some(table.edits()))
        {
            heard.from_station |= m.from.role == Role::Station;
            last.claims.push((m.from, t.claim));
            continue;
        }
        // In process the receivers of a message share its decoding and its sender's history;
        // an agent process decodes into its own buffer and merges every row.
        let mut own = std::mem::take(&mut last.rows);
        let received = match m.shared {
            Some(shared) => shared.get(m.bytes),
            None => {
                let claim = crate::table::decode_into(m.bytes, &mut own).ok();
                crate::table::Received { claim, rows: own.as_slice(), since: None }
            }
        };
        // Rows unchanged since the sender's message we merged last (of the same history, with
        // no centre of ours moved since) are passed over.
        let moves = table.moves();
        let after = before
            .and_then(|t| t.merged)
            .zip(received.since)
            .filter(|(g, s)| g.history == s.history && g.moves == moves)
            .map(|(g, _)| g.seq);
        let rows = received.rows;
        let merged = received.since.map(|s| Merged { history: s.history, seq: s.seq, moves });
        let out = received.claim.map(|claim| {
            let spot = claim
                .and_then(|c| rows.get(usize::from(c.row)).map(|r| (r, c.since)))
                .map(|(r, since)| SpotClaim { color: r.color, center: r.center(), since });
            let outcome = match (received.since, after) {
                (Some(since), Some(after)) => table.merge_changed(rows, since.rows, after, listen.hops),
                _ => table.merge_by(rows, listen.hops),
            };
            // After the merge every row received is in our table as new as it: what the
            // sender lacks is what it did not send.
            let lacked = listen.differences && table.lacks(rows, &mut last.covered);
            (outcome, spot, lacked)
        });
        own.clear();
        last.rows = own;
        match out {
            Some((out, claim, lacked)) => {
                let judged = listen.differences.then(|| table.edits());
                last.remember(m.from, LastTable { len, digest, claim, merged, judged });
                last.claims.push((m.from, claim));
                heard.added += out.added;
                heard.replaced += out.replaced;
                heard.from_station |= m.from.role == Role::Station;
                heard.stale |= lacked;
            }
            None => *invalid = invalid.saturating_add(1),
        }
    }
    heard
}

/// PAPER M4: is it agent `id`'s turn to flood its table at `tick`? Staggered by id so that
/// neighbours do not all transmit in the same tick.
pub fn flood_due(tick: u64, id: u16, period_ticks: u64) -> bool {
    (tick + u64::from(id)).is_multiple_of(period_ticks.max(1))
}

/// One agent's controller, whatever its role.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Agent {
    Worker(Box<Worker>),
    Courier(Box<Courier>),
    Station(Box<Station>),
}

impl Agent {
    /// The controller for `agent` under `method`, with its own random stream from the seed.
    pub fn new(scenario: &Scenario, method: Method, agent: AgentRef) -> Self {
        let seed = scenario.framework.seed;
        let id = u64::from(agent.id);
        let mut a = match agent.role {
            Role::Worker => Agent::Worker(Box::new(Worker::new(
                WorkerParams::new(scenario, method, agent.id),
                scenario.initial_color(agent.id),
                Rng::stream(seed, stream::WORKER, id),
            ))),
            Role::Courier => Agent::Courier(Box::new(Courier::new(
                CourierParams::new(scenario, method, agent.id),
                Rng::stream(seed, stream::COURIER, id),
            ))),
            Role::Station => Agent::Station(Box::new(Station::new(StationParams::new(scenario, agent.id)))),
        };
        a.heard_mut().reserve_senders(&scenario.agent_list(method));
        // Every spot of the arena, and as many again for estimates a robot takes for others.
        a.table_mut().reserve(2 * scenario.spots.len());
        a.heard_mut().reserve_rows(2 * scenario.spots.len());
        a
    }

    pub fn step(&mut self, sensors: &Sensors, inbox: Inbox<'_>) -> Action {
        match self {
            Agent::Worker(w) => w.step(sensors, inbox),
            Agent::Courier(c) => c.step(sensors, inbox),
            Agent::Station(s) => s.step(sensors, inbox),
        }
    }

    /// [`Self::step`] into `out`, giving the controller back the buffer of the message `out`
    /// held (the last one it sent), so that flooding allocates nothing in steady state. The
    /// buffer that comes back where the last message was sent from, of its length, is taken to
    /// hold those bytes still (an unchanged table is sent again as it is): a caller that puts
    /// other bytes in `out.message` must put them in a buffer of its own, not in that one.
    pub fn step_into(&mut self, sensors: &Sensors, inbox: Inbox<'_>, out: &mut Action) {
        if let Some(bytes) = out.message.take() {
            self.heard_mut().recycle(bytes);
        }
        *out = self.step(sensors, inbox);
    }

    fn heard_mut(&mut self) -> &mut LastHeard {
        match self {
            Agent::Worker(w) => &mut w.heard,
            Agent::Courier(c) => &mut c.heard,
            Agent::Station(s) => &mut s.heard,
        }
    }

    fn table_mut(&mut self) -> &mut Table {
        match self {
            Agent::Worker(w) => &mut w.table,
            Agent::Courier(c) => &mut c.table,
            Agent::Station(s) => &mut s.table,
        }
    }

    pub fn table(&self) -> &Table {
        match self {
            Agent::Worker(w) => &w.table,
            Agent::Courier(c) => &c.table,
            Agent::Station(s) => &s.table,
        }
    }
}

#[cfg(test)]
mod tests;
