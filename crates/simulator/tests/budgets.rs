//! Issue 15, item 6: the latency budget and the sensing uncertainty `Z_d` in a run's outputs.
//! `Z_d` comes from the cameras' noise model: every shipped cell's configured `Z_d` covers
//! what its cameras give at their working range, and a camera that cannot (a reduced
//! resolution) raises the controller's `Z_d` to the model's value.

use std::path::PathBuf;

use reflex_sim::{SimOptions, Simulation};

fn scenarios() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut all: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    all.sort();
    all
}

#[test]
fn every_shipped_cell_configures_a_z_d_its_cameras_noise_model_supports() {
    let options = SimOptions {
        react: true,
        ..Default::default()
    };
    for path in scenarios() {
        let sim = Simulation::open_with(&path, &options).unwrap();
        let configured = sim.scenario().safety.sensing_uncertainty;
        let c = sim.controller().unwrap();
        let budgets = c.sensing_budgets();
        assert_eq!(budgets.len(), c.cameras().len());
        for (b, cam) in budgets.iter().zip(c.cameras()) {
            eprintln!(
                "{}: camera {} range {:.2} m: noise {:.4} + quantization {:.4} + footprint {:.4} = Z_d {:.4} m (configured {configured})",
                path.display(),
                cam.name,
                b.range,
                b.noise,
                b.quantization,
                b.footprint,
                b.z_d
            );
            assert!(b.range > 1.0 && b.range < 5.0, "{b:?}");
            assert!(
                b.z_d <= configured,
                "{}: camera {} needs Z_d >= {} m",
                path.display(),
                cam.name,
                b.z_d
            );
        }
        assert_eq!(
            c.reactor().config().ssm.sensing_uncertainty,
            configured,
            "the configured Z_d is used as it is"
        );
    }
}

#[test]
fn a_coarse_camera_raises_z_d_to_its_noise_model_and_the_outputs_say_so() {
    let options = SimOptions {
        react: true,
        camera_size: Some((64, 53)),
        duration: Some(1.0),
        ..Default::default()
    };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/bin_picking.ron");
    let mut sim = Simulation::open_with(&path, &options).unwrap();
    let configured = sim.scenario().safety.sensing_uncertainty;
    let c = sim.controller().unwrap();
    let b = c.sensing_budgets()[0];
    // At 64 px across, a pixel covers eight times the full resolution's footprint.
    assert!(b.z_d > configured, "{b:?}");
    let used = c.reactor().config().ssm.sensing_uncertainty;
    assert_eq!(used, b.z_d);
    let summary = sim.run_to_end().unwrap();
    let control = summary.control.unwrap();
    assert_eq!(control.sensing_budget.len(), 1);
    assert_eq!(control.sensing_budget[0].z_d, used);
    assert_eq!(control.sensing_budget[0].z_d_model, b.z_d);
    // The latency budget: named terms that add up, and T_r as S_p used it.
    let l = control.latency_budget;
    assert!((l.frame_period - 1.0 / 30.0).abs() < 1e-12);
    assert!(
        (l.reaction_time - (l.frame_period + l.frame_age + l.processing + l.command)).abs() < 1e-15
    );
    assert_eq!(l.to_braking, l.reaction_time + l.brake_delay);
    assert_eq!(l.processing, control.modelled_latency);
    assert!(
        control
            .detection_latency_definition
            .contains("clearance + S_p")
    );
    // In the simulator frames arrive as they are captured: none is late.
    assert_eq!(control.late_frames, 0);
    assert_eq!(control.worst_frame_age, Some(0.0));
}

