//! Byte layouts of what crosses the bus: the world's frame (sensors and radio inboxes of every
//! agent, all messages of the tick, once) and an agent's action. Plain little-endian records at
//! fixed offsets, so an agent reads its own record and its messages in place in shared memory,
//! without decoding anybody else's. Readers check every offset and length: malformed bytes give
//! an error, never a panic.
//!
//! Frame:
//! ```text
//! header   magic u32 | version u16 | flags u16 (1 = run over) | tick u64 | agents u32 | messages u32 | inbox entries u32 | 0 u32
//! agents   per agent, AGENT_REC bytes: proximity 8 x f64 | gps 2 x f64 | compass f64 | energy f64 |
//!          ground u8 (0 none, 1 black, 2 green) | alive u8 | 0 u16 | inbox start u32 | inbox len u32 | 0 u32
//! inboxes  u32 message indices, each agent's run in sender order
//! messages per message: role u8 | 0 u8 | id u16 | offset u32 | len u32 | digest u64 (of the payload)
//! bytes    the payloads
//! ```
//! Action: `tick u64 | left f64 | right f64 | status u8 | found u8 | invalid u16 | len u32 (u32::MAX: none) | color u32 (0 none, 1 + code) | trip u8 (0 none, 1 spot, 2 charger, 3 station) | abandon u8 (0 none, 1 redirected, 2 deadline) | 0 u16 | goal x f64 | goal y f64 | payload`.

use chapar_core::scenario::{AgentRef, Color, Role};
use chapar_core::world::{Abandon, Action, InboxSource, MsgRef, Sensors, Status, Trip, TripKind};

pub const FRAME_MAGIC: u32 = 0x4348_4652;
/// The version of the whole protocol (frame, action, hello; `docs/protocol.md`). Version 1 had
/// no hello layout of its own; 2 added it and the trip in the action; 3 the world's digest of
/// each message in its record.
pub const PROTOCOL_VERSION: u16 = 3;
/// The frame header's version field: the protocol's.
pub const FRAME_VERSION: u16 = PROTOCOL_VERSION;
/// An agent's start-up hello: `HELLO_TICK u64 | HELLO_MAGIC u32 | protocol version u16 | 0 u16`.
/// This layout never changes between protocol versions, so that a world can always tell an
/// agent of another version from a broken one.
pub const HELLO_MAGIC: u32 = 0x4f4c_4548;
pub const HELLO_LEN: usize = 16;
pub const HEADER: usize = 32;
pub const AGENT_REC: usize = 120;
pub const MSG_REC: usize = 20;
pub const ACTION_HEADER: usize = 56;
/// The tick an agent puts in its start-up "hello".
pub const HELLO_TICK: u64 = u64::MAX;
/// The tick an agent answers the world's last frame ("run over") with, just before it exits.
pub const BYE_TICK: u64 = u64::MAX - 1;
const FLAG_OVER: u16 = 1;
const NO_MESSAGE: u32 = u32::MAX;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("buffer of {0} bytes is too short")]
    Short(usize),
    #[error("bad magic")]
    Magic,
    #[error("protocol version {got}, expected {want} (docs/protocol.md)")]
    Version { got: u16, want: u16 },
    #[error("{0} out of bounds")]
    Bounds(&'static str),
    #[error("bad {0}")]
    Field(&'static str),
}

fn put_u16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_le_bytes());
}
fn put_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}
fn put_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
fn put_f64(b: &mut [u8], at: usize, v: f64) {
    put_u64(b, at, v.to_bits());
}

fn get<const N: usize>(b: &[u8], at: usize) -> Result<[u8; N], WireError> {
    b.get(at..at + N).and_then(|s| s.try_into().ok()).ok_or(WireError::Short(b.len()))
}
fn get_u16(b: &[u8], at: usize) -> Result<u16, WireError> {
    get::<2>(b, at).map(u16::from_le_bytes)
}
fn get_u32(b: &[u8], at: usize) -> Result<u32, WireError> {
    get::<4>(b, at).map(u32::from_le_bytes)
}
fn get_u64(b: &[u8], at: usize) -> Result<u64, WireError> {
    get::<8>(b, at).map(u64::from_le_bytes)
}
fn get_f64(b: &[u8], at: usize) -> Result<f64, WireError> {
    get_u64(b, at).map(f64::from_bits)
}

