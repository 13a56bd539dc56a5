//! Where each participant runs: the topology's `[hosts]` and `host = "…"`, with
//! `--host NAME=ENDPOINT` overrides, mapped onto the network's participants (an exosystem goes
//! with its node), and which samples cross hosts. Pure: no Zenoh here (that is
//! `zenoh_link.rs`, built only with the `multi-host` feature).

use cosync_core::network::{Network, ParticipantKind};
use cosync_core::topology::{Placement, Topology, endpoint_problem};

/// A participant placed on another host: started as `coordinator __relay` (relay.rs).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RemoteAgent {
    pub host: String,
    pub connect: String,
    pub key_file: String,
}

/// `--host NAME=ENDPOINT`: a command-line address for a declared host.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostOverride {
    pub name: String,
    pub endpoint: String,
}

/// A `--host` that cannot be used, or a placement this coordinator cannot run (exit code 2).
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum PlacementError {
    #[error("expected NAME=ENDPOINT such as b=tcp/10.0.0.2:7447, found {found:?}")]
    NotNameEndpoint { found: String },
    /// The endpoint of a `--host`, and what is wrong with it.
    #[error("{why}")]
    Endpoint {
        endpoint: String,
        why: cosync_core::topology::NotAnEndpoint,
    },
    #[error(
        "--host {name}={endpoint}: the topology declares no host `{name}` (its [hosts]: {known})"
    )]
    UnknownHost {
        name: String,
        endpoint: String,
        /// The declared hosts, comma-separated, or `none`.
        known: String,
    },
    #[error(
        "{topology}: places participants on other hosts, but this coordinator was built without multi-host support: build it with `cargo build --release --features multi-host` (docs/multi-host.md)"
    )]
    NoMultiHost { topology: String },
    /// A `[hosts]` key file that the relay could not use.
    #[error("host `{host}`: the key file {path} {why}")]
    KeyFile {
        host: String,
        path: String,
        why: KeyFileProblem,
    },
}

impl std::str::FromStr for HostOverride {
    type Err = PlacementError;
    fn from_str(s: &str) -> Result<Self, PlacementError> {
        let Some((name, endpoint)) = s.split_once('=') else {
            return Err(PlacementError::NotNameEndpoint {
                found: s.to_string(),
            });
        };
        if let Some(why) = endpoint_problem(endpoint) {
            return Err(PlacementError::Endpoint {
                endpoint: endpoint.to_string(),
                why,
            });
        }
        Ok(Self {
            name: name.to_string(),
            endpoint: endpoint.to_string(),
        })
    }
}

/// Applies `--host` overrides; an override naming no declared host is an error (exit 2).
pub fn apply_overrides(
    placement: &mut Placement,
    overrides: &[HostOverride],
) -> Result<(), PlacementError> {
    for o in overrides {
        match placement.hosts.iter_mut().find(|h| h.name == o.name) {
            Some(h) => h.connect = o.endpoint.clone(),
            None => {
                let known: Vec<&str> = placement.hosts.iter().map(|h| h.name.as_str()).collect();
                return Err(PlacementError::UnknownHost {
                    name: o.name.clone(),
                    endpoint: o.endpoint.clone(),
                    known: if known.is_empty() {
                        "none".to_string()
                    } else {
                        known.join(", ")
                    },
                });
            }
        }
    }
    Ok(())
}

/// The host of every participant (index into `placement.hosts`; `None`: the coordinator's).
pub fn participant_hosts(topology: &Topology, network: &Network) -> Vec<Option<usize>> {
    let p = &topology.placement;
    network
        .participants
        .iter()
        .map(|part| {
            let k = part.id.saturating_sub(1);
            match part.kind {
                ParticipantKind::Plant | ParticipantKind::Exosystem => {
                    p.node_host.get(k).copied().flatten()
                }
                ParticipantKind::Edge => p.edge_host.get(k).copied().flatten(),
                // Blocks run on the coordinator's host.
                ParticipantKind::Block => None,
            }
        })
        .collect()
}

/// The samples that cross hosts in every stage: each (source participant, destination host)
/// pair once, where some participant on the destination host reads the source's output and
/// the source runs elsewhere. Sorted.
pub fn crossings(network: &Network, hosts: &[Option<usize>]) -> Vec<(usize, Option<usize>)> {
    let mut out: Vec<(usize, Option<usize>)> = Vec::new();
    for (i, p) in network.participants.iter().enumerate() {
        for &src in &p.inputs {
            let pair = (src, hosts[i]);
            if hosts[src] != hosts[i] && !out.contains(&pair) {
                out.push(pair);
            }
        }
    }
    out.sort();
    out
}

