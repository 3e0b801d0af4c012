//! A hosts file (`chapar run --hosts HOSTS.toml`, `docs/hosts.md`): the machines that lend
//! agents to a run, the credentials every one of them and the launcher share, and the rule that
//! says which agent runs where. Pure: read, checked, and placed here; the zenoh side is
//! `chapar-hosts`.
//!
//! ```toml
//! credentials = "run.secret"      # zenoh user:password lines (chapar-host credentials FILE)
//! placement = "round-robin"       # or "fill"
//! local = true                    # the world's own host takes agents too
//!
//! [[host]]
//! name = "lab2"
//! endpoint = "tcp/10.0.0.2:7447"  # where its `chapar-host serve` listens
//! roles = ["worker"]              # optional: only these roles (default: every role)
//! max_agents = 40                 # optional: at most this many
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use chapar_core::scenario::{AgentRef, Role};

/// A hosts file that cannot be used: the file, the field, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {field}: {reason}")]
pub struct HostsError {
    pub file: String,
    pub field: String,
    pub reason: String,
}

/// How agents are dealt to the hosts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// In turn: the world's host (when it takes agents), then each host in the file's order,
    /// skipping a host that does not take the agent's role or is full.
    #[default]
    RoundRobin,
    /// The first host of the file's order that takes the role and has room; the world's host
    /// takes what none of them does.
    Fill,
}

/// One host that lends agents.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Host {
    /// Its name: 1-32 characters a-z, 0-9, `-`; it names its zenoh keys.
    pub name: String,
    /// The zenoh endpoint its `chapar-host serve` listens on (`tcp/ADDRESS:PORT`).
    pub endpoint: String,
    /// The roles it takes (all of them when the file says nothing).
    pub roles: Vec<Role>,
    /// At most this many agents.
    pub max_agents: Option<usize>,
}

