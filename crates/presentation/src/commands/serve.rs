//! `reflex serve CONFIG`: the engine as a Zenoh node (keys and encodings:
//! `reflex_transport::keys`, `reflex_transport::wire`; README "Several machines").

use std::path::Path;
use std::time::Duration;

use reflex_app::{Controller, ControllerOptions, ControllerSpec};
use reflex_transport::node::{ServeOptions, serve};
use reflex_transport::record::Recorder;
use reflex_transport::{Clock, Engine, Keys, NetConfig};

use crate::cli::{ClockArg, NetArgs, ServeArgs};
use crate::error::CliError;

/// The Zenoh settings of the network flags.
pub fn net_config(net: &NetArgs) -> Result<(NetConfig, Keys), CliError> {
    let keys = Keys::new(&net.cell, &net.robot)?;
    Ok((
        NetConfig {
            listen: net.listen.clone(),
            connect: net.connect.clone(),
            multicast: !net.no_multicast,
            client: net.client,
            ..Default::default()
        },
        keys,
    ))
}

fn seconds(what: &str, v: f64) -> Result<Duration, CliError> {
    if !(v.is_finite() && v > 0.0) {
        return Err(CliError::Input(format!(
            "{what} must be a positive number of seconds, got {v}"
        )));
    }
    Ok(Duration::from_secs_f64(v))
}

/// What builds the engine's controller (also what a recording keeps for its replay).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct EngineSetup {
    pub config: String,
    pub config_text: String,
    pub camera_size: Option<(u32, u32)>,
    pub seed: Option<u64>,
    pub clock: String,
    pub deterministic_planning: bool,
    pub cell: String,
    pub robot: String,
}

/// The controller a configuration (or a scenario) describes.
pub fn build_controller(setup: &EngineSetup, path: &Path) -> Result<Controller, CliError> {
    let options = ControllerOptions {
        camera_size: setup.camera_size,
        deterministic_planning: setup.deterministic_planning,
        ..Default::default()
    };
    match ControllerSpec::load(path) {
        Ok((mut spec, source)) => {
            if let Some(seed) = setup.seed {
                spec.seed = seed;
            }
            Ok(Controller::new(&spec, &source, options)?)
        }
        Err(as_config) => match reflex_sim::Scenario::load(path) {
            Ok(loaded) => {
                let seed = setup.seed.unwrap_or(loaded.scenario.simulation.seed);
                let spec = loaded.scenario.controller_spec(seed);
                Ok(Controller::new(&spec, &loaded.source, options)?)
            }
            Err(as_scenario) => Err(CliError::Input(format!(
                "{} is neither a controller configuration ({as_config}) nor a scenario ({as_scenario})",
                path.display()
            ))),
        },
    }
}

pub fn run(args: &ServeArgs) -> Result<(), CliError> {
    let (net, keys) = net_config(&args.net)?;
    let camera_size = args.size;
    let input_timeout = seconds("--input-timeout", args.input_timeout)?;
    let exit_idle = args
        .exit_idle
        .map(|v| seconds("--exit-idle", v))
        .transpose()?;
    let max_run = args.max_run.map(|v| seconds("--max-run", v)).transpose()?;
    let config_text = std::fs::read_to_string(&args.config)
        .map_err(|e| CliError::Input(format!("cannot read {}: {e}", args.config.display())))?;
    let clock = match args.clock {
        ClockArg::Joints => Clock::Joints,
        ClockArg::Ticks => Clock::Ticks,
    };
    let setup = EngineSetup {
        config: std::path::absolute(&args.config)
            .unwrap_or_else(|_| args.config.clone())
            .display()
            .to_string(),
        config_text,
        camera_size,
        seed: args.seed,
        clock: format!("{clock:?}").to_lowercase(),
        deterministic_planning: !args.planning_wall_clock,
        cell: keys.cell.clone(),
        robot: keys.robot.clone(),
    };
    let controller = build_controller(&setup, &args.config)?;
    let mut recorder = match &args.record {
        Some(path) => Some(Recorder::create(
            path,
            &serde_json::to_value(&setup).map_err(|e| CliError::Input(e.to_string()))?,
        )?),
        None => None,
    };
    let session = net.open()?;
    let mut engine = Engine::new(controller, clock);
    eprintln!(
        "reflex serve: cell '{}', robot '{}', {} camera(s), clock {}; keys reflex/{}/...",
        keys.cell,
        keys.robot,
        engine.controller().cameras().len(),
        setup.clock,
        keys.cell
    );
    let options = ServeOptions {
        keys,
        diagnostics_period: Duration::from_millis(200),
        input_timeout,
        exit_idle,
        max_run,
        stop: None,
    };
    let report = serve(&session, &mut engine, clock, &options, recorder.as_mut());
    let finished = recorder.map(Recorder::finish).transpose();
    let report = report?;
    finished?;
    let c = engine.counters();
    println!(
        "reflex serve: {} messages, {} commands, {} frames ({} refused by the watchdog), dropped: {} duplicate, {} out of order, {} ahead of the clock, {} foreign, {} malformed; final state {}",
        report.messages,
        report.commands,
        c.frames,
        c.frames_rejected,
        c.duplicates,
        c.out_of_order,
        c.frames_ahead,
        c.frames_foreign,
        c.malformed,
        engine.controller().state().as_str()
    );
    Ok(())
}
