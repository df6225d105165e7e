//! The wire encodings, version [`VERSION`]: every message is a fixed little-endian
//! [`Header`] followed by a body whose layout its [`Kind`] names. Readers refuse a message
//! whose magic, version, kind or length is wrong, saying which; nothing here panics on any
//! input.
//!
//! Header (32 bytes): magic `RFLX`, version u16, kind u16, sequence u64 (per publisher, from 0),
//! stamp f64 (seconds on the publisher's clock: a frame's capture, a joint state's time, a tick's
//! time, a command's tick), sent u64 (publisher's wall clock at publication, ns since the Unix
//! epoch: for latency figures only, never for decisions).
//!
//! Bodies (see docs/outputs.md for the table):
//! - depth and baseline: camera name (u16 length + UTF-8), width u32, height u32, fx fy cx cy
//!   f64, format u8 (1 = f32 metres, 2 = u16 millimetres, 0 invalid), compression u8 (0 none,
//!   1 LZ4 block with its size in front), step u64 (lockstep tick this frame belongs to, or
//!   u64::MAX), then the pixels row-major;
//! - joints: count u16, then f64 each;
//! - tick: step u64, frames u32 (frames published for this step before the tick);
//! - command: step u64, events u32 (events of this tick published before it), state and
//!   reason (u8 length + ASCII names as in the event log), speed scale, target scale f64, flags
//!   u8 (1 stop, 2 new path, 4 on detour, 8 task done), measured separation f64 and `S_p` f64
//!   (NaN: none), count u16 and the setpoint f64 each;
//! - event, diagnostics: step u64, then one UTF-8 JSON document (the event log's line; the
//!   diagnostics' counters and times);
//! - task: one UTF-8 JSON document, a task in the form a configuration's or a scenario's
//!   `task` takes (`reflex_app::config::TaskSpec`: `waypoints` with `name` and `joints`
//!   (radians) or `joints_deg`, optional `duration`; `acceleration`; optional
//!   `velocity_scale`, `dwell`, `repeat`); unknown fields are refused.

use crate::error::{Result, TransportError};

/// First four bytes of every message.
pub const MAGIC: [u8; 4] = *b"RFLX";
/// The encoding version this crate writes and reads.
pub const VERSION: u16 = 1;
/// Bytes of the header.
pub const HEADER_LEN: usize = 32;
/// `step` of a frame outside lockstep.
pub const NO_STEP: u64 = u64::MAX;

/// What a message carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A depth frame of a camera.
    Depth = 1,
    /// The robot's measured joints.
    Joints = 2,
    /// A lockstep tick: the publisher's inputs for this step are all out.
    Tick = 3,
    /// The engine's command of a tick.
    Command = 4,
    /// One event of the engine.
    Event = 5,
    /// The engine's counters and times.
    Diagnostics = 6,
    /// A frame of the empty cell for a camera's static baseline.
    Baseline = 7,
    /// A new task for the robot.
    Task = 8,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 8] = [
        Kind::Depth,
        Kind::Joints,
        Kind::Tick,
        Kind::Command,
        Kind::Event,
        Kind::Diagnostics,
        Kind::Baseline,
        Kind::Task,
    ];

    fn from_u16(v: u16) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| *k as u16 == v)
    }

    /// Its name in messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Depth => "depth",
            Kind::Joints => "joints",
            Kind::Tick => "tick",
            Kind::Command => "command",
            Kind::Event => "event",
            Kind::Diagnostics => "diagnostics",
            Kind::Baseline => "baseline",
            Kind::Task => "task",
        }
    }
}

/// The fixed part of every message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    /// What the body is.
    pub kind: Kind,
    /// The publisher's sequence number.
    pub seq: u64,
    /// Seconds on the publisher's clock.
    pub stamp: f64,
    /// Publisher's wall clock at publication, ns since the Unix epoch (0: unknown).
    pub sent_ns: u64,
}

/// How depth pixels travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthFormat {
    /// 32-bit floats, metres (exact).
    F32 = 1,
    /// 16-bit unsigned millimetres (0 = no depth; values past 65.535 m and invalid ones become 0).
    U16Mm = 2,
}

/// Pixel block compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// As is.
    None = 0,
    /// LZ4 block (size prepended).
    Lz4 = 1,
}

/// A depth frame's description (everything but the pixels).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthMeta {
    /// The camera's name in the engine's configuration.
    pub camera: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Intrinsics: fx, fy, cx, cy (pixels).
    pub intrinsics: [f64; 4],
    /// Pixel format on the wire.
    pub format: DepthFormat,
    /// Compression on the wire.
    pub compression: Compression,
    /// The lockstep step ([`NO_STEP`] outside lockstep).
    pub step: u64,
}

