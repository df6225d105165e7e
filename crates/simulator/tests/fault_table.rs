//! Issue 15, item 9: every state of the controller under every input fault. A host loop of
//! its own (as `Simulation::step`, with the faults put into what it pushes) runs a shipped
//! cell until the controller enters a state, then makes one input go bad: the camera drops
//! out, its frames freeze, it sends garbage (all NaN) or frames of the wrong size, or the
//! joint states stop. In every case the controller must name the fault in a `fault`
//! transition within the watchdog's detection time and bring the robot's speed scale to 0
//! within the stopping model's time, and hold it there while the fault lasts.

use std::path::PathBuf;

use reflex_app::control::{Reason, State};
use reflex_app::{ControlEvent, Controller};
use reflex_sim::{Scenario, SimOptions, World, scenario_controller};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    Dropout,
    Frozen,
    Garbage,
    WrongSize,
    JointsStale,
}

const FAULTS: [Fault; 5] = [
    Fault::Dropout,
    Fault::Frozen,
    Fault::Garbage,
    Fault::WrongSize,
    Fault::JointsStale,
];

impl Fault {
    /// The reason the controller must give.
    fn reason(self) -> Reason {
        match self {
            Fault::Dropout => Reason::CameraStale,
            Fault::Frozen => Reason::FrozenFrame,
            Fault::Garbage => Reason::DepthInvalid,
            Fault::WrongSize => Reason::FrameSize,
            Fault::JointsStale => Reason::JointsStale,
        }
    }

    /// Whether the fault shows at the next tick (a bad frame is pushed at once); a dropout
    /// shows after `stale_periods` frame periods, stale joints after `joint_timeout`.
    fn immediate(self) -> bool {
        matches!(self, Fault::Frozen | Fault::Garbage | Fault::WrongSize)
    }
}

/// What one run saw.
struct Outcome {
    /// The controller's state when the fault was injected (after that tick).
    injected_in: State,
    injected_at: f64,
    /// The `fault` transition: time, from, reason, camera.
    fault: Option<(f64, State, Reason, Option<String>)>,
    /// `(t, speed scale, target scale)` of every tick from the injection on.
    after: Vec<(f64, f64, f64)>,
    /// Speed scale at the tick of the fault transition.
    scale_at_fault: f64,
    /// Time to rest from that scale (the controller's stopping model), seconds.
    stopping_time: f64,
    /// The control period, seconds.
    period: f64,
}

/// Runs `name` until the controller enters `state` (the `nth` entry), then injects `fault`
/// for `hold` seconds.
fn run(name: &str, state: State, fault: Fault, hold: f64) -> Option<Outcome> {
    let options = SimOptions {
        camera_size: Some((128, 106)),
        react: true,
        ..Default::default()
    };
    let loaded = Scenario::load(&scenario(name)).unwrap();
    let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
    let mut world = World::new(&loaded, &robot, &options.world()).unwrap();
    let mut c: Controller =
        scenario_controller(&loaded, robot, &mut world, options.controller()).unwrap();
    let mut q = world.joint_positions().to_vec();
    let mut last_good: Option<(f64, Vec<f64>)> = None;
    let mut injected: Option<(f64, State)> = None;
    let mut out = Outcome {
        injected_in: state,
        injected_at: 0.0,
        fault: None,
        after: Vec::new(),
        scale_at_fault: 0.0,
        stopping_time: 0.0,
        period: c.control_period(),
    };
    while !world.is_finished() {
        let t = world.begin_step().unwrap();
        q.copy_from_slice(c.setpoint());
        world.set_joints(&q).unwrap();
        let captured: Vec<usize> = world.capture().unwrap().iter().map(|d| d.camera).collect();
        let active = injected.is_some_and(|(t0, _)| t < t0 + hold);
        if !(active && fault == Fault::JointsStale) {
            c.push_joints(t, &q).unwrap();
        }
        // An immediate fault is a bad frame pushed at the first step after the injection,
        // then at every frame of the camera while it lasts.
        let first = injected.is_some_and(|(t0, _)| t0 < t && out.after.is_empty());
        let mut frames: Vec<usize> = captured.clone();
        if active && fault.immediate() && first && !frames.contains(&0) {
            frames.push(0);
        }
        for i in frames {
            let bad = active && i == 0;
            match (bad, fault) {
                (true, Fault::Dropout) => {}
                (true, Fault::Frozen) => {
                    let (stamp, depth) = last_good.as_ref().expect("a frame before");
                    let d: Vec<f32> = depth.iter().map(|&x| x as f32).collect();
                    c.push_frame(i, t, *stamp, &d).unwrap();
                }
                (true, Fault::Garbage) => {
                    let n = c.cameras()[i].model.pixel_count();
                    c.push_frame(i, t, t, &vec![f32::NAN; n]).unwrap();
                }
                (true, Fault::WrongSize) => {
                    let n = c.cameras()[i].model.pixel_count();
                    assert!(c.push_frame(i, t, t, &vec![1.0; n - 1]).is_err());
                }
                _ => {
                    let (stamp, depth) = world.delivered_frame(i).expect("delivered");
                    if i == 0 {
                        last_good = Some((stamp, depth.iter().map(|&x| x as f64).collect()));
                    }
                    c.push_frame(i, t, stamp, depth).unwrap();
                }
            }
        }
        let cmd = c.tick(t).unwrap();
        if injected.is_some() {
            // Whatever the fault, the command says stop once it is detected.
            assert!(
                out.fault.is_none() || cmd.stop,
                "{state:?} / {fault:?} at {t}"
            );
        }
        let (scale, target) = (cmd.speed_scale, cmd.target_scale);
        let state_now = cmd.state;
        for e in c.drain_events() {
            if let ControlEvent::StateChanged(tr) = e
                && tr.to == State::Fault
                && injected.is_some()
                && out.fault.is_none()
            {
                out.fault = Some((tr.t, tr.from, tr.reason, tr.camera.clone()));
                out.scale_at_fault = tr.speed_scale;
                out.stopping_time = c.reactor().config().stopping.stopping_time(tr.speed_scale);
            }
        }
        world.end_step().unwrap();
        match injected {
            None if state_now == state => {
                injected = Some((t, state));
                out.injected_at = t;
            }
            Some((t0, _)) => {
                if t >= t0 + hold {
                    return Some(out);
                }
                out.after.push((t, scale, target));
            }
            None => {}
        }
    }
    None
}