/// How `drive` starts each participant: its relay when it runs on another host.
pub fn remote_agents(topology: &Topology, network: &Network) -> Vec<Option<RemoteAgent>> {
    let p = &topology.placement;
    participant_hosts(topology, network)
        .into_iter()
        .map(|h| {
            h.map(|h| RemoteAgent {
                host: p.hosts[h].name.clone(),
                connect: p.hosts[h].connect.clone(),
                key_file: p.hosts[h].key_file.clone(),
            })
        })
        .collect()
}

/// Each remote host's participants (ascending) and those of them whose outputs are read on
/// another host: one relay stands for all of a host's participants, and only those outputs
/// leave the host.
pub struct HostGroups {
    groups: Vec<(String, Vec<usize>, Vec<usize>)>,
}

impl HostGroups {
    pub fn new(network: &Network, remote: &[Option<RemoteAgent>]) -> Self {
        let host = |i: usize| {
            remote
                .get(i)
                .and_then(Option::as_ref)
                .map(|r| r.host.as_str())
        };
        let mut groups: Vec<(String, Vec<usize>, Vec<usize>)> = Vec::new();
        for i in 0..network.participants.len() {
            let Some(h) = host(i) else { continue };
            let read_elsewhere = network
                .participants
                .iter()
                .enumerate()
                .any(|(j, p)| host(j) != Some(h) && p.inputs.contains(&i));
            let g = match groups.iter_mut().position(|g| g.0 == h) {
                Some(g) => g,
                None => {
                    groups.push((h.to_string(), Vec::new(), Vec::new()));
                    groups.len() - 1
                }
            };
            groups[g].1.push(i);
            if read_elsewhere {
                groups[g].2.push(i);
            }
        }
        Self { groups }
    }

    fn group(&self, host: &str) -> Option<&(String, Vec<usize>, Vec<usize>)> {
        self.groups.iter().find(|g| g.0 == host)
    }

    /// The lowest participant placed on `host`.
    pub fn first_member(&self, host: &str) -> Option<usize> {
        self.group(host).and_then(|g| g.1.first().copied())
    }

    pub fn members_of(&self, host: &str) -> Vec<usize> {
        self.group(host).map(|g| g.1.clone()).unwrap_or_default()
    }

    /// The participants on `host` whose outputs are read elsewhere.
    pub fn read_elsewhere(&self, host: &str) -> Vec<usize> {
        self.group(host).map(|g| g.2.clone()).unwrap_or_default()
    }
}

/// A placement on other hosts needs a coordinator built with the `multi-host` feature.
pub fn check_supported(topology: &Topology) -> Result<(), PlacementError> {
    if topology.placement.is_distributed() && !cfg!(feature = "multi-host") {
        return Err(PlacementError::NoMultiHost {
            topology: topology.name.clone(),
        });
    }
    #[cfg(feature = "multi-host")]
    for h in &topology.placement.hosts {
        check_key_file(&h.name, std::path::Path::new(&h.key_file))?;
    }
    Ok(())
}

/// A host's key file, checked before anything starts (exit 2) in the form the relay reads it
/// (`cosync_multihost::remote::Key::read`): a regular file (a FIFO would wait out the
/// handshake, `/dev/zero` read without end), owner-only, 64 hex digits.
#[cfg(feature = "multi-host")]
fn check_key_file(host: &str, path: &std::path::Path) -> Result<(), PlacementError> {
    use std::os::unix::fs::PermissionsExt;
    let problem = |why: KeyFileProblem| PlacementError::KeyFile {
        host: host.to_string(),
        path: path.display().to_string(),
        why,
    };
    let text = cosync_files::read_regular_to_string(path, 4096)
        .map_err(|e| problem(KeyFileProblem::Read(e)))?;
    let mode = std::fs::metadata(path)
        .map_err(|e| problem(KeyFileProblem::Read(e)))?
        .permissions()
        .mode()
        & 0o777;
    if mode & 0o077 != 0 {
        return Err(problem(KeyFileProblem::Open { mode }));
    }
    let text = text.trim();
    if text.len() != 64 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(problem(KeyFileProblem::Format));
    }
    Ok(())
}

/// What is wrong with a host's key file.
#[derive(Debug, thiserror::Error)]
pub enum KeyFileProblem {
    #[error("cannot be read: {0}")]
    Read(std::io::Error),
    #[error("is readable by others (mode {mode:o}): chmod 600 it")]
    Open { mode: u32 },
    #[error("is not 64 hex digits (write one with `coordinator host --gen-key FILE`)")]
    Format,
}

/// Equal when they say the same (`std::io::Error` has no equality of its own), so that
/// [`PlacementError`] stays comparable in tests.
impl PartialEq for KeyFileProblem {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Read(a), Self::Read(b)) => {
                a.kind() == b.kind() && a.to_string() == b.to_string()
            }
            (Self::Open { mode: a }, Self::Open { mode: b }) => a == b,
            (Self::Format, Self::Format) => true,
            _ => false,
        }
    }
}

