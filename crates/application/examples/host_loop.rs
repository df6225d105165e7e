//! A Rust host: its own robot, Reflex's reactive controller, Reflex's virtual cameras.
//!
//! ```sh
//! cargo run --release --example host_loop -p reflex-app -- scenarios/bin_picking.ron events.jsonl
//! ```
//!
//! Per control period the simulator's world moves its obstacles, the host's robot stands at
//! the last setpoint (an ideal position-controlled arm), the virtual cameras render it, and
//! the host pushes its joints and every delivered frame into the [`Controller`], ticks it and
//! takes the next setpoint. The events go to the file in the order `reflex run` writes them,
//! so both logs are equal for the same scenario and seed. A host with real cameras pushes its
//! own frames instead and builds the controller with [`Controller::new`] from a
//! [`reflex_app::ControllerSpec`].

use std::io::Write;
use std::path::Path;

use reflex_app::Controller;
use reflex_sim::{Scenario, SimOptions, World, scenario_controller};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(scenario), Some(events)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: host_loop SCENARIO.ron EVENTS.jsonl [--size WxH]");
        std::process::exit(1);
    };
    let mut options = SimOptions::default();
    if let (Some(flag), Some(size)) = (args.get(3), args.get(4))
        && flag == "--size"
    {
        let (w, h) = size.split_once('x').ok_or("--size takes WxH")?;
        options.camera_size = Some((w.parse()?, h.parse()?));
    }

    // The frame source (Reflex's virtual cameras) and the controller the scenario describes.
    let loaded = Scenario::load(Path::new(scenario))?;
    let robot = loaded.scenario.robot.load(&loaded.source)?;
    let mut world = World::new(&loaded, &robot, &options.world())?;
    let mut controller: Controller =
        scenario_controller(&loaded, robot, &mut world, options.controller())?;

    let mut out = std::io::BufWriter::new(std::fs::File::create(events)?);
    let mut write = |line: String| writeln!(out, "{line}");
    // The host's robot starts where the task starts.
    let mut q = controller.setpoint().to_vec();
    for e in world.drain_events() {
        write(e.to_json_line())?;
    }
    while !world.is_finished() {
        let t = world.begin_step()?;
        world.set_joints(&q)?;
        let delivered: Vec<usize> = world.capture()?.iter().map(|d| d.camera).collect();
        for e in world.drain_events() {
            write(e.to_json_line())?;
        }

        controller.push_joints(t, &q)?;
        for camera in delivered {
            let (stamp, depth) = world.delivered_frame(camera).ok_or("a delivered frame")?;
            controller.push_frame(camera, t, stamp, depth)?;
        }
        let command = controller.tick(t)?;
        // The host's robot: a position-controlled arm that reaches the setpoint in one period.
        q.copy_from_slice(command.setpoint);
        for e in controller.drain_events() {
            write(e.to_json_line())?;
        }

        world.end_step()?;
        for e in world.drain_events() {
            write(e.to_json_line())?;
        }
    }
    out.flush()?;
    let stats = controller.stats();
    println!(
        "host_loop: {} steps, contacts {}, task completed {}, final state {}",
        world.steps(),
        world.contacts(),
        stats.task_completed,
        stats.final_state.as_str()
    );
    if world.contacts() > 0 {
        std::process::exit(3);
    }
    Ok(())
}
