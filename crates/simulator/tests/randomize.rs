//! The scenario randomizer: the same seed gives the same perturbed scenario bit for bit, every
//! draw stays inside its range, a perturbed scenario passes the scenario checks and no
//! obstacle starts inside the robot, on every shipped cell; bad ranges are refused by name.

use std::path::PathBuf;
use std::sync::OnceLock;

use nalgebra::{Translation3, Vector3};
use proptest::prelude::*;
use reflex_app::config::{NoiseSpec, ShapeSpec, build_shape};
use reflex_core::Pose;
use reflex_sim::randomize::{RandomizeConfig, Randomizer, to_ron};
use reflex_sim::scenario::FlowSpec;
use reflex_sim::{LoadedScenario, Scenario};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every shipped cell and one written for the tests (a gantry, not an arm), loaded once.
fn cells() -> &'static Vec<(LoadedScenario, Randomizer)> {
    static CELLS: OnceLock<Vec<(LoadedScenario, Randomizer)>> = OnceLock::new();
    CELLS.get_or_init(|| {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(repo().join("scenarios"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "ron"))
            .collect();
        paths.sort();
        paths.push(
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/scenarios/physics_drop.ron"),
        );
        paths
            .iter()
            .map(|p| {
                let loaded = Scenario::load(p).unwrap();
                let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
                let r =
                    Randomizer::new(loaded.clone(), &robot, RandomizeConfig::default()).unwrap();
                (loaded, r)
            })
            .collect()
    })
}

fn obstacle_shape(
    loaded: &LoadedScenario,
    o: &reflex_sim::scenario::ObstacleSpec,
) -> (parry3d::shape::SharedShape, Pose) {
    let rotation = reflex_core::math::rotation_from_rpy(
        o.rpy_deg[0].to_radians(),
        o.rpy_deg[1].to_radians(),
        o.rpy_deg[2].to_radians(),
    );
    let s = build_shape(
        &o.shape,
        Pose::from_parts(Translation3::identity(), rotation),
        true,
        &loaded.source,
        "t",
    )
    .unwrap();
    let first = o.flow.first_point().unwrap();
    (s.shape, Translation3::from(Vector3::from(first)) * s.pose)
}

