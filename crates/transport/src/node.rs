//! The nodes on Zenoh: [`serve`] runs an [`Engine`] on a session (what `reflex serve` does),
//! [`Outlet`] publishes a node's messages (cameras, joints, the lockstep clock), [`Inlet`]
//! receives the engine's outputs in order.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

use crate::engine::{Call, Clock, Engine, Topic};
use crate::error::{Result, TransportError};
use crate::keys::Keys;
use crate::net::wall_ns;
use crate::record::Recorder;
use crate::wire::{self, CommandMsg, DepthMeta, Header, Kind};

fn zerr(what: &str) -> impl Fn(zenoh::Error) -> TransportError + '_ {
    move |e| TransportError::Zenoh(format!("{what}: {e}"))
}

/// How [`serve`] runs.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The cell's and robot's keys.
    pub keys: Keys,
    /// Diagnostics are published this often (wall clock).
    pub diagnostics_period: Duration,
    /// With [`Clock::Joints`]: tick on the wall clock when no tick came for this long, so a
    /// vanished robot controller or camera still ends in a stop.
    pub input_timeout: Duration,
    /// Return when no input came for this long after the first one (`None`: run until stopped).
    pub exit_idle: Option<Duration>,
    /// Return after this long in all (`None`: no limit).
    pub max_run: Option<Duration>,
    /// Return once this is set (by another thread).
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What a [`serve`] run did. Latencies are wall clock from a frame's publication (its
/// header's send time) to each stage, so each figure includes those before it.
#[derive(Debug, Clone, Default)]
pub struct ServeReport {
    /// Commands published.
    pub commands: u64,
    /// Messages received.
    pub messages: u64,
    /// A frame's publication to its delivery by Zenoh to the node (the subscriber's callback).
    pub to_delivery: crate::stats::Latency,
    /// A frame's publication to the node loop taking it from the queue.
    pub to_arrival: crate::stats::Latency,
    /// A frame's publication to the end of its decoding.
    pub to_decoded: crate::stats::Latency,
    /// A frame's publication to the end of its processing by the controller (a frame
    /// stamped after the robot's last joint state waits for the next one first).
    pub to_processed: crate::stats::Latency,
    /// A frame's publication to the command of the next tick (the command that used it).
    pub to_command: crate::stats::Latency,
    /// Per frame: decoding alone (header, pixels to metres, LZ4), ns.
    pub decode: crate::stats::Latency,
    /// Per tick: the controller's tick alone, ns.
    pub tick: crate::stats::Latency,
}

/// The node's sequence counter and send buffer: every message it publishes goes through
/// [`Sender::send`] (header, encoding, put).
struct Sender {
    seq: u64,
    out: Vec<u8>,
}

impl Sender {
    /// Encodes a message of `kind` with `encode` after its header and publishes it; returns
    /// the header.
    fn send(
        &mut self,
        publisher: &zenoh::pubsub::Publisher<'_>,
        kind: Kind,
        stamp: f64,
        encode: impl FnOnce(&mut Vec<u8>, &Header) -> Result<()>,
    ) -> Result<Header> {
        let h = Header {
            kind,
            seq: self.seq,
            stamp,
            sent_ns: wall_ns(),
        };
        self.seq += 1;
        encode(&mut self.out, &h)?;
        publisher
            .put(self.out.as_slice())
            .wait()
            .map_err(|e| TransportError::Zenoh(format!("publish {}: {e}", kind.as_str())))?;
        Ok(h)
    }
}

/// A received message with the wall time of its delivery.
type Delivered = (u64, zenoh::sample::Sample);

/// Messages queued between Zenoh's delivery and the node loop at most (then Zenoh waits:
/// nothing is dropped here).
const INPUT_QUEUE: usize = 4096;

