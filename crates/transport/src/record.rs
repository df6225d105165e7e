//! Recording a node's inputs into MCAP and reading them back.
//!
//! Channels (message encoding `reflex.call.v1` and `reflex.wire.v1`, no schema):
//! - `/reflex/session` (JSON, first message): what built the controller (`config`: its path,
//!   `config_text`: its text, `camera_size`, `clock`, `cell`, `robot`);
//! - `/reflex/call`: every [`Call`] of the controller, in order: tag u8 (1 baseline, 2 joints,
//!   3 frame, 4 tick, 5 task), then little-endian fields: baseline: camera u32, frames u32,
//!   pixels u32, f32 each frame; joints: t f64, count u16, f64 each; frame: camera u32, t f64,
//!   stamp f64, pixels u32, f32 each; tick: t f64, step u64; task: t f64, length u32, the
//!   task message's JSON text (UTF-8);
//! - `/reflex/command`: each command the node published, in its wire encoding.
//!
//! Log time is the node's wall clock when it received the input (ns since the Unix epoch, held
//! non-decreasing); publish time is the input's own stamp (ns). Replay uses only the calls.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::engine::Call;
use crate::error::{Result, TransportError};

/// The session channel's topic.
pub const SESSION_TOPIC: &str = "/reflex/session";
/// The calls' topic.
pub const CALL_TOPIC: &str = "/reflex/call";
/// The commands' topic.
pub const COMMAND_TOPIC: &str = "/reflex/command";

fn rec_err(path: &Path) -> impl Fn(mcap::McapError) -> TransportError + '_ {
    move |e| TransportError::Recording(format!("{}: {e}", path.display()))
}

/// Writes a recording.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    path: PathBuf,
    session: u16,
    call: u16,
    command: u16,
    sequence: u32,
    last_log: u64,
    buf: Vec<u8>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .finish()
    }
}

impl Recorder {
    /// Creates `path` and writes the session description first.
    pub fn create(path: &Path, session: &serde_json::Value) -> Result<Self> {
        let file = std::fs::File::create(path).map_err(|e| {
            TransportError::Recording(format!("{}: cannot create: {e}", path.display()))
        })?;
        let err = rec_err(path);
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("reflex")
            .create(BufWriter::new(file))
            .map_err(&err)?;
        let none = BTreeMap::new();
        let s = writer
            .add_channel(0, SESSION_TOPIC, "json", &none)
            .map_err(&err)?;
        let call = writer
            .add_channel(0, CALL_TOPIC, "reflex.call.v1", &none)
            .map_err(&err)?;
        let command = writer
            .add_channel(0, COMMAND_TOPIC, "reflex.wire.v1", &none)
            .map_err(&err)?;
        let mut r = Self {
            writer,
            path: path.to_path_buf(),
            session: s,
            call,
            command,
            sequence: 0,
            last_log: 0,
            buf: Vec::new(),
        };
        let text = session.to_string();
        r.write(s, crate::net::wall_ns(), 0, text.as_bytes().to_vec())?;
        Ok(r)
    }

    fn write(&mut self, channel: u16, log: u64, publish: u64, data: Vec<u8>) -> Result<()> {
        let log_time = log.max(self.last_log);
        self.last_log = log_time;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time,
            publish_time: publish,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(rec_err(&self.path))?;
        self.buf = data;
        Ok(())
    }

    /// Records one call, received at wall time `log_ns`.
    pub fn call(&mut self, call: &Call<'_>, log_ns: u64) -> Result<()> {
        let mut b = std::mem::take(&mut self.buf);
        encode_call(&mut b, call);
        let stamp = match call {
            Call::Baseline { .. } => 0.0,
            Call::Joints { t, .. } | Call::Tick { t, .. } | Call::Task { t, .. } => *t,
            Call::Frame { stamp, .. } => *stamp,
        };
        self.write(self.call, log_ns, nanos(stamp), b)
    }