/// The states, each with a shipped cell that reaches it.
const STATES: [(State, &str); 7] = [
    (State::Executing, "bin_picking_blocked.ron"),
    (State::Slowed, "bin_picking.ron"),
    (State::Stopping, "bin_picking_blocked.ron"),
    (State::Stopped, "bin_picking_blocked.ron"),
    (State::Replanning, "bin_picking_blocked.ron"),
    (State::Waiting, "bin_picking_blocked.ron"),
    (State::Resuming, "bin_picking_blocked.ron"),
];

#[test]
fn every_state_under_every_fault_stops_the_robot_and_says_why() {
    let mut table = Vec::new();
    for (state, cell) in STATES {
        for fault in FAULTS {
            let loaded = Scenario::load(&scenario(cell)).unwrap();
            let rate = loaded.scenario.cameras[0].rate_hz;
            let period = 1.0 / rate;
            let o = run(cell, state, fault, 1.5)
                .unwrap_or_else(|| panic!("{cell} never enters {state:?}"));
            let (t_f, from, reason, camera) = o
                .fault
                .clone()
                .unwrap_or_else(|| panic!("{state:?} / {fault:?}: no fault transition"));
            // Detection: the watchdog's time for this fault, plus one step.
            let dt = 0.01;
            let detect = match fault {
                Fault::Dropout => 2.0 * period,
                Fault::JointsStale => 0.05,
                _ => 0.0,
            } + dt;
            assert!(
                t_f - o.injected_at <= detect + 1e-9,
                "{state:?} / {fault:?}: fault after {} s",
                t_f - o.injected_at
            );
            assert_eq!(reason, fault.reason(), "{state:?} / {fault:?}");
            if fault == Fault::JointsStale {
                assert_eq!(camera, None);
            } else {
                assert_eq!(camera.as_deref(), Some("kinect"), "{state:?} / {fault:?}");
            }
            if fault.immediate() {
                assert_eq!(
                    from, state,
                    "{fault:?} is seen in the state it was injected in"
                );
            }
            // The stop: target 0 from the fault on; speed 0 within the stopping model's time
            // from the scale at the fault, plus one control period.
            let mut stopped_at = None;
            for &(t, scale, target) in o.after.iter().filter(|a| a.0 >= t_f) {
                assert_eq!(target, 0.0, "{state:?} / {fault:?}: target {target} at {t}");
                if scale == 0.0 && stopped_at.is_none() {
                    stopped_at = Some(t);
                }
                if stopped_at.is_some() {
                    assert_eq!(scale, 0.0, "{state:?} / {fault:?}: moved again at {t}");
                }
            }
            let stopped_at = stopped_at
                .unwrap_or_else(|| panic!("{state:?} / {fault:?}: never at rest: {:?}", o.after));
            assert!(
                stopped_at - t_f <= o.stopping_time + o.period + 1e-9,
                "{state:?} / {fault:?}: at rest {} s after the fault, scale was {} (T_s {})",
                stopped_at - t_f,
                o.scale_at_fault,
                o.stopping_time
            );
            table.push((
                o.injected_in,
                fault,
                from,
                t_f - o.injected_at,
                stopped_at - t_f,
            ));
        }
    }
    for row in &table {
        eprintln!("{row:?}");
    }
    assert_eq!(table.len(), STATES.len() * FAULTS.len());
}