/// Parses a received key into the engine's topic (`None`: not an input of this engine).
pub fn topic_of<'k>(keys: &Keys, key: &'k str) -> Option<Topic<'k>> {
    let rest = key
        .strip_prefix("reflex/")?
        .strip_prefix(keys.cell.as_str())?;
    let rest = rest.strip_prefix('/')?;
    if let Some(cam) = rest.strip_prefix("camera/") {
        let (name, what) = cam.split_once('/')?;
        return match what {
            "depth" => Some(Topic::Depth(name)),
            "baseline" => Some(Topic::Baseline(name)),
            _ => None,
        };
    }
    let r = rest.strip_prefix("robot/")?;
    let (robot, what) = r.split_once('/')?;
    if robot != keys.robot {
        return None;
    }
    match what {
        "joints" => Some(Topic::Joints),
        "tick" => Some(Topic::Tick),
        "task" => Some(Topic::Task),
        _ => None,
    }
}

/// Runs the engine on `session` until `exit_idle` or `max_run` ends it: every input message
/// goes through [`Engine::on_message`] (and into `recorder`); each tick's events and command
/// are published, events first, commands and events at Zenoh's real-time priority.
pub fn serve(
    session: &zenoh::Session,
    engine: &mut Engine,
    clock: Clock,
    options: &ServeOptions,
    mut recorder: Option<&mut Recorder>,
) -> Result<ServeReport> {
    let keys = &options.keys;
    // One subscriber for everything: one publisher's messages stay in their order. Its
    // callback only stamps the delivery and queues the sample (no copy).
    let (tx, rx) = std::sync::mpsc::sync_channel::<Delivered>(INPUT_QUEUE);
    let _sub = session
        .declare_subscriber(keys.all())
        .callback(move |sample| {
            let _ = tx.send((wall_ns(), sample));
        })
        .wait()
        .map_err(zerr("subscribe"))?;
    let publisher = |key: String| {
        session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(zerr("declare publisher"))
    };
    let command_pub = publisher(keys.command())?;
    let events_pub = publisher(keys.events())?;
    let diag_pub = session
        .declare_publisher(keys.diagnostics())
        .wait()
        .map_err(zerr("declare publisher"))?;

    let started = Instant::now();
    let mut last_input: Option<Instant> = None;
    let mut last_tick_wall = Instant::now();
    let mut last_diag: Option<Instant> = None;
    let mut sender = Sender {
        seq: 0,
        out: Vec::new(),
    };
    // A fragmented payload is gathered here (reused), a contiguous one read in place.
    let mut gather: Vec<u8> = Vec::new();
    let mut report = ServeReport::default();
    let mut record_error: Option<TransportError> = None;
    loop {
        let now = Instant::now();
        if options.max_run.is_some_and(|m| now - started >= m)
            || options
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
        {
            break;
        }
        if let (Some(idle), Some(last)) = (options.exit_idle, last_input)
            && now - last >= idle
        {
            break;
        }
        if last_diag.is_none_or(|d| now - d >= options.diagnostics_period) {
            last_diag = Some(now);
            let extra = serde_json::json!({
                "messages": report.messages,
                "commands": report.commands,
                "frame_to_command_ms": report.to_command.summary_ms(),
            });
            let text = engine.diagnostics_json(&extra);
            sender.send(
                &diag_pub,
                Kind::Diagnostics,
                engine.last_tick().unwrap_or(0.0),
                |out, h| {
                    wire::encode_text(out, h, 0, &text);
                    Ok(())
                },
            )?;
        }
        let wait = options
            .diagnostics_period
            .min(Duration::from_millis(20))
            .max(Duration::from_millis(1));
        let sample = match rx.recv_timeout(wait) {
            Ok(s) => Some(s),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => None,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(TransportError::Zenoh(
                    "the subscriber closed: the session ended".into(),
                ));
            }
        };
        let mut ticked = None;
        let mut frame: Option<(u64, u64, u64)> = None;
        let mut decode_ns = 0;
        let mut handled = false;
        {
            let rec_ns = wall_ns();
            let mut record = |call: &Call<'_>| {
                if let Some(r) = recorder.as_deref_mut()
                    && record_error.is_none()
                    && let Err(e) = r.call(call, rec_ns)
                {
                    record_error = Some(e);
                }
            };
            if let Some((delivered_ns, sample)) = sample {
                let key = sample.key_expr().as_str();
                if let Some(topic) = topic_of(keys, key) {
                    report.messages += 1;
                    last_input = Some(Instant::now());
                    let payload = sample.payload();
                    let mut slices = payload.slices();
                    let bytes: &[u8] = match (slices.next(), slices.next()) {
                        (Some(one), None) => one,
                        (None, _) => &[],
                        _ => {
                            gather.clear();
                            for s in payload.slices() {
                                gather.extend_from_slice(s);
                            }
                            &gather
                        }
                    };
                    if let (Topic::Depth(_), Ok((h, _))) = (topic, wire::read_header(bytes)) {
                        frame = Some((h.sent_ns, delivered_ns, rec_ns));
                    }
                    ticked = engine.on_message(topic, bytes, &mut record)?;
                    handled = true;
                    decode_ns = engine.last_decode_ns();
                }
            }
            // Inputs that stopped, or that come but never tick (a clock that jumped back).
            if ticked.is_none()
                && clock == Clock::Joints
                && engine.last_tick().is_some()
                && last_tick_wall.elapsed() >= options.input_timeout
            {
                ticked =
                    engine.watchdog_tick(last_tick_wall.elapsed().as_secs_f64(), &mut record)?;
            }
        }
        if let Some(e) = record_error.take() {
            return Err(e);
        }
        if let Some((sent, delivered, taken)) = frame {
            for (l, at) in [
                (&mut report.to_delivery, delivered),
                (&mut report.to_arrival, taken),
                (&mut report.to_decoded, taken + decode_ns),
            ] {
                l.pending(sent);
                l.used(at);
            }
            report.decode.push(decode_ns);
        }
        let processed = wall_ns();
        for &sent in engine.pushed_frames().iter().filter(|_| handled) {
            report.to_processed.pending(sent);
            report.to_processed.used(processed);
            report.to_command.pending(sent);
        }
        if let Some(tick) = ticked {
            last_tick_wall = Instant::now();
            report.tick.push(engine.last_tick_ns());
            let step = tick.command.step;
            let stamp = engine.last_tick().unwrap_or(0.0);
            for line in &tick.events {
                sender.send(&events_pub, Kind::Event, stamp, |out, h| {
                    wire::encode_text(out, h, step, line);
                    Ok(())
                })?;
            }
            let h = sender.send(&command_pub, Kind::Command, stamp, |out, h| {
                wire::encode_command(out, h, &tick.command)
            })?;
            report.to_command.used(h.sent_ns);
            report.commands += 1;
            if let Some(r) = recorder.as_deref_mut() {
                // The recorded command's sent time is not part of a replay's comparison.
                r.command(&sender.out, h.stamp, wall_ns())?;
            }
        }
    }
    Ok(report)
}

