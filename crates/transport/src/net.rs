//! Opening a Zenoh session from Reflex's network settings: peer-to-peer by default (multicast
//! scouting finds the peers on the local network), explicit listen and connect endpoints, or a
//! client of a router.

use zenoh::Wait;

use crate::error::{Result, TransportError};

/// How this node joins the network.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NetConfig {
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`); empty: Zenoh's default.
    pub listen: Vec<String>,
    /// Endpoints to connect to (peers or a router).
    pub connect: Vec<String>,
    /// Multicast scouting (finds peers without endpoints); off when endpoints say it all.
    pub multicast: bool,
    /// Connect as a client of a router instead of as a peer.
    pub client: bool,
    /// Batches (64 KiB each) in a link's queue for data (frames): [`DATA_QUEUE`] holds a
    /// whole 512 x 424 f32 frame; Zenoh's own default is 2, and a frame that finds the queue
    /// full for 1 ms is dropped (live cameras) or waits (lockstep).
    pub data_queue: usize,
}

/// Default of [`NetConfig::data_queue`] (Zenoh's maximum).
pub const DATA_QUEUE: usize = 16;

/// How long a live camera's frame may wait for room in a full queue before Zenoh drops it,
/// microseconds (Zenoh's default: 1,000): a tenth of a 30 Hz camera's period, so a link
/// that stalls for a moment (a busy core) delays the frame instead of losing it.
pub const DROP_WAIT_US: u32 = 3_000;

impl Default for NetConfig {
    fn default() -> Self {
        Self {
            listen: Vec::new(),
            connect: Vec::new(),
            multicast: true,
            client: false,
            data_queue: DATA_QUEUE,
        }
    }
}

fn zenoh_err(what: &str) -> impl Fn(zenoh::Error) -> TransportError + '_ {
    move |e| TransportError::Zenoh(format!("{what}: {e}"))
}

fn check_endpoint(e: &str) -> Result<()> {
    let ok = e.starts_with("tcp/") && e.len() > 4 && e[4..].contains(':');
    if !ok {
        return Err(TransportError::Request(format!(
            "endpoint '{e}' is not tcp/HOST:PORT (this build speaks TCP only), e.g. tcp/127.0.0.1:7447"
        )));
    }
    Ok(())
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

impl NetConfig {
    /// The Zenoh configuration.
    pub fn zenoh_config(&self) -> Result<zenoh::Config> {
        for e in self.listen.iter().chain(&self.connect) {
            check_endpoint(e)?;
        }
        if self.client && self.connect.is_empty() {
            return Err(TransportError::Request(
                "a client needs a router to connect to: give --connect tcp/HOST:PORT".into(),
            ));
        }
        let mut c = zenoh::Config::default();
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v)
                .map_err(|e| TransportError::Zenoh(format!("config {k} = {v}: {e}")))
        };
        set(
            &mut c,
            "mode",
            if self.client {
                "\"client\""
            } else {
                "\"peer\""
            },
        )?;
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", &json_list(&self.listen))?;
        }
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", &json_list(&self.connect))?;
        }
        set(
            &mut c,
            "scouting/multicast/enabled",
            if self.multicast { "true" } else { "false" },
        )?;
        if !(1..=16).contains(&self.data_queue) {
            return Err(TransportError::Request(format!(
                "data queue of {} batches: give 1 to 16",
                self.data_queue
            )));
        }
        set(
            &mut c,
            "transport/link/tx/queue/size/data",
            &self.data_queue.to_string(),
        )?;
        set(
            &mut c,
            "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
            &DROP_WAIT_US.to_string(),
        )?;
        Ok(c)
    }

    /// Opens the session.
    pub fn open(&self) -> Result<zenoh::Session> {
        let c = self.zenoh_config()?;
        zenoh::open(c).wait().map_err(zenoh_err("open session"))
    }
}

/// Wall clock, ns since the Unix epoch (latency figures only).
pub fn wall_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// A free TCP port on 127.0.0.1 (for tests and benchmarks that need their own endpoints).
pub fn free_local_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")
        .map_err(|e| TransportError::Request(format!("no free local port: {e}")))?;
    l.local_addr()
        .map(|a| a.port())
        .map_err(|e| TransportError::Request(format!("no free local port: {e}")))
}
