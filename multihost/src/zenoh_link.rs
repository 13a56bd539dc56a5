//! The one module that knows Zenoh (`tests/invariants.rs` checks it): a session
//! configured for explicit endpoints only — no multicast scouting, no gossip, no other
//! transport than TCP — that puts byte messages on keys and hands every message of its
//! subscriptions, in arrival order, to one blocking queue; and liveliness tokens, which Zenoh
//! withdraws the moment a session or its connection ends (a killed peer is known at once,
//! not after a silence).

use std::sync::mpsc::{Receiver, Sender, channel};
use std::time::Duration;

use zenoh::Wait;

/// The Zenoh crate itself, for the tests that play a keyless stranger on a daemon's port:
/// they must speak Zenoh as any client would, and this module stays its only user here.
pub use zenoh;

/// A failure of the Zenoh session.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// A configuration key that Zenoh refused.
    #[error("zenoh: configuring {key}: {source}")]
    Config { key: String, source: zenoh::Error },
    /// Opening the session, declaring on it or putting on it failed.
    #[error("zenoh: {0}")]
    Session(zenoh::Error),
}

fn err(e: zenoh::Error) -> LinkError {
    LinkError::Session(e)
}

/// What [`Link::watch_alive`] appends to the key of a withdrawn token (not a valid key
/// expression, so no message can carry it).
pub const GONE: &str = "#gone";

/// One message: its key and its bytes.
pub type Message = (String, Vec<u8>);

/// A Zenoh session with its subscriptions' queue.
pub struct Link {
    // Field order is drop order: subscriptions and tokens before the session.
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    tokens: Vec<zenoh::liveliness::LivelinessToken>,
    session: zenoh::Session,
    tx: Sender<Message>,
    rx: std::sync::Mutex<Receiver<Message>>,
}

/// The configuration every cosync session shares: TCP only, where it is told.
fn config(mode: &str, listen: &[&str], connect: &[&str]) -> Result<zenoh::Config, LinkError> {
    let mut c = zenoh::Config::default();
    let list = |v: &[&str]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|source| LinkError::Config {
                key: key.to_string(),
                source,
            })
    };
    set(&mut c, "mode", format!("\"{mode}\""))?;
    set(&mut c, "listen/endpoints", list(listen))?;
    set(&mut c, "connect/endpoints", list(connect))?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "scouting/gossip/enabled", "false".into())?;
    set(&mut c, "adminspace/enabled", "false".into())?;
    if !connect.is_empty() {
        // Give up (an error) when the endpoint cannot be reached in 3 s.
        set(&mut c, "connect/timeout_ms", "3000".into())?;
        set(&mut c, "connect/exit_on_failure", "true".into())?;
    }
    Ok(c)
}

impl Link {
    /// A host daemon's session, accepting connections on `endpoint` only, from at most
    /// `max_peers` Zenoh sessions at once (one TCP link each; handshakes still pending are
    /// at most 16), so that connecting is no way to grow the daemon without bound.
    pub fn listen(endpoint: &str, max_peers: usize) -> Result<Self, LinkError> {
        let mut c = config("peer", &[endpoint], &[])?;
        for (key, value) in [
            ("transport/unicast/max_sessions", max_peers.to_string()),
            ("transport/unicast/max_links", "1".to_string()),
            ("transport/unicast/accept_pending", "16".to_string()),
            ("transport/unicast/accept_timeout", "5000".to_string()),
        ] {
            c.insert_json5(key, &value)
                .map_err(|source| LinkError::Config {
                    key: key.to_string(),
                    source,
                })?;
        }
        Self::open(c)
    }

    /// A coordinator-side session connected to the daemon at `endpoint`; it listens nowhere.
    pub fn connect(endpoint: &str) -> Result<Self, LinkError> {
        Self::open(config("client", &[], &[endpoint])?)
    }

    fn open(config: zenoh::Config) -> Result<Self, LinkError> {
        let session = zenoh::open(config).wait().map_err(err)?;
        let (tx, rx) = channel();
        Ok(Self {
            subscribers: Vec::new(),
            tokens: Vec::new(),
            session,
            tx,
            rx: std::sync::Mutex::new(rx),
        })
    }

    /// Queues every message put on keys matching `key_expr` from now on.
    pub fn subscribe(&mut self, key_expr: &str) -> Result<(), LinkError> {
        let tx = self.tx.clone();
        let sub = self
            .session
            .declare_subscriber(key_expr.to_string())
            .callback(move |sample| {
                let _ = tx.send((
                    sample.key_expr().as_str().to_string(),
                    sample.payload().to_bytes().into_owned(),
                ));
            })
            .wait()
            .map_err(err)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Says this session is alive on `key` for as long as it lasts.
    pub fn declare_alive(&mut self, key: &str) -> Result<(), LinkError> {
        let token = self
            .session
            .liveliness()
            .declare_token(key.to_string())
            .wait()
            .map_err(err)?;
        self.tokens.push(token);
        Ok(())
    }

    /// Queues `(<token key>` + [`GONE`]`, [])` whenever a liveliness token matching `key_expr`
    /// is withdrawn: its session ended, or the connection to it broke.
    pub fn watch_alive(&mut self, key_expr: &str) -> Result<(), LinkError> {
        let tx = self.tx.clone();
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(key_expr.to_string())
            // With history, tokens declared before this subscription are known too, so that
            // their withdrawal is reported.
            .history(true)
            .callback(move |sample| {
                if sample.kind() == zenoh::sample::SampleKind::Delete {
                    let _ = tx.send((format!("{}{GONE}", sample.key_expr().as_str()), Vec::new()));
                }
            })
            .wait()
            .map_err(err)?;
        self.subscribers.push(sub);
        Ok(())
    }

    /// Puts `bytes` on `key` (reliable, in order per key).
    pub fn put(&self, key: &str, bytes: Vec<u8>) -> Result<(), LinkError> {
        self.session.put(key.to_string(), bytes).wait().map_err(err)
    }

    /// The next queued message, waiting at most `within`.
    pub fn recv(&self, within: Duration) -> Option<Message> {
        let rx = self.rx.lock().unwrap_or_else(|e| e.into_inner());
        rx.recv_timeout(within).ok()
    }
}