/// Publishes a node's messages, one sequence counter per key.
pub struct Outlet<'s> {
    session: &'s zenoh::Session,
    publishers: HashMap<String, (zenoh::pubsub::Publisher<'static>, u64)>,
    block: bool,
    buf: Vec<u8>,
    scratch: Vec<u8>,
}

impl std::fmt::Debug for Outlet<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Outlet")
            .field("keys", &self.publishers.len())
            .finish()
    }
}

impl<'s> Outlet<'s> {
    /// An outlet on `session`; `block`: wait when the network is congested (lockstep, nothing
    /// lost) instead of dropping (live cameras: a lost frame is a sensor fault).
    pub fn new(session: &'s zenoh::Session, block: bool) -> Self {
        Self {
            session,
            publishers: HashMap::new(),
            block,
            buf: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Declares the publisher of `key` now (so subscribers learn of it early).
    pub fn declare(&mut self, key: &str) -> Result<()> {
        if !self.publishers.contains_key(key) {
            let cc = if self.block {
                CongestionControl::Block
            } else {
                CongestionControl::Drop
            };
            // One priority for all: a node's messages keep their order on its link (a joint
            // state never overtakes the frame sent before it, so no run depends on timing).
            let p = self
                .session
                .declare_publisher(key.to_owned())
                .congestion_control(cc)
                .express(true)
                .wait()
                .map_err(zerr("declare publisher"))?;
            self.publishers.insert(key.to_owned(), (p, 0));
        }
        Ok(())
    }

    fn header(&mut self, key: &str, kind: Kind, stamp: f64) -> Result<Header> {
        self.declare(key)?;
        let slot = self.publishers.get_mut(key).expect("declared above");
        let seq = slot.1;
        slot.1 += 1;
        Ok(Header {
            kind,
            seq,
            stamp,
            sent_ns: wall_ns(),
        })
    }

    fn put(&mut self, key: &str) -> Result<()> {
        let (p, _) = &self.publishers[key];
        // The encoded message goes to Zenoh as it is (no copy); the next one is encoded into
        // a buffer of the same capacity (one allocation, no growth).
        let cap = self.buf.capacity();
        let msg = std::mem::replace(&mut self.buf, Vec::with_capacity(cap));
        p.put(msg).wait().map_err(zerr("publish"))
    }

    /// Publishes raw bytes on `key` as they are (fault injection in tests).
    pub fn put_raw(&mut self, key: &str, bytes: &[u8]) -> Result<()> {
        self.declare(key)?;
        self.buf.clear();
        self.buf.extend_from_slice(bytes);
        self.put(key)
    }

    /// Encodes a depth or baseline frame without publishing it (the last encoded bytes).
    pub fn encode_depth(
        &mut self,
        key: &str,
        kind: Kind,
        stamp: f64,
        meta: &DepthMeta,
        depth: &[f32],
    ) -> Result<&[u8]> {
        let h = self.header(key, kind, stamp)?;
        wire::encode_depth(&mut self.buf, &mut self.scratch, &h, meta, depth)?;
        Ok(&self.buf)
    }

    /// Publishes a depth or baseline frame; returns its size on the wire, bytes.
    pub fn depth(
        &mut self,
        key: &str,
        kind: Kind,
        stamp: f64,
        meta: &DepthMeta,
        depth: &[f32],
    ) -> Result<usize> {
        let n = self.encode_depth(key, kind, stamp, meta, depth)?.len();
        self.put(key)?;
        Ok(n)
    }

    /// Publishes a joint state.
    pub fn joints(&mut self, key: &str, t: f64, q: &[f64]) -> Result<()> {
        let h = self.header(key, Kind::Joints, t)?;
        wire::encode_joints(&mut self.buf, &h, q)?;
        self.put(key)
    }

    /// Publishes a new task for the robot.
    pub fn task(
        &mut self,
        key: &str,
        stamp: f64,
        task: &reflex_app::config::TaskSpec,
    ) -> Result<()> {
        let h = self.header(key, Kind::Task, stamp)?;
        wire::encode_task(&mut self.buf, &h, task)?;
        self.put(key)
    }

    /// Publishes a lockstep tick.
    pub fn tick(&mut self, key: &str, t: f64, step: u64, frames: u32) -> Result<()> {
        let h = self.header(key, Kind::Tick, t)?;
        wire::encode_tick(&mut self.buf, &h, step, frames);
        self.put(key)
    }
}

/// One output of the engine as received.
#[derive(Debug, Clone, PartialEq)]
pub enum EngineOutput {
    /// An event line of a step.
    Event(u64, String),
    /// A command (and its header's sent time).
    Command(CommandMsg, Header),
    /// A diagnostics document.
    Diagnostics(String),
}

/// Receives an engine's outputs, in the order it published them.
pub struct Inlet {
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl std::fmt::Debug for Inlet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Inlet").finish()
    }
}

impl Inlet {
    /// Subscribes to the engine outputs of `keys`.
    pub fn new(session: &zenoh::Session, keys: &Keys) -> Result<Self> {
        let sub = session
            .declare_subscriber(keys.engine_outputs())
            .with(zenoh::handlers::FifoChannel::new(4096))
            .wait()
            .map_err(zerr("subscribe"))?;
        Ok(Self { sub })
    }

