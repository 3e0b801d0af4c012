//! Recordings, pictures and the web viewer, through the real binaries (and a real browser).

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use chapar_core::Scenario;
use chapar_core::runner::Simulation;
use chapar_core::scenario::Method;
use chapar_core::view::Snapshot;
use chapar_view::Recording;

use crate::util::{chapar, leftovers, output, repo, run_id, serial, stderr, stdout};

const PAPER: &str = "scenarios/paper/exp2-3g3b.toml";

fn record(path: &Path, extra: &[&str]) -> Value {
    let o = output(
        chapar()
            .arg("run")
            .arg(repo(PAPER))
            .args(["--method", "decentralized", "--ticks", "400", "--kill", "worker:3@150", "--json", "--record"])
            .arg(path)
            .args(extra),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(stdout(&o).trim()).expect("one JSON result")
}

#[test]
fn a_recording_holds_the_runs_true_poses_in_both_runtimes() {
    let _g = serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let (mp, ip) = (dir.path().join("mp.mcap"), dir.path().join("ip.mcap"));
    let run = run_id("rec");
    let result = record(&mp, &["--run-id", &run]);
    record(&ip, &["--in-process"]);
    assert!(leftovers(&run).is_empty());
    let a = Recording::read(&mp).expect("the multi-process recording reads");
    let b = Recording::read(&ip).expect("the in-process recording reads");
    assert_eq!(a.ticks.len(), 400);
    assert_eq!(a.scene, b.scene);
    assert_eq!(a.ticks, b.ticks, "same scenario and seed: the same snapshots, multi-process or in-process");
    // And they are the world's true poses: step the same run here and compare every tick.
    let mut sc = Scenario::load(&repo(PAPER)).expect("scenario").with_overrides(None, Some(400));
    sc.add_fault("worker:3@150").expect("fault spec");
    let mut sim = Simulation::new(Arc::new(sc), Method::DECENTRALIZED);
    let mut snap = Snapshot::default();
    for recorded in &a.ticks {
        sim.step_with(|w, d| snap.capture(w, d));
        assert_eq!(&snap, recorded, "tick {}", recorded.tick);
    }
    let fault = a.faults.iter().find(|f| f.role.name() == "worker" && f.id == 3).expect("the kill is recorded");
    assert_eq!((fault.tick, fault.planned), (150, true));
    assert!(!a.ticks[200].agents[fault.agent as usize].alive);
    assert_eq!(a.result.as_ref().map(|r| &r["trajectory_hash"]), Some(&result["trajectory_hash"]));
}

#[test]
fn render_draws_a_recorded_tick_and_refuses_bad_input() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rec = dir.path().join("r.mcap");
    record(&rec, &["--in-process"]);
    let png = dir.path().join("f.png");
    let o = output(chapar().arg("render").arg(&rec).args(["--tick", "200", "--width", "500", "--out"]).arg(&png));
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&png).expect("a PNG").to_rgb8();
    assert_eq!(img.width(), 500);
    let gif = dir.path().join("a.gif");
    let frames = dir.path().join("frames");
    let o = output(
        chapar()
            .arg("render")
            .arg(&rec)
            .args(["--from", "100", "--to", "190", "--every", "30", "--gif"])
            .arg(&gif)
            .arg("--frames")
            .arg(&frames),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read(&gif).expect("a GIF").starts_with(b"GIF8"));
    let names: Vec<String> = std::fs::read_dir(&frames)
        .expect("frames")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 4, "ticks 100, 130, 160, 190: {names:?}");
    assert!(names.contains(&"tick-000190.png".to_string()));

    // The replay server: the page, the scene and the recorded ticks, until Ctrl-C.
    let mut view =
        chapar().arg("view").arg(&rec).args(["--port", "0"]).stderr(Stdio::piped()).spawn().expect("view starts");
    let line = line_with(view.stderr.take().expect("stderr"), "replay of", Duration::from_secs(20)).expect("the URL");
    let addr = line.split("http://").nth(1).and_then(|s| s.split('/').next()).expect("host:port").to_string();
    assert!(http_get(&addr, "/").contains("<canvas id=\"arena\""));
    let state: Value = serde_json::from_str(&http_get(&addr, "/api/state")).expect("state JSON");
    assert_eq!((state["live"].as_bool(), state["ticks"].as_u64()), (Some(false), Some(400)));
    let ticks: Vec<Snapshot> = serde_json::from_str(&http_get(&addr, "/api/ticks?from=10&to=12")).expect("ticks JSON");
    let recorded = Recording::read(&rec).expect("reads");
    assert_eq!(ticks, recorded.ticks[10..12].to_vec());
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(view.id() as i32), nix::sys::signal::Signal::SIGINT)
        .expect("SIGINT");
    assert!(view.wait().expect("exits").success(), "Ctrl-C ends a replay cleanly");

    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, "not a recording").expect("write");
    for (args, needle) in [
        (vec![rec.to_str().unwrap_or_default(), "--tick", "9999", "--out", "x.png"], "no tick 9999"),
        (vec![junk.to_str().unwrap_or_default(), "--out", "x.png"], "junk.mcap"),
        (vec!["/nonexistent/r.mcap", "--out", "x.png"], "/nonexistent/r.mcap"),
        (vec![rec.to_str().unwrap_or_default()], "--out FILE, --gif FILE or --frames DIR"),
        (vec![rec.to_str().unwrap_or_default(), "--from", "50", "--to", "10", "--gif", "x.gif"], "--from 50"),
        (vec![rec.to_str().unwrap_or_default(), "--tick", "5", "--gif", "x.gif"], "--tick picks the tick of --out"),
    ] {
        let o = output(chapar().arg("render").args(&args).current_dir(dir.path()));
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    let o = output(chapar().arg("view").arg(&junk).args(["--port", "0"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = output(chapar().arg("run").arg(repo(PAPER)).args(["--view", "--in-process"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = output(chapar().arg("run").arg(repo(PAPER)).args(["--pace", "10"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for pace in ["1e-20", "0", "-3", "fast"] {
        let o = output(chapar().arg("run").arg(repo(PAPER)).args(["--view", "--pace", pace]));
        assert_eq!(o.status.code(), Some(2), "--pace {pace}: {}", stderr(&o));
    }
    let o = output(chapar().arg("run").arg(repo(PAPER)).args(["--in-process", "--record", "/nonexistent/dir/r.mcap"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--record /nonexistent/dir/r.mcap"), "{}", stderr(&o));
}

/// Read lines from `r` on a thread until one contains `needle`; return that line.
fn line_with(r: impl Read + Send + 'static, needle: &'static str, timeout: Duration) -> Option<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut sent = false;
        for line in BufReader::new(r).lines().map_while(Result::ok) {
            if !sent && line.contains(needle) {
                sent = tx.send(line).is_ok();
            }
        }
    });
    rx.recv_timeout(timeout).ok()
}

/// A plain HTTP GET on 127.0.0.1, body as text (Chromium keeps the connection open, so the
/// body is read by its Content-Length).
fn http_get(addr: &str, path: &str) -> String {
    let s = std::net::TcpStream::connect(addr).expect("connects");
    s.set_read_timeout(Some(Duration::from_secs(5))).expect("timeout");
    let mut w = &s;
    write!(w, "GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").expect("request");
    let mut r = BufReader::new(&s);
    let mut len = 0;
    let mut line = String::new();
    while r.read_line(&mut line).is_ok_and(|n| n > 0) && line != "\r\n" {
        if let Some((k, v)) = line.split_once(':')
            && k.eq_ignore_ascii_case("content-length")
        {
            len = v.trim().parse().unwrap_or(0);
        }
        line.clear();
    }
    let mut body = vec![0; len];
    r.read_exact(&mut body).expect("body");
    String::from_utf8_lossy(&body).into_owned()
}

/// A minimal Chrome DevTools Protocol client over one page's WebSocket.
struct Cdp {
    ws: tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>,
    next: u64,
}

impl Cdp {
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next += 1;
        let id = self.next;
        let msg = json!({"id": id, "method": method, "params": params}).to_string();
        self.ws.send(tungstenite::Message::text(msg)).expect("CDP send");
        loop {
            let m = self.ws.read().expect("CDP read");
            let Ok(text) = m.to_text() else { continue };
            let v: Value = serde_json::from_str(text).unwrap_or(Value::Null);
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
        }
    }

    fn eval(&mut self, expr: &str) -> Value {
        self.call("Runtime.evaluate", json!({"expression": expr, "returnByValue": true}))["result"]["value"].clone()
    }

    /// The page's own report of what it drew last: (robots, agents, tick).
    fn drawn(&mut self) -> (i64, i64, i64) {
        let v = self.eval("JSON.stringify(document.getElementById('drawn').dataset)");
        let d: Value = serde_json::from_str(v.as_str().unwrap_or("{}")).unwrap_or(Value::Null);
        let n = |k: &str| d[k].as_str().and_then(|s| s.parse().ok()).unwrap_or(-1);
        (n("robots"), n("agents"), n("tick"))
    }
}

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn chromium() -> Option<&'static str> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"].into_iter().find(|p| Path::new(p).exists())
}

/// The live viewer in Debian's headless Chromium: the page draws the run's robots, follows the
/// run, pauses and resumes it, and a screenshot shows them. `.ci/run` installs Chromium and sets
/// CHAPAR_BROWSER_TEST=1, which makes a missing browser a failure instead of a skip.
#[test]
fn the_live_viewer_draws_the_swarm_in_a_real_browser() {
    let Some(browser) = chromium() else {
        assert!(
            std::env::var_os("CHAPAR_BROWSER_TEST").is_none(),
            "CHAPAR_BROWSER_TEST is set but Chromium is missing"
        );
        eprintln!("skipped: no Chromium (apt-get install chromium)");
        return;
    };
    let _g = serial();
    let run = run_id("view");
    let mut child = chapar()
        .arg("run")
        .arg(repo(PAPER))
        .args([
            "--method",
            "decentralized",
            "--ticks",
            "4000",
            "--view",
            "--port",
            "0",
            "--pace",
            "40",
            "--run-id",
            &run,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chapar starts");
    let err = child.stderr.take().expect("stderr");
    let mut run_proc = Killed(child);
    let line = line_with(err, "live run at http://", Duration::from_secs(30)).expect("the URL is printed");
    let url = line.split("at ").nth(1).expect("a URL").trim().to_string();

    let profile = tempfile::tempdir().expect("profile dir");
    let mut b = std::process::Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--no-first-run",
            "--disable-sync",
            "--disable-quic",
            "--window-size=1200,900",
            "--remote-debugging-port=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(&url)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    let berr = b.stderr.take().expect("stderr");
    let _browser = Killed(b);
    let devtools = line_with(berr, "DevTools listening on ws://", Duration::from_secs(30)).expect("DevTools starts");
    let addr = devtools.split("ws://").nth(1).and_then(|s| s.split('/').next()).expect("host:port").to_string();
    let mut page = None;
    let start = Instant::now();
    while page.is_none() && start.elapsed() < Duration::from_secs(20) {
        let list: Value = serde_json::from_str(&http_get(&addr, "/json/list")).unwrap_or(Value::Null);
        page = list
            .as_array()
            .into_iter()
            .flatten()
            .find(|t| t["type"] == "page")
            .and_then(|t| t["webSocketDebuggerUrl"].as_str().map(String::from));
        std::thread::sleep(Duration::from_millis(100));
    }
    let (ws, _) = tungstenite::connect(page.expect("a page target")).expect("CDP connects");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(10))).expect("timeout");
    }
    let mut cdp = Cdp { ws, next: 0 };

    // 10 workers and 3 couriers are robots; with 3 stations, 16 agents.
    let start = Instant::now();
    let mut drawn = cdp.drawn();
    while drawn.0 != 13 && start.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(100));
        drawn = cdp.drawn();
    }
    assert_eq!((drawn.0, drawn.1), (13, 16), "the page reports what it drew");
    std::thread::sleep(Duration::from_millis(600));
    let later = cdp.drawn().2;
    assert!(later > drawn.2, "the page follows the live run ({} then {later})", drawn.2);

    // Pause: the world stops; play: it goes on.
    cdp.eval("document.getElementById('play').click()");
    std::thread::sleep(Duration::from_millis(700));
    let paused = cdp.drawn().2;
    std::thread::sleep(Duration::from_millis(700));
    assert_eq!(cdp.drawn().2, paused, "paused");
    cdp.eval("document.getElementById('play').click()");
    std::thread::sleep(Duration::from_millis(700));
    assert!(cdp.drawn().2 > paused, "resumed");

    let shot = cdp.call("Page.captureScreenshot", json!({"format": "png"}));
    let png = data_encoding::BASE64.decode(shot["data"].as_str().unwrap_or_default().as_bytes()).expect("base64");
    let img = image::load_from_memory(&png).expect("a PNG screenshot").to_rgb8();
    let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
    let station = count([0x0d, 0x47, 0xa1]);
    let courier = count([0x6d, 0x4c, 0x41]);
    let workers: usize =
        [[0x1e, 0x88, 0xe5], [0xfb, 0x8c, 0x00], [0xe5, 0x39, 0x35], [0x00, 0xac, 0xc1]].into_iter().map(count).sum();
    assert!(
        station > 50 && courier > 50 && workers > 50,
        "stations {station}, couriers {courier}, workers {workers} px"
    );
    if let Ok(dir) = std::env::var("CHAPAR_SCREENSHOT_DIR") {
        let _ = std::fs::write(Path::new(&dir).join("viewer.png"), &png);
    }

    // Ctrl-C ends chapar (and the run) cleanly.
    let pid = nix::unistd::Pid::from_raw(run_proc.0.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).expect("SIGINT");
    let start = Instant::now();
    while run_proc.0.try_wait().expect("wait").is_none() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(run_proc.0.try_wait().expect("wait").is_some(), "chapar exits on Ctrl-C");
    assert!(crate::util::wait_for(Duration::from_secs(5), || leftovers(&run).is_empty()), "{:?}", leftovers(&run));
    assert!(
        crate::util::wait_for(Duration::from_secs(5), || crate::util::processes_with(&run).is_empty()),
        "processes left"
    );
}
