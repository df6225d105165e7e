//! Obstacles with physics (rapier3d) against analytic cases: free fall lands at
//! `t = sqrt(2 h / g)` within a step, the ground truth records the contact with the robot at
//! that time, a box knocked over ends lying down, and a scripted physics obstacle is refused
//! where it cannot work.

use std::path::PathBuf;

use reflex_sim::scenario::GRAVITY;
use reflex_sim::{Event, Scenario, SimOptions, Simulation};

fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scenarios")
        .join(name)
}

fn blind() -> SimOptions {
    SimOptions::default()
}

#[test]
fn a_dropped_part_lands_and_touches_the_robot_when_free_fall_says() {
    let mut sim = Simulation::open_with(&scenario_path("physics_drop.ron"), &blind()).unwrap();
    let dt = sim.world().time_step();
    let g = -GRAVITY[2];
    let appear = 0.1;
    let rail_contact = appear + (2.0 * 0.5 / g).sqrt();
    let floor_landing = appear + (2.0 * 0.3 / g).sqrt();
    let mut contact_at = None;
    let mut landed_at = None;
    while !sim.is_finished() {
        let step = sim.step().unwrap();
        for e in sim.drain_events() {
            if let Event::ContactBegan { t, obstacle, link } = e
                && obstacle == "on_rail"
                && contact_at.is_none()
            {
                assert_eq!(link, "robot/rail");
                contact_at = Some(t);
            }
        }
        let poses = sim.world().obstacle_poses();
        let (_, floor) = poses.iter().find(|p| p.0 == "on_floor").unwrap();
        if let Some(p) = floor
            && landed_at.is_none()
            && p.translation.z - 0.04 <= 1e-3
        {
            landed_at = Some(step.t);
        }
    }
    let contact_at = contact_at.expect("the part falls onto the rail");
    let landed_at = landed_at.expect("the part lands on the floor");
    assert!(
        (contact_at - rail_contact).abs() <= dt + 1e-9,
        "contact at {contact_at} s, free fall says {rail_contact} s"
    );
    assert!(
        (landed_at - floor_landing).abs() <= dt + 1e-9,
        "landed at {landed_at} s, free fall says {floor_landing} s"
    );
    let summary = sim.summary();
    let rail = summary
        .obstacles
        .iter()
        .find(|o| o.name == "on_rail")
        .unwrap();
    assert_eq!(rail.contacts, 1, "{rail:?}");
    assert_eq!(rail.first_contact_link.as_deref(), Some("robot/rail"));
    let floor = summary
        .obstacles
        .iter()
        .find(|o| o.name == "on_floor")
        .unwrap();
    assert_eq!(floor.contacts, 0, "the floor is not the robot: {floor:?}");
}

#[test]
fn a_box_knocked_over_ends_lying_on_the_floor() {
    let mut sim = Simulation::open_with(&scenario_path("physics_drop.ron"), &blind()).unwrap();
    sim.run_to_end().unwrap();
    let poses = sim.world().obstacle_poses();
    let (_, pose) = poses.iter().find(|p| p.0 == "tall_box").unwrap();
    let pose = pose.expect("present");
    // Standing, its centre is 0.2 m up; lying on a side, 0.05 m.
    assert!(
        (pose.translation.z - 0.05).abs() < 0.01,
        "centre at {} m",
        pose.translation.z
    );
    let up = pose.rotation * nalgebra::Vector3::z();
    assert!(up.z.abs() < 0.1, "its long axis still points up: {up}");
}

#[test]
fn the_same_physics_scenario_runs_the_same_twice() {
    let run = || {
        let mut sim = Simulation::open_with(&scenario_path("physics_drop.ron"), &blind()).unwrap();
        let summary = sim.run_to_end().unwrap();
        let poses: Vec<_> = sim
            .world()
            .obstacle_poses()
            .into_iter()
            .map(|(n, p)| (n.to_string(), p.map(|p| p.to_homogeneous())))
            .collect();
        (summary, poses)
    };
    assert_eq!(run(), run());
}

#[test]
fn a_physics_obstacle_is_refused_where_it_cannot_work() {
    let text = std::fs::read_to_string(scenario_path("physics_drop.ron")).unwrap();
    let looped = text.replacen(
        "flow: Physics(xyz: (-0.6, 0.0, 0.62)),",
        "flow: Physics(xyz: (-0.6, 0.0, 0.62)), looped: true,",
        1,
    );
    let e = Scenario::parse(&looped, "looped.ron")
        .unwrap_err()
        .to_string();
    assert!(e.contains("looped") && e.contains("cannot loop"), "{e}");
    let bouncy = text.replacen(
        "flow: Physics(xyz: (-0.6, 0.0, 0.62)),",
        "flow: Physics(xyz: (-0.6, 0.0, 0.62), restitution: 1.5),",
        1,
    );
    let e = Scenario::parse(&bouncy, "bouncy.ron")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("restitution") && e.contains("between 0 and 1"),
        "{e}"
    );
}
