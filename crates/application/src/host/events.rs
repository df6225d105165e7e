//! What the controller tells a host besides its commands: state changes with their reasons
//! and the task's waypoint arrivals, as plain serde data (the same JSON lines as the
//! simulator's `events.jsonl`), and counts for a run's summary.

use serde::Serialize;

use crate::control::State;
pub use crate::control::StateChange;

/// A time as the event log writes it: rounded to the nanosecond, so that a time on the step
/// grid prints as its decimal (`4.31`, not `4.3100000000000005` from `431 * 0.01`).
pub fn round_time(t: f64) -> f64 {
    if t.is_finite() {
        (t * 1e9).round() / 1e9
    } else {
        t
    }
}

/// Serializes a time with [`round_time`] (for `#[serde(serialize_with)]`).
pub fn serialize_time<S: serde::Serializer>(t: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(round_time(*t))
}

/// The robot's setpoint arrived at a waypoint of its task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WaypointArrival {
    /// Time the setpoint is for (the tick's time plus one control period).
    #[serde(serialize_with = "serialize_time")]
    pub t: f64,
    /// The waypoint's name.
    pub waypoint: String,
    /// Its index in the task (not in the log: the name is).
    #[serde(skip)]
    pub index: usize,
    /// Arrivals so far, this one included.
    pub count: u64,
}

/// A task given to the controller at run time ([`crate::Controller::set_task`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskNote {
    /// Host time of the event.
    #[serde(serialize_with = "serialize_time")]
    pub t: f64,
    /// The task's waypoint names.
    pub waypoints: Vec<String>,
    /// Why it was refused (refusals only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// One event of the controller (one JSON object per line, tagged by `event`).
// A state change carries S_p with its latency terms; events come per state change, not per
// frame, so boxing it would only add an allocation.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum ControlEvent {
    /// The state machine moved.
    StateChanged(StateChange),
    /// The task reached a waypoint.
    WaypointReached(WaypointArrival),
    /// A new task was accepted; it starts when the robot is at rest.
    TaskAccepted(TaskNote),
    /// A new task was refused (`reason`); the current one goes on.
    TaskRefused(TaskNote),
    /// The accepted task started, from the setpoint at rest.
    TaskStarted(TaskNote),
}

impl ControlEvent {
    /// The event as one line of JSON (no newline).
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).expect("events serialize to JSON")
    }

    /// Its time, seconds.
    pub fn t(&self) -> f64 {
        match self {
            ControlEvent::StateChanged(e) => e.t,
            ControlEvent::WaypointReached(e) => e.t,
            ControlEvent::TaskAccepted(e)
            | ControlEvent::TaskRefused(e)
            | ControlEvent::TaskStarted(e) => e.t,
        }
    }
}

/// Counts over a controller's life (deterministic: no wall-clock values).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlStats {
    /// Whether the task ran through (one full cycle for a repeating task, the end otherwise).
    pub task_completed: bool,
    /// Time between the first two arrivals at the first waypoint, seconds.
    pub cycle_time: Option<f64>,
    /// The task's cycle time without obstruction, seconds.
    pub unobstructed_cycle_time: f64,
    /// State changes.
    pub transitions: u64,
    /// Entries into `Replanning`.
    pub replans: u64,
    /// Smallest measured separation, metres.
    pub min_measured_distance: Option<f64>,
    /// Waypoint arrivals.
    pub waypoints_reached: u64,
    /// The state now.
    pub final_state: State,
}
