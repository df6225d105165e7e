//! The reactive controller end to end in the simulator, at reduced camera resolution.

use std::path::PathBuf;

use reflex_app::control::{Reason, State};
use reflex_sim::events::write_jsonl;
use reflex_sim::scenario::{FaultSpec, Scenario};
use reflex_sim::{Event, SimOptions, Simulation};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

fn small(duration: f64) -> SimOptions {
    SimOptions {
        duration: Some(duration),
        camera_size: Some((256, 212)),
        react: true,
        ..Default::default()
    }
}

fn transitions(events: &[Event]) -> Vec<(f64, State, State, Reason)> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::StateChanged(s) => Some((s.t, s.from, s.to, s.reason)),
            _ => None,
        })
        .collect()
}

#[test]
fn quiet_cell_runs_without_a_stop_and_completes_its_cycle() {
    let mut sim = Simulation::open_with(&scenario("quiet_cell.ron"), &small(8.0)).unwrap();
    let summary = sim.run_to_end().unwrap();
    let c = summary.control.unwrap();
    assert_eq!(c.stops + c.fault_stops, 0, "{:?}", c.stop_records);
    assert!(c.task_completed);
    let cycle = c.cycle_time.unwrap();
    assert!((cycle - c.unobstructed_cycle_time).abs() < 0.02, "{cycle}");
    let tr = transitions(&sim.drain_events());
    assert_eq!(tr.len(), 1, "{tr:?}");
    assert_eq!((tr[0].1, tr[0].2), (State::Idle, State::Executing));
}

/// The quiet cell with one injected fault from 2.0 to 2.5 s on the Kinect.
fn fault_run(fault: FaultSpec) -> (Vec<(f64, State, State, Reason)>, f64) {
    let mut loaded = Scenario::load(&scenario("quiet_cell.ron")).unwrap();
    loaded.scenario.faults = vec![fault];
    let options = small(4.5);
    let mut sim = Simulation::from_scenario(loaded, &options).unwrap();
    let period = 1.0 / sim.scenario().cameras[0].rate_hz;
    sim.run_to_end().unwrap();
    let events = sim.drain_events();
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::FaultInjected { active: true, .. }))
    );
    (transitions(&events), period)
}

fn assert_stop_and_recovery(tr: &[(f64, State, State, Reason)], period: f64, reasons: &[Reason]) {
    let fault = tr
        .iter()
        .find(|x| x.2 == State::Fault)
        .unwrap_or_else(|| panic!("no fault: {tr:?}"));
    assert!(reasons.contains(&fault.3), "{fault:?}");
    assert!(fault.0 >= 2.0, "{fault:?}");
    assert!(
        fault.0 - 2.0 <= 2.0 * period + 1e-9,
        "protective stop {} s after the fault began (period {period})",
        fault.0 - 2.0
    );
    // Recovery: back to motion after the fault ended, through Stopped and Resuming.
    let after: Vec<_> = tr.iter().filter(|x| x.0 > fault.0).collect();
    assert!(
        after
            .iter()
            .any(|x| x.1 == State::Fault && x.3 == Reason::InputsRecovered && x.0 >= 2.5),
        "{tr:?}"
    );
    assert!(after.iter().any(|x| x.2 == State::Executing), "{tr:?}");
}

#[test]
fn camera_dropout_stops_within_two_periods_and_recovers() {
    let (tr, period) = fault_run(FaultSpec::CameraDropout {
        camera: "kinect".into(),
        from: 2.0,
        to: 2.5,
    });
    assert_stop_and_recovery(&tr, period, &[Reason::CameraStale]);
}

#[test]
fn frozen_frames_stop_within_two_periods_and_recover() {
    let (tr, period) = fault_run(FaultSpec::FrozenFrames {
        camera: "kinect".into(),
        from: 2.0,
        to: 2.5,
    });
    assert_stop_and_recovery(&tr, period, &[Reason::FrozenFrame, Reason::StaleFrame]);
}

#[test]
fn garbage_depth_stops_within_two_periods_and_recovers() {
    let (tr, period) = fault_run(FaultSpec::DepthGarbage {
        camera: "kinect".into(),
        from: 2.0,
        to: 2.5,
    });
    assert_stop_and_recovery(&tr, period, &[Reason::DepthInvalid]);
}

#[test]
fn faults_name_a_camera_that_exists() {
    let text = std::fs::read_to_string(scenario("quiet_cell.ron")).unwrap();
    let text = text.replacen(
        "obstacles: [],",
        "obstacles: [], faults: [CameraDropout(camera: \"nope\", from: 1.0, to: 2.0)],",
        1,
    );
    let e = Scenario::parse(&text, "q.ron").unwrap_err().to_string();
    assert!(e.contains("faults[0]") && e.contains("'nope'"), "{e}");
}

fn log(seed: Option<u64>) -> Vec<u8> {
    let options = SimOptions { seed, ..small(5.0) };
    let mut sim = Simulation::open_with(&scenario("bin_picking.ron"), &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let mut bytes = Vec::new();
    write_jsonl(&sim.drain_events(), &mut bytes).unwrap();
    bytes.extend(serde_json::to_vec(&summary).unwrap());
    bytes
}

#[test]
fn the_same_seed_gives_byte_identical_events_with_the_controller() {
    let a = log(None);
    assert_eq!(a, log(None));
    let text = String::from_utf8(a).unwrap();
    assert!(
        text.contains("\"event\":\"state_changed\""),
        "the controller acted"
    );
    assert!(text.contains("\"s_h\""), "S_p terms are in the log");
}

#[test]
fn the_agv_makes_the_controller_stop_before_contact() {
    let mut sim = Simulation::open_with(&scenario("bin_picking.ron"), &small(5.0)).unwrap();
    let summary = sim.run_to_end().unwrap();
    let c = summary.control.unwrap();
    assert!(c.stops >= 1, "{c:?}");
    // The stop is decided while the box is still away from the arm, and the ramp is physical:
    // the speed scale falls no faster than the stopping model allows.
    let first = &c.stop_records[0];
    assert!(first.true_distance.unwrap() > 0.2, "{first:?}");
    let rows = sim.timeline();
    let rate = sim
        .controller()
        .unwrap()
        .reactor()
        .config()
        .stopping
        .scale_rate();
    for w in rows.windows(2) {
        let ds = (w[1].speed_scale - w[0].speed_scale).abs();
        assert!(ds <= rate * (w[1].t - w[0].t) + 1e-9, "{w:?}");
    }
}