impl Eq for KeyFileProblem {}

/// The relays' counters (`logs/host-<name>.zenoh.json`, one per remote host, written by
/// relay.rs) for summary.json: per host, the samples sent down and received over Zenoh, the
/// records received, the commands exchanged, and each participant's remote pid and network
/// namespace. `None` when no participant ran elsewhere.
pub fn host_counters(logs: &std::path::Path) -> Option<serde_json::Value> {
    let mut hosts = serde_json::Map::new();
    let mut files: Vec<_> = std::fs::read_dir(logs)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".zenoh.json"))
        .collect();
    files.sort();
    for f in files {
        let Some(mut c) = std::fs::read_to_string(&f)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        else {
            continue;
        };
        let Some(host) = c["host"].as_str().map(str::to_string) else {
            continue;
        };
        if let Some(o) = c.as_object_mut() {
            o.remove("host");
        }
        hosts.insert(host, c);
    }
    (!hosts.is_empty()).then_some(serde_json::Value::Object(hosts))
}

/// `check`'s placement lines: each host, its participants, and the samples crossing hosts.
pub fn report(topology: &Topology, network: &Network, hosts: &[Option<usize>]) -> Vec<String> {
    let p = &topology.placement;
    let name = |h: Option<usize>| h.map_or("local", |h| p.hosts[h].name.as_str());
    let mut lines = vec!["placement:".to_string()];
    let mut groups: Vec<Option<usize>> = vec![None];
    groups.extend((0..p.hosts.len()).map(Some));
    for g in groups {
        let members: Vec<&str> = network
            .participants
            .iter()
            .zip(hosts)
            .filter(|(_, h)| **h == g)
            .map(|(part, _)| part.name.as_str())
            .collect();
        let addr = g.map_or_else(
            || "the coordinator's machine".to_string(),
            |h| format!("{}, key {}", p.hosts[h].connect, p.hosts[h].key_file),
        );
        lines.push(format!(
            "  host {} ({addr}): {}",
            name(g),
            if members.is_empty() {
                "no participants".to_string()
            } else {
                members.join(", ")
            }
        ));
    }
    let cross = crossings(network, hosts);
    let shown: Vec<String> = cross
        .iter()
        .map(|&(src, to)| {
            format!(
                "{} ({} → {})",
                network.participants[src].name,
                name(hosts[src]),
                name(to)
            )
        })
        .collect();
    lines.push(format!(
        "  samples crossing hosts per stage: {}{}",
        cross.len(),
        if shown.is_empty() {
            String::new()
        } else {
            format!(": {}", shown.join(", "))
        }
    ));
    let remote = hosts.iter().filter(|h| h.is_some()).count();
    lines.push(format!(
        "  records crossing hosts per recorded step: {remote}"
    ));
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_parse_and_apply_to_declared_hosts_only() {
        assert!("b=tcp/10.0.0.2:7447".parse::<HostOverride>().is_ok());
        assert!("b".parse::<HostOverride>().is_err());
        assert!("b=udp/1.2.3.4:1".parse::<HostOverride>().is_err());
        let mut p = Placement::default();
        let o: HostOverride = "c=tcp/127.0.0.1:7000".parse().unwrap();
        assert!(
            apply_overrides(&mut p, &[o])
                .unwrap_err()
                .to_string()
                .contains("no host `c`")
        );
    }

    /// fig2-left with nodes 3 and 4 on b: one group of four, and only the plants' outputs
    /// leave b (the exosystems are read by their own plants only).
    #[test]
    fn a_host_group_holds_its_participants_and_forwards_only_what_is_read_elsewhere() {
        let topology = crate::load::load(None).expect("the embedded default topology");
        let network = Network::build(&topology);
        let on_b = |name: &str| name.ends_with('3') || name.ends_with('4');
        let remote: Vec<Option<RemoteAgent>> = network
            .participants
            .iter()
            .map(|p| {
                on_b(&p.name).then(|| RemoteAgent {
                    host: "b".into(),
                    connect: "tcp/127.0.0.1:7447".into(),
                    key_file: "b.key".into(),
                })
            })
            .collect();
        let groups = HostGroups::new(&network, &remote);
        let names = |v: Vec<usize>| -> Vec<String> {
            let mut n: Vec<String> = v
                .into_iter()
                .map(|i| network.participants[i].name.clone())
                .collect();
            n.sort();
            n
        };
        assert_eq!(
            names(groups.members_of("b")),
            ["exo3", "exo4", "node3", "node4"]
        );
        assert_eq!(names(groups.read_elsewhere("b")), ["node3", "node4"]);
        let first = groups.first_member("b").expect("b has members");
        assert!(groups.members_of("b").iter().all(|&i| i >= first));
        assert!(groups.members_of("c").is_empty() && groups.first_member("c").is_none());
    }
}
