//! The controller's state machine: one transition table, [`transition`], in one `match`.
//!
//! ```text
//!  Idle ──start──▶ Executing ◀──clear── Slowed
//!                    │   ╲──slow──────────▶│
//!                    │ hazard              │ hazard
//!                    ▼                     ▼
//!  Resuming ──hazard──▶ Stopping ──halted──▶ Stopped ──hold_elapsed | threatened──▶ Replanning
//!     ▲  │                                     ▲                                     │   │   │
//!     │  ├─at_speed──▶ Executing               └──────────────hazard─────────────────┘   │   │
//!     │  └─slow──────▶ Slowed                                                             │   │
//!     └────────────────────────────plan_found──────────────────────────────────────────────┘   │
//!                                 Waiting ◀──────────────no_path─────────────────────────────────┘
//!                                 Waiting ──hold_elapsed | threatened──▶ Replanning
//!  Executing | Slowed ──task_done──▶ Completed
//!  every state but Completed and Fault ──fault──▶ Fault ──recovered──▶ Stopped
//! ```
//!
//! Which [`Input`] applies in a control tick is decided by the controller, highest priority
//! first: `fault`, `recovered`, `hazard`, `task_done`, `halted`, `threatened`, `hold_elapsed`,
//! the planner's answer, `at_speed`, `slow`, `clear`, `start`. One transition at most per tick.
//!
//! `threatened` is the evasive path: the robot is at rest (stopped or waiting for a path) and
//! an obstacle's box, moved along its tracked velocity, would reach the standing robot within
//! the evasion horizon, so stopping cannot avoid the contact; the planner is asked for a
//! retreat away from the obstacle's predicted path, one that keeps the evasion clearance from
//! it all the way (a retreat the obstacle would overtake meets it moving; staying meets it at
//! rest). When none exists the robot stays stopped (`no_path`, with the reason `no_retreat`
//! in the log) and asks again. A retreat is speed
//! and separation monitored too: one that closes on an obstacle inside clearance + `S_p`
//! stops. A retreat ends away from the task's path:
//! the controller stops there (`hazard`, reason `retreat_ended`) and plans the way back to the
//! task when the obstacle has passed. With a planner that plans around obstacles
//! ([`super::Replanner::plans_around`]), `hold_elapsed` needs only the robot's surroundings
//! (no obstacle within the clearance plus `S_p` at rest, no threat, good inputs) to have been
//! clear for the hold time, not the original path, and `Waiting` retries on the next frame;
//! a resume that stops again for a predicted collision on its new path restarts that hold.

use serde::Serialize;

/// The controller's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// Not started: inputs not ready yet.
    Idle,
    /// Following the path at full speed.
    Executing,
    /// Following the path at a reduced speed (speed and separation monitoring).
    Slowed,
    /// Decelerating to a stop along the path (never a jump).
    Stopping,
    /// Stopped on the path; waiting for the path ahead to clear.
    Stopped,
    /// Asking the planner for a way on.
    Replanning,
    /// Blocked: the planner found no path; retried when the path has been clear again.
    Waiting,
    /// Accelerating back along the (original or new) path.
    Resuming,
    /// The task ended (tasks that do not repeat).
    Completed,
    /// Inputs are bad (camera stale, garbage frames, joint states missing): protective stop.
    Fault,
}

impl State {
    /// Every state, in declaration order.
    pub const ALL: [State; 10] = [
        State::Idle,
        State::Executing,
        State::Slowed,
        State::Stopping,
        State::Stopped,
        State::Replanning,
        State::Waiting,
        State::Resuming,
        State::Completed,
        State::Fault,
    ];

    /// The snake_case name (as in the event log).
    pub fn as_str(self) -> &'static str {
        match self {
            State::Idle => "idle",
            State::Executing => "executing",
            State::Slowed => "slowed",
            State::Stopping => "stopping",
            State::Stopped => "stopped",
            State::Replanning => "replanning",
            State::Waiting => "waiting",
            State::Resuming => "resuming",
            State::Completed => "completed",
            State::Fault => "fault",
        }
    }

    /// Whether the robot may move along its path in this state (its speed target is above 0).
    pub fn moves(self) -> bool {
        matches!(self, State::Executing | State::Slowed | State::Resuming)
    }
}

/// What happened, as the state machine sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Input {
    /// Inputs are ready (every camera seen, every obstacle in view tracked and the path
    /// clear, or the hold time passed): start the task.
    Start,
    /// Speed and separation monitoring asks for less than full speed.
    Slow,
    /// Nothing asks for less than full speed.
    Clear,
    /// The robot must stop (protective distance, near miss, predicted collision).
    Hazard,
    /// The robot's speed reached zero.
    Halted,
    /// The path ahead has been clear (and the inputs good) for the hold time.
    HoldElapsed,
    /// The planner gave a path (or the original path is resumed).
    PlanFound,
    /// The planner found no path.
    NoPath,
    /// The robot is back at its target speed.
    AtSpeed,
    /// Stopped (or waiting) while an obstacle keeps approaching: stopping alone cannot avoid
    /// the contact, so the planner is asked for a retreat.
    Threatened,
    /// The task is done.
    TaskDone,
    /// An input went bad.
    Fault,
    /// Inputs are good again, the path clear, the robot at rest.
    Recovered,
}

