//! The engine as a node, without the network: [`Engine`] turns received messages into calls
//! of the [`Controller`] ([`Call`]: the only way it is driven, so a recording of the calls
//! replays bit for bit) and gives back what to publish.
//!
//! Faults of the network become faults of the sensor: a frame that is a duplicate (same
//! camera, same sequence number) or out of order (stamp before the camera's last) is dropped
//! and counted; a frame stamped after the engine's time (a camera clock ahead) is dropped and
//! counted; a late frame goes to the controller, whose watchdog refuses it as stale; a camera
//! whose frames stop (lost, vanished publisher) goes stale in the watchdog; joint states that
//! run backwards (a clock jump) are refused and counted, and without fresh joint states the
//! watchdog stops for stale joints. Each ends in the protective stop a camera fault gives.
//!
//! A task message becomes [`Call::Task`] at the engine's time (the last joint state or tick):
//! the controller's [`Controller::set_task`] checks it, and its `task_accepted` or
//! `task_refused` event goes out with the next tick's events; a task whose JSON does not
//! parse is counted as malformed and named in the diagnostics, like any message.

use std::collections::BTreeMap;

use reflex_app::{Controller, FrameVerdict};

use crate::error::{Result, TransportError};
use crate::wire::{self, CommandMsg, DepthMeta, Header, Kind};

/// A frame stamped up to this much after the robot's last joint state waits for the robot's
/// clock; further ahead it is a clock fault and dropped, seconds.
pub const AHEAD_LIMIT: f64 = 0.1;

/// When the engine ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// On each tick message of the lockstep clock (the simulator): deterministic.
    Ticks,
    /// On the first joint state at or after the last tick plus one control period (the robot
    /// controller's clock); the node also ticks when inputs stop (see [`Engine::watchdog_tick`]).
    Joints,
}

/// One call of the controller.
#[derive(Debug, Clone, PartialEq)]
pub enum Call<'a> {
    /// `set_baseline(camera, frames, setpoint)`.
    Baseline {
        /// Camera index.
        camera: usize,
        /// The empty cell's frames.
        frames: Vec<&'a [f32]>,
    },
    /// `push_joints(t, q)`.
    Joints {
        /// Joint state time.
        t: f64,
        /// Positions.
        q: &'a [f64],
    },
    /// `push_frame(camera, t, stamp, depth)`.
    Frame {
        /// Camera index.
        camera: usize,
        /// Arrival, engine time.
        t: f64,
        /// Capture stamp.
        stamp: f64,
        /// Metres.
        depth: &'a [f32],
    },
    /// `set_task(t, task)`, the task as its JSON text (parsed by the call, so that a replay
    /// parses the same bytes).
    Task {
        /// Engine time.
        t: f64,
        /// The task message's JSON document.
        text: &'a str,
    },
    /// `tick(t)`, with the step it answers.
    Tick {
        /// Tick time.
        t: f64,
        /// The step (lockstep) or a count of ticks.
        step: u64,
    },
}

/// What one tick gives to publish.
#[derive(Debug, Clone, PartialEq)]
pub struct TickOutput {
    /// The event log's lines of this tick.
    pub events: Vec<String>,
    /// The command.
    pub command: CommandMsg,
}

/// Counts of what the engine received and did (the diagnostics).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Counters {
    /// Frames given to the controller.
    pub frames: u64,
    /// Of those, refused by the watchdog.
    pub frames_rejected: u64,
    /// Frames dropped as duplicates.
    pub duplicates: u64,
    /// Frames dropped as out of order.
    pub out_of_order: u64,
    /// Frames dropped as stamped after the engine's time.
    pub frames_ahead: u64,
    /// Frames dropped before the baselines were complete.
    pub frames_early: u64,
    /// Frames of unknown cameras or of the wrong size or intrinsics.
    pub frames_foreign: u64,
    /// Joint states given to the controller.
    pub joints: u64,
    /// Joint states refused (out of order, wrong length).
    pub joints_refused: u64,
    /// Messages that did not decode.
    pub malformed: u64,
    /// Ticks.
    pub ticks: u64,
    /// Ticks of the node's watchdog (inputs stopped).
    pub watchdog_ticks: u64,
    /// Lockstep steps with more frames than their tick announced.
    pub lockstep_mismatches: u64,
    /// Lockstep frames of a step already ticked (dropped).
    pub frames_late: u64,
    /// Lockstep ticks before the baselines or of a step already ticked.
    pub ticks_refused: u64,
    /// Tasks the controller accepted.
    pub tasks: u64,
    /// Tasks the controller refused (the reason is in the `task_refused` event).
    pub tasks_refused: u64,
}