fn role_code(r: Role) -> u8 {
    match r {
        Role::Worker => 0,
        Role::Courier => 1,
        Role::Station => 2,
    }
}

fn role_of(c: u8) -> Result<Role, WireError> {
    match c {
        0 => Ok(Role::Worker),
        1 => Ok(Role::Courier),
        2 => Ok(Role::Station),
        _ => Err(WireError::Field("role")),
    }
}

/// What goes into one frame: the runner's frame of the tick.
pub use chapar_core::runner::Frame as FrameParts;

/// A frame's byte layout: its size and its encoding.
pub trait FrameLayout {
    /// The size of the encoded frame.
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        false
    }
    /// Encode into `buf`, which must be exactly `self.len()` bytes.
    fn write(&self, buf: &mut [u8]);
}

fn inbox_entries(f: &FrameParts<'_>) -> usize {
    (0..f.sensors.len()).map(|i| f.delivery.inbox.get(i).map_or(0, Vec::len)).sum()
}

impl FrameLayout for FrameParts<'_> {
    fn len(&self) -> usize {
        HEADER
            + self.sensors.len() * AGENT_REC
            + 4 * inbox_entries(self)
            + self.delivery.messages.len() * MSG_REC
            + self.delivery.messages.iter().map(|m| m.bytes.len()).sum::<usize>()
    }

    fn write(&self, buf: &mut [u8]) {
        let n = self.sensors.len();
        let entries = inbox_entries(self);
        let m = self.delivery.messages.len();
        put_u32(buf, 0, FRAME_MAGIC);
        put_u16(buf, 4, FRAME_VERSION);
        put_u16(buf, 6, if self.over { FLAG_OVER } else { 0 });
        put_u64(buf, 8, self.tick);
        put_u32(buf, 16, n as u32);
        put_u32(buf, 20, m as u32);
        put_u32(buf, 24, entries as u32);
        put_u32(buf, 28, 0);
        let inbox_at = HEADER + n * AGENT_REC;
        let msgs_at = inbox_at + 4 * entries;
        let bytes_at = msgs_at + m * MSG_REC;
        let mut entry = 0usize;
        for (i, s) in self.sensors.iter().enumerate() {
            let at = HEADER + i * AGENT_REC;
            for (k, p) in s.proximity_m.iter().enumerate() {
                put_f64(buf, at + 8 * k, *p);
            }
            put_f64(buf, at + 64, s.gps_m[0]);
            put_f64(buf, at + 72, s.gps_m[1]);
            put_f64(buf, at + 80, s.compass_rad);
            put_f64(buf, at + 88, s.energy_ticks);
            buf[at + 96] = match s.ground {
                None => 0,
                Some(Color::Black) => 1,
                Some(Color::Green) => 2,
            };
            buf[at + 97] = u8::from(self.alive.get(i).copied().unwrap_or(false));
            put_u16(buf, at + 98, 0);
            let inbox = self.delivery.inbox.get(i).map_or(&[][..], Vec::as_slice);
            put_u32(buf, at + 100, entry as u32);
            put_u32(buf, at + 104, inbox.len() as u32);
            put_u32(buf, at + 108, 0);
            put_u64(buf, at + 112, 0);
            for &idx in inbox {
                put_u32(buf, inbox_at + 4 * entry, idx);
                entry += 1;
            }
        }
        let mut off = bytes_at;
        for (k, msg) in self.delivery.messages.iter().enumerate() {
            let at = msgs_at + k * MSG_REC;
            buf[at] = role_code(msg.from.role);
            buf[at + 1] = 0;
            put_u16(buf, at + 2, msg.from.id);
            put_u32(buf, at + 4, off as u32);
            put_u32(buf, at + 8, msg.bytes.len() as u32);
            put_u64(buf, at + 12, msg.digest);
            buf[off..off + msg.bytes.len()].copy_from_slice(&msg.bytes);
            off += msg.bytes.len();
        }
    }
}

/// A received frame, read in place.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    buf: &'a [u8],
    pub tick: u64,
    pub over: bool,
    agents: usize,
    messages: usize,
    entries: usize,
}

