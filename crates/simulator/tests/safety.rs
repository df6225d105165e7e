//! Issue 15: the safety log and its SSM audit, end to end in the simulator (reduced camera
//! resolution): the shipped AGV cells keep S_p while moving, a deliberately wrong controller
//! setting is caught by the audit, and an obstacle walking into a stopped robot makes it
//! retreat.

use std::path::PathBuf;

use reflex_app::control::{Reason, State};
use reflex_app::host::safety::{SPEED_EPSILON, audit, write_csv};
use reflex_sim::scenario::Scenario;
use reflex_sim::{Event, SimOptions, Simulation};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

fn small() -> SimOptions {
    SimOptions {
        camera_size: Some((256, 212)),
        react: true,
        ..Default::default()
    }
}

#[test]
fn the_safety_log_has_one_sample_per_step_with_the_true_separation_and_is_deterministic() {
    let options = SimOptions {
        duration: Some(7.0),
        ..small()
    };
    let run = || {
        let mut sim = Simulation::open_with(&scenario("bin_picking.ron"), &options).unwrap();
        let summary = sim.run_to_end().unwrap();
        let mut csv = Vec::new();
        write_csv(sim.safety_log(), &mut csv).unwrap();
        (summary, sim.safety_log().to_vec(), csv)
    };
    let (summary, log, csv) = run();
    assert_eq!(log.len() as u64, summary.steps);
    let c = summary.control.as_ref().unwrap();
    assert_eq!(c.ssm_audit.steps, summary.steps);
    // The AGV is seen: samples with a measured separation, S_p and its terms, the true
    // separation beside it; the measured one is never far above the truth.
    let seen: Vec<_> = log
        .iter()
        .filter(|s| s.measured_separation.is_some())
        .collect();
    assert!(seen.len() > 50, "{} samples with an obstacle", seen.len());
    for s in &seen {
        let sep = s.separation.unwrap();
        let sum = sep.s_h + sep.s_r + sep.s_s + sep.c + sep.z_d + sep.z_r;
        assert!((sep.s_p - sum).abs() < 1e-12, "{s:?}");
        let truth = s.true_separation.expect("the obstacle is in the cell");
        assert!(
            s.measured_separation.unwrap() < truth + 0.1,
            "measured {:?} vs true {truth}",
            s.measured_separation
        );
        assert!(
            s.frame_age.is_some_and(|a| (0.0..0.2).contains(&a)),
            "{s:?}"
        );
        assert!(s.visible_since.is_some_and(|v| v <= s.t), "{s:?}");
    }
    // Speeds follow the scale: at rest the robot neither moves nor approaches.
    for s in &log {
        if s.speed_scale == 0.0 {
            assert_eq!(s.robot_speed, 0.0, "{s:?}");
            assert!(s.approach_speed.is_none_or(|v| v == 0.0), "{s:?}");
        }
    }
    assert!(log.iter().any(|s| s.robot_speed > 0.5));
    // Same scenario and seed: the same log, bit for bit.
    let (_, _, again) = run();
    assert_eq!(csv, again);
}

#[test]
fn the_agv_cells_keep_s_p_while_moving() {
    let mut distance_stops = 0;
    for name in ["bin_picking.ron", "panda_cell.ron"] {
        let mut sim = Simulation::open_with(&scenario(name), &small()).unwrap();
        let summary = sim.run_to_end().unwrap();
        let c = summary.control.as_ref().unwrap();
        assert_eq!(c.ssm_audit.violations, 0, "{name}: {:?}", c.ssm_audit);
        assert_eq!(summary.contacts, 0, "{name}: {:?}", c.contact_records);
        assert!(c.task_completed, "{name}");
        // The summary's audit is the log's.
        assert_eq!(audit(sim.safety_log(), SPEED_EPSILON), c.ssm_audit);
        // Every stop for an obstacle happened where S_p says: a protective stop inside
        // clearance + S_p (as computed at the decision), a near miss inside the clearance.
        let clearance = sim.scenario().safety.clearance;
        assert!(c.stops >= 1, "{name}");
        for r in &c.stop_records {
            let (Some(d), Some(sep)) = (r.measured_distance, r.separation) else {
                continue;
            };
            match r.reason {
                Reason::ProtectiveDistance => assert!(d < clearance + sep.s_p, "{name}: {r:?}"),
                Reason::NearMiss => assert!(d < clearance, "{name}: {r:?}"),
                _ => continue,
            }
            distance_stops += 1;
        }
    }
    assert!(distance_stops >= 1, "no stop for a distance to check");
}