impl DepthMeta {
    /// The description of frames of camera `camera` with this model, outside lockstep.
    pub fn for_camera(
        camera: &str,
        model: &reflex_core::sensing::CameraModel,
        format: DepthFormat,
        compression: Compression,
    ) -> Self {
        let k = model.intrinsics();
        Self {
            camera: camera.to_string(),
            width: model.width(),
            height: model.height(),
            intrinsics: [k.fx, k.fy, k.cx, k.cy],
            format,
            compression,
            step: NO_STEP,
        }
    }
}

/// The engine's command of one tick, as it travels.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandMsg {
    /// The tick's step.
    pub step: u64,
    /// Events of this tick published before this command.
    pub events: u32,
    /// State after the tick (event log name).
    pub state: String,
    /// Reason of the last change (event log name).
    pub reason: String,
    /// Speed scale, [0, 1].
    pub speed_scale: f64,
    /// Speed scale steered towards.
    pub target_scale: f64,
    /// Whether the robot must stop.
    pub stop: bool,
    /// Whether a replanned path began at this tick.
    pub new_path: bool,
    /// Whether the setpoint follows a replanned path.
    pub on_detour: bool,
    /// Whether the task has ended.
    pub task_done: bool,
    /// Measured separation, metres.
    pub min_distance: Option<f64>,
    /// `S_p`, metres.
    pub s_p: Option<f64>,
    /// Joint setpoint for one control period later.
    pub setpoint: Vec<f64>,
}

fn malformed(kind: &str, what: String) -> TransportError {
    TransportError::Malformed(format!("{kind} message: {what}"))
}

/// Writes the header into `out` (cleared first).
pub fn write_header(out: &mut Vec<u8>, h: &Header) {
    out.clear();
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(h.kind as u16).to_le_bytes());
    out.extend_from_slice(&h.seq.to_le_bytes());
    out.extend_from_slice(&h.stamp.to_le_bytes());
    out.extend_from_slice(&h.sent_ns.to_le_bytes());
}

/// Reads the header; the rest of the bytes are the body.
pub fn read_header(bytes: &[u8]) -> Result<(Header, &[u8])> {
    if bytes.len() < HEADER_LEN {
        return Err(TransportError::Malformed(format!(
            "message of {} bytes is shorter than the {HEADER_LEN}-byte header",
            bytes.len()
        )));
    }
    if bytes[0..4] != MAGIC {
        return Err(TransportError::Malformed(format!(
            "message starts with {:02x?}, not the magic \"RFLX\": not a Reflex message",
            &bytes[0..4]
        )));
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != VERSION {
        return Err(TransportError::Version(format!(
            "message has encoding version {version}, this build reads version {VERSION}: run the same Reflex version on both ends"
        )));
    }
    let k = u16::from_le_bytes([bytes[6], bytes[7]]);
    let kind = Kind::from_u16(k).ok_or_else(|| {
        TransportError::Malformed(format!("message kind {k} is unknown (1 to 8 are defined)"))
    })?;
    let mut r = Reader::new(&bytes[8..HEADER_LEN], kind.as_str());
    let seq = r.u64("sequence")?;
    let stamp = r.f64("stamp")?;
    let sent_ns = r.u64("sent")?;
    if !stamp.is_finite() {
        return Err(malformed(
            kind.as_str(),
            format!("stamp {stamp} is not finite"),
        ));
    }
    Ok((
        Header {
            kind,
            seq,
            stamp,
            sent_ns,
        },
        &bytes[HEADER_LEN..],
    ))
}

/// Reads little-endian fields off a body, naming the field that is missing.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
    kind: &'static str,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8], kind: &'static str) -> Self {
        Self { bytes, at: 0, kind }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.bytes.len());
        let Some(end) = end else {
            return Err(malformed(
                self.kind,
                format!(
                    "ends at byte {} of the body, {what} needs {n} more",
                    self.bytes.len(),
                ),
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, what)?);
        Ok(a)
    }

    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.array::<1>(what)?[0])
    }
    fn u16(&mut self, what: &str) -> Result<u16> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }
    fn u32(&mut self, what: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    fn u64(&mut self, what: &str) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    fn f64(&mut self, what: &str) -> Result<f64> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }

    fn finite(&mut self, what: &str) -> Result<f64> {
        let v = self.f64(what)?;
        if !v.is_finite() {
            return Err(malformed(self.kind, format!("{what} is {v}, not finite")));
        }
        Ok(v)
    }

    fn string(&mut self, len: usize, what: &str) -> Result<String> {
        let b = self.take(len, what)?;
        std::str::from_utf8(b)
            .map(str::to_owned)
            .map_err(|_| malformed(self.kind, format!("{what} is not UTF-8")))
    }

    fn rest(&mut self) -> &'a [u8] {
        let s = &self.bytes[self.at..];
        self.at = self.bytes.len();
        s
    }

    fn end(&self) -> Result<()> {
        if self.at != self.bytes.len() {
            return Err(malformed(
                self.kind,
                format!(
                    "{} bytes left over after the body: the sender writes another layout",
                    self.bytes.len() - self.at
                ),
            ));
        }
        Ok(())
    }
}