    /// Records a published command (its wire bytes).
    pub fn command(&mut self, bytes: &[u8], stamp: f64, log_ns: u64) -> Result<()> {
        let mut b = std::mem::take(&mut self.buf);
        b.clear();
        b.extend_from_slice(bytes);
        self.write(self.command, log_ns, nanos(stamp), b)
    }

    /// Finishes the file (summary, index).
    pub fn finish(mut self) -> Result<()> {
        let _ = self.session;
        self.writer.finish().map_err(rec_err(&self.path))?;
        Ok(())
    }
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

/// A call as it is recorded.
pub fn encode_call(b: &mut Vec<u8>, call: &Call<'_>) {
    b.clear();
    match call {
        Call::Baseline { camera, frames } => {
            b.push(1);
            b.extend_from_slice(&(*camera as u32).to_le_bytes());
            b.extend_from_slice(&(frames.len() as u32).to_le_bytes());
            let n = frames.first().map_or(0, |f| f.len());
            b.extend_from_slice(&(n as u32).to_le_bytes());
            for f in frames {
                for v in f.iter() {
                    b.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        Call::Joints { t, q } => {
            b.push(2);
            b.extend_from_slice(&t.to_le_bytes());
            b.extend_from_slice(&(q.len() as u16).to_le_bytes());
            for v in q.iter() {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        Call::Frame {
            camera,
            t,
            stamp,
            depth,
        } => {
            b.push(3);
            b.extend_from_slice(&(*camera as u32).to_le_bytes());
            b.extend_from_slice(&t.to_le_bytes());
            b.extend_from_slice(&stamp.to_le_bytes());
            b.extend_from_slice(&(depth.len() as u32).to_le_bytes());
            for v in depth.iter() {
                b.extend_from_slice(&v.to_le_bytes());
            }
        }
        Call::Tick { t, step } => {
            b.push(4);
            b.extend_from_slice(&t.to_le_bytes());
            b.extend_from_slice(&step.to_le_bytes());
        }
        Call::Task { t, text } => {
            b.push(5);
            b.extend_from_slice(&t.to_le_bytes());
            b.extend_from_slice(&(text.len() as u32).to_le_bytes());
            b.extend_from_slice(text.as_bytes());
        }
    }
}

/// A recorded call, owning its data.
#[derive(Debug, Clone, PartialEq)]
pub enum OwnedCall {
    /// See [`Call::Baseline`].
    Baseline(usize, Vec<Vec<f32>>),
    /// See [`Call::Joints`].
    Joints(f64, Vec<f64>),
    /// See [`Call::Frame`].
    Frame(usize, f64, f64, Vec<f32>),
    /// See [`Call::Tick`].
    Tick(f64, u64),
    /// See [`Call::Task`].
    Task(f64, String),
}

impl OwnedCall {
    /// As a call.
    pub fn as_call(&self) -> Call<'_> {
        match self {
            OwnedCall::Baseline(c, f) => Call::Baseline {
                camera: *c,
                frames: f.iter().map(Vec::as_slice).collect(),
            },
            OwnedCall::Joints(t, q) => Call::Joints { t: *t, q },
            OwnedCall::Frame(c, t, s, d) => Call::Frame {
                camera: *c,
                t: *t,
                stamp: *s,
                depth: d,
            },
            OwnedCall::Tick(t, s) => Call::Tick { t: *t, step: *s },
            OwnedCall::Task(t, text) => Call::Task { t: *t, text },
        }
    }
}

fn take<'a>(b: &mut &'a [u8], n: usize, what: &str) -> Result<&'a [u8]> {
    if b.len() < n {
        return Err(TransportError::Recording(format!(
            "a recorded call ends early: {what} needs {n} bytes, {} left",
            b.len()
        )));
    }
    let (h, t) = b.split_at(n);
    *b = t;
    Ok(h)
}

fn u32_(b: &mut &[u8], what: &str) -> Result<u32> {
    let s = take(b, 4, what)?;
    Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

fn f64_(b: &mut &[u8], what: &str) -> Result<f64> {
    let s = take(b, 8, what)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(s);
    Ok(f64::from_le_bytes(a))
}

fn f32s(b: &mut &[u8], n: usize, what: &str) -> Result<Vec<f32>> {
    let s = take(b, n.saturating_mul(4), what)?;
    Ok(s.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Decodes a recorded call.
pub fn decode_call(mut b: &[u8]) -> Result<OwnedCall> {
    let b = &mut b;
    let tag = take(b, 1, "the tag")?[0];
    let call = match tag {
        1 => {
            let camera = u32_(b, "camera")? as usize;
            let frames = u32_(b, "frame count")? as usize;
            let n = u32_(b, "pixel count")? as usize;
            let mut all = Vec::new();
            for _ in 0..frames {
                all.push(f32s(b, n, "baseline pixels")?);
            }
            OwnedCall::Baseline(camera, all)
        }
        2 => {
            let t = f64_(b, "time")?;
            let s = take(b, 2, "joint count")?;
            let n = u16::from_le_bytes([s[0], s[1]]) as usize;
            let mut q = Vec::with_capacity(n);
            for _ in 0..n {
                q.push(f64_(b, "joint")?);
            }
            OwnedCall::Joints(t, q)
        }
        3 => {
            let camera = u32_(b, "camera")? as usize;
            let t = f64_(b, "arrival")?;
            let stamp = f64_(b, "stamp")?;
            let n = u32_(b, "pixel count")? as usize;
            OwnedCall::Frame(camera, t, stamp, f32s(b, n, "pixels")?)
        }
        4 => OwnedCall::Tick(f64_(b, "time")?, {
            let s = take(b, 8, "step")?;
            let mut a = [0u8; 8];
            a.copy_from_slice(s);
            u64::from_le_bytes(a)
        }),
        5 => {
            let t = f64_(b, "time")?;
            let n = u32_(b, "task length")? as usize;
            let text = std::str::from_utf8(take(b, n, "task text")?)
                .map_err(|_| TransportError::Recording("a recorded task is not UTF-8".into()))?
                .to_owned();
            OwnedCall::Task(t, text)
        }
        t => {
            return Err(TransportError::Recording(format!(
                "a recorded call has tag {t} (1 to 5 are defined): not a reflex.call.v1 recording"
            )));
        }
    };
    if !b.is_empty() {
        return Err(TransportError::Recording(format!(
            "a recorded call has {} bytes left over",
            b.len()
        )));
    }
    Ok(call)
}

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The session description.
    pub session: serde_json::Value,
    /// The calls, in order.
    pub calls: Vec<OwnedCall>,
    /// The commands the node published, wire bytes, in order.
    pub commands: Vec<Vec<u8>>,
}

/// Reads a recording written by [`Recorder`].
pub fn read(path: &Path) -> Result<Recording> {
    let bytes = std::fs::read(path)
        .map_err(|e| TransportError::Recording(format!("{}: cannot read: {e}", path.display())))?;
    let err = rec_err(path);
    let mut session = None;
    let mut calls = Vec::new();
    let mut commands = Vec::new();
    for m in mcap::MessageStream::new(&bytes).map_err(&err)? {
        let m = m.map_err(&err)?;
        match m.channel.topic.as_str() {
            SESSION_TOPIC => {
                session = Some(serde_json::from_slice(&m.data).map_err(|e| {
                    TransportError::Recording(format!(
                        "{}: the session description is not JSON: {e}",
                        path.display()
                    ))
                })?)
            }
            CALL_TOPIC => calls.push(
                decode_call(&m.data)
                    .map_err(|e| TransportError::Recording(format!("{}: {e}", path.display())))?,
            ),
            COMMAND_TOPIC => commands.push(m.data.into_owned()),
            _ => {}
        }
    }
    let session = session.ok_or_else(|| {
        TransportError::Recording(format!(
            "{}: no {SESSION_TOPIC} message: not a recording of reflex serve",
            path.display()
        ))
    })?;
    Ok(Recording {
        session,
        calls,
        commands,
    })
}