/// A lockstep frame waiting for its step's tick.
#[derive(Debug)]
struct Pending {
    camera: usize,
    seq: u64,
    sent_ns: u64,
    stamp: f64,
    step: u64,
    depth: Vec<f32>,
}

/// The engine (see the module docs).
pub struct Engine {
    controller: Controller,
    clock: Clock,
    names: BTreeMap<String, usize>,
    /// Baseline frames received per camera, by place in the set (until set).
    baselines: Vec<Vec<Option<Vec<f32>>>>,
    baseline_set: Vec<bool>,
    last_seq: Vec<Option<u64>>,
    last_stamp: Vec<Option<f64>>,
    now: Option<f64>,
    last_tick: Option<f64>,
    ticks: u64,
    pending: Vec<Pending>,
    spare: Vec<Vec<f32>>,
    pending_tick: Option<(f64, u64, u32)>,
    last_step: Option<u64>,
    counters: Counters,
    last_error: Option<String>,
    depth: Vec<f32>,
    scratch: Vec<u8>,
    q: Vec<f64>,
    /// Wall-clock ns of the last frame's decoding and of the last tick (figures only).
    decode_ns: u64,
    tick_ns: u64,
    /// Send times of the frames given to the controller by the last message (figures only).
    pushed: Vec<u64>,
}

