//! Recordings: a run as an MCAP file with JSON channels (JSON Schema), so that Foxglove,
//! Lichtblick and the `mcap` CLI open it as they are.
//!
//! | topic           | schema         | when                        | what                         |
//! |-----------------|----------------|-----------------------------|------------------------------|
//! | `/chapar/scene` | `chapar.Scene` | once, log time 0            | arena, obstacles, spots, agents and their radio ranges |
//! | `/chapar/tick`  | `chapar.Tick`  | every tick, at its end time | poses, status, color, energy, alive; spot occupancy; radio links |
//! | `/chapar/fault` | `chapar.Fault` | the tick an agent fails     | agent index, role, id, planned |
//! | `/chapar/result`| `chapar.Result`| once, after the last tick   | the run's result JSON        |
//!
//! Log times are simulated time (tick end × control period), so the timeline in a viewer reads
//! in simulated seconds.
//!
//! The [`Tap`] does the encoding and the file writing on its own thread, so that a recording
//! costs the world's lockstep loop one snapshot copy per tick.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

use serde::{Deserialize, Serialize};

use chapar_core::scenario::Role;
use chapar_core::view::{Scene, Snapshot};

pub const TOPIC_SCENE: &str = "/chapar/scene";
pub const TOPIC_TICK: &str = "/chapar/tick";
pub const TOPIC_FAULT: &str = "/chapar/fault";
pub const TOPIC_RESULT: &str = "/chapar/result";

use crate::control::{LIVE_SCENE, LIVE_TICK};

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{file}: {reason}")]
    File { file: String, reason: String },
    #[error("{file}: not a chapar recording: {reason}")]
    Format { file: String, reason: String },
    #[error("the recording thread stopped: {0}")]
    Thread(String),
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::File { file: path.display().to_string(), reason: e.to_string() }
}

const RECT: &str = r#"{"type":"object","properties":{"min":{"type":"array","items":{"type":"number"}},"max":{"type":"array","items":{"type":"number"}}}}"#;

fn scene_schema() -> String {
    format!(
        r#"{{"title":"chapar.Scene","type":"object","properties":{{
"name":{{"type":"string"}},"method":{{"type":"string"}},"seed":{{"type":"integer"}},
"run_ticks":{{"type":"integer"}},"control_period_s":{{"type":"number"}},"arena":{RECT},
"robot_radius_m":{{"type":"number"}},"obstacles":{{"type":"array","items":{RECT}}},
"spots":{{"type":"array","items":{{"type":"object","properties":{{"id":{{"type":"integer"}},"rect":{RECT},"color":{{"type":"string"}},"capacity":{{"type":"integer"}}}}}}}},
"chargers":{{"type":"array","items":{{"type":"object","properties":{{"center":{{"type":"array","items":{{"type":"number"}}}},"radius_m":{{"type":"number"}}}}}}}},
"agents":{{"type":"array","items":{{"type":"object","properties":{{"role":{{"type":"string"}},"id":{{"type":"integer"}},"radio_range_m":{{"type":"number"}}}}}}}}}}}}"#
    )
}

const TICK_SCHEMA: &str = r#"{"title":"chapar.Tick","type":"object","properties":{
"tick":{"type":"integer"},
"agents":{"type":"array","items":{"type":"object","properties":{"role":{"type":"string"},"id":{"type":"integer"},
"x":{"type":"number"},"y":{"type":"number"},"heading":{"type":"number"},"status":{"type":"string"},
"color":{"type":["string","null"]},"energy_ticks":{"type":["number","null"]},"alive":{"type":"boolean"}}}},
"occupancy":{"type":"array","items":{"type":"integer"}},
"links":{"type":"array","items":{"type":"array","items":{"type":"integer"}}},
"faults":{"type":"array","items":{"type":"object","properties":{"agent":{"type":"integer"},"planned":{"type":"boolean"}}}}}}"#;

const FAULT_SCHEMA: &str = r#"{"title":"chapar.Fault","type":"object","properties":{"tick":{"type":"integer"},
"agent":{"type":"integer"},"role":{"type":"string"},"id":{"type":"integer"},"planned":{"type":"boolean"}}}"#;

