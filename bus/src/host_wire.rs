//! What travels over zenoh between the launcher's bridge and a host (`docs/hosts.md`), and under
//! which keys (the zenoh side itself is `chapar-host`'s; these are plain bytes, fuzzed). Every key of a run is scoped by the run's id; messages are bincode, decoded with
//! a size limit and never trusted (a bad one is refused with a reason, never a panic).

use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// Largest message accepted (a frame of the largest swarm is a few MB).
pub const MAX_MESSAGE: usize = 256 << 20;

/// The key a host answers start requests on (queryable).
pub fn start_key(host: &str) -> String {
    format!("chapar/host/{host}/start")
}

/// The bench's echo: a host sends back every message put here (`chapar-host rtt`).
pub fn echo_key(host: &str) -> String {
    format!("chapar/host/{host}/echo")
}

/// Where a host's echoes come back.
pub fn echoed_key(host: &str) -> String {
    format!("chapar/host/{host}/echoed")
}

/// The liveliness token a host holds while its `chapar-host serve` runs.
pub fn host_token(host: &str) -> String {
    format!("chapar/host/{host}/alive")
}

/// The liveliness token the bridge holds while the run's world is there.
pub fn world_token(run: &str) -> String {
    format!("chapar/run/{run}/world")
}

/// The liveliness token a host holds while it serves the run.
pub fn serving_token(run: &str, host: &str) -> String {
    format!("chapar/run/{run}/host/{host}")
}

/// Every host's serving token of the run.
pub fn serving_tokens(run: &str) -> String {
    format!("chapar/run/{run}/host/*")
}

/// The run's frames, as the world wrote them (the bridge puts, every host subscribes).
pub fn frame_key(run: &str) -> String {
    format!("chapar/run/{run}/frame")
}

/// A host's answers to the run's frames (the host puts, the bridge subscribes).
pub fn answers_key(run: &str, host: &str) -> String {
    format!("chapar/run/{run}/answers/{host}")
}

/// Every host's answers of the run.
pub fn all_answers(run: &str) -> String {
    format!("chapar/run/{run}/answers/*")
}

/// The last chunk of a key: the host of a serving token or an answers key.
pub fn last_chunk(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or(key)
}

/// One agent a host is to start.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Placed {
    /// Its record in every frame.
    pub index: u32,
    /// `worker:3`, `courier:1`, `station:2`.
    pub agent: String,
    /// A worker's initial colour (`green`, `black`).
    pub color: Option<String>,
    /// Its behaviour (`controller` in every real run; test hooks otherwise).
    pub behaviour: String,
}

/// The launcher's bridge asks a host to start its share of a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StartRun {
    /// The chapar protocol of the bridge (`PROTOCOL_VERSION`); a host of another refuses.
    pub protocol: u16,
    pub run: String,
    /// The scenario file's text (the host has no copy of it).
    pub scenario_toml: String,
    pub method: String,
    pub seed: u64,
    /// How many agents the run has in all (every frame holds them all).
    pub agents_total: u32,
    pub agents: Vec<Placed>,
    /// The world's reply deadline for a silent agent, ms (the host gives up on one at half).
    pub reply_deadline_ms: u64,
    /// How long the host waits for its agents to join, ms.
    pub startup_timeout_ms: u64,
}

/// A host's answer to [`StartRun`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum Started {
    /// Its agents have joined (those listed died before they could); it now follows the frames.
    Ready { never_joined: Vec<u32> },
    /// It cannot serve the run, and why.
    Refused { reason: String },
}

/// A host's answers to one frame.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HostAnswers {
    /// The frame's tick.
    pub tick: u64,
    /// Whether the frame was the last one (the answers are the agents' goodbyes).
    pub over: bool,
    /// Each answering agent's index and its answer, as it encoded it.
    pub actions: Vec<(u32, Vec<u8>)>,
    /// Agents whose process the host saw end.
    pub dead: Vec<u32>,
    /// The host's last message for this frame (answers travel on as they come: a silent
    /// agent does not hold back the others').
    pub last: bool,
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE>()
}

/// Encode a message.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    // Encoding our own plain structs into a vector cannot fail.
    bincode::serde::encode_to_vec(msg, config()).unwrap_or_default()
}

/// Decode a message; the whole payload must be one message.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let (msg, used) = bincode::serde::decode_from_slice(bytes, config()).map_err(|e| e.to_string())?;
    if used != bytes.len() {
        return Err(format!("{} bytes after the message", bytes.len() - used));
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_read_back_as_written_and_garbage_is_refused() {
        let a = HostAnswers { tick: 7, over: false, actions: vec![(3, vec![1, 2, 3])], dead: vec![5], last: true };
        let bytes = encode(&a);
        assert_eq!(decode::<HostAnswers>(&bytes), Ok(a));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode::<HostAnswers>(&longer).is_err());
        assert!(decode::<HostAnswers>(&bytes[..bytes.len() - 1]).is_err());
        assert!(decode::<Started>(&[9, 9, 9]).is_err());
        // A length far past the limit is refused without allocating it.
        assert!(decode::<HostAnswers>(&[0, 0, 0xfc, 0xff, 0xff, 0xff, 0x7f]).is_err());
    }

    #[test]
    fn keys_are_scoped_by_run_and_host() {
        assert_eq!(frame_key("r1"), "chapar/run/r1/frame");
        assert_eq!(answers_key("r1", "lab2"), "chapar/run/r1/answers/lab2");
        assert_eq!(last_chunk(&answers_key("r1", "lab2")), "lab2");
        assert_eq!(last_chunk(&serving_token("r1", "b")), "b");
        assert_ne!(frame_key("r1"), frame_key("r2"));
    }
}
