//! Defects that `reflex sweep` found, each kept as a scenario under `tests/scenarios/`.

use std::path::PathBuf;

use reflex_sim::{SimOptions, Simulation};

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenarios")
        .join(name)
}

/// The controller on, `duration` seconds, cameras at 256 x 212.
fn small(duration: f64) -> SimOptions {
    SimOptions {
        react: true,
        duration: Some(duration),
        camera_size: Some((256, 212)),
        ..Default::default()
    }
}

/// A camera 40 ms late in an empty cell: the robot filter must place the robot where it was
/// when each frame was captured, or the moving robot's own points stop it (it stopped three
/// times in these 6 s, for an obstacle 2 cm away that was not there).
#[test]
fn delayed_frames_do_not_show_the_robot_to_itself() {
    let mut sim = Simulation::open_with(&scenario_path("delayed_frames.ron"), &small(6.0)).unwrap();
    let summary = sim.run_to_end().unwrap();
    let control = summary.control.expect("the controller ran");
    // The frames did arrive late.
    let ages: Vec<f64> = sim
        .safety_log()
        .iter()
        .filter_map(|s| s.frame_age)
        .collect();
    assert!(ages.iter().any(|&a| a >= 0.04 - 1e-9), "{ages:?}");
    assert_eq!(control.stops, 0, "{:?}", control.stop_records);
    assert_eq!(control.fault_stops, 0);
    assert_eq!(control.min_measured_distance, None);
    assert_eq!(control.ssm_audit.violations, 0);
}

/// The UR5 cell of `ur5_bin_picking --perturb 6` with its obstacles removed: at the start
/// pose the upper arm lies within the robot filter's padding of the table beside the base,
/// so a baseline masked at the start joints alone leaves that patch of table out, and the
/// moving arm stopped three times in 10 s for a "near miss" 5 cm away with nothing in the
/// cell. The baseline's views along the task must fill it: an empty cell never stops the
/// robot.
#[test]
fn the_table_beside_the_arms_start_pose_is_in_the_baseline() {
    let mut sim =
        Simulation::open_with(&scenario_path("ur5_empty_table.ron"), &small(10.0)).unwrap();
    let summary = sim.run_to_end().unwrap();
    let control = summary.control.expect("the controller ran");
    assert!(
        summary.waypoints_reached >= 3,
        "the arm went through its task: {} waypoints",
        summary.waypoints_reached
    );
    assert_eq!(control.stops, 0, "{:?}", control.stop_records);
    assert_eq!(control.fault_stops, 0);
    assert_eq!(control.ssm_audit.violations, 0);
}