const RESULT_SCHEMA: &str = r#"{"title":"chapar.Result","type":"object"}"#;

/// One fault message (`/chapar/fault`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub tick: u64,
    pub agent: u32,
    pub role: Role,
    pub id: u16,
    pub planned: bool,
}

/// Writes a recording, synchronously.
pub struct McapWriter {
    path: PathBuf,
    out: mcap::Writer<BufWriter<File>>,
    tick: u16,
    fault: u16,
    result: u16,
    period_ns: f64,
    buf: Vec<u8>,
    scene: Scene,
}

impl std::fmt::Debug for McapWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapWriter").field("path", &self.path).finish_non_exhaustive()
    }
}

impl McapWriter {
    pub fn create(path: &Path, scene: &Scene) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|e| file_error(path, e))?;
        let err = |e: mcap::McapError| file_error(path, e);
        let mut out = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Level 1: a third of the CPU of the default for a file about 10 % larger.
            .compression_level(1)
            // Chunks of 256 kB (about 80 ticks of the paper swarm): if the world is killed, what
            // it wrote up to its last chunk can still be read.
            .chunk_size(Some(256 * 1024))
            .profile("")
            .library(concat!("chapar ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let meta = BTreeMap::new();
        let mut channel = |name: &str, schema: &str, topic: &str| -> Result<u16, RecordError> {
            let id = out.add_schema(name, "jsonschema", schema.as_bytes()).map_err(err)?;
            out.add_channel(id, topic, "json", &meta).map_err(err)
        };
        let scene_ch = channel("chapar.Scene", &scene_schema(), TOPIC_SCENE)?;
        let tick = channel("chapar.Tick", TICK_SCHEMA, TOPIC_TICK)?;
        let fault = channel("chapar.Fault", FAULT_SCHEMA, TOPIC_FAULT)?;
        let result = channel("chapar.Result", RESULT_SCHEMA, TOPIC_RESULT)?;
        let mut w = McapWriter {
            path: path.to_path_buf(),
            out,
            tick,
            fault,
            result,
            period_ns: scene.control_period_s * 1e9,
            buf: Vec::with_capacity(4096),
            scene: scene.clone(),
        };
        let json = serde_json::to_vec(scene).map_err(|e| file_error(path, e))?;
        w.write(scene_ch, 0, 0, &json)?;
        Ok(w)
    }

    fn write(&mut self, channel_id: u16, sequence: u32, log_time: u64, data: &[u8]) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader { channel_id, sequence, log_time, publish_time: log_time };
        self.out.write_to_known_channel(&header, data).map_err(|e| file_error(&self.path, e))
    }

    fn time_of(&self, tick: u64) -> u64 {
        ((tick + 1) as f64 * self.period_ns).round() as u64
    }

    pub fn tick(&mut self, snap: &Snapshot) -> Result<(), RecordError> {
        let t = self.time_of(snap.tick);
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, snap).map_err(|e| file_error(&self.path, e))?;
        let buf = std::mem::take(&mut self.buf);
        let done = self.write(self.tick, snap.tick as u32, t, &buf);
        self.buf = buf;
        done?;
        for f in &snap.faults {
            let Some(a) = self.scene.agents.get(f.agent as usize) else { continue };
            let rec = FaultRecord { tick: snap.tick, agent: f.agent, role: a.role, id: a.id, planned: f.planned };
            let json = serde_json::to_vec(&rec).map_err(|e| file_error(&self.path, e))?;
            self.write(self.fault, snap.tick as u32, t, &json)?;
        }
        Ok(())
    }

    pub fn finish(mut self, result: Option<&str>, last_tick: u64) -> Result<(), RecordError> {
        if let Some(r) = result {
            let t = self.time_of(last_tick);
            self.write(self.result, 0, t, r.as_bytes())?;
        }
        self.out.finish().map_err(|e| file_error(&self.path, e))?;
        Ok(())
    }
}

/// Where a [`Tap`] sends what it sees.
#[derive(Debug, Default)]
pub struct TapOutputs {
    /// An MCAP file.
    pub record: Option<PathBuf>,
    /// Live lines (`S <scene>` once, then `V <tick>`) for the launcher's web viewer.
    pub live: bool,
}