fn largest_extent(shape: &ShapeSpec) -> f64 {
    match shape {
        ShapeSpec::Box { size } => size.iter().copied().fold(0.0, f64::max),
        ShapeSpec::Sphere { radius } => 2.0 * radius,
        ShapeSpec::Cylinder { radius, length } => (2.0 * radius).max(*length),
        ShapeSpec::Mesh { .. } => f64::NAN,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn a_perturbed_cell_declares_a_bound_on_every_camera_s_calibration_error(seed in any::<u64>(), cell in 0usize..9) {
        let (loaded, r) = &cells()[cell % cells().len()];
        let p = r.perturb(seed).unwrap().scenario;
        let bound = p.safety.calibration;
        prop_assert!(bound.position >= loaded.scenario.safety.calibration.position);
        for e in &p.camera_errors {
            let [a, b, c] = e.rpy_deg.map(f64::to_radians);
            let angle = reflex_core::math::rotation_from_rpy(a, b, c).angle().to_degrees();
            prop_assert!(Vector3::from(e.xyz).norm() <= bound.position, "{e:?} {bound:?}");
            prop_assert!(angle <= bound.rotation_deg, "{e:?} {bound:?}");
        }
        // Told not to, it keeps the scenario's own statement.
        let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
        let quiet = RandomizeConfig { declare_calibration: false, ..RandomizeConfig::default() };
        let r = Randomizer::new(loaded.clone(), &robot, quiet).unwrap();
        prop_assert_eq!(r.perturb(seed).unwrap().scenario.safety.calibration, loaded.scenario.safety.calibration);
    }

    #[test]
    fn the_same_seed_gives_the_same_scenario_bit_for_bit(seed in any::<u64>(), cell in 0usize..9) {
        let (loaded, r) = &cells()[cell % cells().len()];
        let a = r.perturb(seed).unwrap();
        let b = r.perturb(seed).unwrap();
        prop_assert_eq!(&a.scenario, &b.scenario);
        prop_assert_eq!(to_ron(&a.scenario).unwrap(), to_ron(&b.scenario).unwrap());
        // A randomizer built anew agrees.
        let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
        let again = Randomizer::new(loaded.clone(), &robot, RandomizeConfig::default()).unwrap();
        prop_assert_eq!(&again.perturb(seed).unwrap().scenario, &a.scenario);
        // The text reads back to the same scenario.
        let text = to_ron(&a.scenario).unwrap();
        prop_assert_eq!(&Scenario::parse(&text, "perturbed.ron").unwrap(), &a.scenario);
        // Another seed gives another cell.
        prop_assert_ne!(&r.perturb(seed ^ 1).unwrap().scenario, &a.scenario);
    }

    #[test]
    fn every_draw_stays_in_its_range_and_the_cell_stays_valid(seed in any::<u64>(), cell in 0usize..9) {
        let c = RandomizeConfig::default();
        let (loaded, r) = &cells()[cell % cells().len()];
        let p = r.perturb(seed).unwrap();
        let s = &p.scenario;
        s.validate("perturbed").unwrap();
        prop_assert_eq!(s.simulation.seed, seed);
        prop_assert_eq!(&s.robot, &loaded.scenario.robot);
        prop_assert_eq!(&s.task, &loaded.scenario.task);
        prop_assert_eq!(&s.scene, &loaded.scenario.scene);
        let base = &loaded.scenario;
        let extra: Vec<_> = s.obstacles.iter().filter(|o| o.name.starts_with("random_")).collect();
        prop_assert!(extra.len() <= c.extra_obstacles.1 as usize);
        prop_assert_eq!(s.obstacles.len() - extra.len(), base.obstacles.len());
        for o in &s.obstacles {
            // No obstacle starts inside the robot, wherever the task has it.
            let (shape, pose) = obstacle_shape(&p, o);
            prop_assert!(
                r.cell().distance_to_robot(&shape, &pose) > 0.0,
                "{} starts inside the robot", o.name
            );
            if let FlowSpec::Speed { speed, .. } = &o.flow {
                prop_assert!(c.speed.contains(*speed), "{}: speed {speed}", o.name);
            }
        }
        for o in &extra {
            prop_assert!(o.start_time >= c.start_time.min() - 1e-12);
            prop_assert!(o.start_time <= c.start_time.max() + 1e-12);
            let extent = largest_extent(&o.shape);
            match &o.flow {
                FlowSpec::Speed { .. } => {
                    prop_assert!(extent >= c.size.min() - 1e-9 && extent <= c.size.max() + 1e-9, "{}: {extent}", o.name);
                    // Random crossings start outside the task envelope.
                    let first = Vector3::from(o.flow.first_point().unwrap());
                    prop_assert!(!r.cell().envelope.inflated(c.entry_margin).contains(&first));
                }
                FlowSpec::Physics { .. } => {
                    prop_assert!(extent > 0.0 && extent <= c.size.max().max(c.box_height.max()) + 1e-9);
                }
                FlowSpec::Timed { .. } => prop_assert!(false, "no random timed flows"),
            }
        }
        for (o, b) in s.obstacles.iter().zip(&base.obstacles) {
            prop_assert_eq!(&o.name, &b.name);
            if b.start_time == 0.0 {
                prop_assert_eq!(o.start_time, 0.0);
            } else {
                prop_assert!((o.start_time - b.start_time).abs() <= c.start_jitter + 1e-9 || o.start_time == 0.0);
            }
        }
        prop_assert_eq!(s.camera_errors.len(), s.cameras.len());
        for e in &s.camera_errors {
            prop_assert!(e.xyz.iter().all(|v| v.abs() <= c.camera_xyz));
            prop_assert!(e.rpy_deg.iter().all(|v| v.abs() <= c.camera_rpy_deg));
            prop_assert!(c.latency.contains(e.latency));
            prop_assert!(c.frame_drop.contains(e.frame_drop));
        }
        for (cam, b) in s.cameras.iter().zip(&base.cameras) {
            if let (NoiseSpec::KinectV2 { sigma_a, .. }, NoiseSpec::KinectV2 { sigma_a: a0, .. }) = (&cam.noise, &b.noise) {
                let k = sigma_a / a0;
                prop_assert!(k >= c.noise_scale.min() - 1e-9 && k <= c.noise_scale.max() + 1e-9);
            }
        }
    }
}

#[test]
fn physics_obstacles_and_several_obstacles_are_drawn() {
    let (_, r) = &cells()[0];
    let mut kinds = std::collections::BTreeSet::new();
    let mut most = 0;
    for seed in 0..60 {
        let s = r.perturb(seed).unwrap().scenario;
        let extra: Vec<_> = s
            .obstacles
            .iter()
            .filter(|o| o.name.starts_with("random_"))
            .collect();
        most = most.max(extra.len());
        for o in extra {
            kinds.insert(
                o.name
                    .split_once('_')
                    .unwrap()
                    .1
                    .split_once('_')
                    .unwrap()
                    .1
                    .to_string(),
            );
        }
    }
    assert_eq!(most, 2);
    for k in ["crossing", "conveyor_drop", "knocked_over", "thrown"] {
        assert!(kinds.contains(k), "{k} never drawn: {kinds:?}");
    }
}

#[test]
fn ranges_narrowed_to_a_point_give_that_point() {
    let (loaded, _) = &cells()[0];
    let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
    let text = "(speed: (1.25, 1.25), latency: (0.02, 0.02), frame_drop: (0.0, 0.0), \
                extra_obstacles: (1, 1), kinds: (crossing: 1.0, conveyor_drop: 0.0, knocked_over: 0.0, thrown: 0.0))";
    let config = RandomizeConfig::parse(text, "point.ron").unwrap();
    let r = Randomizer::new(loaded.clone(), &robot, config).unwrap();
    for seed in 0..8 {
        let s = r.perturb(seed).unwrap().scenario;
        let speeds: Vec<f64> = s
            .obstacles
            .iter()
            .filter_map(|o| match &o.flow {
                FlowSpec::Speed { speed, .. } => Some(*speed),
                _ => None,
            })
            .collect();
        assert!(
            !speeds.is_empty() && speeds.iter().all(|&v| v == 1.25),
            "{speeds:?}"
        );
        assert!(
            s.camera_errors
                .iter()
                .all(|e| e.latency == 0.02 && e.frame_drop == 0.0)
        );
        assert_eq!(
            s.obstacles
                .iter()
                .filter(|o| o.name.starts_with("random_0_crossing"))
                .count(),
            1
        );
    }
}

#[test]
fn a_bad_ranges_file_is_refused_with_file_and_field() {
    let dir = std::env::temp_dir().join(format!("reflex-randomize-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("ranges.ron");
    std::fs::write(&file, "(\n    size: (0.4, 0.1),\n)\n").unwrap();
    let e = RandomizeConfig::load(&file).unwrap_err().to_string();
    assert!(
        e.contains("ranges.ron") && e.contains("size") && e.contains("minimum is above"),
        "{e}"
    );
    std::fs::write(&file, "(\n    speed: (0.2, \"fast\"),\n)\n").unwrap();
    let e = RandomizeConfig::load(&file).unwrap_err().to_string();
    assert!(e.contains("ranges.ron") && e.contains("2:"), "{e}");
    let e = RandomizeConfig::load(&dir.join("missing.ron"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.ron"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_camera_error_is_checked_like_the_rest_of_the_scenario() {
    let text = std::fs::read_to_string(repo().join("scenarios/bin_picking.ron")).unwrap();
    let with = |errors: &str| {
        text.replacen(
            "    simulation: (",
            &format!("    camera_errors: [{errors}],\n    simulation: ("),
            1,
        )
    };
    Scenario::parse(
        &with("(camera: \"kinect\", latency: 0.02, frame_drop: 0.01)"),
        "ok.ron",
    )
    .unwrap();
    for (errors, words) in [
        ("(camera: \"nope\")", "no camera 'nope'"),
        ("(camera: \"kinect\", latency: 2.0)", "latency"),
        ("(camera: \"kinect\", frame_drop: 1.0)", "frame_drop"),
        ("(camera: \"kinect\"), (camera: \"kinect\")", "twice"),
    ] {
        let e = Scenario::parse(&with(errors), "bad.ron")
            .unwrap_err()
            .to_string();
        assert!(e.contains(words), "{errors}: {e}");
    }
}