impl Input {
    /// Every input, in declaration order.
    pub const ALL: [Input; 13] = [
        Input::Start,
        Input::Slow,
        Input::Clear,
        Input::Hazard,
        Input::Halted,
        Input::HoldElapsed,
        Input::PlanFound,
        Input::NoPath,
        Input::AtSpeed,
        Input::Threatened,
        Input::TaskDone,
        Input::Fault,
        Input::Recovered,
    ];
}

/// Why a transition happened (the `reason` of a `state_changed` event).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// Inputs ready, task started.
    Start,
    /// An obstacle is inside the slow-down band above the protective distance.
    SlowDown,
    /// No obstacle inside the slow-down band any more.
    SpeedRestored,
    /// An obstacle is inside the protective separation distance `S_p` (plus the clearance).
    ProtectiveDistance,
    /// An obstacle is closer than the clearance.
    NearMiss,
    /// The robot's motion over the look-ahead horizon meets an inflated obstacle.
    CollisionPredicted,
    /// The robot came to rest.
    Halted,
    /// The path ahead has been clear for the hold time.
    PathClear,
    /// The planner's answer: resume (the original path, or a new one).
    PlanFound,
    /// The planner found no path.
    NoPath,
    /// Back at the target speed.
    AtSpeed,
    /// The task ended.
    TaskComplete,
    /// A camera delivered no frame for more than its allowed number of periods.
    CameraStale,
    /// A frame's timestamp is older than the joint state by more than the tolerance.
    StaleFrame,
    /// A frame's timestamp did not advance (a frozen driver).
    FrozenFrame,
    /// A frame of the wrong size.
    FrameSize,
    /// A frame with mostly invalid pixels.
    DepthInvalid,
    /// Joint states stopped arriving.
    JointsStale,
    /// Inputs are good again and the path is clear.
    InputsRecovered,
    /// An obstacle keeps approaching the stopped robot: retreat.
    ObstacleApproaching,
    /// A retreat ended away from the task's path: stop there and plan the way back.
    RetreatEnded,
    /// An obstacle keeps approaching the standing robot and no retreat keeps away from its
    /// predicted motion: the robot stays stopped (and asks again).
    NoRetreat,
}

impl Reason {
    /// The snake_case name (as in the event log).
    pub fn as_str(self) -> &'static str {
        match self {
            Reason::Start => "start",
            Reason::SlowDown => "slow_down",
            Reason::SpeedRestored => "speed_restored",
            Reason::ProtectiveDistance => "protective_distance",
            Reason::NearMiss => "near_miss",
            Reason::CollisionPredicted => "collision_predicted",
            Reason::Halted => "halted",
            Reason::PathClear => "path_clear",
            Reason::PlanFound => "plan_found",
            Reason::NoPath => "no_path",
            Reason::AtSpeed => "at_speed",
            Reason::TaskComplete => "task_complete",
            Reason::CameraStale => "camera_stale",
            Reason::StaleFrame => "stale_frame",
            Reason::FrozenFrame => "frozen_frame",
            Reason::FrameSize => "frame_size",
            Reason::DepthInvalid => "depth_invalid",
            Reason::JointsStale => "joints_stale",
            Reason::InputsRecovered => "inputs_recovered",
            Reason::ObstacleApproaching => "obstacle_approaching",
            Reason::RetreatEnded => "retreat_ended",
            Reason::NoRetreat => "no_retreat",
        }
    }

    /// Whether this reason is an input fault (watchdog), not an obstacle.
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            Reason::CameraStale
                | Reason::StaleFrame
                | Reason::FrozenFrame
                | Reason::FrameSize
                | Reason::DepthInvalid
                | Reason::JointsStale
        )
    }
}