#[test]
fn a_retreat_that_ignores_s_p_is_caught_by_the_audit() {
    // Full resolution: the default bin_picking run, where the retreat from the AGV ends by
    // closing on it inside S_p when S_p is ignored (the controller before issue 15).
    let run = |retreat_ignores_ssm: bool| {
        let options = SimOptions {
            react: true,
            retreat_ignores_ssm,
            ..Default::default()
        };
        let mut sim = Simulation::open_with(&scenario("bin_picking.ron"), &options).unwrap();
        let summary = sim.run_to_end().unwrap();
        let a = summary.control.as_ref().unwrap().ssm_audit;
        let flagged = sim.safety_log().iter().filter(|s| s.violates()).count() as u64;
        assert_eq!(a.violations, flagged);
        a
    };
    let wrong = run(true);
    assert!(wrong.violations > 0, "{wrong:?}");
    let w = wrong.worst.unwrap();
    assert!(w.measured_separation < w.s_p && w.approach_speed > SPEED_EPSILON);
    assert_eq!(w.state, State::Executing);
    let right = run(false);
    assert_eq!(right.violations, 0, "{right:?}");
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

/// A scenario written for these tests (`crates/simulator/tests/scenarios`).
fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenarios")
        .join(name)
}

fn walk_into_stopped() -> PathBuf {
    fixture("walk_into_stopped.ron")
}

#[test]
fn an_obstacle_walking_into_the_stopped_robot_makes_it_retreat_without_a_contact() {
    // Without retreats (evasion horizon 0) the robot waits where it stopped and the walker
    // hits it: the contact is the stationary robot's.
    let mut loaded = Scenario::load(&walk_into_stopped()).unwrap();
    loaded.scenario.safety.evade_horizon = 0.0;
    let mut sim = Simulation::from_scenario(loaded, &small()).unwrap();
    let summary = sim.run_to_end().unwrap();
    let c = summary.control.as_ref().unwrap();
    assert!(summary.contacts >= 1, "{:?}", summary.obstacles);
    assert_eq!(
        c.contacts_stationary, summary.contacts,
        "{:?}",
        c.contact_records
    );
    assert_eq!(c.contacts_moving, 0);
    assert!(c.contact_records.iter().all(|r| r.obstacle == "walker"
        && r.max_robot_speed <= SPEED_EPSILON
        && matches!(r.state, State::Stopped | State::Waiting | State::Replanning)));

    // With the controller's evasion: once the task is blocked (waiting, no path), the walker
    // is seen coming and the robot retreats from it; no contact of any kind.
    let mut sim = Simulation::open_with(&walk_into_stopped(), &small()).unwrap();
    let summary = sim.run_to_end().unwrap();
    let c = summary.control.as_ref().unwrap();
    let tr = transitions(&sim.drain_events());
    assert_eq!(summary.contacts, 0, "{:?} {tr:?}", summary.obstacles);
    assert_eq!(c.ssm_audit.violations, 0, "{:?}", c.ssm_audit);
    let waited = tr
        .iter()
        .position(|t| t.2 == State::Waiting && t.3 == Reason::NoPath)
        .expect("the blocked tray leaves no path");
    let retreat = tr[waited..]
        .windows(2)
        .find(|w| {
            w[0].0 >= 9.0
                && w[0].3 == Reason::ObstacleApproaching
                && w[1].1 == State::Replanning
                && w[1].2 == State::Resuming
        })
        .unwrap_or_else(|| panic!("no retreat from the walker: {tr:?}"));
    // The robot moves away on the retreat: its speed rises after the plan is found.
    let t0 = retreat[1].0;
    assert!(
        sim.safety_log()
            .iter()
            .any(|s| s.t > t0 && s.t < t0 + 1.0 && s.robot_speed > 0.1),
        "the retreat did not move the robot"
    );
    // Then the walker keeps coming along a line through the robot's base: no retreat keeps
    // away from that, so the robot stays stopped and the log says so.
    let no_retreat: Vec<f64> = tr
        .iter()
        .filter(|t| t.3 == Reason::NoRetreat)
        .map(|t| t.0)
        .collect();
    assert!(!no_retreat.is_empty(), "{tr:?}");
    for t in no_retreat {
        let s = sim.safety_log().iter().find(|s| s.t == t).unwrap();
        assert_eq!(s.state, State::Waiting);
        assert_eq!((s.speed_scale, s.robot_speed), (0.0, 0.0), "{s:?}");
    }
    // (The run above without retreats shows standing still was no option.)
    let walker = summary
        .obstacles
        .iter()
        .find(|o| o.name == "walker")
        .unwrap();
    assert!(walker.min_distance.is_some_and(|d| d > 0.0), "{walker:?}");
}

