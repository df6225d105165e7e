//! Any valid URDF loads and runs: the test robots of `tests/fixtures/robots`, which nobody
//! tuned Reflex for, load with the structure their URDF gives, the robot filter removes every
//! pixel the camera sees of them, the planner finds paths between their waypoints, and the
//! controller runs their tasks without a stop.

use nalgebra::Vector3;
use reflex_app::config::{ShapeSpec, Source, StaticSpec, build_shape};
use reflex_core::collision::{DisabledPairs, PairSampling, SceneShape};
use reflex_core::filtering::{RobotFilter, RobotFilterParams};
use reflex_core::planning::{Budget, Planner, PlannerConfig};
use reflex_core::robot::{JointKind, LoadOptions, RobotModel};
use reflex_sim::{LoadedScenario, Scenario, SimOptions, Simulation};
use reflex_tests::robot_fixtures::{TEST_ROBOTS, TestRobot, temp_dir, test_robot};

fn load(robot: &TestRobot) -> RobotModel {
    RobotModel::from_urdf_file(&robot.urdf(), &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", robot.file))
}

fn position(model: &RobotModel, q: &[f64], link: &str) -> Vector3<f64> {
    let mut poses = model.pose_buffer();
    model.forward_kinematics(q, &mut poses).unwrap();
    poses[model.link_index(link).unwrap()].translation.vector
}

#[test]
fn every_test_robot_loads_with_the_structure_of_its_urdf() {
    for robot in TEST_ROBOTS {
        let model = load(robot);
        assert_eq!(model.name(), robot.name);
        assert_eq!(model.dof(), robot.dof, "{}", robot.file);
        let home = model.home_positions();
        model.check_positions(&home).unwrap();
        assert_eq!(model.positions_from_named(&[]).unwrap(), home);
        for (name, q) in robot.waypoints {
            model
                .check_positions(q)
                .unwrap_or_else(|e| panic!("{} {name}: {e}", robot.file));
        }
    }

    // The arm: its base is mounted off the URDF root, and j2 and j4 cannot be zero.
    let arm = load(test_robot("arm7_offset.urdf"));
    let home = arm.home_positions();
    assert_eq!(home, vec![0.0, 0.2, 0.0, -0.3, 0.0, 0.0, 0.0]);
    assert!(arm.check_positions(&arm.zero_positions()).is_err());
    let mut poses = arm.pose_buffer();
    arm.forward_kinematics(&home, &mut poses).unwrap();
    let base = poses[arm.link_index("base_link").unwrap()];
    assert!((base.translation.vector - Vector3::new(0.2, -0.1, 0.02)).norm() < 1e-12);
    assert!((base.rotation.angle() - 0.6).abs() < 1e-12);

    // The gantry: the rail's prismatic joint comes first and carries the whole arm.
    let gantry = load(test_robot("gantry.urdf"));
    let first = gantry.independent_joints().next().unwrap();
    assert_eq!(
        (first.name.as_str(), first.kind),
        ("rail_x", JointKind::Prismatic)
    );
    let q = [0.1, 0.7, -0.4, 0.9, 0.3];
    let mut moved = q;
    moved[0] += 0.3;
    let shift = position(&gantry, &moved, "hand") - position(&gantry, &q, "hand");
    assert!(
        (shift - Vector3::new(0.3, 0.0, 0.0)).norm() < 1e-12,
        "{shift}"
    );

    // The gripper: the right finger follows the left one, right = 0.5 * left + 0.01.
    let gripper = load(test_robot("gripper_mimic.urdf"));
    let right = &gripper.joints()[gripper.joint_index("finger_right_joint").unwrap()];
    let mimic = right.mimic.expect("the right finger mimics");
    assert_eq!((mimic.multiplier, mimic.offset), (0.5, 0.01));
    let names: Vec<&str> = gripper
        .independent_joints()
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(names, ["j1", "j2", "j3", "finger_left_joint"]);
    for left in [0.0, 0.02, 0.04] {
        let q = [0.0, 0.0, 0.0, left];
        let values = gripper.all_joint_values(&q).unwrap();
        assert!(
            (values[gripper.joint_index("finger_right_joint").unwrap()] - (0.5 * left + 0.01))
                .abs()
                < 1e-12
        );
        // At zero pose the palm is level: the fingers open along the world's Y.
        let gap = position(&gripper, &q, "finger_left") - position(&gripper, &q, "finger_right");
        assert!(
            (gap - Vector3::new(0.0, 0.02 + 1.5 * left + 0.01, 0.0)).norm() < 1e-12,
            "{gap}"
        );
    }

    // Continuous joints have no limits; a full turn changes nothing; the wrist frame between
    // pitch and roll has no geometry yet the hand beyond it has.
    let cont = load(test_robot("continuous_gap.urdf"));
    let continuous: Vec<&str> = cont
        .independent_joints()
        .filter(|j| j.kind == JointKind::Continuous)
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(continuous, ["base_turn", "wrist_roll"]);
    assert!(cont.check_positions(&[40.0, 0.0, 0.0, 0.0, -40.0]).is_ok());
    let q = [0.3, 0.4, 0.5, 0.6, 0.7];
    let turned = [0.3 + std::f64::consts::TAU, 0.4, 0.5, 0.6, 0.7];
    assert!((position(&cont, &q, "tool0") - position(&cont, &turned, "tool0")).norm() < 1e-9);
    let links = cont.links();
    assert!(
        links[cont.link_index("wrist_frame").unwrap()]
            .shapes
            .is_empty()
    );
    assert_eq!(links[cont.link_index("hand").unwrap()].shapes.len(), 1);
}

/// The scenario of `robot`, written into `dir` and loaded, its camera noise-free or not.
fn scenario(robot: &TestRobot, test: &str, noise: bool) -> (std::path::PathBuf, LoadedScenario) {
    let path = robot.write_scenario(&temp_dir(test));
    let mut loaded = Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", robot.file));
    if !noise {
        for c in &mut loaded.scenario.cameras {
            c.noise = reflex_app::config::NoiseSpec::None;
        }
    }
    (path, loaded)
}

/// Steps the scenario without a controller and scores the robot filter (the scenario's
/// padding) on the robot's own pixels: (robot pixels seen, robot pixels kept).
fn own_pixels_kept(loaded: LoadedScenario) -> (usize, usize) {
    let padding = loaded.scenario.safety.robot_padding;
    let mut sim = Simulation::from_scenario(loaded, &SimOptions::default()).unwrap();
    let mut filter = RobotFilter::new(RobotFilterParams {
        padding,
        ..Default::default()
    })
    .unwrap();
    let score = sim.score_robot_filter(&mut filter).unwrap();
    (score.seen, score.kept)
}

#[test]
fn the_robot_filter_keeps_none_of_each_test_robots_own_pixels() {
    for robot in TEST_ROBOTS {
        let (_, loaded) = scenario(robot, "any-urdf-pixels", false);
        let (seen, kept) = own_pixels_kept(loaded);
        println!(
            "{}: {seen} robot pixels over the task, {kept} kept",
            robot.file
        );
        assert!(
            seen > 10_000,
            "{}: the camera saw the robot in only {seen} pixels",
            robot.file
        );
        assert_eq!(
            kept, 0,
            "{}: the robot filter kept {kept} of its own pixels",
            robot.file
        );
    }
    std::fs::remove_dir_all(temp_dir("any-urdf-pixels")).ok();
}

#[test]
fn the_planner_connects_the_waypoints_of_each_test_robot() {
    for robot in TEST_ROBOTS {
        let model = load(robot);
        let (path, loaded) = scenario(robot, "any-urdf-plan", false);
        let source = Source::file(&path);
        let scene = StaticSpec::scene_shapes(&loaded.scenario.scene, &Source::file(&path)).unwrap();
        let (disabled_pairs, report) =
            DisabledPairs::compute(&model, &PairSampling::default()).unwrap();
        println!(
            "{}: {} self-collision pairs checked, {} disabled",
            robot.file,
            report.checked.len(),
            report.disabled.len()
        );
        let mut planner = Planner::new(
            model.clone(),
            PlannerConfig {
                disabled_pairs,
                ..Default::default()
            },
        )
        .unwrap();
        planner.set_scene(&scene);
        if robot.file == "gantry.urdf" {
            // The arm pointing straight down reaches 9 cm through the floor.
            assert!(!planner.is_valid(&[0.0, 0.0, 1.5, 0.0, 0.0]).unwrap());
        }
        // From home through every waypoint, as the task goes.
        let mut from = model.home_positions();
        for (name, to) in robot.waypoints {
            assert!(
                planner.is_valid(to).unwrap(),
                "{} {name}: in collision",
                robot.file
            );
            let path = planner
                .plan(&from, to, Budget::Checks(5_000_000))
                .unwrap_or_else(|e| panic!("{} to {name}: {e}", robot.file));
            println!(
                "  to {name}: {} waypoints, {:.2} s, {} planning checks",
                path.waypoints.len(),
                path.trajectory.duration(),
                path.stats.planning_checks
            );
            assert_eq!(path.waypoints.first().unwrap(), &from);
            assert_eq!(path.waypoints.last().unwrap(), to);
            let duration = path.trajectory.duration();
            assert!(duration > 0.0, "{} to {name}", robot.file);
            for k in 0..=20 {
                let point = path.trajectory.sample(duration * k as f64 / 20.0).unwrap();
                model.check_positions(&point.position).unwrap();
                assert!(
                    planner.is_valid(&point.position).unwrap(),
                    "{} to {name}: in collision at {k}/20 of the path",
                    robot.file
                );
            }
            from = to.to_vec();
        }

        // A ball where the last link passes halfway along a move blocks the straight path:
        // the planner goes around it (each move whose ends stay clear of the ball).
        let tip = (0..model.links().len())
            .rev()
            .find(|&l| model.links()[l].obb.is_some())
            .unwrap();
        let mut ends = vec![model.home_positions()];
        ends.extend(robot.waypoints.iter().map(|(_, q)| q.to_vec()));
        let mut detours = 0;
        for pair in ends.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            let mid: Vec<f64> = a.iter().zip(b).map(|(x, y)| 0.5 * (x + y)).collect();
            let mut poses = model.pose_buffer();
            model.forward_kinematics(&mid, &mut poses).unwrap();
            let centre = poses[tip] * model.links()[tip].obb.unwrap().pose;
            let ball = build_shape(
                &ShapeSpec::Sphere { radius: 0.04 },
                centre.translation.into(),
                false,
                &source,
                "ball",
            )
            .unwrap();
            let mut blocked = scene.clone();
            blocked.push(SceneShape {
                name: "ball".into(),
                pose: ball.pose,
                shape: ball.shape,
            });
            planner.set_scene(&blocked);
            assert!(!planner.is_valid(&mid).unwrap(), "{}", robot.file);
            if !(planner.is_valid(a).unwrap() && planner.is_valid(b).unwrap()) {
                continue;
            }
            let path = planner
                .plan(a, b, Budget::Checks(5_000_000))
                .unwrap_or_else(|e| panic!("{} around the ball, {a:?} to {b:?}: {e}", robot.file));
            println!(
                "  around a ball on {}'s way: {} waypoints, {} iterations",
                model.links()[tip].name,
                path.waypoints.len(),
                path.stats.iterations
            );
            assert!(
                path.waypoints.len() > 2,
                "{}: the straight move was taken",
                robot.file
            );
            let duration = path.trajectory.duration();
            for k in 0..=50 {
                let point = path.trajectory.sample(duration * k as f64 / 50.0).unwrap();
                assert!(
                    planner.is_valid(&point.position).unwrap(),
                    "{} around the ball: in collision at {k}/50 of the path",
                    robot.file
                );
            }
            detours += 1;
        }
        assert!(detours >= 1, "{}: no detour planned", robot.file);
    }
    std::fs::remove_dir_all(temp_dir("any-urdf-plan")).ok();
}

#[test]
fn the_controller_runs_each_test_robots_task_without_a_stop() {
    let options = SimOptions {
        react: true,
        ..Default::default()
    };
    for robot in TEST_ROBOTS {
        let (_, loaded) = scenario(robot, "any-urdf-run", true);
        let mut sim = Simulation::from_scenario(loaded, &options).unwrap();
        let summary = sim.run_to_end().unwrap();
        let control = summary.control.as_ref().expect("the controller ran");
        println!(
            "{}: contacts {}, stops {}, completed {}, final state {:?}",
            robot.file,
            summary.contacts,
            control.stops,
            control.task_completed,
            control.final_state
        );
        assert_eq!(summary.contacts, 0, "{}", robot.file);
        assert_eq!(
            control.stops + control.fault_stops,
            0,
            "{}: stopped with nothing in the cell",
            robot.file
        );
        assert!(
            control.task_completed,
            "{}: the task did not complete",
            robot.file
        );
        assert!(
            control.min_measured_distance.is_none(),
            "{}: the controller measured an obstacle",
            robot.file
        );
    }
    std::fs::remove_dir_all(temp_dir("any-urdf-run")).ok();
}
