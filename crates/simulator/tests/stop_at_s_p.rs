//! Issue 15, item 9: the stop happens at the distance `S_p` predicts. The bin-picking arm
//! works while a 0.3 m box comes straight at it (from the camera's side, seen from afar) at
//! 0.5 m/s; the look-ahead
//! is cut to 10 ms so that only speed and separation monitoring decides. The stop must be
//! commanded at the first step at which the measured separation of the moving robot falls
//! below clearance + `S_p` (the same tick, at most one step later), never while it is still
//! outside, with `S_p` built from the box's tracked speed; the robot then stops short of it.

use std::path::PathBuf;

use reflex_app::config::ShapeSpec;
use reflex_app::control::{Reason, State};
use reflex_sim::scenario::{FlowSpec, ObstacleSpec, Scenario};
use reflex_sim::{Event, SimOptions, Simulation};

const SPEED: f64 = 0.5;

#[test]
fn the_stop_is_commanded_where_the_measured_separation_crosses_s_p() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/bin_picking.ron");
    let mut loaded = Scenario::load(&path).unwrap();
    loaded.scenario.safety.lookahead = 0.01;
    loaded.scenario.obstacles = vec![ObstacleSpec {
        name: "incoming".into(),
        shape: ShapeSpec::Box {
            size: [0.3, 0.3, 0.3],
        },
        rpy_deg: [0.0; 3],
        start_time: 1.0,
        flow: FlowSpec::Speed {
            // It stands still 1.275 m on, short of the stopped arm.
            waypoints: vec![[1.9, 1.3, 1.2], [0.88, 0.535, 1.2]],
            speed: SPEED,
        },
        looped: false,
    }];
    let options = SimOptions {
        camera_size: Some((256, 212)),
        react: true,
        duration: Some(5.0),
        ..Default::default()
    };
    let mut sim = Simulation::from_scenario(loaded, &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let log = sim.safety_log().to_vec();
    let stops: Vec<_> = sim
        .drain_events()
        .into_iter()
        .filter_map(|e| match e {
            Event::StateChanged(s) if s.to == State::Stopping => Some(s),
            _ => None,
        })
        .collect();
    let stop = stops.first().expect("the robot stops for the box");
    assert!(
        matches!(stop.reason, Reason::ProtectiveDistance | Reason::NearMiss),
        "{stop:?}"
    );
    // The first step of a moving robot inside clearance + S_p (as the tick computed it).
    let inside = |s: &reflex_app::host::SafetySample| {
        s.measured_separation
            .zip(s.separation)
            .is_some_and(|(d, sep)| d < s.clearance + sep.s_p)
    };
    let k = (1..log.len())
        .find(|&k| log[k - 1].state.moves() && inside(&log[k]))
        .expect("the box comes inside S_p");
    assert!(
        stop.t >= log[k].t - 1e-9 && stop.t <= log[k].t + 0.01 + 1e-9,
        "crossing at {} s, stop at {} s",
        log[k].t,
        stop.t
    );
    // Before it the robot moved outside clearance + S_p at every step.
    for s in &log[..k] {
        if s.state.moves() {
            assert!(
                !inside(s),
                "inside S_p and still moving at {} s: {s:?}",
                s.t
            );
        }
    }
    // S_p at the stop: from the box's tracked speed (true 0.5 m/s plus the 0.1 m/s margin,
    // within the tracker's error), every term as the formula gives it.
    let sep = stop.separation.expect("S_p at the stop");
    assert!(sep.speed_known, "{sep:?}");
    assert!(
        (sep.obstacle_speed - (SPEED + 0.1)).abs() < 0.2,
        "v_h {}",
        sep.obstacle_speed
    );
    let (s_p, ..) = sep.recompute();
    assert!((s_p - sep.s_p).abs() < 1e-12);
    let d = stop.min_distance.unwrap();
    let clearance = sim.scenario().safety.clearance;
    assert!(
        d < clearance + sep.s_p && d > clearance + sep.s_p - SPEED * 0.05 - 0.05,
        "stopped at {d} m, clearance + S_p = {} m",
        clearance + sep.s_p
    );
    // And it stops short of the box: no contact, the true separation never below the
    // clearance less the sensing uncertainty.
    assert_eq!(
        summary.contacts,
        0,
        "{:?} {:?}",
        summary.control.as_ref().map(|c| &c.contact_records),
        stops
    );
    let c = summary.control.unwrap();
    assert_eq!(c.ssm_audit.violations, 0, "{:?}", c.ssm_audit.worst);
    assert_eq!(c.ssm_audit.term_mismatches, 0);
}