impl<'a> FrameView<'a> {
    pub fn parse(buf: &'a [u8]) -> Result<Self, WireError> {
        if get_u32(buf, 0)? != FRAME_MAGIC {
            return Err(WireError::Magic);
        }
        let version = get_u16(buf, 4)?;
        if version != FRAME_VERSION {
            return Err(WireError::Version { got: version, want: FRAME_VERSION });
        }
        let over = get_u16(buf, 6)? & FLAG_OVER != 0;
        let tick = get_u64(buf, 8)?;
        let agents = get_u32(buf, 16)? as usize;
        let messages = get_u32(buf, 20)? as usize;
        let entries = get_u32(buf, 24)? as usize;
        let need = HEADER as u128
            + agents as u128 * AGENT_REC as u128
            + 4 * entries as u128
            + messages as u128 * MSG_REC as u128;
        if need > buf.len() as u128 {
            return Err(WireError::Short(buf.len()));
        }
        Ok(FrameView { buf, tick, over, agents, messages, entries })
    }

    pub fn agents(&self) -> usize {
        self.agents
    }

    fn rec(&self, i: usize) -> Result<usize, WireError> {
        if i >= self.agents {
            return Err(WireError::Bounds("agent index"));
        }
        Ok(HEADER + i * AGENT_REC)
    }

    pub fn alive(&self, i: usize) -> Result<bool, WireError> {
        let at = self.rec(i)?;
        Ok(self.buf[at + 97] != 0)
    }

    pub fn sensors(&self, i: usize) -> Result<Sensors, WireError> {
        let at = self.rec(i)?;
        let b = self.buf;
        let mut proximity_m = [0.0; 8];
        for (k, p) in proximity_m.iter_mut().enumerate() {
            *p = get_f64(b, at + 8 * k)?;
        }
        let ground = match b[at + 96] {
            0 => None,
            1 => Some(Color::Black),
            2 => Some(Color::Green),
            _ => return Err(WireError::Field("ground")),
        };
        Ok(Sensors {
            tick: self.tick,
            proximity_m,
            ground,
            gps_m: [get_f64(b, at + 64)?, get_f64(b, at + 72)?],
            compass_rad: get_f64(b, at + 80)?,
            energy_ticks: get_f64(b, at + 88)?,
        })
    }

    /// Agent `i`'s inbox, checked: every index and every payload it points to is in bounds.
    /// Nothing is copied or collected: the messages are read from the frame when asked for.
    pub fn inbox(&self, i: usize) -> Result<FrameInbox<'a>, WireError> {
        let at = self.rec(i)?;
        let start = get_u32(self.buf, at + 100)? as usize;
        let len = get_u32(self.buf, at + 104)? as usize;
        if start.checked_add(len).is_none_or(|e| e > self.entries) {
            return Err(WireError::Bounds("inbox"));
        }
        let inbox_at = HEADER + self.agents * AGENT_REC;
        let inbox = FrameInbox {
            buf: self.buf,
            indices_at: inbox_at + 4 * start,
            msgs_at: inbox_at + 4 * self.entries,
            messages: self.messages,
            len,
        };
        for k in 0..len {
            inbox.entry(k)?;
        }
        Ok(inbox)
    }
}

/// An agent's inbox pointing into a frame (checked when made).
#[derive(Debug, Clone, Copy)]
pub struct FrameInbox<'a> {
    buf: &'a [u8],
    indices_at: usize,
    msgs_at: usize,
    messages: usize,
    len: usize,
}

impl<'a> FrameInbox<'a> {
    fn entry(&self, k: usize) -> Result<MsgRef<'a>, WireError> {
        let idx = get_u32(self.buf, self.indices_at + 4 * k)? as usize;
        if idx >= self.messages {
            return Err(WireError::Bounds("message index"));
        }
        let m = self.msgs_at + idx * MSG_REC;
        let role = role_of(get::<1>(self.buf, m)?[0])?;
        let id = get_u16(self.buf, m + 2)?;
        let off = get_u32(self.buf, m + 4)? as usize;
        let n = get_u32(self.buf, m + 8)? as usize;
        let bytes = off.checked_add(n).and_then(|e| self.buf.get(off..e)).ok_or(WireError::Bounds("payload"))?;
        Ok(MsgRef { from: AgentRef { role, id }, bytes, digest: get_u64(self.buf, m + 12)?, shared: None })
    }
}

