//! The event log and the summary of a run: plain serde data, deterministic for a scenario and
//! seed (no wall-clock values, fixed field order, vectors in scenario order). The controller's
//! own events ([`reflex_app::ControlEvent`]) appear in the log as they are.

use std::io::Write;

use reflex_app::ControlEvent;
use reflex_app::host::{StateChange, TaskNote, WaypointArrival, serialize_time};
use serde::Serialize;

/// The schema name of the event log, on its first line (the `started` event).
pub const EVENTS_SCHEMA: &str = "reflex.events";
/// The version of the event log's schema (changes when a field is renamed, removed or changes
/// meaning).
pub const EVENTS_VERSION: u32 = 1;

/// One entry of the event log (one JSON object per line, tagged by `event`). Times are
/// written rounded to the nanosecond ([`reflex_app::host::round_time`]). The first line, the
/// `started` event, names the log's schema and version (docs/outputs.md).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The simulation was set up.
    Started {
        /// [`EVENTS_SCHEMA`]: what the log is.
        schema: &'static str,
        /// [`EVENTS_VERSION`].
        version: u32,
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        scenario: String,
        seed: u64,
        time_step: f64,
        #[serde(serialize_with = "serialize_time")]
        duration: f64,
        cameras: Vec<String>,
        obstacles: Vec<String>,
    },
    /// An obstacle entered the cell (its start time).
    ObstacleAppeared {
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        obstacle: String,
    },
    /// The robot arrived at a waypoint of its task (from the controller, or from the blind
    /// trajectory without one).
    WaypointReached(WaypointArrival),
    /// A camera captured a frame.
    Frame {
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        camera: String,
        index: u64,
        /// Pixels with a valid depth value.
        valid_pixels: usize,
        /// Pixels whose label is an obstacle (ground truth, valid depth or not).
        obstacle_pixels: usize,
        /// 64-bit digest of depth bits and labels (`DepthFrame::digest`), hex.
        digest: String,
    },
    /// Ground truth: an obstacle touches or penetrates the robot.
    ContactBegan {
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        obstacle: String,
        /// The robot link (or `tool/NAME`) nearest to the obstacle.
        link: String,
    },
    /// Ground truth: the obstacle no longer touches the robot.
    ContactEnded {
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        obstacle: String,
        distance: f64,
    },
    /// The controller changed state.
    StateChanged(StateChange),
    /// The controller accepted a new task (see `reflex_app::Controller::set_task`).
    TaskAccepted(TaskNote),
    /// The controller refused a new task.
    TaskRefused(TaskNote),
    /// The accepted task started.
    TaskStarted(TaskNote),
    /// An injected fault began (`active`) or ended.
    FaultInjected {
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        camera: String,
        fault: String,
        active: bool,
    },
    /// The simulation reached its duration.
    Finished {
        #[serde(serialize_with = "serialize_time")]
        t: f64,
        steps: u64,
        contacts: u64,
    },
}

impl From<ControlEvent> for Event {
    fn from(e: ControlEvent) -> Self {
        match e {
            ControlEvent::StateChanged(s) => Event::StateChanged(s),
            ControlEvent::WaypointReached(w) => Event::WaypointReached(w),
            ControlEvent::TaskAccepted(n) => Event::TaskAccepted(n),
            ControlEvent::TaskRefused(n) => Event::TaskRefused(n),
            ControlEvent::TaskStarted(n) => Event::TaskStarted(n),
        }
    }
}

impl Event {
    /// The event as one line of JSON (no newline).
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).expect("events serialize to JSON")
    }
}

/// Writes events as JSON lines.
pub fn write_jsonl(events: &[Event], mut out: impl Write) -> std::io::Result<()> {
    for e in events {
        writeln!(out, "{}", e.to_json_line())?;
    }
    Ok(())
}

/// What a label of the label images stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelKind {
    /// A body of the static scene.
    Static,
    /// A robot link or its tool.
    Robot,
    /// A moving obstacle.
    Obstacle,
}

/// One entry of the label table (label 0 is "nothing" and has none).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LabelInfo {
    /// The label value in the label images.
    pub id: u16,
    /// Static body name, `robot/LINK`, `tool/NAME` or obstacle name.
    pub name: String,
    /// Which kind of body.
    pub kind: LabelKind,
}

