//! `chapar-host`: chapar across machines, over zenoh (`docs/hosts.md`).
//!
//! - `chapar-host serve --name NAME --listen tcp/ADDRESS:PORT --credentials FILE`: on every
//!   machine that lends agents.
//! - `chapar-host credentials FILE`: write a fresh credentials file (copy it to every machine).
//! - `chapar-host bridge ...`: started by `chapar run --hosts` on the world's machine.
//! - `chapar-host probe ...`: what a session sees of a run (the tests' stranger).

mod bridge;
mod net;
mod serve;

use chapar_bus::host_wire as wire;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "chapar-host", about = "chapar across machines: agents on other hosts over zenoh")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Lend this machine's processes to runs: listen for a launcher and serve its runs.
    Serve {
        /// This host's name in hosts files (1-32 characters a-z, 0-9, -).
        #[arg(long)]
        name: String,
        /// The zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447.
        #[arg(long)]
        listen: String,
        /// The credentials file (`user:password` lines; `chapar-host credentials`).
        #[arg(long)]
        credentials: PathBuf,
        /// Serve one run, then exit.
        #[arg(long)]
        once: bool,
    },
    /// Write a fresh credentials file (it must not exist yet; mode 0600).
    Credentials { file: PathBuf },
    /// The world's machine's end of a run (started by `chapar run --hosts`).
    #[command(hide = true)]
    Bridge(bridge::BridgeArgs),
    /// The wire's floor: round trips of `bytes` out and `reply_bytes` back through the first
    /// host of a hosts file (its echo), as one JSON line of µs: `{"p50_us":..,"p99_us":..}`.
    #[command(hide = true)]
    Rtt {
        #[arg(long)]
        hosts: PathBuf,
        #[arg(long)]
        bytes: usize,
        #[arg(long, default_value_t = 64)]
        reply_bytes: usize,
        #[arg(long, default_value_t = 1000)]
        count: usize,
    },
    /// Join the zenoh network at an endpoint and report what this session can see and do of a
    /// run, as one JSON line: `{"peers":N,"frames":N,"hosts_seen":N,"starts_answered":N}`.
    /// Without credentials it tries as a stranger would: read the frames, forge answers, ask a
    /// host to start a run.
    #[command(hide = true)]
    Probe {
        /// Join at this endpoint (a host's)...
        #[arg(long, required_unless_present = "listen")]
        connect: Option<String>,
        /// ...or wait at this one, as a host named in a hosts file would (a host gone bad).
        #[arg(long)]
        listen: Option<String>,
        #[arg(long)]
        run: String,
        /// The host whose token to look for and whom to ask for a run.
        #[arg(long)]
        host: String,
        #[arg(long)]
        credentials: Option<PathBuf>,
        /// Forge answers on this host's key: agent `forge_index` answering and dead, every
        /// 50 ms (without credentials, always: on `host`'s key, agent 0).
        #[arg(long)]
        forge_as: Option<String>,
        #[arg(long, default_value_t = 0)]
        forge_index: u32,
        #[arg(long, default_value_t = 2.0)]
        seconds: f64,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    chapar_bus::process::log_to_stderr("warn,zenoh::net::routing::hat::peer=error");
    let outcome = match cli.command {
        Cmd::Serve { name, listen, credentials, once } => {
            if let Err(e) = std::fs::metadata(&credentials) {
                eprintln!("chapar-host: error: --credentials {}: {e}", credentials.display());
                return ExitCode::from(2);
            }
            serve::serve(&serve::ServeArgs { name, listen, credentials, once, lease: net::LEASE })
        }
        Cmd::Credentials { file } => net::write_credentials(&file).map(|()| println!("wrote {}", file.display())),
        Cmd::Bridge(args) => {
            chapar_bus::process::die_with_parent();
            bridge::bridge(&args)
        }
        Cmd::Rtt { hosts, bytes, reply_bytes, count } => rtt(&hosts, bytes, reply_bytes, count),
        Cmd::Probe { connect, listen, run, host, credentials, forge_as, forge_index, seconds } => {
            let links = net::Links { listen: listen.into_iter().collect(), connect: connect.into_iter().collect() };
            let forge = match (&forge_as, &credentials) {
                (Some(h), _) => Some((h.clone(), forge_index)),
                (None, None) => Some((host.clone(), 0)),
                (None, Some(_)) => None,
            };
            let seconds = Duration::from_secs_f64(seconds.clamp(0.1, 60.0));
            probe(&links, &run, &host, credentials.as_deref(), forge, seconds)
        }
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("chapar-host: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// See [`Cmd::Probe`].
fn probe(
    links: &net::Links,
    run: &str,
    host: &str,
    credentials: Option<&std::path::Path>,
    forge: Option<(String, u32)>,
    seconds: Duration,
) -> anyhow::Result<()> {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use zenoh::Wait;
    let session = net::open(links, credentials, net::LEASE)?;
    let frames = Arc::new(AtomicUsize::new(0));
    let seen = Arc::clone(&frames);
    let _sub = session
        .declare_subscriber(wire::frame_key(run))
        .callback(move |_| {
            seen.fetch_add(1, Ordering::SeqCst);
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let start = std::time::Instant::now();
    let mut starts_answered = 0;
    let mut hosts_seen = 0;
    let mut most_peers = 0;
    while start.elapsed() < seconds {
        most_peers = most_peers.max(net::peers(&session));
        // Forged answers (an answer and a death) and, as a stranger, a request to start a run.
        if let Some((as_host, index)) = &forge {
            let forged = wire::HostAnswers {
                tick: 0,
                over: false,
                actions: vec![(*index, vec![0; 56])],
                dead: vec![*index],
                last: true,
            };
            let _ = session.put(wire::answers_key(run, as_host), wire::encode(&forged)).wait();
        }
        if let Ok(replies) = session.liveliness().get(wire::host_token(host)).timeout(Duration::from_millis(100)).wait()
        {
            hosts_seen += replies.iter().filter(|r| r.result().is_ok()).count();
        }
        if credentials.is_none()
            && let Ok(replies) =
                session.get(wire::start_key(host)).payload(vec![1u8, 2, 3]).timeout(Duration::from_millis(100)).wait()
        {
            starts_answered += replies.iter().count();
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    println!(
        "{{\"peers\":{most_peers},\"frames\":{},\"hosts_seen\":{hosts_seen},\"starts_answered\":{starts_answered}}}",
        frames.load(Ordering::SeqCst)
    );
    Ok(())
}

/// See [`Cmd::Rtt`].
fn rtt(hosts: &std::path::Path, bytes: usize, reply_bytes: usize, count: usize) -> anyhow::Result<()> {
    use zenoh::Wait;
    let hosts = chapar_bus::hosts::Hosts::load(hosts)?;
    let host = &hosts.hosts[0];
    let links = net::Links { listen: Vec::new(), connect: vec![host.endpoint.clone()] };
    let session = net::open(&links, Some(&hosts.credentials), net::LEASE)?;
    let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
    let back = session.declare_subscriber(wire::echoed_key(&host.name)).wait().map_err(z)?;
    let out = session.declare_publisher(wire::echo_key(&host.name)).express(true).wait().map_err(z)?;
    let mut message = vec![0u8; bytes.max(4)];
    message[..4].copy_from_slice(&(reply_bytes as u32).to_le_bytes());
    let start = std::time::Instant::now();
    while net::peers(&session) == 0 {
        if start.elapsed() > Duration::from_secs(10) {
            anyhow::bail!("no link to {} ({}) within 10 s", host.name, host.endpoint);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // The host's subscriber must be known before anything is measured: echo until one returns.
    loop {
        out.put(message.clone()).wait().map_err(z)?;
        if back.recv_timeout(Duration::from_millis(100)).map_err(z)?.is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(10) {
            anyhow::bail!("{} never echoed", host.name);
        }
    }
    let mut us = Vec::with_capacity(count);
    for k in 0..count + count / 10 {
        let t = std::time::Instant::now();
        out.put(message.clone()).wait().map_err(z)?;
        back.recv_timeout(Duration::from_secs(5)).map_err(z)?.ok_or_else(|| anyhow::anyhow!("an echo was lost"))?;
        if k >= count / 10 {
            us.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    us.sort_by(f64::total_cmp);
    let at = |q: f64| us[((us.len() - 1) as f64 * q).round() as usize];
    println!("{{\"p50_us\":{:.1},\"p99_us\":{:.1},\"count\":{}}}", at(0.5), at(0.99), us.len());
    Ok(())
}