impl InboxSource for FrameInbox<'_> {
    fn count(&self) -> usize {
        self.len
    }
    fn message(&self, k: usize) -> MsgRef<'_> {
        // Every entry was checked when the inbox was made; an empty message is unreachable.
        self.entry(k).unwrap_or(MsgRef {
            from: AgentRef { role: Role::Worker, id: 0 },
            bytes: &[],
            digest: 0,
            shared: None,
        })
    }
}

/// A hello's flag: the agent waits on the run's wake page and counts its answers there
/// ([`crate::wake`]; `docs/protocol.md`, "Waking"). Without it (every hello of before the page,
/// and any agent that only uses the iceoryx2 events) the world wakes it and hears it by events.
pub const HELLO_WAKE_PAGE: u16 = 1;

/// A hello's flag: the agent runs on another host and this hello comes from the bridge that
/// stands in for it on the world's host (`docs/hosts.md`). The world does not kill such an agent
/// itself when it fails it: the agent's own host does, before the agent sees another frame.
pub const HELLO_BRIDGED: u16 = 2;

/// A hello's flag, with [`HELLO_BRIDGED`]: the agent this hello stands for died on its host
/// before it joined; the world fails it before the first frame, as a local agent that died
/// during start-up.
pub const HELLO_GONE: u16 = 4;

/// What a hello says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hello {
    pub version: u16,
    pub flags: u16,
}

/// Write a hello of protocol `version` with `flags` (ours: [`PROTOCOL_VERSION`],
/// [`HELLO_WAKE_PAGE`]; `buf` is [`HELLO_LEN`] bytes).
pub fn write_hello(buf: &mut [u8], version: u16, flags: u16) {
    put_u64(buf, 0, HELLO_TICK);
    put_u32(buf, 8, HELLO_MAGIC);
    put_u16(buf, 12, version);
    put_u16(buf, 14, flags);
}

/// What an agent's first sample says: `None` when it is not a hello (an action), else the
/// protocol version it speaks and its flags, or an error when it starts as a hello but is not
/// one.
pub fn read_hello(buf: &[u8]) -> Option<Result<Hello, WireError>> {
    if get_u64(buf, 0).ok()? != HELLO_TICK {
        return None;
    }
    Some(match (get_u32(buf, 8), get_u16(buf, 12), get_u16(buf, 14)) {
        (Ok(HELLO_MAGIC), Ok(version), Ok(flags)) => Ok(Hello { version, flags }),
        (Ok(_), Ok(_), Ok(_)) => Err(WireError::Magic),
        _ => Err(WireError::Short(buf.len())),
    })
}

pub fn action_len(a: &Action) -> usize {
    ACTION_HEADER + a.message.as_ref().map_or(0, Vec::len)
}

/// Encode an action for `tick` into `buf` (exactly `action_len(a)` bytes).
pub fn write_action(buf: &mut [u8], tick: u64, a: &Action) {
    put_u64(buf, 0, tick);
    put_f64(buf, 8, a.wheels_rad_s[0]);
    put_f64(buf, 16, a.wheels_rad_s[1]);
    buf[24] = a.status as u8;
    buf[25] = u8::from(a.found_spot);
    put_u16(buf, 26, a.invalid_rx);
    match &a.message {
        Some(m) => {
            put_u32(buf, 28, m.len() as u32);
            buf[ACTION_HEADER..ACTION_HEADER + m.len()].copy_from_slice(m);
        }
        None => put_u32(buf, 28, NO_MESSAGE),
    }
    put_u32(buf, 32, a.color.map_or(0, |c| u32::from(c.code()) + 1));
    buf[36] = a.trip.map_or(0, |t| t.kind as u8);
    buf[37] = a.abandon.map_or(0, |x| x as u8);
    put_u16(buf, 38, 0);
    let goal = a.trip.map_or([0.0; 2], |t| t.goal);
    put_f64(buf, 40, goal[0]);
    put_f64(buf, 48, goal[1]);
}

/// Decode an action: its tick and the action (the payload copied out).
pub fn read_action(buf: &[u8]) -> Result<(u64, Action), WireError> {
    let mut a = Action::default();
    let tick = read_action_into(buf, &mut a, &mut Vec::new())?;
    Ok((tick, a))
}

