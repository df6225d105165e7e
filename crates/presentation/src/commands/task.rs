//! `reflex task FILE`: sends a new task to a running `reflex serve` on the cell's
//! `reflex/<cell>/robot/<robot>/task` key and waits for the engine's answer on its events
//! (`task_accepted`, or `task_refused` with the reason).

use std::path::Path;
use std::time::{Duration, Instant};

use reflex_app::ControllerSpec;
use reflex_app::config::{TaskSpec, parse_ron};
use reflex_transport::node::{EngineOutput, Inlet, Outlet};

use crate::cli::TaskArgs;
use crate::commands::serve::net_config;
use crate::error::CliError;

/// The task of `path`: a task on its own (`(waypoints: [...], ...)`), or a controller
/// configuration's or a scenario's.
pub fn load_task(path: &Path) -> Result<TaskSpec, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("cannot read {}: {e}", path.display())))?;
    let origin = path.display().to_string();
    let task = match parse_ron::<TaskSpec>(&text, &origin) {
        Ok(task) => task,
        Err(as_task) => match ControllerSpec::load(path) {
            Ok((spec, _)) => spec.task,
            Err(_) => match reflex_sim::Scenario::load(path) {
                Ok(loaded) => loaded.scenario.controller_spec(0).task,
                Err(_) => {
                    return Err(CliError::Input(format!(
                        "{origin} holds no task: as a task on its own it reads {as_task}; nor is it a controller configuration or a scenario"
                    )));
                }
            },
        },
    };
    task.validate(&origin)?;
    Ok(task)
}

pub fn run(args: &TaskArgs) -> Result<(), CliError> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(CliError::Input(format!(
            "--timeout must be a positive number of seconds, got {}",
            args.timeout
        )));
    }
    let timeout = Duration::from_secs_f64(args.timeout);
    let task = load_task(&args.task)?;
    let (net, keys) = net_config(&args.net)?;
    let session = net.open()?;
    let inlet = Inlet::new(&session, &keys)?;
    let mut outlet = Outlet::new(&session, true);
    outlet.declare(&keys.task())?;
    // The engine is there (and its subscription known) once its diagnostics arrive.
    inlet.diagnostics_until(timeout, |_| true)?;
    outlet.task(&keys.task(), 0.0, &task)?;
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let Some(out) = inlet.next(left)? else {
            return Err(CliError::Input(format!(
                "the engine did not answer the task within {} s: does reflex serve tick (its robot's joint states, or the lockstep clock, must come)?",
                args.timeout
            )));
        };
        let EngineOutput::Event(_, line) = out else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) else {
            continue;
        };
        let kind = v["event"].as_str().unwrap_or("");
        if kind != "task_accepted" && kind != "task_refused" {
            continue;
        }
        if args.json {
            println!("{line}");
        } else if kind == "task_accepted" {
            println!(
                "reflex task: accepted at t = {} ({} waypoint(s)); it starts when the robot is at rest",
                v["t"],
                v["waypoints"].as_array().map_or(0, Vec::len)
            );
        }
        if kind == "task_refused" {
            return Err(CliError::Input(format!(
                "the engine refused the task: {}",
                v["reason"].as_str().unwrap_or("(no reason given)")
            )));
        }
        return Ok(());
    }
}
