//! # reflex-app: the application layer of Reflex
//!
//! This crate owns what turns the engine into a running cell, with no C in sight. It trusts
//! `reflex-core` for geometry, perception and planning, and adds time, state, scenario files
//! and the event log:
//!
//! | module | owns |
//! | --- | --- |
//! | [`scenario`] | scenario files (RON, serde, unknown fields refused, errors with file, line, column, field and a hint) |
//! | [`simulation`] | the fixed-step clock and simulator loop: object flows, task execution, virtual cameras, ground truth |
//! | [`trajectory`] | synchronized trapezoidal joint-space motion within the URDF velocity limits |
//! | [`flow`] | object flows: waypoints at a speed or with times, once or looped |
//! | [`events`] | the event log (JSON lines) and the run summary |
//! | [`error`] | [`AppError`], the crate's one error type |
//! | [`control`] | the reactive controller: state machine, speed and separation monitoring, tracking, look-ahead, watchdog, replanning through the core planner |
//!
//! The state machine's diagram is in [`control::state`]; its one transition table is
//! [`control::state::transition`]. A host drives [`control::Controller`] with joint states and
//! frames; with `SimOptions::react` the simulator drives the same controller: per captured
//! frame it runs the perception pipeline for that camera (static baselines are rendered once at
//! the start with the robot and every obstacle hidden, three noisy frames per camera), then
//! ticks the controller each step, and the robot follows the commanded speed scale through
//! [`trajectory::Executor`] (a stop is a deceleration ramp within the stopping model). The
//! processing latency in the reaction time is a modelled constant (`safety.processing_latency`),
//! so the event log stays deterministic; measured pipeline times are kept apart
//! ([`control::Controller::timing`]) and never logged.
//!
//! Trust: this layer trusts `reflex-core` for geometry, kinematics and perception (the virtual
//! camera, parry3d queries) and checks everything a scenario file says before handing it on.
//! It does the file I/O of scenarios; it writes nothing itself (the CLI writes reports). Ground
//! truth (true distances and contacts from parry3d) is recorded for scoring and never feeds a
//! controller. A scenario and seed give the same event log and summary, bit for bit.

pub mod control;
pub mod error;
pub mod events;
pub mod flow;
pub mod scenario;
pub mod simulation;
pub mod trajectory;

pub use error::{AppError, Result};
pub use events::{Event, Summary};
pub use scenario::Scenario;
pub use simulation::{SimOptions, Simulation, StepReport};
