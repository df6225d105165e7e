//! Issue 15, item 9: the simulator's ground truth against analytic geometry. A probe robot
//! (a 0.2 m cube as its base, a 0.05 m ball on a mast) stands still; obstacles at known
//! positions and on straight flows give distances and contact times by hand.

use std::path::PathBuf;

use reflex_sim::{Event, SimOptions, Simulation};

const URDF: &str = r#"<robot name="probe">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
  <link name="mast"><collision><origin xyz="0 0 0.4"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="mast"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
</robot>"#;

/// The probe's base cube is centred at (0, 0, 1); its ball at (0, 0, 1.4).
const SCENARIO: &str = r#"(
    name: "ground_truth_probe",
    robot: (urdf: "probe.urdf", base: XyzRpy(xyz: (0.0, 0.0, 1.0))),
    cameras: [],
    obstacles: [
        // A ball 0.5 m in front of the cube's centre: 0.5 - 0.1 - 0.1 = 0.3 m from the cube,
        // sqrt(0.5^2 + 0.4^2) - 0.15 = 0.49031 m from the mast's ball.
        (name: "ball", shape: Sphere(radius: 0.1), start_time: 0.0,
         flow: Timed(points: [(t: 0.0, xyz: (0.5, 0.0, 1.0))]), looped: false),
        // A cube face to face with the base (along +Y), closing at 0.5 m/s from a 0.8 m gap: touches
        // at t = 1.6 s and stays (its flow ends touching, then pushes 1 cm in).
        (name: "pusher", shape: Box(size: (0.2, 0.2, 0.2)), start_time: 0.0,
         flow: Speed(waypoints: [(0.0, -1.0, 1.0), (0.0, -0.19, 1.0)], speed: 0.5), looped: false),
        // A ball (r = 0.05) crossing along Y at x = 0.12, above nothing but the cube's +X face
        // region: it overlaps the cube while |y| <= 0.1 + sqrt(0.05^2 - 0.02^2) = 0.14583 m,
        // so contact from (1 - 0.14583) / 0.5 = 1.70834 s to (1 + 0.14583) / 0.5 = 2.29166 s
        // after its start at 3 s.
        (name: "crosser", shape: Sphere(radius: 0.05), start_time: 3.0,
         flow: Speed(waypoints: [(0.12, -1.0, 1.0), (0.12, 1.0, 1.0)], speed: 0.5), looped: false),
    ],
    task: (waypoints: [(name: "still", joints: [0.0])], acceleration: 1.0, repeat: false),
    simulation: (time_step: 0.01, duration: 6.0, seed: 1),
)"#;

fn write_cell() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reflex-ground-truth-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("probe.urdf"), URDF).unwrap();
    let path = dir.join("probe.ron");
    std::fs::write(&path, SCENARIO).unwrap();
    path
}

#[test]
fn distances_and_contacts_match_analytic_geometry() {
    let path = write_cell();
    let options = SimOptions {
        capture: false,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&path, &options).unwrap();
    let mut events = Vec::new();
    let mut steps = 0;
    while !sim.is_finished() {
        sim.step().unwrap();
        steps += 1;
        let t = sim.time();
        let d: std::collections::HashMap<_, _> =
            sim.world().obstacle_distances().into_iter().collect();
        // The ball at rest: 0.3 m from the cube (nearer than the mast's ball).
        let ball = d["ball"].unwrap();
        assert!((ball - 0.3).abs() < 1e-5, "t = {t}: ball {ball}");
        // The pusher: the gap closes at 0.5 m/s until it touches.
        let pusher = d["pusher"].unwrap();
        let gap = (0.8 - 0.5 * t).max(0.0);
        assert!(
            (pusher - gap).abs() < 1e-5,
            "t = {t}: pusher {pusher} vs {gap}"
        );
        // The crosser: absent before its start; then the distance from its centre to the
        // cube (or the mast's ball) minus its radius, clamped at 0.
        match d["crosser"] {
            None => assert!(t < 3.0 - 1e-9, "t = {t}"),
            Some(c) => {
                let y = -1.0 + 0.5 * (t - 3.0).min(4.0);
                let (dx, dy) = (0.12f64 - 0.1, (y.abs() - 0.1).max(0.0));
                let to_cube = (dx * dx + dy * dy).sqrt() - 0.05;
                let to_mast = (0.12f64.powi(2) + y * y + 0.4f64.powi(2)).sqrt() - 0.1;
                let want = to_cube.min(to_mast).max(0.0);
                assert!((c - want).abs() < 1e-5, "t = {t}: crosser {c} vs {want}");
            }
        }
        events.extend(sim.drain_events());
    }
    assert_eq!(steps, 600);
    let began: Vec<(f64, String, String)> = events
        .iter()
        .filter_map(|e| match e {
            Event::ContactBegan { t, obstacle, link } => Some((*t, obstacle.clone(), link.clone())),
            _ => None,
        })
        .collect();
    let ended: Vec<(f64, String)> = events
        .iter()
        .filter_map(|e| match e {
            Event::ContactEnded { t, obstacle, .. } => Some((*t, obstacle.clone())),
            _ => None,
        })
        .collect();
    // The pusher touches at 1.6 s (the first step at or after it; f32 geometry may put the
    // touch one step later) on the base, and never lets go.
    let pusher: Vec<_> = began.iter().filter(|b| b.1 == "pusher").collect();
    assert_eq!(pusher.len(), 1, "{began:?}");
    assert!(
        pusher[0].0 >= 1.6 - 1e-9 && pusher[0].0 <= 1.61 + 1e-9,
        "{pusher:?}"
    );
    assert_eq!(pusher[0].2, "robot/base");
    // The crosser: in contact from 4.70834 s to 5.29166 s, on the base: the first step in
    // contact is 4.71, the first step out 5.30.
    let crosser: Vec<_> = began.iter().filter(|b| b.1 == "crosser").collect();
    assert_eq!(crosser.len(), 1, "{began:?}");
    assert!((crosser[0].0 - 4.71).abs() < 1e-6, "{crosser:?}");
    assert_eq!(crosser[0].2, "robot/base");
    let out: Vec<_> = ended.iter().filter(|e| e.1 == "crosser").collect();
    assert_eq!(out.len(), 1, "{ended:?}");
    assert!((out[0].0 - 5.30).abs() < 1e-6, "{out:?}");
    assert!(ended.iter().all(|e| e.1 != "pusher" && e.1 != "ball"));
    // The summary counts the same.
    let summary = sim.summary();
    assert_eq!(summary.contacts, 2);
    let by_name = |n: &str| summary.obstacles.iter().find(|o| o.name == n).unwrap();
    assert_eq!(by_name("ball").contacts, 0);
    assert!((by_name("ball").min_distance.unwrap() - 0.3).abs() < 1e-5);
    assert_eq!(by_name("crosser").contact_steps, 59, "4.71 to 5.29 s");
    assert_eq!(
        by_name("pusher").first_contact_link.as_deref(),
        Some("robot/base")
    );
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}
