//! # reflex-sim: the cell simulator of Reflex
//!
//! Runs the whole loop without a host: scenario files, the fixed-step clock, object flows,
//! injected camera faults, virtual depth cameras in a cell and the ground truth that scores a
//! controller. It sits above `reflex-app` and drives the same [`reflex_app::Controller`] a
//! host does; a host with no cameras of its own can take frames from the [`World`] (through
//! the C ABI's `reflex_sim_*`) while it moves its own robot.
//!
//! | module | owns |
//! | --- | --- |
//! | [`scenario`] | scenario files (RON): the controller's configuration plus obstacles, faults and the clock |
//! | [`world`] | the simulated cell: obstacles, robot bodies at given joints, cameras and faults, ground truth |
//! | [`simulation`] | [`Simulation`]: the clock moving the robot blindly or by the controller, scoring |
//! | [`flow`] | object flows: waypoints at a speed or with times, once or looped |
//! | [`randomize`] | randomized cells: a scenario perturbed deterministically from a seed |
//! | [`sweep`] | many randomized runs in parallel, scored and tabled (`reflex sweep`) |
//! | [`events`] | the event log (JSON lines) and the run summary |
//! | [`error`] | [`SimError`], the crate's one error type |
//!
//! Trust: this layer trusts `reflex-app` and `reflex-core`; it reads scenario files and the
//! files they name, writes nothing (the CLI writes reports). Ground truth (true distances and
//! contacts from parry3d) is recorded for scoring and never feeds a controller. A scenario and
//! seed give the same event log and summary, bit for bit.

pub mod error;
pub mod events;
pub mod flow;
pub mod randomize;
pub mod scenario;
pub mod simulation;
pub mod sweep;
pub mod world;

pub use error::{Result, SimError};
pub use events::{Event, Summary};
pub use scenario::{LoadedScenario, Scenario};
pub use simulation::{OwnPixels, SimOptions, Simulation, StepReport, scenario_controller};
pub use world::{CameraRenderer, RendererFactory, World, WorldOptions};