impl std::fmt::Debug for Engine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Engine")
            .field("clock", &self.clock)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// Where a received message came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic<'a> {
    /// A camera's depth.
    Depth(&'a str),
    /// A camera's baseline.
    Baseline(&'a str),
    /// The robot's joints.
    Joints,
    /// The lockstep clock.
    Tick,
    /// A new task.
    Task,
}

impl Engine {
    /// Wraps a controller (baselines not yet set: they come as messages).
    pub fn new(controller: Controller, clock: Clock) -> Self {
        let n = controller.cameras().len();
        let names = controller
            .cameras()
            .iter()
            .enumerate()
            .map(|(i, c)| (c.name.clone(), i))
            .collect();
        Self {
            controller,
            clock,
            names,
            baselines: vec![Vec::new(); n],
            baseline_set: vec![false; n],
            last_seq: vec![None; n],
            last_stamp: vec![None; n],
            now: None,
            last_tick: None,
            ticks: 0,
            pending: Vec::new(),
            spare: Vec::new(),
            pending_tick: None,
            last_step: None,
            counters: Counters::default(),
            last_error: None,
            depth: Vec::new(),
            scratch: Vec::new(),
            q: Vec::new(),
            decode_ns: 0,
            tick_ns: 0,
            pushed: Vec::new(),
        }
    }

    /// Wall-clock time the last depth message took to decode, ns (figures only).
    pub fn last_decode_ns(&self) -> u64 {
        self.decode_ns
    }

    /// The publishers' send times (ns since the Unix epoch) of the frames the last
    /// [`Engine::on_message`] gave to the controller: a frame can wait for the robot's
    /// clock or its lockstep tick, and then goes in with a later message (figures only).
    pub fn pushed_frames(&self) -> &[u64] {
        &self.pushed
    }

    /// Wall-clock time the last tick of the controller took, ns (figures only).
    pub fn last_tick_ns(&self) -> u64 {
        self.tick_ns
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Whether every camera has its baseline (frames are used only then).
    pub fn ready(&self) -> bool {
        self.baseline_set.iter().all(|b| *b)
    }

    /// The last tick's time.
    pub fn last_tick(&self) -> Option<f64> {
        self.last_tick
    }

    /// The diagnostics document (JSON).
    pub fn diagnostics_json(&self, extra: &serde_json::Value) -> String {
        let c = &self.controller;
        let ages: serde_json::Map<String, serde_json::Value> = c
            .cameras()
            .iter()
            .enumerate()
            .map(|(i, cam)| {
                let age = match (self.now, self.last_stamp[i]) {
                    (Some(n), Some(s)) => serde_json::json!(n - s),
                    _ => serde_json::Value::Null,
                };
                (cam.name.clone(), age)
            })
            .collect();
        serde_json::json!({
            "schema": "reflex.diagnostics",
            "version": 1,
            "ready": self.ready(),
            "state": c.state().as_str(),
            "time": self.now,
            "frame_ages": ages,
            "counters": self.counters,
            "last_error": self.last_error,
            "node": extra,
        })
        .to_string()
    }

    fn note(&mut self, e: impl std::fmt::Display) {
        self.last_error = Some(e.to_string());
    }

    /// One received message on `topic`: decodes it and calls the controller; `record` sees
    /// every call before it is made. Returns the tick's output when it ticked. A message that
    /// does not decode or that the controller refuses is counted and changes nothing.
    pub fn on_message(
        &mut self,
        topic: Topic<'_>,
        bytes: &[u8],
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<Option<TickOutput>> {
        self.pushed.clear();
        let (header, body) = match wire::read_header(bytes) {
            Ok(x) => x,
            Err(e) => {
                self.counters.malformed += 1;
                self.note(&e);
                return Ok(None);
            }
        };
        let expected = match topic {
            Topic::Depth(_) => Kind::Depth,
            Topic::Baseline(_) => Kind::Baseline,
            Topic::Joints => Kind::Joints,
            Topic::Tick => Kind::Tick,
            Topic::Task => Kind::Task,
        };
        if header.kind != expected {
            self.counters.malformed += 1;
            self.note(format!(
                "a {} message on the {} key",
                header.kind.as_str(),
                expected.as_str()
            ));
            return Ok(None);
        }
        match topic {
            Topic::Depth(name) | Topic::Baseline(name) => {
                let mut depth = std::mem::take(&mut self.depth);
                let mut scratch = std::mem::take(&mut self.scratch);
                let decoding = std::time::Instant::now();
                let decoded = wire::decode_depth(body, header.kind, &mut depth, &mut scratch);
                self.decode_ns = decoding.elapsed().as_nanos() as u64;
                let out = match decoded {
                    Ok(meta) if meta.camera != name => {
                        self.counters.frames_foreign += 1;
                        self.note(format!(
                            "frame of camera '{}' on the key of camera '{name}'",
                            meta.camera
                        ));
                        Ok(None)
                    }
                    Ok(meta) => {
                        if header.kind == Kind::Baseline {
                            self.on_baseline(&header, &meta, &depth, record)
                                .map(|_| None)
                        } else {
                            self.on_frame(&header, &meta, &depth, record)
                        }
                    }
                    Err(e) => {
                        self.counters.malformed += 1;
                        self.note(&e);
                        Ok(None)
                    }
                };
                self.depth = depth;
                self.scratch = scratch;
                out
            }
            Topic::Joints => {
                let mut q = std::mem::take(&mut self.q);
                let out = match wire::decode_joints(body, &mut q) {
                    Ok(()) => self.on_joints(header.stamp, &q, record),
                    Err(e) => {
                        self.counters.malformed += 1;
                        self.note(&e);
                        Ok(None)
                    }
                };
                self.q = q;
                out
            }
            Topic::Task => match wire::task_text(body) {
                Ok(text) => {
                    let t = self.now.or(self.last_tick).unwrap_or(0.0);
                    self.apply(&Call::Task { t, text }, record)
                }
                Err(e) => {
                    self.counters.malformed += 1;
                    self.note(&e);
                    Ok(None)
                }
            },
            Topic::Tick => match wire::decode_tick(body) {
                Ok((step, frames)) => {
                    if self.clock != Clock::Ticks {
                        self.note("a tick message, but this engine ticks on joint states");
                        return Ok(None);
                    }
                    if !self.ready() || self.last_step.is_some_and(|l| step <= l) {
                        self.counters.ticks_refused += 1;
                        return Ok(None);
                    }
                    self.pending_tick = Some((header.stamp, step, frames));
                    self.flush(record)
                }
                Err(e) => {
                    self.counters.malformed += 1;
                    self.note(&e);
                    Ok(None)
                }
            },
        }
    }

    fn known_camera(&mut self, meta: &DepthMeta) -> Option<usize> {
        let Some(&i) = self.names.get(&meta.camera) else {
            self.counters.frames_foreign += 1;
            let known: Vec<&str> = self.names.keys().map(String::as_str).collect();
            self.note(format!(
                "frame of camera '{}', which the configuration does not have (it has: {})",
                meta.camera,
                known.join(", ")
            ));
            return None;
        };
        let cam = &self.controller.cameras()[i];
        let k = cam.model.intrinsics();
        let own = [k.fx, k.fy, k.cx, k.cy];
        let same_k = own
            .iter()
            .zip(meta.intrinsics)
            .all(|(a, b)| (a - b).abs() <= 1e-6 * a.abs().max(1.0));
        if cam.model.width() != meta.width || cam.model.height() != meta.height || !same_k {
            self.counters.frames_foreign += 1;
            self.note(format!(
                "camera '{}': frame of {} x {} with intrinsics {:?}, the configuration has {} x {} with {:?}",
                meta.camera,
                meta.width,
                meta.height,
                meta.intrinsics,
                cam.model.width(),
                cam.model.height(),
                own
            ));
            return None;
        }
        Some(i)
    }

    fn on_baseline(
        &mut self,
        header: &Header,
        meta: &DepthMeta,
        depth: &[f32],
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<()> {
        let Some(i) = self.known_camera(meta) else {
            return Ok(());
        };
        if self.baseline_set[i] {
            return Ok(());
        }
        // A baseline message's step is the number of frames in the set, its sequence number
        // modulo that count its place: a set sent again fills the same places.
        let count = meta.step.clamp(1, 64) as usize;
        let slots = &mut self.baselines[i];
        if slots.len() != count {
            *slots = vec![None; count];
        }
        slots[(header.seq % count as u64) as usize] = Some(depth.to_vec());
        if slots.iter().any(Option::is_none) {
            return Ok(());
        }
        let frames: Vec<Vec<f32>> = std::mem::take(slots).into_iter().flatten().collect();
        let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
        self.apply(
            &Call::Baseline {
                camera: i,
                frames: refs,
            },
            record,
        )?;
        Ok(())
    }

    fn on_frame(
        &mut self,
        header: &Header,
        meta: &DepthMeta,
        depth: &[f32],
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<Option<TickOutput>> {
        let Some(i) = self.known_camera(meta) else {
            return Ok(None);
        };
        if !self.ready() {
            self.counters.frames_early += 1;
            return Ok(None);
        }
        if self.last_seq[i] == Some(header.seq)
            || self
                .pending
                .iter()
                .any(|p| p.camera == i && p.seq == header.seq)
        {
            self.counters.duplicates += 1;
            return Ok(None);
        }
        if self.clock == Clock::Ticks && meta.step != wire::NO_STEP {
            // Lockstep: held until the step's tick, then pushed in camera order, whichever
            // publisher's messages came first.
            if self.last_step.is_some_and(|l| meta.step <= l) {
                self.counters.frames_late += 1;
                return Ok(None);
            }
            let mut buf = self.spare.pop().unwrap_or_default();
            buf.clear();
            buf.extend_from_slice(depth);
            self.pending.push(Pending {
                camera: i,
                seq: header.seq,
                sent_ns: header.sent_ns,
                stamp: header.stamp,
                step: meta.step,
                depth: buf,
            });
            return self.flush(record);
        }
        self.push(i, header.seq, header.sent_ns, header.stamp, depth, record)?;
        Ok(None)
    }

    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        i: usize,
        seq: u64,
        sent_ns: u64,
        stamp: f64,
        depth: &[f32],
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<()> {
        if let Some(last) = self.last_stamp[i]
            && stamp < last
        {
            self.counters.out_of_order += 1;
            return Ok(());
        }
        let Some(now) = self.now else {
            // No joint state yet: the engine has no time to put the frame at.
            self.counters.frames_early += 1;
            return Ok(());
        };
        if stamp > now + 1e-9 && stamp <= now + AHEAD_LIMIT {
            // Captured after the robot's last joint state: it waits for the robot's clock.
            let mut buf = self.spare.pop().unwrap_or_default();
            buf.clear();
            buf.extend_from_slice(depth);
            self.pending.push(Pending {
                camera: i,
                seq,
                sent_ns,
                stamp,
                step: wire::NO_STEP,
                depth: buf,
            });
            return Ok(());
        }
        if stamp > now + 1e-9 {
            self.counters.frames_ahead += 1;
            let name = self.controller.cameras()[i].name.clone();
            self.note(format!(
                "camera '{name}': frame stamped {stamp} is after the engine's time {now} (a clock ahead?)"
            ));
            return Ok(());
        }
        self.last_seq[i] = Some(seq);
        self.last_stamp[i] = Some(stamp);
        self.apply(
            &Call::Frame {
                camera: i,
                t: now,
                stamp,
                depth,
            },
            record,
        )?;
        self.pushed.push(sent_ns);
        Ok(())
    }

    /// Frames that waited for the robot's clock and are now in its past, oldest first.
    fn flush_ahead(&mut self, record: &mut dyn FnMut(&Call<'_>)) -> Result<()> {
        let Some(now) = self.now else {
            return Ok(());
        };
        if !self
            .pending
            .iter()
            .any(|p| p.step == wire::NO_STEP && p.stamp <= now + 1e-9)
        {
            return Ok(());
        }
        let mut due = Vec::new();
        let mut k = 0;
        while k < self.pending.len() {
            let p = &self.pending[k];
            if p.step == wire::NO_STEP && p.stamp <= now + 1e-9 {
                due.push(self.pending.swap_remove(k));
            } else {
                k += 1;
            }
        }
        due.sort_by(|a, b| a.stamp.total_cmp(&b.stamp).then(a.camera.cmp(&b.camera)));
        for p in due {
            self.push(p.camera, p.seq, p.sent_ns, p.stamp, &p.depth, record)?;
            self.spare.push(p.depth);
        }
        Ok(())
    }

    /// Lockstep: when the tick of a step is in and all its frames, pushes them (camera order)
    /// and ticks.
    fn flush(&mut self, record: &mut dyn FnMut(&Call<'_>)) -> Result<Option<TickOutput>> {
        let Some((t, step, frames)) = self.pending_tick else {
            return Ok(None);
        };
        let have = self.pending.iter().filter(|p| p.step == step).count();
        if have < frames as usize {
            return Ok(None);
        }
        if have > frames as usize {
            self.counters.lockstep_mismatches += 1;
            self.note(format!(
                "step {step}: the clock announced {frames} frame(s), {have} arrived"
            ));
        }
        self.pending_tick = None;
        let mut mine: Vec<Pending> = Vec::new();
        let mut k = 0;
        while k < self.pending.len() {
            if self.pending[k].step <= step {
                let p = self.pending.swap_remove(k);
                if p.step == step {
                    mine.push(p);
                } else {
                    self.counters.frames_late += 1;
                    self.spare.push(p.depth);
                }
            } else {
                k += 1;
            }
        }
        mine.sort_by_key(|p| (p.camera, p.seq));
        for p in mine {
            self.push(p.camera, p.seq, p.sent_ns, p.stamp, &p.depth, record)?;
            self.spare.push(p.depth);
        }
        self.last_step = Some(step);
        self.tick(t, step, record).map(Some)
    }

    fn on_joints(
        &mut self,
        t: f64,
        q: &[f64],
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<Option<TickOutput>> {
        if !self.ready() {
            return Ok(None);
        }
        if self.now.is_some_and(|n| t < n) || self.last_tick.is_some_and(|l| t < l) {
            self.counters.joints_refused += 1;
            self.note(format!(
                "joint state at {t} is before the engine's time {:?}: a clock jumped back",
                self.now
            ));
            return Ok(None);
        }
        if q.len() != self.controller.dof() {
            self.counters.joints_refused += 1;
            self.note(format!(
                "joint state of {} values, the robot has {} joints",
                q.len(),
                self.controller.dof()
            ));
            return Ok(None);
        }
        self.apply(&Call::Joints { t, q }, record)?;
        self.flush_ahead(record)?;
        if self.clock == Clock::Joints {
            let period = self.controller.control_period();
            let due = self.last_tick.is_none_or(|l| t >= l + period - 1e-9);
            if due && self.last_tick.is_none_or(|l| t > l) {
                let step = self.ticks;
                return self.tick(t, step, record).map(Some);
            }
        }
        Ok(None)
    }

    /// With [`Clock::Joints`], a tick when inputs stopped: at the last tick plus `elapsed`
    /// seconds (the node's wall clock since then), so the watchdog sees the silence. `None`
    /// before the first tick.
    pub fn watchdog_tick(
        &mut self,
        elapsed: f64,
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<Option<TickOutput>> {
        let Some(last) = self.last_tick else {
            return Ok(None);
        };
        if !(elapsed.is_finite() && elapsed > 0.0) {
            return Ok(None);
        }
        self.counters.watchdog_ticks += 1;
        let step = self.ticks;
        self.tick(last + elapsed, step, record).map(Some)
    }

    fn tick(&mut self, t: f64, step: u64, record: &mut dyn FnMut(&Call<'_>)) -> Result<TickOutput> {
        match self.apply(&Call::Tick { t, step }, record)? {
            Some(out) => Ok(out),
            None => Err(TransportError::Request("a tick gave no command".into())),
        }
    }

    /// Makes one call of the controller (live, or from a recording). Refused inputs are
    /// counted and change nothing; a tick the controller refuses is an error.
    pub fn apply(
        &mut self,
        call: &Call<'_>,
        record: &mut dyn FnMut(&Call<'_>),
    ) -> Result<Option<TickOutput>> {
        record(call);
        match call {
            Call::Baseline { camera, frames } => {
                let setpoint = self.controller.setpoint().to_vec();
                if let Err(e) = self.controller.set_baseline(*camera, frames, &setpoint) {
                    self.note(&e);
                    return Err(e.into());
                }
                self.baseline_set[*camera] = true;
                Ok(None)
            }
            Call::Joints { t, q } => {
                match self.controller.push_joints(*t, q) {
                    Ok(()) => {
                        self.counters.joints += 1;
                        self.now = Some(*t);
                    }
                    Err(e) => {
                        self.counters.joints_refused += 1;
                        self.note(&e);
                    }
                }
                Ok(None)
            }
            Call::Frame {
                camera,
                t,
                stamp,
                depth,
            } => {
                match self.controller.push_frame(*camera, *t, *stamp, depth) {
                    Ok(FrameVerdict::Processed(_)) => self.counters.frames += 1,
                    Ok(FrameVerdict::Rejected(_)) => {
                        self.counters.frames += 1;
                        self.counters.frames_rejected += 1;
                    }
                    Err(e) => {
                        self.counters.out_of_order += 1;
                        self.note(&e);
                    }
                }
                Ok(None)
            }
            Call::Task { t, text } => {
                match wire::parse_task(text) {
                    Ok(task) => match self.controller.set_task(*t, &task, "task message") {
                        Ok(()) => self.counters.tasks += 1,
                        Err(e) => {
                            // Said in the `task_refused` event of the next tick too.
                            self.counters.tasks_refused += 1;
                            self.note(&e);
                        }
                    },
                    Err(e) => {
                        self.counters.malformed += 1;
                        self.note(&e);
                    }
                }
                Ok(None)
            }
            Call::Tick { t, step } => {
                let ticking = std::time::Instant::now();
                let command = self.controller.tick(*t)?;
                self.tick_ns = ticking.elapsed().as_nanos() as u64;
                let mut msg = CommandMsg {
                    step: *step,
                    events: 0,
                    state: command.state.as_str().into(),
                    reason: command.reason.as_str().into(),
                    speed_scale: command.speed_scale,
                    target_scale: command.target_scale,
                    stop: command.stop,
                    new_path: command.new_path,
                    on_detour: command.on_detour,
                    task_done: command.task_done,
                    min_distance: command.min_distance,
                    s_p: command.separation.map(|s| s.s_p),
                    setpoint: command.setpoint.to_vec(),
                };
                let events: Vec<String> = self
                    .controller
                    .drain_events()
                    .iter()
                    .map(|e| e.to_json_line())
                    .collect();
                msg.events = events.len() as u32;
                self.ticks += 1;
                self.counters.ticks += 1;
                self.last_tick = Some(*t);
                self.now = Some(self.now.map_or(*t, |n| n.max(*t)));
                Ok(Some(TickOutput {
                    events,
                    command: msg,
                }))
            }
        }
    }
}
