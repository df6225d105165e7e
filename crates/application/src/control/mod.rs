//! The reactive control loop: a host-driven [`Controller`] that turns depth frames and joint
//! states into speed commands, with one state machine, speed and separation monitoring,
//! obstacle tracking, a look-ahead, and a watchdog over its own inputs.
//!
//! | module | owns |
//! | --- | --- |
//! | [`state`] | the states, inputs, reasons and the one transition table (diagram there) |
//! | [`ssm`] | speed and separation monitoring after ISO/TS 15066, the stopping model |
//! | [`tracking`] | clusters to tracks per camera, velocities, fusion across cameras |
//! | [`lookahead`] | robot geometry (links and tool), measured separation, the look-ahead |
//! | [`watchdog`] | stale, frozen, wrong-size and blind frames, missing joint states |
//! | [`controller`] | the [`Controller`] itself, its [`Command`] and the planner seam |
//! | [`replan`] | [`PlanningReplanner`]: detours and retreats planned around the obstacles |

pub mod controller;
pub mod lookahead;
pub mod replan;
pub mod ssm;
pub mod state;
pub mod tracking;
pub mod watchdog;

pub use controller::{
    Command, ControlReport, Controller, ControllerConfig, Motion, NewPath, Replan, ReplanRequest,
    Replanner, ResumeOriginalPath, Transition,
};
pub use replan::{PlanningReplanner, ReplanConfig, ReplanStats};
pub use state::{Input, Reason, State};
