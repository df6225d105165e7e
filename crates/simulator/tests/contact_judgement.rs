//! Issue 15: every contact says whether some controller could have avoided it, judged on the
//! ground truth. The project's arm stands still in the bin-picking cell (its camera sees the
//! whole cell) while two balls arrive:
//! - `slow_ball` rolls at 0.3 m/s from 1.05 m away into the base (`base_link`, a cylinder of
//!   radius 0.12 m that no joint moves): seen long before, touched on a fixed link;
//! - `dropped_ball` appears 5 cm above the wrist sphere (`link_5`, r 0.05 m at
//!   (0.4, 0, 1.5)) and sinks into it at 0.1 m/s: first seen inside clearance + `S_p`.

use std::path::PathBuf;

use reflex_sim::events::Unavoidable;
use reflex_sim::{SimOptions, Simulation};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario(obstacles: &str) -> String {
    let urdf = repo().join("assets/robots/reflex_arm6.urdf");
    format!(
        r#"(
    name: "contact_judgement",
    robot: (urdf: "{}", base: XyzRpy(xyz: (0.0, 0.0, 0.75))),
    scene: [
        (name: "floor", shape: Box(size: (8.0, 8.0, 0.02)), pose: XyzRpy(xyz: (0.0, 0.0, -0.01))),
        (name: "table", shape: Box(size: (1.4, 1.2, 0.75)), pose: XyzRpy(xyz: (0.35, 0.0, 0.375))),
    ],
    cameras: [(
        name: "kinect",
        model: Fov(width: 256, height: 212, fov_deg: 70.0, fov_axis: Diagonal),
        depth: Radial,
        pose: LookAt(eye: (2.0, 1.4, 2.0), target: (0.0, 0.0, 1.0), up: (0.0, 0.0, 1.0)),
        rate_hz: 30.0,
        noise: None,
    )],
    obstacles: [{obstacles}],
    task: (waypoints: [(name: "rest", joints: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0])], acceleration: 1.0, repeat: false),
    safety: (clearance: 0.10, robot_padding: 0.02, filter_radius: 0.03),
    simulation: (time_step: 0.01, duration: 5.0, seed: 1),
)"#,
        urdf.display()
    )
}

/// The cell run to its end with the controller on: the contact records.
fn contacts(name: &str, obstacles: &str) -> Vec<reflex_sim::events::ContactRecord> {
    let dir = std::env::temp_dir().join(format!("reflex-judgement-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, scenario(obstacles)).unwrap();
    let options = SimOptions {
        react: true,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&path, &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    summary.control.expect("the controller ran").contact_records
}

#[test]
fn contacts_are_judged_avoidable_or_not_with_the_reason() {
    let records = &contacts(
        "cell",
        r#"
        (name: "slow_ball", shape: Sphere(radius: 0.04), start_time: 0.5,
         flow: Speed(waypoints: [(-1.2, 0.0, 0.82), (-0.15, 0.0, 0.82)], speed: 0.3), looped: false),
        (name: "dropped_ball", shape: Sphere(radius: 0.04), start_time: 1.0,
         flow: Speed(waypoints: [(0.4, 0.0, 1.64), (0.4, 0.0, 1.55)], speed: 0.1), looped: false),
        "#,
    );
    let of = |name: &str| {
        records
            .iter()
            .find(|r| r.obstacle == name)
            .unwrap_or_else(|| panic!("no contact with {name}: {records:#?}"))
    };

    let base = of("slow_ball");
    assert_eq!(base.link, "robot/base_link");
    assert!(base.link_fixed);
    let seen = base.first_seen.expect("the camera saw it");
    assert!(
        seen >= 0.5 && seen < base.t,
        "seen at {seen}, contact at {}",
        base.t
    );
    let (d, p) = (
        base.separation_when_seen.unwrap(),
        base.protective_when_seen.unwrap(),
    );
    assert!(d >= p, "seen at {d} m, outside clearance + S_p = {p} m");
    assert_eq!(base.unavoidable, Some(Unavoidable::FixedLink));

    let wrist = of("dropped_ball");
    assert_eq!(wrist.link, "robot/link_5");
    assert!(!wrist.link_fixed);
    let seen = wrist.first_seen.expect("the camera saw it");
    assert!(seen >= 1.0 && seen <= wrist.t);
    let (d, p) = (
        wrist.separation_when_seen.unwrap(),
        wrist.protective_when_seen.unwrap(),
    );
    assert!(d < 0.06 && d < p, "seen at {d} m, clearance + S_p {p} m");
    assert_eq!(wrist.unavoidable, Some(Unavoidable::SeenInsideProtective));
}

#[test]
fn a_link_its_one_joint_cannot_turn_away_has_no_escape() {
    // `link_1` turns about the base's vertical axis (joint 1 alone moves it); its first shape
    // is a cylinder on that axis (radius 0.1 m, z 0.90 to 1.06 m here). A ball rolling into
    // it from the side overlaps it at every turn of joint 1: no motion clears it. A ball
    // into the wrist, which five joints move, stays avoidable.
    let records = contacts(
        "turning",
        r#"
        (name: "side_ball", shape: Sphere(radius: 0.04), start_time: 0.5,
         flow: Speed(waypoints: [(-1.2, 0.0, 0.98), (-0.12, 0.0, 0.98)], speed: 0.3), looped: false),
        "#,
    );
    let ball = records
        .iter()
        .find(|r| r.obstacle == "side_ball")
        .unwrap_or_else(|| panic!("no contact with the ball: {records:#?}"));
    assert_eq!(ball.link, "robot/link_1");
    assert!(!ball.link_fixed && ball.no_escape, "{ball:#?}");
    let (d, p) = (
        ball.separation_when_seen.unwrap(),
        ball.protective_when_seen.unwrap(),
    );
    assert!(d >= p, "seen in time: {d} m against {p} m");
    assert_eq!(ball.unavoidable, Some(Unavoidable::NoEscape));
}