/// The transition table: the next state for `input` in `state`, or `None` (no transition).
pub fn transition(state: State, input: Input) -> Option<State> {
    use Input as I;
    use State as S;
    match (state, input) {
        (S::Idle, I::Start) => Some(S::Executing),
        (S::Executing, I::Slow) => Some(S::Slowed),
        (S::Slowed, I::Clear) => Some(S::Executing),
        (S::Executing | S::Slowed | S::Resuming, I::Hazard) => Some(S::Stopping),
        (S::Executing | S::Slowed, I::TaskDone) => Some(S::Completed),
        (S::Stopping, I::Halted) => Some(S::Stopped),
        (S::Stopped | S::Waiting, I::HoldElapsed | I::Threatened) => Some(S::Replanning),
        (S::Replanning, I::PlanFound) => Some(S::Resuming),
        (S::Replanning, I::NoPath) => Some(S::Waiting),
        (S::Replanning, I::Hazard) => Some(S::Stopped),
        (S::Resuming, I::AtSpeed) => Some(S::Executing),
        (S::Resuming, I::Slow) => Some(S::Slowed),
        (S::Completed | S::Fault, I::Fault) => None,
        (_, I::Fault) => Some(S::Fault),
        (S::Fault, I::Recovered) => Some(S::Stopped),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every (state, input) pair with a transition, written out: the table above must give
    /// exactly these.
    const EXPECTED: &[(State, Input, State)] = &[
        (State::Idle, Input::Start, State::Executing),
        (State::Idle, Input::Fault, State::Fault),
        (State::Executing, Input::Slow, State::Slowed),
        (State::Executing, Input::Hazard, State::Stopping),
        (State::Executing, Input::TaskDone, State::Completed),
        (State::Executing, Input::Fault, State::Fault),
        (State::Slowed, Input::Clear, State::Executing),
        (State::Slowed, Input::Hazard, State::Stopping),
        (State::Slowed, Input::TaskDone, State::Completed),
        (State::Slowed, Input::Fault, State::Fault),
        (State::Stopping, Input::Halted, State::Stopped),
        (State::Stopping, Input::Fault, State::Fault),
        (State::Stopped, Input::HoldElapsed, State::Replanning),
        (State::Stopped, Input::Threatened, State::Replanning),
        (State::Stopped, Input::Fault, State::Fault),
        (State::Replanning, Input::PlanFound, State::Resuming),
        (State::Replanning, Input::NoPath, State::Waiting),
        (State::Replanning, Input::Hazard, State::Stopped),
        (State::Replanning, Input::Fault, State::Fault),
        (State::Waiting, Input::HoldElapsed, State::Replanning),
        (State::Waiting, Input::Threatened, State::Replanning),
        (State::Waiting, Input::Fault, State::Fault),
        (State::Resuming, Input::Hazard, State::Stopping),
        (State::Resuming, Input::AtSpeed, State::Executing),
        (State::Resuming, Input::Slow, State::Slowed),
        (State::Resuming, Input::Fault, State::Fault),
        (State::Fault, Input::Recovered, State::Stopped),
    ];

    #[test]
    fn the_table_has_exactly_the_documented_transitions() {
        for &state in &State::ALL {
            for &input in &Input::ALL {
                let want = EXPECTED
                    .iter()
                    .find(|(s, i, _)| *s == state && *i == input)
                    .map(|e| e.2);
                assert_eq!(transition(state, input), want, "{state:?} on {input:?}");
            }
        }
    }

    #[test]
    fn a_walk_visits_every_transition_and_every_state() {
        // A path through the machine that takes every documented edge at least once.
        let walk = [
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::Threatened, State::Replanning),
            (Input::NoPath, State::Waiting),
            (Input::Threatened, State::Replanning),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::NoPath, State::Waiting),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::NoPath, State::Waiting),
            (Input::HoldElapsed, State::Replanning),
            (Input::Hazard, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::Hazard, State::Stopping),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::Slow, State::Slowed),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::Slow, State::Slowed),
            (Input::Hazard, State::Stopping),
            (Input::Halted, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::Slow, State::Slowed),
            (Input::Clear, State::Executing),
            (Input::Fault, State::Fault),
            (Input::Recovered, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::AtSpeed, State::Executing),
            (Input::Slow, State::Slowed),
            (Input::TaskDone, State::Completed),
        ];
        let mut seen = std::collections::HashSet::new();
        let mut states = std::collections::HashSet::new();
        // Two starts: from Idle with Fault, and from Idle with Start into the rest.
        let mut state = State::Idle;
        states.insert(state);
        let start = [
            (Input::Start, State::Executing),
            (Input::Hazard, State::Stopping),
            (Input::Halted, State::Stopped),
            (Input::HoldElapsed, State::Replanning),
            (Input::PlanFound, State::Resuming),
            (Input::AtSpeed, State::Executing),
            (Input::TaskDone, State::Completed),
        ];
        for (input, want) in start {
            let next = transition(state, input).expect("a transition");
            assert_eq!(next, want, "{state:?} on {input:?}");
            seen.insert((state, input));
            states.insert(next);
            state = next;
        }
        state = State::Idle;
        for (input, want) in walk {
            let next = transition(state, input).expect("a transition");
            assert_eq!(next, want, "{state:?} on {input:?}");
            seen.insert((state, input));
            states.insert(next);
            state = next;
        }
        for (s, i, _) in EXPECTED {
            assert!(seen.contains(&(*s, *i)), "the walk misses {s:?} on {i:?}");
        }
        assert_eq!(states.len(), State::ALL.len(), "every state is reached");
        // Completed is terminal.
        for &input in &Input::ALL {
            assert_eq!(transition(State::Completed, input), None);
        }
    }
}