/// Frames of one camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraSummary {
    /// Camera name.
    pub name: String,
    /// Image size.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Capture rate, Hz.
    pub rate_hz: f64,
    /// Frames captured.
    pub frames: u64,
    /// Frames in which some obstacle pixel was seen (ground-truth labels).
    pub frames_with_obstacle: u64,
    /// Frames lost between capture and delivery ([`crate::scenario::CameraErrorSpec`]);
    /// written only when some were.
    #[serde(skip_serializing_if = "is_zero")]
    pub frames_dropped: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Ground truth for one obstacle over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObstacleSummary {
    /// Obstacle name.
    pub name: String,
    /// When it appeared (`None`: never, its start time is after the run).
    pub appeared_at: Option<f64>,
    /// Smallest true distance to the robot, metres (0 in contact).
    pub min_distance: Option<f64>,
    /// When that distance occurred (first time).
    pub min_distance_time: Option<f64>,
    /// The link nearest at that time.
    pub min_distance_link: Option<String>,
    /// Contact episodes (a contact that begins counts once until it ends).
    pub contacts: u64,
    /// Steps spent in contact.
    pub contact_steps: u64,
    /// Time of the first contact.
    pub first_contact: Option<f64>,
    /// Link of the first contact.
    pub first_contact_link: Option<String>,
}

/// Summary of a run: deterministic for a scenario and seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed used.
    pub seed: u64,
    /// Step length, seconds.
    pub time_step: f64,
    /// Steps made.
    pub steps: u64,
    /// Simulated time, seconds.
    pub simulated_time: f64,
    /// Waypoint arrivals of the robot's task.
    pub waypoints_reached: u64,
    /// Per camera.
    pub cameras: Vec<CameraSummary>,
    /// Per obstacle (ground truth).
    pub obstacles: Vec<ObstacleSummary>,
    /// Contact episodes over all obstacles.
    pub contacts: u64,
    /// Label table of the label images.
    pub labels: Vec<LabelInfo>,
    /// The reactive controller's results (absent when it did not run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<ControlSummary>,
}

/// One stop of the robot, scored against the ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StopRecord {
    /// When the stop was decided.
    pub t: f64,
    /// Why.
    pub reason: reflex_app::control::Reason,
    /// Measured separation at the decision, metres.
    pub measured_distance: Option<f64>,
    /// True separation at the decision, metres.
    pub true_distance: Option<f64>,
    /// Smallest true separation until the robot moved again, metres.
    pub min_true_distance: Option<f64>,
    /// `S_p` (with its terms) at the decision.
    pub separation: Option<reflex_app::control::ssm::Separation>,
    /// For a predicted collision: the smallest true distance between the robot along the
    /// path the controller previewed and the obstacles where they truly would be then,
    /// metres.
    pub predicted_true_distance: Option<f64>,
    /// A stop for an obstacle while the true distance stayed above clearance + `S_p` and,
    /// for a predicted collision, the previewed path stayed that far from the true obstacles
    /// too (a path that would have entered clearance + `S_p` justifies the stop).
    pub false_stop: bool,
}