/// A checked hosts file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Hosts {
    /// The zenoh credentials file (`user:password` lines), resolved against the hosts file.
    pub credentials: PathBuf,
    pub placement: Placement,
    /// Whether the world's host runs agents too.
    pub local: bool,
    pub hosts: Vec<Host>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HostsText {
    credentials: PathBuf,
    #[serde(default)]
    placement: Placement,
    #[serde(default = "yes")]
    local: bool,
    #[serde(default)]
    host: Vec<HostText>,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HostText {
    name: String,
    endpoint: String,
    roles: Option<Vec<String>>,
    max_agents: Option<usize>,
}

/// Whether `name` may name a host (and its zenoh keys).
pub fn valid_name(name: &str) -> bool {
    (1..=32).contains(&name.len()) && name.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-')
}

impl Hosts {
    /// Read and check a hosts file.
    pub fn load(path: &Path) -> Result<Hosts, HostsError> {
        let file = path.display().to_string();
        let err = |field: &str, reason: String| HostsError { file: file.clone(), field: field.into(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| err("(file)", format!("cannot read it: {e}")))?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::parse(&text, base).map_err(|(field, reason)| err(&field, reason))
    }

    /// Check the text of a hosts file whose relative paths are relative to `base`; an error
    /// is the field and the reason.
    pub fn parse(text: &str, base: &Path) -> Result<Hosts, (String, String)> {
        let raw: HostsText = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|s| line_col(text, s.start)).unwrap_or_default();
            ("(syntax)".to_string(), format!("{at}{}", e.message()))
        })?;
        if raw.host.is_empty() {
            return Err(("host".into(), "no [[host]]: name at least one machine that lends agents".into()));
        }
        let mut hosts: Vec<Host> = Vec::with_capacity(raw.host.len());
        for (k, h) in raw.host.into_iter().enumerate() {
            let field = |f: &str| format!("host[{k}].{f}");
            if !valid_name(&h.name) {
                return Err((field("name"), format!("`{}`: use 1-32 characters a-z, 0-9, -", h.name)));
            }
            if hosts.iter().any(|o| o.name == h.name) {
                return Err((field("name"), format!("`{}` is named twice", h.name)));
            }
            let Some(address) = h.endpoint.strip_prefix("tcp/") else {
                return Err((field("endpoint"), format!("`{}`: a zenoh TCP endpoint, tcp/ADDRESS:PORT", h.endpoint)));
            };
            if address.rsplit_once(':').is_none_or(|(a, p)| a.is_empty() || p.parse::<u16>().is_err()) {
                return Err((field("endpoint"), format!("`{}`: no ADDRESS:PORT after tcp/", h.endpoint)));
            }
            let roles = match h.roles {
                None => vec![Role::Worker, Role::Courier, Role::Station],
                Some(names) => {
                    let mut roles = Vec::new();
                    for n in names {
                        let role = match n.as_str() {
                            "worker" => Role::Worker,
                            "courier" => Role::Courier,
                            "station" => Role::Station,
                            other => {
                                return Err((field("roles"), format!("`{other}` is not worker, courier or station")));
                            }
                        };
                        roles.push(role);
                    }
                    if roles.is_empty() {
                        return Err((field("roles"), "empty: the host would take nothing".into()));
                    }
                    roles
                }
            };
            if h.max_agents == Some(0) {
                return Err((field("max_agents"), "0: the host would take nothing".into()));
            }
            hosts.push(Host { name: h.name, endpoint: h.endpoint, roles, max_agents: h.max_agents });
        }
        Ok(Hosts { credentials: base.join(raw.credentials), placement: raw.placement, local: raw.local, hosts })
    }

    /// Where each agent of `agents` runs: `None` on the world's host, `Some(k)` on host `k`.
    /// An error when some agent has no place (no host takes its role, or all are full).
    pub fn place(&self, agents: &[AgentRef]) -> Result<Vec<Option<usize>>, String> {
        let mut load = vec![0usize; self.hosts.len()];
        let takes = |k: usize, a: &AgentRef, load: &[usize]| {
            let h = &self.hosts[k];
            h.roles.contains(&a.role) && h.max_agents.is_none_or(|m| load[k] < m)
        };
        // Round robin over the places: the world's host (when it takes agents) first.
        let places: Vec<Option<usize>> =
            self.local.then_some(None).into_iter().chain((0..self.hosts.len()).map(Some)).collect();
        let mut turn = 0;
        let mut out = Vec::with_capacity(agents.len());
        for a in agents {
            let place = match self.placement {
                Placement::RoundRobin => {
                    let start = turn;
                    let j = (0..places.len())
                        .map(|j| (start + j) % places.len())
                        .find(|&j| places[j].is_none_or(|k| takes(k, a, &load)));
                    j.map(|j| {
                        turn = j + 1;
                        places[j]
                    })
                }
                Placement::Fill => {
                    let host = (0..self.hosts.len()).find(|&k| takes(k, a, &load));
                    match host {
                        Some(k) => Some(Some(k)),
                        None => self.local.then_some(None),
                    }
                }
            };
            let Some(place) = place else {
                return Err(format!("{a} has no place: no host takes a {} or has room for it", a.role.name()));
            };
            if let Some(k) = place {
                load[k] += 1;
            }
            out.push(place);
        }
        Ok(out)
    }
}

/// "line L, column C: " of byte offset `at` of `text` (both from 1, the column in characters).
fn line_col(text: &str, at: usize) -> String {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {col}: ")
}

