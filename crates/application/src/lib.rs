//! # reflex-app: the reactive controller and its Rust orchestration API
//!
//! This crate owns what turns the engine into a reactive loop that a host drives, with no C
//! and no simulator in sight. It trusts `reflex-core` for geometry, perception and planning,
//! and adds time, state, the task and the events:
//!
//! | module | owns |
//! | --- | --- |
//! | [`config`] | one description of each thing (poses, shapes, cameras, robot, task, safety, the controller's configuration) in one RON syntax, with errors that name file, line, column and field |
//! | [`host`] | [`Controller`]: the loop a host drives (joint states and frames in, a [`Command`] with the setpoint out, events) |
//! | [`control`] | the reactive core ([`control::Reactor`]): state machine, speed and separation monitoring, tracking, look-ahead, watchdog, the planner seam and the planner behind it |
//! | [`trajectory`] | synchronized trapezoidal joint-space motion within the URDF velocity limits; the executor that follows it at a speed scale |
//! | [`error`] | [`AppError`], the crate's one error type |
//!
//! The state machine's diagram is in [`control::state`]; its one transition table is
//! [`control::state::transition`]. Time comes only from the host: the same inputs give the
//! same commands and events, bit for bit. The processing latency in the reaction time is a
//! modelled constant (`safety.processing_latency`); measured pipeline times are kept apart
//! ([`control::Reactor::timing`]) and never logged.
//!
//! Trust: this layer trusts `reflex-core` for geometry, kinematics and perception, and checks
//! every value a host or a configuration file gives before handing it on. It reads
//! configuration files and the files they name (URDF, meshes); it writes nothing. The cell
//! simulator (`reflex-sim`) sits above it and drives the same [`Controller`] a host does.

pub mod config;
pub mod control;
pub mod error;
pub mod host;
pub mod trajectory;

pub use config::ControllerSpec;
pub use error::{AppError, Result};
pub use host::{Command, ControlEvent, Controller, ControllerOptions, FrameVerdict};