/// The quiet cell (no intruder) with its camera 5 mm and 0.3 degrees per axis off the pose
/// the controller is given: the robot's own points land up to about 2 cm beside where the
/// controller places the robot, as far as the robot filter's padding.
fn miscalibrated_quiet_cell(declared: bool) -> Simulation {
    use reflex_sim::scenario::CameraErrorSpec;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/quiet_cell.ron");
    let mut loaded = reflex_sim::Scenario::load(&path).unwrap();
    let s = &mut loaded.scenario;
    s.camera_errors.push(CameraErrorSpec {
        camera: "kinect".into(),
        xyz: [0.005, -0.005, 0.005],
        rpy_deg: [0.3, -0.3, 0.3],
        latency: 0.0,
        frame_drop: 0.0,
    });
    if declared {
        s.safety.calibration.position = 0.005 * 3f64.sqrt();
        s.safety.calibration.rotation_deg = 0.3 * 3f64.sqrt();
    }
    let robot = s.robot.load(&loaded.source).unwrap();
    let options = SimOptions {
        react: true,
        camera_size: Some((256, 212)),
        ..Default::default()
    };
    Simulation::with_robot(loaded, robot, &options).unwrap()
}

#[test]
fn a_declared_calibration_error_widens_the_padding_and_z_d_by_its_reach() {
    let plain = miscalibrated_quiet_cell(false);
    let declared = miscalibrated_quiet_cell(true);
    let (p, d) = (plain.controller().unwrap(), declared.controller().unwrap());
    let (bp, bd) = (p.sensing_budgets()[0], d.sensing_budgets()[0]);
    assert_eq!(bp.calibration, 0.0);
    let expected = 0.005 * 3f64.sqrt() + bd.range * (0.3 * 3f64.sqrt()).to_radians();
    assert!((bd.calibration - expected).abs() < 1e-12, "{bd:?}");
    assert!((bd.z_d - (bp.z_d + expected)).abs() < 1e-12);
    let padding =
        |c: &reflex_app::host::Controller| c.reactor().config().pipeline.robot_filter.padding;
    assert_eq!(padding(p), 0.02);
    assert!((padding(d) - (0.02 + expected)).abs() < 1e-12);
}

#[test]
fn with_its_calibration_error_declared_a_miscalibrated_empty_cell_does_not_stop() {
    let stops = |declared: bool| {
        let mut sim = miscalibrated_quiet_cell(declared);
        let control = sim.run_to_end().unwrap().control.unwrap();
        (control.stops, control.false_stops, control.task_completed)
    };
    let (stops_plain, false_plain, _) = stops(false);
    // Undeclared, the robot's own points beyond the padding are taken for an obstacle.
    assert!(false_plain > 0, "{stops_plain} stops, {false_plain} false");
    let (stops_declared, _, completed) = stops(true);
    assert_eq!(
        stops_declared, 0,
        "an empty cell: every stop would be false"
    );
    assert!(completed);
}

#[test]
fn a_camera_twice_as_noisy_as_the_kinect_model_does_not_stop_an_empty_cell() {
    use reflex_app::config::NoiseSpec;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/quiet_cell.ron");
    let mut loaded = reflex_sim::Scenario::load(&path).unwrap();
    for c in &mut loaded.scenario.cameras {
        if let NoiseSpec::KinectV2 {
            sigma_a, sigma_b, ..
        } = &mut c.noise
        {
            *sigma_a *= 2.0;
            *sigma_b *= 2.0;
        }
    }
    let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
    let options = SimOptions {
        react: true,
        camera_size: Some((256, 212)),
        ..Default::default()
    };
    let mut sim = Simulation::with_robot(loaded, robot, &options).unwrap();
    // The padding covers the extra noise at the working range.
    let c = sim.controller().unwrap();
    let range = c.sensing_budgets()[0].range;
    let extra = 3.0 * (0.0015 + 0.0010 * range * range);
    let padding = c.reactor().config().pipeline.robot_filter.padding;
    assert!((padding - (0.02 + extra)).abs() < 1e-9, "padding {padding}");
    let control = sim.run_to_end().unwrap().control.unwrap();
    assert_eq!(control.stops, 0, "an empty cell: every stop would be false");
    assert!(control.task_completed);
}