/// The user and password of the first `user:password` line of a zenoh credentials file
/// (the launcher and every host introduce themselves with them).
pub fn first_credentials(path: &Path) -> Result<(String, String), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read it: {e}", path.display()))?;
    let line = text.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#'));
    match line.and_then(|l| l.split_once(':')) {
        Some((u, p)) if !u.is_empty() && !p.is_empty() => Ok((u.to_string(), p.to_string())),
        _ => Err(format!("{}: no `user:password` line", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agents(spec: &[(Role, u16)]) -> Vec<AgentRef> {
        spec.iter().map(|&(role, id)| AgentRef { role, id }).collect()
    }

    fn hosts(text: &str) -> Hosts {
        Hosts::parse(text, Path::new("/base")).unwrap_or_else(|e| panic!("{e:?}"))
    }

    const TWO: &str = r#"
credentials = "s.secret"
[[host]]
name = "b"
endpoint = "tcp/127.0.0.1:7447"
[[host]]
name = "c"
endpoint = "tcp/127.0.0.1:7448"
"#;

    #[test]
    fn round_robin_deals_in_turn_starting_with_the_worlds_host() {
        let h = hosts(TWO);
        assert_eq!(h.credentials, Path::new("/base/s.secret"));
        let a = agents(&[(Role::Worker, 1), (Role::Worker, 2), (Role::Worker, 3), (Role::Worker, 4)]);
        assert_eq!(h.place(&a), Ok(vec![None, Some(0), Some(1), None]));
    }

    #[test]
    fn round_robin_skips_a_host_that_does_not_take_the_role_or_is_full() {
        let text = TWO
            .replace("name = \"c\"", "name = \"c\"\nroles = [\"station\"]")
            .replace("name = \"b\"", "name = \"b\"\nmax_agents = 1");
        let h = hosts(&text);
        let a = agents(&[(Role::Worker, 1), (Role::Worker, 2), (Role::Worker, 3), (Role::Station, 1)]);
        // worker 1 local, worker 2 on b (now full), worker 3: c takes no workers, b is full, so
        // local; the station: the turn is past local, b is full, c takes it.
        assert_eq!(h.place(&a), Ok(vec![None, Some(0), None, Some(1)]));
    }

    #[test]
    fn fill_uses_the_hosts_in_order_and_the_worlds_host_for_the_rest() {
        let text = format!("placement = \"fill\"\n{}", TWO.replace("name = \"b\"", "name = \"b\"\nmax_agents = 2"));
        let h = hosts(&text);
        let a = agents(&[(Role::Worker, 1), (Role::Worker, 2), (Role::Worker, 3)]);
        assert_eq!(h.place(&a), Ok(vec![Some(0), Some(0), Some(1)]));
        let local_only = Hosts { hosts: vec![Host { max_agents: Some(1), ..h.hosts[0].clone() }], ..h };
        assert_eq!(local_only.place(&a), Ok(vec![Some(0), None, None]));
    }

    #[test]
    fn an_agent_without_a_place_is_an_error_naming_it() {
        let text = format!("local = false\n{}", TWO.replace("name = \"b\"", "name = \"b\"\nroles = [\"worker\"]"))
            .replace("name = \"c\"", "name = \"c\"\nroles = [\"worker\"]");
        let h = hosts(&text);
        let e = h.place(&agents(&[(Role::Worker, 1), (Role::Station, 2)])).expect_err("no place for a station");
        assert!(e.contains("station:2"), "{e}");
        assert_eq!(h.place(&agents(&[(Role::Worker, 1), (Role::Worker, 2)])), Ok(vec![Some(0), Some(1)]));
    }

    #[test]
    fn bad_files_name_the_field_and_the_reason() {
        let bad = |text: &str| Hosts::parse(text, Path::new(".")).expect_err(text);
        let with = |from: &str, to: &str| TWO.replacen(from, to, 1);
        assert_eq!(bad("credentials = \"x\"").0, "host");
        assert_eq!(bad(&with("name = \"b\"", "name = \"B b\"")).0, "host[0].name");
        assert_eq!(bad(&with("name = \"c\"", "name = \"b\"")).0, "host[1].name");
        assert_eq!(bad(&with("tcp/127.0.0.1:7447", "udp/1.2.3.4:5")).0, "host[0].endpoint");
        assert_eq!(bad(&with("tcp/127.0.0.1:7447", "tcp/127.0.0.1")).0, "host[0].endpoint");
        assert_eq!(bad(&with("tcp/127.0.0.1:7447", "tcp/:7447")).0, "host[0].endpoint");
        assert_eq!(bad(&with("name = \"b\"", "name = \"b\"\nroles = [\"robot\"]")).0, "host[0].roles");
        assert_eq!(bad(&with("name = \"b\"", "name = \"b\"\nroles = []")).0, "host[0].roles");
        assert_eq!(bad(&with("name = \"b\"", "name = \"b\"\nmax_agents = 0")).0, "host[0].max_agents");
        let (field, reason) = bad(&with("credentials", "credential"));
        assert_eq!(field, "(syntax)");
        assert!(reason.starts_with("line 2, column 1: "), "{reason}");
        assert!(valid_name("lab-2") && !valid_name("") && !valid_name(&"a".repeat(33)));
    }

    #[test]
    fn the_first_credentials_line_is_read_and_a_file_without_one_refused() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("s");
        std::fs::write(&path, "# run\n\nchapar:pw1\nother:pw2\n").expect("write");
        assert_eq!(first_credentials(&path), Ok(("chapar".into(), "pw1".into())));
        std::fs::write(&path, "chapar:\n").expect("write");
        assert!(first_credentials(&path).is_err());
        assert!(first_credentials(&dir.path().join("missing")).is_err());
    }
}