/// [`read_action`] into `out`, reusing buffers: the payload goes into the message buffer `out`
/// held, or into `spare`; an action without a message leaves its old buffer in `spare`. The
/// world decodes each agent's answer this way, so a steady-state tick copies without
/// allocating. On error `out` is left as it was.
pub fn read_action_into(buf: &[u8], out: &mut Action, spare: &mut Vec<u8>) -> Result<u64, WireError> {
    let tick = get_u64(buf, 0)?;
    let wheels_rad_s = [get_f64(buf, 8)?, get_f64(buf, 16)?];
    let status = Status::from_code(get::<1>(buf, 24)?[0]).ok_or(WireError::Field("status"))?;
    let found_spot = get::<1>(buf, 25)?[0] != 0;
    let invalid_rx = get_u16(buf, 26)?;
    let len = get_u32(buf, 28)?;
    let color = match get_u32(buf, 32)? {
        0 => None,
        c => Some(
            Color::from_code(u8::try_from(c - 1).map_err(|_| WireError::Field("color"))?)
                .ok_or(WireError::Field("color"))?,
        ),
    };
    let trip = match get::<1>(buf, 36)?[0] {
        0 => None,
        k => {
            let kind = TripKind::from_code(k).ok_or(WireError::Field("trip"))?;
            let goal = [get_f64(buf, 40)?, get_f64(buf, 48)?];
            if !goal.iter().all(|v| v.is_finite()) {
                return Err(WireError::Field("trip goal"));
            }
            Some(Trip { kind, goal })
        }
    };
    let abandon = match get::<1>(buf, 37)?[0] {
        0 => None,
        k => Some(Abandon::from_code(k).ok_or(WireError::Field("abandon"))?),
    };
    let payload = if len == NO_MESSAGE {
        None
    } else {
        let end = ACTION_HEADER.checked_add(len as usize).ok_or(WireError::Bounds("payload"))?;
        Some(buf.get(ACTION_HEADER..end).ok_or(WireError::Bounds("payload"))?)
    };
    let old = out.message.take();
    let message = match payload {
        Some(p) => {
            let mut m = old.unwrap_or_else(|| std::mem::take(spare));
            m.clear();
            // Room for the sender's table to grow by a few rows without a new buffer.
            m.reserve(2 * p.len());
            m.extend_from_slice(p);
            Some(m)
        }
        None => {
            if let Some(m) = old
                && m.capacity() > spare.capacity()
            {
                *spare = m;
            }
            None
        }
    };
    *out = Action { wheels_rad_s, status, message, found_spot, invalid_rx, color, trip, abandon };
    Ok(tick)
}

#[cfg(test)]
mod tests {
    use super::*;
    use chapar_core::world::{Delivery, Inbox, Message};

    fn sensors(i: usize) -> Sensors {
        Sensors {
            tick: 7,
            proximity_m: [0.01 * i as f64; 8],
            ground: if i.is_multiple_of(2) { Some(Color::Green) } else { None },
            gps_m: [i as f64, 2.0 * i as f64],
            compass_rad: -0.5,
            energy_ticks: 99.0,
        }
    }

    #[test]
    fn frame_round_trip_reads_each_agent_in_place() {
        let s: Vec<Sensors> = (0..3).map(sensors).collect();
        let alive = [true, false, true];
        let from = |id| AgentRef { role: Role::Worker, id };
        let delivery = Delivery {
            histories: Default::default(),
            messages: vec![Message::new(from(1), b"abc".to_vec()), Message::new(from(3), b"zz".to_vec())],
            inbox: vec![vec![1], vec![], vec![0, 1]],
        };
        let parts = FrameParts { tick: 7, over: false, sensors: &s, alive: &alive, delivery: &delivery };
        let mut buf = vec![0u8; parts.len()];
        parts.write(&mut buf);
        let v = FrameView::parse(&buf).expect("parses");
        assert_eq!((v.tick, v.over, v.agents()), (7, false, 3));
        for i in 0..3 {
            assert_eq!(v.sensors(i).expect("sensors"), s[i]);
            assert_eq!(v.alive(i).expect("alive"), alive[i]);
        }
        let inbox = v.inbox(2).expect("inbox");
        let got: Vec<(u16, Vec<u8>, u64)> =
            Inbox::new(&inbox).iter().map(|m| (m.from.id, m.bytes.to_vec(), m.digest)).collect();
        let d = chapar_core::radio::digest;
        assert_eq!(
            got,
            vec![(1, b"abc".to_vec(), d(b"abc")), (3, b"zz".to_vec(), d(b"zz"))],
            "the world's digests too"
        );
        assert_eq!(v.inbox(1).expect("inbox").count(), 0);
        assert!(v.inbox(3).is_err());
    }

