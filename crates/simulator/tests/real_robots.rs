//! The shipped cells on their own robots, real meshes included: every task keeps clear of its
//! static scene and of itself, the robot filter keeps none of the robot's own rendered pixels
//! (against the simulator's labels, over the whole task), and the real-robot cells run with
//! the controller: no contact, no false stop.

use std::path::PathBuf;

use reflex_app::config::{Source, StaticSpec, build_shape, pose_from_spec};
use reflex_core::collision::{DisabledPairs, RobotCollider, SceneShape};
use reflex_core::filtering::{RobotFilter, RobotFilterParams};
use reflex_sim::{SimOptions, Simulation};

fn scenarios_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

fn scenario(name: &str) -> PathBuf {
    scenarios_dir().join(name)
}

/// Every scenario that ships.
fn shipped() -> Vec<PathBuf> {
    let mut all: Vec<PathBuf> = std::fs::read_dir(scenarios_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    all.sort();
    assert!(all.len() >= 8, "{all:?}");
    all
}

/// Which links move with some joint: their pose differs between two joint vectors that
/// differ in every joint.
fn moving_links(model: &reflex_core::robot::RobotModel) -> Vec<bool> {
    let a = model.home_positions();
    let b: Vec<f64> = model
        .independent_joints()
        .zip(&a)
        .map(|(j, q)| {
            let up = q + 0.1;
            if up <= j.limits.upper { up } else { q - 0.1 }
        })
        .collect();
    let (mut pa, mut pb) = (model.pose_buffer(), model.pose_buffer());
    model.forward_kinematics(&a, &mut pa).unwrap();
    model.forward_kinematics(&b, &mut pb).unwrap();
    pa.iter()
        .zip(&pb)
        .map(|(x, y)| {
            (x.translation.vector - y.translation.vector).norm() > 1e-9
                || x.rotation.angle_to(&y.rotation) > 1e-9
        })
        .collect()
}

/// The smallest distance between a moving link's shapes and the scene, with (link, shape).
fn scene_distance(
    model: &reflex_core::robot::RobotModel,
    poses: &[reflex_core::Pose],
    scene: &[SceneShape],
    moving: &[bool],
) -> (f64, (usize, usize)) {
    use reflex_core::math::parry_seam::to_parry_pose;
    let mut best = (f64::INFINITY, (0, 0));
    for (l, (link, pose)) in model.links().iter().zip(poses).enumerate() {
        if !moving[l] {
            continue;
        }
        for shape in &link.shapes {
            let p = shape.parry_pose(pose);
            for (k, s) in scene.iter().enumerate() {
                let d = parry3d::query::distance(
                    &p,
                    shape.shape.as_ref(),
                    &to_parry_pose(&s.pose),
                    s.shape.as_ref(),
                )
                .expect("parry answers every shape pair of the shipped cells")
                .distance as f64;
                if d < best.0 {
                    best = (d, (l, k));
                }
            }
        }
    }
    best
}

#[test]
fn every_shipped_task_keeps_clear_of_its_static_scene_and_of_itself() {
    for path in shipped() {
        let options = SimOptions {
            react: false,
            capture: false,
            ..Default::default()
        };
        let mut sim = Simulation::open_with(&path, &options).unwrap();
        let scene = StaticSpec::scene_shapes(&sim.scenario().scene, &Source::file(&path)).unwrap();
        let model = sim.world().robot().clone();
        let disabled = match &sim.scenario().robot.srdf {
            Some(srdf) => {
                let file = Source::file(&path).resolve(srdf, "robot.srdf").unwrap();
                DisabledPairs::from_srdf_file(&file, &model).unwrap()
            }
            None => DisabledPairs::none(),
        };
        let collider = RobotCollider::new(&model, &disabled);
        // Links that never move (the base, mounted on the table) touch their mount by design.
        let moving = moving_links(&model);

        let mut worst = (f64::INFINITY, 0.0, String::new());
        let mut step = 0;
        while !sim.is_finished() {
            sim.step().unwrap();
            step += 1;
            // Every 20 ms of motion.
            if step % 2 != 0 {
                continue;
            }
            let poses = sim.world().link_poses();
            let (d, pair) = scene_distance(&model, poses, &scene, &moving);
            if d < worst.0 {
                let (l, s) = pair;
                worst = (
                    d,
                    sim.time(),
                    format!("{} / {}", model.links()[l].name, scene[s].name),
                );
            }
            assert_eq!(
                collider.self_collision(&model, poses),
                None,
                "{}: self-collision at {:.2} s",
                path.display(),
                sim.time()
            );
        }
        println!(
            "{}: closest to the static scene {:.4} m at {:.2} s ({})",
            path.file_name().unwrap().to_string_lossy(),
            worst.0,
            worst.1,
            worst.2
        );
        assert!(
            worst.0 > 0.005,
            "{}: the task comes within {:.4} m of the static scene at {:.2} s ({})",
            path.display(),
            worst.0,
            worst.1,
            worst.2
        );
    }
}

/// `name` with its cameras noise-free and without its obstacles (only the robot moves).
fn quiet(name: &str, noise: bool) -> reflex_sim::LoadedScenario {
    let mut loaded = reflex_sim::Scenario::load(&scenario(name)).unwrap();
    loaded.scenario.obstacles.clear();
    if !noise {
        for c in &mut loaded.scenario.cameras {
            c.noise = reflex_app::config::NoiseSpec::None;
        }
    }
    loaded
}

/// Steps `loaded` without a controller and scores the robot filter (the scenario's padding,
/// the tool attached) on the robot's own pixels: (robot pixels seen, robot pixels kept).
fn own_pixels_kept(loaded: reflex_sim::LoadedScenario) -> (usize, usize) {
    let options = SimOptions {
        react: false,
        ..Default::default()
    };
    let padding = loaded.scenario.safety.robot_padding;
    let mut sim = Simulation::from_scenario(loaded, &options).unwrap();
    let model = sim.world().robot().clone();
    let mut filter = RobotFilter::new(RobotFilterParams {
        padding,
        ..Default::default()
    })
    .unwrap();
    if let Some(tool) = &sim.scenario().robot.tool {
        let link = model.link_index(&tool.link).unwrap();
        let source = Source::file(&scenario("bin_picking.ron"));
        let tool_pose = pose_from_spec(&tool.pose).unwrap();
        let shape = build_shape(&tool.shape, tool_pose, true, &source, "tool").unwrap();
        filter.attach(&model, link, shape).unwrap();
    }
    let score = sim.score_robot_filter(&mut filter).unwrap();
    (score.seen, score.kept)
}

/// The reactive controller at the scenario's own camera sizes and rates.
fn reacting() -> SimOptions {
    SimOptions {
        react: true,
        ..Default::default()
    }
}

#[test]
fn the_robot_filter_keeps_none_of_the_robots_own_pixels_over_the_whole_task() {
    // The project's arm with its gripper, the UR5 and the Panda (their meshes as the camera
    // sees them: triangle meshes; the filter tests their hulls), exact depth.
    for name in ["bin_picking.ron", "ur5_bin_picking.ron", "panda_cell.ron"] {
        let (seen, kept) = own_pixels_kept(quiet(name, false));
        println!("{name}: {seen} robot pixels over the task, {kept} kept");
        assert!(
            seen > 100_000,
            "{name}: the camera saw the robot in only {seen} pixels"
        );
        assert_eq!(
            kept, 0,
            "{name}: the robot filter kept {kept} of the robot's own pixels"
        );
    }
}

#[test]
fn with_depth_noise_the_robots_own_points_never_stop_it() {
    // Kinect v2 noise pushes a few of the robot's own points beyond the padding (a 3-sigma
    // tail at 2 m is 2 cm); they are isolated, and the noise clusters drop them: no stop.
    for name in ["ur5_bin_picking.ron", "panda_cell.ron"] {
        let (seen, kept) = own_pixels_kept(quiet(name, true));
        println!("{name} with noise: {seen} robot pixels, {kept} kept by the robot filter");
        let mut sim = Simulation::from_scenario(quiet(name, true), &reacting()).unwrap();
        let summary = sim.run_to_end().unwrap();
        let control = summary.control.as_ref().expect("the controller ran");
        assert!(control.task_completed, "{name}: the task did not complete");
        assert_eq!(
            control.stops, 0,
            "{name}: {} stops with nothing in the cell",
            control.stops
        );
        assert!(
            control.min_measured_distance.is_none(),
            "{name}: the controller measured an obstacle"
        );
    }
}

#[test]
fn the_real_robot_cells_run_without_contact() {
    for name in ["ur5_bin_picking.ron", "panda_cell.ron"] {
        let mut sim = Simulation::open_with(&scenario(name), &reacting()).unwrap();
        let summary = sim.run_to_end().unwrap();
        let control = summary.control.as_ref().expect("the controller ran");
        println!(
            "{name}: contacts {}, stops {} ({} false), replans {}, completed {}, cycle {:?} s",
            summary.contacts,
            control.stops,
            control.false_stops,
            control.replans,
            control.task_completed,
            control.cycle_time
        );
        assert_eq!(summary.contacts, 0, "{name}");
        assert!(control.task_completed, "{name}: the task did not complete");
        assert!(
            control.stops >= 1,
            "{name}: the obstacle never made the robot stop"
        );
        // Without the controller the obstacle hits the robot: the cell tests the controller.
        let options = SimOptions {
            react: false,
            capture: false,
            ..Default::default()
        };
        let mut open_loop = Simulation::open_with(&scenario(name), &options).unwrap();
        assert!(open_loop.run_to_end().unwrap().contacts >= 1, "{name}");
    }
}