type Sink = (Option<McapWriter>, u64);

/// Snapshots go to the thread in batches: one wake-up per batch rather than per tick (on two
/// cores a wake-up per tick costs the lockstep loop more than the encoding does).
const BATCH: usize = 64;
/// A batch waits at most this long, so that a live viewer lags by no more than that.
const BATCH_WAIT: std::time::Duration = std::time::Duration::from_millis(20);

/// The recording thread: snapshots go in by a bounded channel (a slow disk slows the run down
/// rather than losing ticks) and come back empty to be filled again, so that the steady state
/// allocates nothing on the world's side.
#[derive(Debug)]
pub struct Tap {
    tx: Option<mpsc::SyncSender<Vec<Snapshot>>>,
    back: mpsc::Receiver<Vec<Snapshot>>,
    thread: Option<JoinHandle<Result<Sink, RecordError>>>,
    batch: Vec<Snapshot>,
    /// Snapshots back from the thread, to be filled again.
    spare: Vec<Snapshot>,
    /// Batch vectors back from the thread, emptied.
    empties: Vec<Vec<Snapshot>>,
    since: std::time::Instant,
}

impl Tap {
    pub fn start(scene: &Scene, outputs: TapOutputs) -> Result<Tap, RecordError> {
        let mut writer = match &outputs.record {
            Some(p) => Some(McapWriter::create(p, scene)?),
            None => None,
        };
        let live = outputs.live;
        let scene_line = if live {
            serde_json::to_string(scene).map_err(|e| RecordError::Thread(e.to_string()))?
        } else {
            String::new()
        };
        let (tx, rx) = mpsc::sync_channel::<Vec<Snapshot>>(4);
        let (back_tx, back) = mpsc::channel::<Vec<Snapshot>>();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || -> Result<Sink, RecordError> {
                let stdout = std::io::stdout();
                let mut line = Vec::with_capacity(4096);
                if live {
                    let mut out = stdout.lock();
                    let _ = writeln!(out, "{LIVE_SCENE}{scene_line}").and_then(|()| out.flush());
                }
                let mut last = 0;
                for batch in rx {
                    for snap in &batch {
                        if let Some(w) = writer.as_mut() {
                            w.tick(snap)?;
                        }
                        if live {
                            line.extend_from_slice(LIVE_TICK.as_bytes());
                            serde_json::to_writer(&mut line, snap).map_err(|e| RecordError::Thread(e.to_string()))?;
                            line.push(b'\n');
                        }
                        last = snap.tick;
                    }
                    if live {
                        let mut out = stdout.lock();
                        // The launcher may be gone; the run notices that on its own.
                        let _ = out.write_all(&line).and_then(|()| out.flush());
                        line.clear();
                    }
                    let _ = back_tx.send(batch);
                }
                Ok((writer, last))
            })
            .map_err(|e| RecordError::Thread(e.to_string()))?;
        Ok(Tap {
            tx: Some(tx),
            back,
            thread: Some(thread),
            batch: Vec::with_capacity(BATCH),
            spare: Vec::new(),
            empties: Vec::new(),
            since: std::time::Instant::now(),
        })
    }

    /// An empty snapshot to fill: one that came back from the thread, or a new one.
    pub fn blank(&mut self) -> Snapshot {
        if self.spare.is_empty() {
            for mut used in self.back.try_iter() {
                self.spare.append(&mut used);
                self.empties.push(used);
            }
        }
        self.spare.pop().unwrap_or_default()
    }

    pub fn send(&mut self, snap: Snapshot) -> Result<(), RecordError> {
        self.batch.push(snap);
        if self.batch.len() >= BATCH || self.since.elapsed() >= BATCH_WAIT {
            self.flush()?;
        }
        Ok(())
    }

    /// Hand the snapshots gathered so far to the thread now (a paused run does this, so that a
    /// live viewer shows the newest tick).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.since = std::time::Instant::now();
        if self.batch.is_empty() {
            return Ok(());
        }
        let tx = self.tx.as_ref().ok_or_else(|| RecordError::Thread("already finished".into()))?;
        let next = self.empties.pop().unwrap_or_else(|| Vec::with_capacity(BATCH));
        let full = std::mem::replace(&mut self.batch, next);
        if tx.send(full).is_err() {
            // The thread ended early: it has an error to tell.
            return Err(self.join().err().unwrap_or_else(|| RecordError::Thread("stopped".into())));
        }
        Ok(())
    }

    fn join(&mut self) -> Result<Sink, RecordError> {
        self.tx = None;
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| RecordError::Thread("panicked".into()))?,
            None => Err(RecordError::Thread("already finished".into())),
        }
    }

    /// Wait for every snapshot to be written; close the file with the run's result.
    pub fn finish(mut self, result: Option<&str>) -> Result<(), RecordError> {
        self.close(result)
    }

    fn close(&mut self, result: Option<&str>) -> Result<(), RecordError> {
        self.flush()?;
        let (writer, last) = self.join()?;
        match writer {
            Some(w) => w.finish(result, last),
            None => Ok(()),
        }
    }
}