    #[test]
    fn frame_is_exactly_its_records_and_roles_survive() {
        // Encoded length, counted by hand: the header, one record per agent, one u32 per inbox
        // entry, one record per message and the payload bytes; nothing more.
        let s: Vec<Sensors> = (0..2).map(sensors).collect();
        let alive = [true, true];
        let delivery = Delivery {
            histories: Default::default(),
            messages: vec![
                Message::new(AgentRef { role: Role::Courier, id: 4 }, b"hello".to_vec()),
                Message::new(AgentRef { role: Role::Station, id: 2 }, b"xyz".to_vec()),
                Message::new(AgentRef { role: Role::Worker, id: 0 }, Vec::new()),
            ],
            inbox: vec![vec![0, 1, 2], vec![1]],
        };
        let parts = FrameParts { tick: 3, over: true, sensors: &s, alive: &alive, delivery: &delivery };
        assert!(!parts.is_empty());
        assert_eq!(parts.len(), HEADER + 2 * AGENT_REC + 4 * 4 + 3 * MSG_REC + 8);
        assert_eq!(parts.len(), 32 + 240 + 16 + 60 + 8);
        let mut buf = vec![0u8; parts.len()];
        parts.write(&mut buf);
        let v = FrameView::parse(&buf).expect("parses");
        assert!(v.over);
        let inbox = v.inbox(0).expect("inbox");
        let got: Vec<AgentRef> = Inbox::new(&inbox).iter().map(|m| m.from).collect();
        assert_eq!(
            got,
            [(Role::Courier, 4), (Role::Station, 2), (Role::Worker, 0)].map(|(role, id)| AgentRef { role, id })
        );
    }

    #[test]
    fn a_hello_says_its_version_and_is_told_from_an_action() {
        let mut buf = [0u8; HELLO_LEN];
        write_hello(&mut buf, PROTOCOL_VERSION, HELLO_WAKE_PAGE);
        assert_eq!(read_hello(&buf), Some(Ok(Hello { version: PROTOCOL_VERSION, flags: HELLO_WAKE_PAGE })));
        assert_eq!(&buf[12..], &[3, 0, 1, 0], "version, then flags, little-endian");
        put_u16(&mut buf, 12, 7);
        assert_eq!(
            read_hello(&buf),
            Some(Ok(Hello { version: 7, flags: 1 })),
            "another version is read, not refused here"
        );
        write_hello(&mut buf, PROTOCOL_VERSION, 0);
        assert_eq!(
            read_hello(&buf),
            Some(Ok(Hello { version: PROTOCOL_VERSION, flags: 0 })),
            "a hello of before the page"
        );
        assert_eq!(read_hello(&buf[..15]), Some(Err(WireError::Short(15))), "the flags cut off");
        put_u32(&mut buf, 8, 0x1234);
        assert_eq!(read_hello(&buf), Some(Err(WireError::Magic)));
        assert_eq!(read_hello(&buf[..10]), Some(Err(WireError::Short(10))));
        let a = Action::default();
        let mut act = vec![0u8; action_len(&a)];
        write_action(&mut act, 5, &a);
        assert_eq!(read_hello(&act), None, "an action is not a hello");
        assert_eq!(read_hello(&[1, 2]), None);
    }

    #[test]
    fn hello_and_bye_are_different_ticks_no_run_reaches() {
        assert_ne!(HELLO_TICK, BYE_TICK);
        assert!(BYE_TICK > u64::from(u32::MAX));
    }

    /// `len` zero bytes that start as a frame of this version: its header, nothing counted.
    fn header(len: usize) -> Vec<u8> {
        let mut buf = vec![0u8; len];
        put_u32(&mut buf, 0, FRAME_MAGIC);
        put_u16(&mut buf, 4, FRAME_VERSION);
        buf
    }

