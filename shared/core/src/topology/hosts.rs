//! Placement: `[hosts]` and `host = "…"` on `[[node]]`, `[[edge]]` and their
//! defaults. A node's exosystem goes with the node; without `host` a participant runs on the
//! coordinator's machine. This module only validates names and addresses: which samples cross
//! hosts is the coordinator's business.

use super::raw::*;
use super::spec::{HostSpec, Placement};
use super::validate::{Checker, R};

/// The name a topology may use for the coordinator's own machine.
pub const LOCAL_HOST: &str = "local";

impl Checker<'_> {
    pub(super) fn placement(&self, raw: &RawTopology, nodes: usize, edges: usize) -> R<Placement> {
        let mut hosts = Vec::new();
        if let Some(table) = &raw.hosts {
            for (name, h) in table.get_ref() {
                let field = format!("hosts.{name}");
                let span = h.span();
                if name == LOCAL_HOST || !valid_name(name) {
                    return Err(self.err(
                        &span,
                        field,
                        format!(
                            "expected a host name of letters, digits, `-` and `_` other than `{LOCAL_HOST}`, found `{name}`"
                        ),
                    ));
                }
                let h = h.get_ref();
                let Some(connect) = &h.connect else {
                    return Err(self.missing(
                        &span,
                        format!("{field}.connect"),
                        "connect",
                        "the host daemon's Zenoh endpoint, such as \"tcp/10.0.0.2:7447\"",
                    ));
                };
                if let Some(why) = endpoint_problem(connect.get_ref()) {
                    return Err(self.err(
                        &connect.span(),
                        format!("{field}.connect"),
                        why.to_string(),
                    ));
                }
                let Some(key_file) = &h.key_file else {
                    return Err(self.missing(
                        &span,
                        format!("{field}.key_file"),
                        "key_file",
                        "the file `coordinator host --gen-key FILE` wrote (relative to the topology file)",
                    ));
                };
                if key_file.get_ref().trim().is_empty() {
                    return Err(self.err(
                        &key_file.span(),
                        format!("{field}.key_file"),
                        "expected a file name, found an empty string",
                    ));
                }
                hosts.push(HostSpec {
                    name: name.clone(),
                    connect: connect.get_ref().clone(),
                    key_file: self.relative_to_topology(key_file.get_ref()),
                    location: self.ix.location(span.start),
                });
            }
        }
        let node_default = self.host_ref(
            &hosts,
            raw.node_defaults
                .as_ref()
                .and_then(|d| d.get_ref().host.as_ref()),
            "node_defaults.host",
        )?;
        let edge_default = self.host_ref(
            &hosts,
            raw.edge_defaults
                .as_ref()
                .and_then(|d| d.get_ref().host.as_ref()),
            "edge_defaults.host",
        )?;
        let mut node_host = vec![node_default; nodes];
        for e in raw.node.as_deref().unwrap_or(&[]) {
            let e = e.get_ref();
            if let (Some(id), Some(h)) = (&e.id, &e.host) {
                let id = id.get_ref().0;
                let at = self.host_ref(&hosts, Some(h), &format!("node[{id}].host"))?;
                if let Some(slot) = usize::try_from(id - 1)
                    .ok()
                    .and_then(|k| node_host.get_mut(k))
                {
                    *slot = at;
                }
            }
        }
        let mut edge_host = vec![edge_default; edges];
        for e in raw.edge.as_deref().unwrap_or(&[]) {
            let e = e.get_ref();
            if let (Some(id), Some(h)) = (&e.id, &e.host) {
                let id = id.get_ref().0;
                let at = self.host_ref(&hosts, Some(h), &format!("edge[{id}].host"))?;
                if let Some(slot) = usize::try_from(id - 1)
                    .ok()
                    .and_then(|k| edge_host.get_mut(k))
                {
                    *slot = at;
                }
            }
        }
        Ok(Placement {
            hosts,
            node_host,
            edge_host,
        })
    }

    /// `host = "name"`: the index into `hosts`, `None` for the coordinator's machine.
    fn host_ref(
        &self,
        hosts: &[HostSpec],
        value: Option<&S<String>>,
        field: &str,
    ) -> R<Option<usize>> {
        let Some(v) = value else { return Ok(None) };
        let name = v.get_ref();
        if name == LOCAL_HOST {
            return Ok(None);
        }
        match hosts.iter().position(|h| &h.name == name) {
            Some(i) => Ok(Some(i)),
            None => {
                let known: Vec<String> = std::iter::once(format!("`{LOCAL_HOST}`"))
                    .chain(hosts.iter().map(|h| format!("`{}`", h.name)))
                    .collect();
                Err(self.err(
                    &v.span(),
                    field,
                    format!(
                        "unknown host `{name}`: expected one of {} (declare it in [hosts])",
                        known.join(", ")
                    ),
                ))
            }
        }
    }

    /// A path of the topology file, relative to its directory unless absolute.
    fn relative_to_topology(&self, path: &str) -> String {
        match self.base_dir {
            Some(base) if !path.starts_with('/') && !base.is_empty() => {
                let mut rest = path;
                while let Some(r) = rest.strip_prefix("./") {
                    rest = r;
                }
                format!("{}/{rest}", base.trim_end_matches('/'))
            }
            _ => path.to_string(),
        }
    }
}

fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// A text that is not an explicit TCP endpoint `tcp/<address>:<port>`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected a Zenoh TCP endpoint such as \"tcp/10.0.0.2:7447\", found {found:?}")]
pub struct NotAnEndpoint {
    pub found: String,
}

/// Why `endpoint` is not an explicit TCP endpoint `tcp/<address>:<port>` (a multi-host run
/// connects only where it is told: no scouting, no other transports), if it is not.
pub fn endpoint_problem(endpoint: &str) -> Option<NotAnEndpoint> {
    let shown = || NotAnEndpoint {
        found: endpoint.to_string(),
    };
    let Some(rest) = endpoint.strip_prefix("tcp/") else {
        return Some(shown());
    };
    let Some((addr, port)) = rest.rsplit_once(':') else {
        return Some(shown());
    };
    let addr = addr.trim_start_matches('[').trim_end_matches(']');
    if addr.is_empty()
        || port.parse::<u16>().map_or(true, |p| p == 0)
        || !addr
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | ':'))
    {
        return Some(shown());
    }
    None
}