/// What the controller did over a run, scored with the ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlSummary {
    /// The task's first full cycle (or, for a task that does not repeat, its end) was reached.
    pub task_completed: bool,
    /// Time of the first full cycle, seconds (waypoint 0 to waypoint 0).
    pub cycle_time: Option<f64>,
    /// The same cycle without any stop or slowing, seconds.
    pub unobstructed_cycle_time: f64,
    /// Stops for obstacles (protective distance, near miss, predicted collision).
    pub stops: u64,
    /// Of those, false stops.
    pub false_stops: u64,
    /// Protective stops for input faults.
    pub fault_stops: u64,
    /// Every stop.
    pub stop_records: Vec<StopRecord>,
    /// Smallest measured separation, metres.
    pub min_measured_distance: Option<f64>,
    /// Detection latencies, seconds: each from the first step at which the true separation
    /// (ground truth) of a moving robot falls below clearance + `S_p` (computed with the
    /// obstacle's true speed) to the step at which the controller decides the stop; see
    /// [`DETECTION_LATENCY`]. Compare them with `latency_budget.reaction_time`.
    pub detection_latencies: Vec<f64>,
    /// What `detection_latencies` measure, in words ([`DETECTION_LATENCY`]).
    pub detection_latency_definition: &'static str,
    /// Entries into clearance + `S_p` that no stop followed while inside.
    pub missed_entries: u64,
    /// State changes.
    pub transitions: u64,
    /// Entries into `Replanning` (planner calls).
    pub replans: u64,
    /// State at the end.
    pub final_state: reflex_app::control::State,
    /// Modelled processing latency used in the reaction time, seconds (the budget's
    /// `processing`; kept for readers of version 1).
    pub modelled_latency: f64,
    /// The end-to-end chain `S_p` is computed against, each term named.
    pub latency_budget: LatencyBudget,
    /// Frames that arrived older than the budget's `frame_age` (host times).
    pub late_frames: u64,
    /// The oldest frame's age at arrival, seconds.
    pub worst_frame_age: Option<f64>,
    /// `Z_d` per camera from its noise model at its working range (the controller's `Z_d`
    /// is at least each one).
    pub sensing_budget: Vec<SensingBudgetRecord>,
    /// The speed and separation audit of the safety log (steps where the robot moved
    /// towards an obstacle inside `S_p`; see [`reflex_app::host::safety`]).
    pub ssm_audit: reflex_app::host::SsmAudit,
    /// Contact episodes with the robot moving (at contact or during it).
    pub contacts_moving: u64,
    /// Contact episodes with the robot at rest throughout.
    pub contacts_stationary: u64,
    /// Every contact episode, classified.
    pub contact_records: Vec<ContactRecord>,
}

/// What a detection latency is, written into every summary.
pub const DETECTION_LATENCY: &str = "time from the first step at which the true separation of a moving robot falls below clearance + S_p (ground truth, true obstacle speed) to the step at which the controller decides the stop";

/// The latency budget: the chain from an obstacle's appearance to braking that `S_p` is
/// computed against (`control/ssm.rs`), seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencyBudget {
    /// `T_frame`: the slowest camera's frame period (the wait for the capture that sees it).
    pub frame_period: f64,
    /// `T_age`: bound on a frame's age at arrival (`safety.frame_latency`).
    pub frame_age: f64,
    /// `T_proc`: bound on processing, pipeline plus control step (`safety.processing_latency`).
    pub processing: f64,
    /// `T_cmd`: the control period plus the command latency (`safety.command_latency`).
    pub command: f64,
    /// `T_r = T_frame + T_age + T_proc + T_cmd`, the reaction time.
    pub reaction_time: f64,
    /// `T_b`: the brake delay (`safety.stopping.brake_delay`), where `T_s` begins.
    pub brake_delay: f64,
    /// `T_r + T_b`: from the obstacle's appearance until the robot starts to decelerate.
    pub to_braking: f64,
}

/// `Z_d` of one camera from its noise model (`reflex_core::sensing::uncertainty`), metres.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensingBudgetRecord {
    /// The camera.
    pub camera: String,
    /// Working range: farthest robot point over the task from the camera plus the clearance.
    pub range: f64,
    /// Depth noise's sigma at that range.
    pub sigma: f64,
    /// 3 sigma (along the ray).
    pub noise: f64,
    /// Half the depth resolution.
    pub quantization: f64,
    /// Half a pixel diagonal at the range.
    pub footprint: f64,
    /// The sum: the smallest `Z_d` the camera supports.
    pub z_d_model: f64,
    /// The `Z_d` the controller uses: `safety.sensing_uncertainty`, raised to the largest
    /// camera's `z_d_model` where it is below.
    pub z_d: f64,
}

/// A ground-truth contact episode, classified by the robot's speed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactRecord {
    /// When it began, seconds.
    pub t: f64,
    /// The obstacle.
    pub obstacle: String,
    /// The controller's state then.
    pub state: reflex_app::control::State,
    /// The robot's fastest point speed over the step that led into the contact, m/s.
    pub speed_at_contact: f64,
    /// Its highest speed from then until the contact ended, m/s.
    pub max_robot_speed: f64,
    /// Whether the robot moved (above [`reflex_app::host::safety::SPEED_EPSILON`]) at the
    /// contact or during it.
    pub robot_moving: bool,
}
