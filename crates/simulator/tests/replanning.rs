//! Issue 5 and 6 end to end: the drone, a box parked across the path to the tray (stop, plan
//! around it) and a box that leaves no path (wait, resume when it leaves). Reduced camera size.

use std::path::PathBuf;

use reflex_app::control::{Reason, State};
use reflex_sim::{Event, SimOptions, Simulation, Summary};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

fn small(react: bool) -> SimOptions {
    SimOptions {
        camera_size: Some((256, 212)),
        react,
        ..Default::default()
    }
}

fn run(name: &str, react: bool) -> (Summary, Vec<(f64, State, State, Reason)>) {
    let mut sim = Simulation::open_with(&scenario(name), &small(react)).unwrap();
    let summary = sim.run_to_end().unwrap();
    let tr = sim
        .drain_events()
        .iter()
        .filter_map(|e| match e {
            Event::StateChanged(s) => Some((s.t, s.from, s.to, s.reason)),
            _ => None,
        })
        .collect();
    (summary, tr)
}

#[test]
fn the_drone_hits_the_blind_arm_and_never_the_controlled_one() {
    let (blind, _) = run("drone_flyover.ron", false);
    assert!(blind.contacts >= 1, "{:?}", blind.obstacles);
    let (summary, tr) = run("drone_flyover.ron", true);
    let c = summary.control.as_ref().unwrap();
    assert_eq!(summary.contacts, 0, "{:?} {tr:?}", summary.obstacles);
    assert!(c.task_completed, "{c:?} {tr:?}");
    assert!(c.stops >= 1, "{c:?}");
}

#[test]
fn no_seed_lets_the_drone_touch_the_controlled_arm() {
    // Before retreats had to keep the evasion clearance from the obstacle's predicted
    // motion, seeds 2 and 4 (full resolution) retreated into the drone's way and touched it.
    for seed in 2..=5 {
        let options = SimOptions {
            seed: Some(seed),
            ..small(true)
        };
        let mut sim = Simulation::open_with(&scenario("drone_flyover.ron"), &options).unwrap();
        let summary = sim.run_to_end().unwrap();
        assert_eq!(summary.contacts, 0, "seed {seed}: {:?}", summary.obstacles);
        assert!(
            summary.control.as_ref().unwrap().task_completed,
            "seed {seed}"
        );
    }
}

#[test]
fn a_box_leaving_no_path_makes_the_robot_wait_then_resume_when_it_leaves() {
    let (summary, tr) = run("bin_picking_blocked.ron", true);
    let c = summary.control.as_ref().unwrap();
    assert_eq!(summary.contacts, 0, "{:?} {tr:?}", summary.obstacles);
    assert!(c.task_completed, "{c:?} {tr:?}");
    assert!(tr.iter().any(|x| x.2 == State::Replanning), "{tr:?}");
    // While the box stands on the tray (until 10 s) no path reaches the place position.
    let waited = tr
        .iter()
        .find(|x| x.2 == State::Waiting && x.3 == Reason::NoPath && x.0 < 10.0)
        .unwrap_or_else(|| panic!("no wait: {tr:?}"));
    // The robot completes its cycle only after the box has left.
    let last_wait = tr
        .iter()
        .filter(|x| x.2 == State::Waiting)
        .map(|x| x.0)
        .fold(0.0, f64::max);
    assert!(last_wait >= 10.0, "waited until {last_wait}: {tr:?}");
    assert!(waited.0 < last_wait);
    let cycle = c.cycle_time.unwrap();
    assert!(cycle > 10.0, "{cycle}");
}

#[test]
fn a_post_parked_across_the_path_is_passed_on_a_detour_without_a_contact() {
    // Without the controller the gripper runs into the post on the way to the tray.
    let (blind, _) = run("bin_picking_parked.ron", false);
    assert!(blind.contacts >= 1, "{:?}", blind.obstacles);
    let (summary, tr) = run("bin_picking_parked.ron", true);
    let c = summary.control.as_ref().unwrap();
    assert_eq!(summary.contacts, 0, "{:?} {tr:?}", summary.obstacles);
    assert!(c.task_completed, "{c:?} {tr:?}");
    assert_eq!(c.final_state, State::Completed, "{tr:?}");
    // The robot stops for the post, plans a detour and resumes on it.
    let detour = tr
        .iter()
        .position(|x| {
            x.1 == State::Replanning && x.2 == State::Resuming && x.3 == Reason::PlanFound
        })
        .unwrap_or_else(|| panic!("no detour: {tr:?}"));
    assert!(
        tr[..detour].iter().any(|x| x.2 == State::Stopping),
        "{tr:?}"
    );
    // Every stop is a predicted collision of the path or the protective distance (passing the
    // post on a detour, the noise can take the measured separation under S_p: the SSM stops,
    // as it must), and each is followed by a detour that is found at once.
    for (k, x) in tr
        .iter()
        .enumerate()
        .filter(|(_, x)| x.2 == State::Stopping)
    {
        assert!(
            matches!(x.3, Reason::CollisionPredicted | Reason::ProtectiveDistance),
            "{x:?} in {tr:?}"
        );
        assert!(
            tr[k..]
                .iter()
                .take(4)
                .any(|y| y.2 == State::Resuming && y.3 == Reason::PlanFound),
            "no detour after {x:?} in {tr:?}"
        );
    }
    assert!(c.stops <= 4, "{c:?} {tr:?}");
    // The post never came within the clearance (0.10 m) of the robot.
    let min = summary.obstacles[0].min_distance.unwrap();
    assert!(min > 0.10, "{min}");
}

#[test]
fn waiting_backs_off_instead_of_planning_on_every_frame() {
    let (_, tr) = run("bin_picking_blocked.ron", true);
    let first_wait = tr.iter().find(|x| x.2 == State::Waiting).unwrap().0;
    let last_wait = tr
        .iter()
        .filter(|x| x.2 == State::Waiting)
        .map(|x| x.0)
        .fold(0.0, f64::max);
    let frames = (last_wait - first_wait) * 30.0;
    let queries = tr
        .iter()
        .filter(|x| x.1 == State::Waiting && x.2 == State::Replanning)
        .count() as f64;
    // Doubling up to one query every 8 frames: about frames / 8 queries, never one a frame.
    assert!(
        queries >= 1.0 && queries <= frames / 6.0 + 5.0,
        "{queries} queries over {frames} frames"
    );
}

#[test]
fn the_agv_scenarios_keep_zero_contacts_and_complete_with_the_controller() {
    for name in ["bin_picking.ron", "two_cameras.ron"] {
        let (blind, _) = run(name, false);
        assert!(blind.contacts >= 1, "{name}: {:?}", blind.obstacles);
        let (summary, tr) = run(name, true);
        let c = summary.control.as_ref().unwrap();
        assert_eq!(
            summary.contacts, 0,
            "{name}: {:?} {tr:?}",
            summary.obstacles
        );
        assert!(c.task_completed, "{name}: {c:?}");
    }
}