/// Encodes a depth (or, with `kind` [`Kind::Baseline`], a baseline) frame into `out`;
/// `scratch` holds the uncompressed pixels when compressing (both reused between frames).
pub fn encode_depth(
    out: &mut Vec<u8>,
    scratch: &mut Vec<u8>,
    header: &Header,
    meta: &DepthMeta,
    depth: &[f32],
) -> Result<()> {
    let pixels = meta.width as usize * meta.height as usize;
    if depth.len() != pixels {
        return Err(TransportError::Request(format!(
            "frame of camera '{}' has {} values, {} x {} needs {pixels}",
            meta.camera,
            depth.len(),
            meta.width,
            meta.height
        )));
    }
    let name = meta.camera.as_bytes();
    let name_len = u16::try_from(name.len()).map_err(|_| {
        TransportError::Request(format!(
            "camera name of {} bytes is longer than 65535",
            name.len()
        ))
    })?;
    write_header(out, header);
    out.extend_from_slice(&name_len.to_le_bytes());
    out.extend_from_slice(name);
    out.extend_from_slice(&meta.width.to_le_bytes());
    out.extend_from_slice(&meta.height.to_le_bytes());
    for v in meta.intrinsics {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.push(meta.format as u8);
    out.push(meta.compression as u8);
    out.extend_from_slice(&meta.step.to_le_bytes());
    let raw = match meta.compression {
        Compression::None => &mut *out,
        Compression::Lz4 => {
            scratch.clear();
            &mut *scratch
        }
    };
    // Sized once and written in place: a push per pixel costs a capacity check each.
    match meta.format {
        DepthFormat::F32 => {
            let start = raw.len();
            raw.resize(start + 4 * depth.len(), 0);
            for (b, v) in raw[start..].chunks_exact_mut(4).zip(depth) {
                b.copy_from_slice(&v.to_le_bytes());
            }
        }
        DepthFormat::U16Mm => {
            let start = raw.len();
            raw.resize(start + 2 * depth.len(), 0);
            for (b, v) in raw[start..].chunks_exact_mut(2).zip(depth) {
                b.copy_from_slice(&metres_to_mm(*v).to_le_bytes());
            }
        }
    }
    if meta.compression == Compression::Lz4 {
        let start = out.len();
        let bound = lz4_flex::block::get_maximum_output_size(scratch.len());
        out.extend_from_slice(&(scratch.len() as u32).to_le_bytes());
        out.resize(start + 4 + bound, 0);
        let n = lz4_flex::block::compress_into(scratch, &mut out[start + 4..])
            .map_err(|e| TransportError::Request(format!("LZ4 compression failed: {e}")))?;
        out.truncate(start + 4 + n);
    }
    Ok(())
}

/// Millimetres of a depth in metres; invalid depths and those past the range become 0.
#[inline]
pub fn metres_to_mm(v: f32) -> u16 {
    // `(v * 1000.0).round()` without the libm call (x86-64's baseline has no rounding
    // instruction; `bench --transport`'s u16 delivery, encoding included, fell from 1.33 to
    // 1.07 ms per 512 x 424 frame with this and the presized buffer): the truncation plus one
    // when the fraction is at least a half, which is exact below 2^16 (the fraction of an
    // f32 that size is representable) and rounds halves away from zero as `round` does.
    // Branch-free, so that a frame's loop vectorises: NaN fails `v > 0.0`, an infinite or
    // too large depth fails the range test, and both select 0.
    let mm = v * 1000.0;
    let m = if v > 0.0 && mm < u16::MAX as f32 + 0.5 {
        mm
    } else {
        0.0
    };
    let t = m as i32;
    (t + i32::from(m - t as f32 >= 0.5)) as u16
}

/// Decodes a depth or baseline body into `depth` (metres; resized, reused) and `scratch`
/// (reused for decompression), and returns its description.
pub fn decode_depth(
    body: &[u8],
    kind: Kind,
    depth: &mut Vec<f32>,
    scratch: &mut Vec<u8>,
) -> Result<DepthMeta> {
    let k = kind.as_str();
    let mut r = Reader::new(body, k);
    let name_len = r.u16("camera name length")? as usize;
    let camera = r.string(name_len, "camera name")?;
    let width = r.u32("width")?;
    let height = r.u32("height")?;
    let mut intrinsics = [0.0; 4];
    for (v, what) in intrinsics.iter_mut().zip(["fx", "fy", "cx", "cy"]) {
        *v = r.finite(what)?;
    }
    let format = match r.u8("format")? {
        1 => DepthFormat::F32,
        2 => DepthFormat::U16Mm,
        f => {
            return Err(malformed(
                k,
                format!("depth format {f} is unknown (1 = f32 metres, 2 = u16 millimetres)"),
            ));
        }
    };
    let compression = match r.u8("compression")? {
        0 => Compression::None,
        1 => Compression::Lz4,
        c => {
            return Err(malformed(
                k,
                format!("compression {c} is unknown (0 = none, 1 = LZ4)"),
            ));
        }
    };
    let step = r.u64("step")?;
    let pixels = (width as u64) * (height as u64);
    let per = match format {
        DepthFormat::F32 => 4u64,
        DepthFormat::U16Mm => 2,
    };
    // A bound before any allocation: a forged size cannot make us reserve gigabytes.
    let max_pixels = 16_u64 * 1024 * 1024;
    if pixels == 0 || pixels > max_pixels {
        return Err(malformed(
            k,
            format!(
                "camera '{camera}': {width} x {height} pixels is outside 1 to {max_pixels} pixels"
            ),
        ));
    }
    let raw_len = (pixels * per) as usize;
    let raw: &[u8] = match compression {
        Compression::None => r.take(raw_len, "the pixels")?,
        Compression::Lz4 => {
            let n = r.u32("uncompressed size")? as usize;
            if n != raw_len {
                return Err(malformed(
                    k,
                    format!(
                        "camera '{camera}': uncompressed size {n} does not match {width} x {height} pixels ({raw_len} bytes)"
                    ),
                ));
            }
            let packed = r.rest();
            scratch.clear();
            scratch.resize(raw_len, 0);
            let got = lz4_flex::block::decompress_into(packed, scratch).map_err(|e| {
                malformed(k, format!("camera '{camera}': LZ4 block is corrupt: {e}"))
            })?;
            if got != raw_len {
                return Err(malformed(
                    k,
                    format!("camera '{camera}': LZ4 block holds {got} bytes, not {raw_len}"),
                ));
            }
            scratch
        }
    };
    r.end()?;
    depth.clear();
    match format {
        DepthFormat::F32 => depth.extend(
            raw.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        ),
        DepthFormat::U16Mm => depth.extend(
            raw.chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]) as f32 / 1000.0),
        ),
    }
    Ok(DepthMeta {
        camera,
        width,
        height,
        intrinsics,
        format,
        compression,
        step,
    })
}

