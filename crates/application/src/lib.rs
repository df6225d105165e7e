//! # reflex-app: the application layer of Reflex
//!
//! This crate will own what turns the engine into a running cell, with no C in sight:
//!
//! - scenario files (RON, serde): robot, static scene, cameras, obstacles and their flows,
//!   the robot's task, safety parameters;
//! - the simulation clock and the simulator loop (capture, move, score against ground truth);
//! - trajectory execution and the reactive state machine (slow, stop, replan, resume);
//! - events and the Rust orchestration API that hosts and the simulator both drive.
//!
//! It trusts `reflex-core` for geometry and perception and adds time, state and I/O of
//! scenario files. It is thin for now: the foundation issue lays the engine first.

/// The one error type of the application layer.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// The engine refused an input.
    #[error(transparent)]
    Core(#[from] reflex_core::CoreError),
}
