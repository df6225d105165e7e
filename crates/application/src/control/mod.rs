//! The reactive control loop: a [`Reactor`] that turns depth frames and joint states into
//! speed decisions, with one state machine, speed and separation monitoring, obstacle
//! tracking, a look-ahead, and a watchdog over its own inputs. [`crate::Controller`] wraps it
//! with the task's trajectory for hosts.
//!
//! | module | owns |
//! | --- | --- |
//! | [`state`] | the states, inputs, reasons and the one transition table (diagram there) |
//! | [`ssm`] | speed and separation monitoring after ISO/TS 15066, the stopping model |
//! | [`tracking`] | clusters to tracks per camera, velocities, fusion across cameras |
//! | [`lookahead`] | robot geometry (links and tool), measured separation, the look-ahead |
//! | [`watchdog`] | stale, frozen, wrong-size and blind frames, missing joint states |
//! | [`reactor`] | the [`Reactor`] itself and its [`Decision`] |
//! | [`replanner`] | the planner seam: [`ReplanRequest`], [`Replan`], the [`Replanner`] trait |
//! | [`replan`] | [`PlanningReplanner`]: detours and retreats planned around the obstacles |

pub mod lookahead;
pub mod reactor;
pub mod replan;
pub mod replanner;
pub mod ssm;
pub mod state;
pub mod tracking;
pub mod watchdog;

pub use reactor::{ControlReport, Decision, Motion, NewPath, Reactor, ReactorConfig, StateChange};
pub use replan::{PlanningReplanner, ReplanConfig};
pub use replanner::{Replan, ReplanRequest, ReplanStats, Replanner, ResumeOriginalPath};
pub use state::{Input, Reason, State};
