//! The controller a host drives: [`Controller`] (built from a
//! [`crate::config::ControllerSpec`]), its [`Command`] per tick and its events.

pub mod controller;
pub mod events;
pub mod latency;
pub mod safety;

pub use controller::{Command, Controller, ControllerCamera, ControllerOptions, FrameVerdict};
pub use events::{
    ControlEvent, ControlStats, StateChange, TaskNote, WaypointArrival, round_time, serialize_time,
};
pub use latency::{LatencyStats, LatencySummary};
pub use safety::{SafetySample, SsmAudit, Violation};