/// Encodes joint positions.
pub fn encode_joints(out: &mut Vec<u8>, header: &Header, q: &[f64]) -> Result<()> {
    let n = u16::try_from(q.len())
        .map_err(|_| TransportError::Request(format!("{} joints is too many", q.len())))?;
    write_header(out, header);
    out.extend_from_slice(&n.to_le_bytes());
    for v in q {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(())
}

/// Decodes joint positions into `q` (reused).
pub fn decode_joints(body: &[u8], q: &mut Vec<f64>) -> Result<()> {
    let mut r = Reader::new(body, "joints");
    let n = r.u16("joint count")? as usize;
    q.clear();
    for i in 0..n {
        q.push(r.finite(&format!("joint {i}"))?);
    }
    r.end()
}

/// Encodes a lockstep tick.
pub fn encode_tick(out: &mut Vec<u8>, header: &Header, step: u64, frames: u32) {
    write_header(out, header);
    out.extend_from_slice(&step.to_le_bytes());
    out.extend_from_slice(&frames.to_le_bytes());
}

/// Decodes a lockstep tick: `(step, frames)`.
pub fn decode_tick(body: &[u8]) -> Result<(u64, u32)> {
    let mut r = Reader::new(body, "tick");
    let step = r.u64("step")?;
    let frames = r.u32("frame count")?;
    r.end()?;
    Ok((step, frames))
}

fn opt(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

fn short_name(out: &mut Vec<u8>, s: &str) -> Result<()> {
    let n = u8::try_from(s.len())
        .map_err(|_| TransportError::Request(format!("name '{s}' is longer than 255 bytes")))?;
    out.push(n);
    out.extend_from_slice(s.as_bytes());
    Ok(())
}

/// Encodes a command.
pub fn encode_command(out: &mut Vec<u8>, header: &Header, c: &CommandMsg) -> Result<()> {
    let n = u16::try_from(c.setpoint.len())
        .map_err(|_| TransportError::Request(format!("{} joints is too many", c.setpoint.len())))?;
    write_header(out, header);
    out.extend_from_slice(&c.step.to_le_bytes());
    out.extend_from_slice(&c.events.to_le_bytes());
    short_name(out, &c.state)?;
    short_name(out, &c.reason)?;
    out.extend_from_slice(&c.speed_scale.to_le_bytes());
    out.extend_from_slice(&c.target_scale.to_le_bytes());
    let flags = c.stop as u8
        | (c.new_path as u8) << 1
        | (c.on_detour as u8) << 2
        | (c.task_done as u8) << 3;
    out.push(flags);
    out.extend_from_slice(&opt(c.min_distance).to_le_bytes());
    out.extend_from_slice(&opt(c.s_p).to_le_bytes());
    out.extend_from_slice(&n.to_le_bytes());
    for v in &c.setpoint {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(())
}

/// Decodes a command.
pub fn decode_command(body: &[u8]) -> Result<CommandMsg> {
    let mut r = Reader::new(body, "command");
    let step = r.u64("step")?;
    let events = r.u32("event count")?;
    let n = r.u8("state length")? as usize;
    let state = r.string(n, "state")?;
    let n = r.u8("reason length")? as usize;
    let reason = r.string(n, "reason")?;
    let speed_scale = r.finite("speed scale")?;
    let target_scale = r.finite("target scale")?;
    let flags = r.u8("flags")?;
    if flags & !0x0f != 0 {
        return Err(malformed(
            "command",
            format!("flags {flags:#04x} set unknown bits (only 0x01 to 0x08 are defined)"),
        ));
    }
    let min_distance = Some(r.f64("separation")?).filter(|v| !v.is_nan());
    let s_p = Some(r.f64("S_p")?).filter(|v| !v.is_nan());
    let dof = r.u16("setpoint length")? as usize;
    let mut setpoint = Vec::with_capacity(dof.min(64));
    for i in 0..dof {
        setpoint.push(r.finite(&format!("setpoint joint {i}"))?);
    }
    r.end()?;
    Ok(CommandMsg {
        step,
        events,
        state,
        reason,
        speed_scale,
        target_scale,
        stop: flags & 1 != 0,
        new_path: flags & 2 != 0,
        on_detour: flags & 4 != 0,
        task_done: flags & 8 != 0,
        min_distance,
        s_p,
        setpoint,
    })
}

/// Encodes an event or diagnostics message: a step and a JSON document.
pub fn encode_text(out: &mut Vec<u8>, header: &Header, step: u64, json: &str) {
    write_header(out, header);
    out.extend_from_slice(&step.to_le_bytes());
    out.extend_from_slice(json.as_bytes());
}

/// Decodes an event or diagnostics message: `(step, JSON text)`.
pub fn decode_text(body: &[u8], kind: Kind) -> Result<(u64, &str)> {
    let mut r = Reader::new(body, kind.as_str());
    let step = r.u64("step")?;
    let text = std::str::from_utf8(r.rest())
        .map_err(|_| malformed(kind.as_str(), "the JSON text is not UTF-8".into()))?;
    Ok((step, text))
}

/// Encodes a task (its JSON document).
pub fn encode_task(
    out: &mut Vec<u8>,
    header: &Header,
    task: &reflex_app::config::TaskSpec,
) -> Result<()> {
    let text = serde_json::to_string(task)
        .map_err(|e| TransportError::Request(format!("the task does not encode as JSON: {e}")))?;
    write_header(out, header);
    out.extend_from_slice(text.as_bytes());
    Ok(())
}

/// The JSON text of a task body (UTF-8 checked; parse it with [`parse_task`]).
pub fn task_text(body: &[u8]) -> Result<&str> {
    std::str::from_utf8(body).map_err(|_| malformed("task", "the JSON text is not UTF-8".into()))
}

/// Parses a task's JSON text, naming what is wrong.
pub fn parse_task(text: &str) -> Result<reflex_app::config::TaskSpec> {
    serde_json::from_str(text).map_err(|e| {
        malformed(
            "task",
            format!(
                "{e}: give a task as a configuration's `task` (waypoints with name and joints or joints_deg, acceleration, optional velocity_scale, dwell, repeat)"
            ),
        )
    })
}