impl Drop for Tap {
    /// A run that ends in an error still leaves a complete file of the ticks it made (without
    /// a result); `finish` has already done this on success.
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.close(None);
        }
    }
}

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub scene: Scene,
    pub ticks: Vec<Snapshot>,
    pub faults: Vec<FaultRecord>,
    /// The run's result JSON, if the run finished.
    pub result: Option<serde_json::Value>,
    /// Why the file ends early, when it does (a world that was killed leaves no footer): the
    /// ticks before that point are kept.
    pub truncated: Option<String>,
}

impl Recording {
    pub fn read(path: &Path) -> Result<Recording, RecordError> {
        let bytes = std::fs::read(path).map_err(|e| file_error(path, e))?;
        let format = |reason: String| RecordError::Format { file: path.display().to_string(), reason };
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| format(format!("not MCAP ({e})")))?;
        let (mut scene, mut ticks, mut faults, mut result, mut truncated) = (None, Vec::new(), Vec::new(), None, None);
        for msg in stream {
            let msg = match msg {
                Ok(m) => m,
                // A file cut short (its writer was killed): keep what came before.
                Err(e) if scene.is_some() && !ticks.is_empty() => {
                    truncated = Some(e.to_string());
                    break;
                }
                Err(e) => return Err(format(format!("damaged MCAP ({e})"))),
            };
            let bad = |topic: &str, e: serde_json::Error| format(format!("{topic}: {e}"));
            match msg.channel.topic.as_str() {
                TOPIC_SCENE => {
                    scene = Some(serde_json::from_slice::<Scene>(&msg.data).map_err(|e| bad(TOPIC_SCENE, e))?)
                }
                TOPIC_TICK => {
                    ticks.push(serde_json::from_slice::<Snapshot>(&msg.data).map_err(|e| bad(TOPIC_TICK, e))?)
                }
                TOPIC_FAULT => faults.push(serde_json::from_slice(&msg.data).map_err(|e| bad(TOPIC_FAULT, e))?),
                TOPIC_RESULT => result = Some(serde_json::from_slice(&msg.data).map_err(|e| bad(TOPIC_RESULT, e))?),
                _ => {}
            }
        }
        let scene = scene.ok_or_else(|| format(format!("no {TOPIC_SCENE} message")))?;
        ticks.sort_by_key(|t| t.tick);
        if let Some(t) = ticks.iter().find(|t| t.agents.len() != scene.agents.len()) {
            return Err(format(format!(
                "tick {} has {} agents, the scene {}",
                t.tick,
                t.agents.len(),
                scene.agents.len()
            )));
        }
        Ok(Recording { scene, ticks, faults, result, truncated })
    }

    /// The snapshot of `tick`, if recorded.
    pub fn at(&self, tick: u64) -> Option<&Snapshot> {
        self.ticks.binary_search_by_key(&tick, |t| t.tick).ok().map(|i| &self.ticks[i])
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use chapar_core::Scenario;
    use chapar_core::runner::Simulation;
    use chapar_core::scenario::Method;

    use super::*;

    #[test]
    fn a_recording_reads_back_as_it_was_written() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper/exp2-3g3b.toml");
        let sc = Arc::new(Scenario::load(Path::new(path)).expect("paper scenario").with_overrides(Some(4), Some(300)));
        let mut sim = Simulation::new(sc, Method::DECENTRALIZED);
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("r.mcap");
        let scene = Scene::of(sim.world());
        let mut tap = Tap::start(&scene, TapOutputs { record: Some(file.clone()), live: false }).expect("tap");
        let mut written = Vec::new();
        for t in 0..300 {
            if t == 120 {
                sim.world_mut().fail(4, false);
            }
            let mut snap = tap.blank();
            sim.step_with(|w, d| snap.capture(w, d));
            written.push(snap.clone());
            tap.send(snap).expect("sent");
        }
        tap.finish(Some(r#"{"ok":true}"#)).expect("finished");
        let rec = Recording::read(&file).expect("reads");
        assert_eq!(rec.scene, scene);
        assert_eq!(rec.ticks, written, "every tick, every field, bit for bit");
        assert_eq!(rec.faults, vec![FaultRecord { tick: 120, agent: 4, role: Role::Worker, id: 5, planned: false }]);
        assert_eq!(rec.result, Some(serde_json::json!({"ok": true})));
        assert_eq!(rec.at(299).map(|s| s.tick), Some(299));
        assert!(rec.at(300).is_none());
    }

    fn record_run(file: &Path, ticks: u64) -> (Tap, Vec<Snapshot>) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/paper/exp2-3g3b.toml");
        let sc = Arc::new(Scenario::load(Path::new(path)).expect("paper scenario").with_overrides(None, Some(ticks)));
        let mut sim = Simulation::new(sc, Method::CENTRALIZED);
        let mut tap = Tap::start(&Scene::of(sim.world()), TapOutputs { record: Some(file.to_path_buf()), live: false })
            .expect("tap");
        let mut written = Vec::new();
        for _ in 0..ticks {
            let mut snap = tap.blank();
            sim.step_with(|w, d| snap.capture(w, d));
            written.push(snap.clone());
            tap.send(snap).expect("sent");
        }
        (tap, written)
    }

    #[test]
    fn a_run_that_stops_early_leaves_what_it_recorded() {
        let dir = tempfile::tempdir().expect("temp dir");
        // Dropped without `finish` (an error ended the run): a complete file without a result.
        let file = dir.path().join("dropped.mcap");
        let (tap, written) = record_run(&file, 150);
        drop(tap);
        let rec = Recording::read(&file).expect("reads");
        assert_eq!((rec.ticks, rec.result, rec.truncated), (written, None, None));
        // Cut short (the world was killed mid-write): the ticks of the chunks before the cut.
        let file = dir.path().join("full.mcap");
        let (tap, written) = record_run(&file, 1500);
        tap.finish(None).expect("finished");
        let bytes = std::fs::read(&file).expect("read");
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).expect("write");
        let rec = Recording::read(&cut).expect("the part before the cut reads");
        assert!(rec.truncated.is_some());
        assert!(!rec.ticks.is_empty() && rec.ticks.len() < written.len(), "{} of {}", rec.ticks.len(), written.len());
        assert_eq!(rec.ticks[..], written[..rec.ticks.len()]);
    }

    #[test]
    fn what_is_not_a_recording_is_refused_with_the_file_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        let missing = dir.path().join("none.mcap");
        let e = Recording::read(&missing).expect_err("missing");
        assert!(matches!(e, RecordError::File { .. }) && e.to_string().contains("none.mcap"), "{e}");
        let junk = dir.path().join("junk.mcap");
        std::fs::write(&junk, b"this is not mcap at all").expect("write");
        let e = Recording::read(&junk).expect_err("junk");
        assert!(matches!(e, RecordError::Format { .. }) && e.to_string().contains("junk.mcap"), "{e}");
        // A valid MCAP file without a scene.
        let empty = dir.path().join("empty.mcap");
        let w = mcap::Writer::new(BufWriter::new(File::create(&empty).expect("create"))).expect("writer");
        drop(w);
        let e = Recording::read(&empty).expect_err("no scene");
        assert!(e.to_string().contains("no /chapar/scene"), "{e}");
    }
}