    #[test]
    fn frame_parse_rejects_garbage_without_panicking() {
        assert!(FrameView::parse(&[]).is_err());
        assert!(FrameView::parse(&[0u8; 64]).is_err());
        let mut buf = header(HEADER);
        put_u32(&mut buf, 16, 1_000_000);
        assert!(FrameView::parse(&buf).is_err(), "claims more agents than bytes");
        put_u32(&mut buf, 16, 0);
        assert!(FrameView::parse(&buf).is_ok(), "an empty frame");
        put_u16(&mut buf, 4, FRAME_VERSION + 1);
        assert_eq!(
            FrameView::parse(&buf).err(),
            Some(WireError::Version { got: FRAME_VERSION + 1, want: FRAME_VERSION }),
            "right magic, another version"
        );
        // Ten inbox entries need forty bytes past the header; twenty are not enough.
        let mut buf = header(HEADER + 20);
        put_u32(&mut buf, 24, 10);
        assert_eq!(FrameView::parse(&buf).err(), Some(WireError::Short(HEADER + 20)));
        put_u32(&mut buf, 24, 5);
        assert!(FrameView::parse(&buf).is_ok(), "five entries fit");
        // Two message records need twenty-four bytes; one fits in twenty.
        put_u32(&mut buf, 24, 0);
        put_u32(&mut buf, 20, 2);
        assert_eq!(FrameView::parse(&buf).err(), Some(WireError::Short(HEADER + 20)));
        put_u32(&mut buf, 20, 1);
        assert!(FrameView::parse(&buf).is_ok(), "one message record fits");
        // Two agents' records need 240 bytes; one fits in 120.
        let mut buf = header(HEADER + AGENT_REC);
        put_u32(&mut buf, 16, 2);
        assert_eq!(FrameView::parse(&buf).err(), Some(WireError::Short(HEADER + AGENT_REC)));
        put_u32(&mut buf, 16, 1);
        assert!(FrameView::parse(&buf).is_ok(), "one agent record fits");
    }

    #[test]
    fn action_round_trip() {
        let a = Action {
            wheels_rad_s: [1.5, -2.0],
            status: Status::Working,
            message: Some(vec![9, 8, 7]),
            found_spot: true,
            invalid_rx: 2,
            color: Some(Color::Green),
            trip: Some(Trip { kind: TripKind::Charger, goal: [0.25, 2.75] }),
            abandon: Some(Abandon::Deadline),
        };
        let mut buf = vec![0u8; action_len(&a)];
        write_action(&mut buf, 42, &a);
        assert_eq!(read_action(&buf).expect("decodes"), (42, a));
        let none = Action::default();
        let mut buf = vec![0u8; action_len(&none)];
        write_action(&mut buf, 1, &none);
        assert_eq!(read_action(&buf).expect("decodes"), (1, none));
    }

    #[test]
    fn action_rejects_garbage() {
        assert!(read_action(&[1, 2, 3]).is_err());
        let mut buf = vec![0u8; ACTION_HEADER];
        put_u32(&mut buf, 28, 1000);
        assert!(read_action(&buf).is_err(), "payload longer than the buffer");
        buf[24] = 200;
        assert!(read_action(&buf).is_err(), "unknown status");
        let mut buf = vec![0u8; ACTION_HEADER];
        put_u32(&mut buf, 28, NO_MESSAGE);
        put_u32(&mut buf, 32, 3);
        assert!(read_action(&buf).is_err(), "unknown color");
        put_u32(&mut buf, 32, 0);
        buf[36] = 9;
        assert_eq!(read_action(&buf).err(), Some(WireError::Field("trip")));
        buf[36] = 1;
        put_f64(&mut buf, 40, f64::NAN);
        assert_eq!(read_action(&buf).err(), Some(WireError::Field("trip goal")));
        put_f64(&mut buf, 40, 1.0);
        buf[37] = 5;
        assert_eq!(read_action(&buf).err(), Some(WireError::Field("abandon")));
        buf[37] = 1;
        assert!(read_action(&buf).is_ok());
    }

    proptest::proptest! {
        #[test]
        fn readers_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..600)) {
            let _ = read_action(&bytes);
            if let Ok(v) = FrameView::parse(&bytes) {
                for i in 0..v.agents().min(4) {
                    let _ = v.sensors(i);
                    let _ = v.inbox(i);
                }
            }
        }
    }
}
