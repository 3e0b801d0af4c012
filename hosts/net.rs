//! The zenoh sessions of a multi-host run: TCP only, no scouting (nothing joins by itself),
//! every link authenticated with the run's user/password credentials (`docs/hosts.md`).

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, anyhow};
use zenoh::{Config, Session, Wait};

/// How long a link may stay silent before its peer is taken for gone: the bound on noticing a
/// host whose link was cut (a host whose process dies closes its socket and is noticed at once).
pub const LEASE: Duration = Duration::from_millis(2000);

/// Where a session listens and where it connects.
#[derive(Debug, Clone, Default)]
pub struct Links {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
}

/// The session config: peer mode, these links, no multicast or gossip scouting, and the
/// credentials file (zenoh's `user:password` dictionary: a peer must present one of its lines;
/// this session presents the first). Without credentials (only the probe of the tests), none.
pub fn config(links: &Links, credentials: Option<&Path>, lease: Duration) -> anyhow::Result<Config> {
    let mut c = Config::default();
    let set = |c: &mut Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))
    };
    let list = |items: &[String]| {
        let quoted: Vec<String> = items.iter().map(|e| format!("{e:?}")).collect();
        format!("[{}]", quoted.join(","))
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(&mut c, "listen/endpoints", list(&links.listen))?;
    set(&mut c, "connect/endpoints", list(&links.connect))?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "scouting/gossip/enabled", "false".into())?;
    set(&mut c, "transport/link/tx/lease", lease.as_millis().to_string())?;
    set(&mut c, "transport/link/tx/keep_alive", "4".into())?;
    if let Some(path) = credentials {
        let (user, password) = chapar_bus::hosts::first_credentials(path).map_err(|e| anyhow!(e))?;
        let dictionary = path.canonicalize().with_context(|| format!("{}", path.display()))?;
        let auth = format!(
            "{{ user: {user:?}, password: {password:?}, dictionary_file: {:?} }}",
            dictionary.display().to_string()
        );
        c.insert_json5("transport/auth/usrpwd", &auth).map_err(|e| anyhow!("zenoh config: credentials: {e}"))?;
    }
    Ok(c)
}

/// Open a session.
pub fn open(links: &Links, credentials: Option<&Path>, lease: Duration) -> anyhow::Result<Session> {
    let c = config(links, credentials, lease)?;
    zenoh::open(c).wait().map_err(|e| anyhow!("zenoh session: {e}"))
}

/// Wait until a liveliness token matching `key` is there (a host's, the world's), at most
/// `timeout`; whether it is.
pub fn wait_for_token(session: &Session, key: &str, timeout: Duration) -> bool {
    let start = std::time::Instant::now();
    loop {
        let found = session
            .liveliness()
            .get(key)
            .timeout(Duration::from_millis(500))
            .wait()
            .is_ok_and(|replies| replies.iter().any(|r| r.result().is_ok()));
        if found {
            return true;
        }
        if start.elapsed() >= timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// How many peers the session has a transport with.
pub fn peers(session: &Session) -> usize {
    session.info().peers_zid().wait().count()
}

/// Write a fresh credentials file: one `chapar:PASSWORD` line, the password 32 random hex
/// digits from the kernel, readable by its owner only.
pub fn write_credentials(path: &Path) -> anyhow::Result<()> {
    use std::io::{Read as _, Write as _};
    use std::os::unix::fs::OpenOptionsExt as _;
    let mut random = [0u8; 16];
    std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut random)).context("reading /dev/urandom")?;
    let password: String = random.iter().map(|b| format!("{b:02x}")).collect();
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("{}: cannot create it (it must not exist yet)", path.display()))?;
    writeln!(f, "chapar:{password}").with_context(|| format!("{}", path.display()))?;
    Ok(())
}