    /// The next output, waiting at most `timeout` (`None`: nothing came).
    pub fn next(&self, timeout: Duration) -> Result<Option<EngineOutput>> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(s) = self.sub.recv_timeout(left).map_err(zerr("receive"))? else {
                return Ok(None);
            };
            let bytes = s.payload().to_bytes();
            let (h, body) = wire::read_header(&bytes)?;
            return Ok(Some(match h.kind {
                Kind::Event => {
                    let (step, text) = wire::decode_text(body, Kind::Event)?;
                    EngineOutput::Event(step, text.to_owned())
                }
                Kind::Command => EngineOutput::Command(wire::decode_command(body)?, h),
                Kind::Diagnostics => {
                    EngineOutput::Diagnostics(wire::decode_text(body, Kind::Diagnostics)?.1.into())
                }
                _ => continue,
            }));
        }
    }

    /// Waits for the command of `step`, collecting its events before it; other steps' outputs
    /// and diagnostics are skipped.
    pub fn command_of(&self, step: u64, timeout: Duration) -> Result<(CommandMsg, Vec<String>)> {
        let deadline = Instant::now() + timeout;
        let mut events = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.next(left)? {
                None => {
                    return Err(TransportError::Timeout(format!(
                        "the engine sent no command for step {step} within {:.1} s: is reflex serve running with the same --cell, --robot and endpoints?",
                        timeout.as_secs_f64()
                    )));
                }
                Some(EngineOutput::Event(s, line)) if s == step => events.push(line),
                Some(EngineOutput::Command(c, _)) if c.step == step => {
                    if events.len() != c.events as usize {
                        return Err(TransportError::Request(format!(
                            "step {step}: the command announces {} event(s), {} arrived",
                            c.events,
                            events.len()
                        )));
                    }
                    return Ok((c, events));
                }
                Some(_) => {}
            }
        }
    }

    /// Waits for a diagnostics document for which `pred` holds.
    pub fn diagnostics_until(
        &self,
        timeout: Duration,
        pred: impl Fn(&serde_json::Value) -> bool,
    ) -> Result<serde_json::Value> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.next(left)? {
                None => {
                    return Err(TransportError::Timeout(format!(
                        "no engine diagnostics as awaited within {:.1} s: is reflex serve running with the same --cell, --robot and endpoints?",
                        timeout.as_secs_f64()
                    )));
                }
                Some(EngineOutput::Diagnostics(text)) => {
                    if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text)
                        && pred(&v)
                    {
                        return Ok(v);
                    }
                }
                Some(_) => {}
            }
        }
    }
}

/// A plain subscriber: the raw messages of a key expression, in order.
pub struct Receiver {
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl std::fmt::Debug for Receiver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Receiver").finish()
    }
}

impl Receiver {
    /// Subscribes to `key_expr`.
    pub fn new(session: &zenoh::Session, key_expr: String) -> Result<Self> {
        let sub = session
            .declare_subscriber(key_expr)
            .with(zenoh::handlers::FifoChannel::new(4096))
            .wait()
            .map_err(zerr("subscribe"))?;
        Ok(Self { sub })
    }

    /// The next message's bytes, waiting at most `timeout`.
    pub fn recv(&self, timeout: Duration) -> Result<Option<Vec<u8>>> {
        Ok(self
            .sub
            .recv_timeout(timeout)
            .map_err(zerr("receive"))?
            .map(|s| s.payload().to_bytes().into_owned()))
    }
}
