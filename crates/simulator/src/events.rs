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
    /// What drew the cameras' frames: `cpu ray caster` (the default, the same bit for bit
    /// on every machine) or the GPU camera with its adapter.
    pub camera_renderer: String,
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
    /// What the calibration error bound (`safety.calibration`) moves a point at that range.
    pub calibration: f64,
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
    /// The robot body it touched (label name, e.g. `robot/link_1`, `tool/gripper`).
    pub link: String,
    /// Whether no joint moves that body (a base link): no motion of the robot clears it.
    pub link_fixed: bool,
    /// Whether one joint alone moves that body and the obstacle overlapped it, when the
    /// contact began, at every sampled value of that joint (73 over its range, 5 degrees
    /// apart for a full turn): no motion of the robot took it out of the way.
    pub no_escape: bool,
    /// The controller's state then.
    pub state: reflex_app::control::State,
    /// The robot's fastest point speed over the step that led into the contact, m/s.
    pub speed_at_contact: f64,
    /// Its highest speed from then until the contact ended, m/s.
    pub max_robot_speed: f64,
    /// Whether the robot moved (above [`reflex_app::host::safety::SPEED_EPSILON`]) at the
    /// contact or during it.
    pub robot_moving: bool,
    /// When a camera first captured a pixel of the obstacle, seconds (`None`: never before
    /// the contact).
    pub first_seen: Option<f64>,
    /// The true separation at that step, metres.
    pub separation_when_seen: Option<f64>,
    /// Clearance + `S_p` at that step (ground truth: the obstacle's true speed), metres.
    pub protective_when_seen: Option<f64>,
    /// Why no controller could have avoided this contact; `None`: one could have.
    pub unavoidable: Option<Unavoidable>,
}

/// Why a contact was beyond any controller's reach, judged on the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Unavoidable {
    /// No camera had captured a pixel of the obstacle before it touched the robot
    /// (occlusion, outside every field of view): nothing was there to react to.
    NeverSeen,
    /// It was first seen already inside clearance + `S_p` (ISO/TS 15066 assumes an intruder
    /// is detected outside it): even a stop decided at once cannot keep the separation.
    SeenInsideProtective,
    /// The body touched is one no joint moves (a base link): no motion of the robot takes it
    /// out of the way, whatever the rest of the arm was doing.
    FixedLink,
    /// The body touched is moved by one joint alone, and the obstacle overlapped it at every
    /// sampled value of that joint ([`ContactRecord::no_escape`]; a link turning about its
    /// own axis, struck where every turn of it reaches).
    NoEscape,
}

impl Unavoidable {
    /// The judgement of one contact record (its other fields set).
    pub fn judge(c: &ContactRecord) -> Option<Self> {
        match (c.separation_when_seen, c.protective_when_seen) {
            (None, _) | (_, None) => Some(Unavoidable::NeverSeen),
            (Some(d), Some(p)) if d < p => Some(Unavoidable::SeenInsideProtective),
            _ if c.link_fixed => Some(Unavoidable::FixedLink),
            _ if c.no_escape => Some(Unavoidable::NoEscape),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(seen: Option<(f64, f64)>, fixed: bool, moving: bool) -> ContactRecord {
        ContactRecord {
            t: 2.0,
            obstacle: "box".into(),
            link: "robot/base_link".into(),
            link_fixed: fixed,
            no_escape: false,
            state: reflex_app::control::State::Waiting,
            speed_at_contact: if moving { 0.5 } else { 0.0 },
            max_robot_speed: if moving { 0.5 } else { 0.0 },
            robot_moving: moving,
            first_seen: seen.map(|_| 1.0),
            separation_when_seen: seen.map(|s| s.0),
            protective_when_seen: seen.map(|s| s.1),
            unavoidable: None,
        }
    }

    #[test]
    fn a_contact_is_unavoidable_only_for_a_stated_reason() {
        use Unavoidable::*;
        let cases = [
            // (first seen at separation, protective), fixed link, moving -> judgement
            (None, false, true, Some(NeverSeen)),
            (None, true, false, Some(NeverSeen)),
            (Some((0.3, 0.5)), false, true, Some(SeenInsideProtective)),
            (Some((0.3, 0.5)), true, false, Some(SeenInsideProtective)),
            (Some((0.8, 0.5)), true, false, Some(FixedLink)),
            // The base does not move, whatever the arm does.
            (Some((0.8, 0.5)), true, true, Some(FixedLink)),
            (Some((0.8, 0.5)), false, false, None),
            (Some((0.8, 0.5)), false, true, None),
            // Exactly at the protective distance counts as seen in time.
            (Some((0.5, 0.5)), false, true, None),
        ];
        // No escape: after the sighting and the fixed link, before "avoidable".
        let mut c = contact(Some((0.8, 0.5)), false, false);
        c.no_escape = true;
        assert_eq!(Unavoidable::judge(&c), Some(NoEscape));
        c.separation_when_seen = Some(0.3);
        assert_eq!(Unavoidable::judge(&c), Some(SeenInsideProtective));
        c.separation_when_seen = Some(0.8);
        c.link_fixed = true;
        assert_eq!(Unavoidable::judge(&c), Some(FixedLink));
        for (seen, fixed, moving, expected) in cases {
            let c = contact(seen, fixed, moving);
            assert_eq!(
                Unavoidable::judge(&c),
                expected,
                "{seen:?} {fixed} {moving}"
            );
        }
    }

    #[test]
    fn the_judgement_is_written_in_snake_case() {
        let text = serde_json::to_string(&[
            Unavoidable::NeverSeen,
            Unavoidable::SeenInsideProtective,
            Unavoidable::FixedLink,
            Unavoidable::NoEscape,
        ])
        .unwrap();
        assert_eq!(
            text,
            r#"["never_seen","seen_inside_protective","fixed_link","no_escape"]"#
        );
    }
}