#[test]
fn a_retreat_the_obstacle_would_overtake_is_refused_and_the_robot_meets_it_at_rest() {
    // An AGV box crosses the UR5 at 1.9 m/s. The controller used to retreat from it along
    // its way (every retreat was allowed that came no closer than standing still would) and
    // met it at 0.7 m/s. A retreat must now keep clear of the box's predicted motion: none
    // does, the robot stays stopped, says so, and any contact is the standing robot's.
    let options = SimOptions {
        duration: Some(5.0),
        ..small()
    };
    let mut sim = Simulation::open_with(&fixture("agv_overtakes_retreat.ron"), &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let c = summary.control.as_ref().unwrap();
    let tr = transitions(&sim.drain_events());
    assert_eq!(c.contacts_moving, 0, "{:?} {tr:?}", c.contact_records);
    assert_eq!(c.ssm_audit.violations, 0, "{:?}", c.ssm_audit);
    // The box is seen coming at the standing robot and every retreat is refused.
    let threatened = tr
        .iter()
        .position(|t| t.1 == State::Stopped && t.3 == Reason::ObstacleApproaching)
        .unwrap_or_else(|| panic!("no threat to the stopped robot: {tr:?}"));
    assert_eq!(
        tr.get(threatened + 1).map(|t| t.3),
        Some(Reason::NoRetreat),
        "{tr:?}"
    );
    // From the stop until the box is past (farther than the clearance again, 0.1 m), the
    // robot does not move and takes no path.
    let halted = tr[threatened].0;
    let near: Vec<_> = sim
        .safety_log()
        .iter()
        .filter(|s| s.t >= halted && s.true_separation.is_some_and(|d| d < 0.1))
        .collect();
    assert!(
        near.len() > 10,
        "the box never came near: {:?}",
        summary.obstacles
    );
    let passed = near.last().unwrap().t;
    for s in sim
        .safety_log()
        .iter()
        .filter(|s| s.t >= halted && s.t <= passed)
    {
        assert!(s.robot_speed <= SPEED_EPSILON, "{s:?}");
    }
    assert!(
        !tr.iter()
            .any(|t| t.0 >= halted && t.0 <= passed && t.2 == State::Resuming),
        "a retreat was taken: {tr:?}"
    );
}

#[test]
fn a_retreat_under_way_stops_when_an_obstacle_tracked_since_would_overtake_it() {
    // The UR5 retreats from a parked AGV box; a cylinder crossing the cell at 0.72 m/s comes
    // at the retreating arm. The controller used to check a retreat only when taking it and
    // met the cylinder at 0.23 m/s; each step of the retreat is now checked against what is
    // tracked, and the robot stops.
    let options = SimOptions {
        duration: Some(10.0),
        ..small()
    };
    let mut sim = Simulation::open_with(&fixture("retreat_overtaken_later.ron"), &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let c = summary.control.as_ref().unwrap();
    let tr = transitions(&sim.drain_events());
    assert_eq!(c.contacts_moving, 0, "{:?} {tr:?}", c.contact_records);
    // A retreat was taken after 8 s (a threat, then a path) and stopped while under way,
    // before the cylinder came within the clearance of the robot.
    let retreat = tr
        .windows(2)
        .position(|w| {
            w[0].0 > 8.0
                && w[0].3 == Reason::ObstacleApproaching
                && w[1].2 == State::Resuming
                && w[1].3 == Reason::PlanFound
        })
        .unwrap_or_else(|| panic!("no retreat after 8 s: {tr:?}"));
    let stopped = tr[retreat + 2..]
        .iter()
        .find(|t| t.2 == State::Stopping)
        .unwrap_or_else(|| panic!("the retreat never stopped: {tr:?}"));
    assert!(
        matches!(stopped.1, State::Resuming | State::Executing),
        "{stopped:?}"
    );
    let first_near = sim
        .safety_log()
        .iter()
        .find(|s| s.t > tr[retreat].0 && s.true_separation.is_some_and(|d| d < 0.1))
        .map(|s| s.t);
    assert!(
        first_near.is_none_or(|t| stopped.0 < t),
        "stopped at {} s, the cylinder within 0.1 m at {first_near:?} s",
        stopped.0
    );
}
