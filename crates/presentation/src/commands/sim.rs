//! `reflex sim SCENARIO --publish`: the scenario's world (obstacles, virtual cameras, faults)
//! as a Zenoh node that publishes frames and joint states and follows `reflex serve`'s
//! commands, in lockstep: step k's joints, frames and tick go out, then the simulator waits
//! for the command of step k before it moves. So the run does not depend on the machines'
//! speed, and its event log equals `reflex run`'s for the same scenario and seed.

use std::io::Write;
use std::time::Duration;

use reflex_sim::simulation::BASELINE_FRAMES;
use reflex_sim::{Scenario, SimOptions, World};
use reflex_transport::node::{Inlet, Outlet};
use reflex_transport::wire::{Compression, DepthFormat, DepthMeta, Kind};

use crate::cli::{DepthFormatArg, SimArgs, SimRole};
use crate::commands::serve::net_config;
use crate::error::CliError;

pub fn run(args: &SimArgs) -> Result<(), CliError> {
    if !args.publish {
        return Err(CliError::Input(
            "reflex sim runs the simulator as a network node: give --publish (reflex run runs a scenario in one process)".into(),
        ));
    }
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(CliError::Input(format!(
            "--timeout must be a positive number of seconds, got {}",
            args.timeout
        )));
    }
    let timeout = Duration::from_secs_f64(args.timeout);
    let (net, keys) = net_config(&args.net)?;
    let options = SimOptions {
        seed: args.seed,
        duration: args.duration,
        camera_size: args.size,
        react: true,
        ..Default::default()
    };
    let loaded = Scenario::load(&args.scenario)?;
    let robot = loaded.scenario.robot.load(&loaded.source)?;
    let mut world = World::new(&loaded, &robot, &options.world())?;
    let format = match args.format {
        DepthFormatArg::F32 => DepthFormat::F32,
        DepthFormatArg::Mm => DepthFormat::U16Mm,
    };
    let compression = if args.compress {
        Compression::Lz4
    } else {
        Compression::None
    };
    let metas: Vec<DepthMeta> = (0..world.camera_count())
        .map(|i| {
            let m = world.camera_model(i).expect("index in range");
            DepthMeta::for_camera(world.camera_names()[i], m, format, compression)
        })
        .collect();

    let names: Vec<String> = world.camera_names().iter().map(|n| n.to_string()).collect();
    let publish: Vec<bool> = match (&args.cameras, args.role) {
        (Some(_), r) if r != SimRole::Cameras => {
            return Err(CliError::Input("--cameras goes with --role cameras".into()));
        }
        (Some(list), _) => {
            let wanted: Vec<&str> = list
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .collect();
            for w in &wanted {
                if !names.iter().any(|n| n == w) {
                    return Err(CliError::Input(format!(
                        "--cameras: the scenario has no camera '{w}' (it has: {})",
                        names.join(", ")
                    )));
                }
            }
            names.iter().map(|n| wanted.contains(&n.as_str())).collect()
        }
        (None, SimRole::Robot) => vec![false; names.len()],
        (None, _) => vec![true; names.len()],
    };
    let session = net.open()?;
    let inlet = Inlet::new(&session, &keys)?;
    // Lockstep: block rather than drop, nothing may be lost.
    let mut outlet = Outlet::new(&session, true);
    for (m, _) in metas.iter().zip(&publish).filter(|(_, p)| **p) {
        outlet.declare(&keys.depth(&m.camera))?;
        outlet.declare(&keys.baseline(&m.camera))?;
    }
    if args.role != SimRole::Cameras {
        outlet.declare(&keys.joints())?;
        outlet.declare(&keys.tick())?;
    }
    // A camera process follows the robot's joint states (declared before any is sent).
    let joints_in = if args.role == SimRole::Cameras {
        Some(reflex_transport::node::Receiver::new(
            &session,
            keys.joints(),
        )?)
    } else {
        None
    };
    eprintln!(
        "reflex sim: waiting for reflex serve (cell '{}', robot '{}')",
        keys.cell, keys.robot
    );
    inlet.diagnostics_until(timeout, |_| true)?;

    // The empty cell, as the in-process controller gets it.
    let mut baselines = Vec::new();
    for i in 0..world.camera_count() {
        baselines.push(world.baseline_frames(i, BASELINE_FRAMES)?);
    }
    let deadline = std::time::Instant::now() + timeout;
    loop {
        for ((m, frames), _) in metas
            .iter()
            .zip(&baselines)
            .zip(&publish)
            .filter(|(_, p)| **p)
        {
            let meta = DepthMeta {
                step: frames.len() as u64,
                ..m.clone()
            };
            for f in frames {
                outlet.depth(&keys.baseline(&m.camera), Kind::Baseline, 0.0, &meta, f)?;
            }
        }
        // Sent again until the engine has them all (it keeps each frame once).
        match inlet.diagnostics_until(Duration::from_secs(2), |v| v["ready"] == true) {
            Ok(_) => break,
            Err(e) if std::time::Instant::now() >= deadline => return Err(e.into()),
            Err(_) => {}
        }
    }

    let mut log: Vec<String> = Vec::new();
    let mut q = robot.start.clone();
    let mut step = 0u64;
    let mut last = None;
    log.extend(world.drain_events().iter().map(|e| e.to_json_line()));
    let mut joints = Vec::new();
    while !world.is_finished() {
        if let Some(rx) = &joints_in {
            // The robot's joint state of this step: the same world at the same time.
            let bytes = rx.recv(timeout)?.ok_or_else(|| {
                CliError::Input(format!(
                    "no joint state for step {step} within {} s: is reflex sim --role robot running?",
                    args.timeout
                ))
            })?;
            let (h, body) = reflex_transport::wire::read_header(&bytes)?;
            reflex_transport::wire::decode_joints(body, &mut joints)?;
            if joints.len() != q.len() {
                return Err(CliError::Input(format!(
                    "the robot's joint state has {} values, the scenario's robot {}",
                    joints.len(),
                    q.len()
                )));
            }
            q.copy_from_slice(&joints);
            let t = world.begin_step()?;
            if t.to_bits() != h.stamp.to_bits() {
                return Err(CliError::Input(format!(
                    "step {step}: the robot's joint state is for t = {}, this world is at {t}: do both run the same scenario, seed and duration?",
                    h.stamp
                )));
            }
        } else {
            world.begin_step()?;
        }
        let t = world.time();
        world.set_joints(&q)?;
        let delivered: Vec<usize> = world.capture()?.iter().map(|d| d.camera).collect();
        log.extend(world.drain_events().iter().map(|e| e.to_json_line()));

        if args.role != SimRole::Cameras {
            outlet.joints(&keys.joints(), t, &q)?;
        }
        for &camera in delivered.iter().filter(|c| publish[**c]) {
            let (stamp, depth) = world
                .delivered_frame(camera)
                .ok_or_else(|| CliError::Input("a delivered frame is missing".into()))?;
            let meta = DepthMeta {
                step,
                ..metas[camera].clone()
            };
            outlet.depth(&keys.depth(&meta.camera), Kind::Depth, stamp, &meta, depth)?;
        }
        if args.role == SimRole::Cameras {
            world.end_step()?;
            world.drain_events();
            step += 1;
            continue;
        }
        outlet.tick(&keys.tick(), t, step, delivered.len() as u32)?;
        let (command, events) = inlet.command_of(step, timeout)?;
        if command.setpoint.len() != q.len() {
            return Err(CliError::Input(format!(
                "the engine's setpoint has {} joints, the scenario's robot {}: does reflex serve run the same cell?",
                command.setpoint.len(),
                q.len()
            )));
        }
        // An ideal position-controlled arm: at the setpoint one period later.
        q.copy_from_slice(&command.setpoint);
        log.extend(events);
        world.end_step()?;
        log.extend(world.drain_events().iter().map(|e| e.to_json_line()));
        last = Some(command);
        step += 1;
    }
    if args.role == SimRole::Cameras {
        // Let the last frames leave before the session closes.
        std::thread::sleep(Duration::from_millis(500));
    }
    if let Some(path) = &args.events {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        for line in &log {
            writeln!(out, "{line}")?;
        }
        out.flush()?;
    }
    let done = last.as_ref().is_some_and(|c| c.task_done);
    let state = last.as_ref().map_or("none", |c| c.state.as_str());
    if args.json {
        let doc = serde_json::json!({
            "schema": "reflex.sim_publish",
            "version": 1,
            "steps": world.steps(),
            "contacts": world.contacts(),
            "task_done": done,
            "final_state": state,
        });
        println!("{doc}");
    } else {
        println!(
            "reflex sim: {} steps, contacts {}, task done {done}, final state {state}",
            world.steps(),
            world.contacts()
        );
    }
    Ok(())
}
