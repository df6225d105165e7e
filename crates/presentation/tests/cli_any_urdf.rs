//! Robots nobody tuned Reflex for (tests/fixtures/robots) through the CLI, as a user with
//! their own URDF runs it: `reflex inspect` prints them, `reflex plan` and `reflex run` work
//! on a scenario of each.

use std::process::Output;

use reflex_core::robot::{LoadOptions, RobotModel};
use reflex_tests::robot_fixtures::{TEST_ROBOTS, temp_dir};
use serde_json::Value;

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

fn success(out: &Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{what}: {err}");
    assert!(!err.contains("outside"), "{what}: {err}");
    String::from_utf8(out.stdout.clone()).expect("UTF-8 output")
}

#[test]
fn inspect_prints_every_test_robot() {
    for robot in TEST_ROBOTS {
        let urdf = robot.urdf().to_string_lossy().to_string();
        let model = RobotModel::from_urdf_file(&robot.urdf(), &LoadOptions::default()).unwrap();
        let text = success(&reflex(&["inspect", &urdf]), robot.file);
        let head = format!(
            "robot {}: {} links, {} joints, {} degrees of freedom",
            robot.name,
            model.links().len(),
            model.joints().len(),
            robot.dof
        );
        assert!(text.starts_with(&head), "{}:\n{text}", robot.file);
        for joint in model.joints() {
            assert!(
                text.lines()
                    .any(|l| l.split_whitespace().next() == Some(joint.name.as_str())),
                "{}: no row for joint {}",
                robot.file,
                joint.name
            );
        }
        for link in model.links() {
            assert!(text.contains(&link.name), "{}: {}", robot.file, link.name);
        }
        if robot.file == "gripper_mimic.urdf" {
            assert!(text.contains("(mimics finger_left_joint)"), "{text}");
        }

        let doc: Value =
            serde_json::from_str(&success(&reflex(&["inspect", &urdf, "--json"]), robot.file))
                .expect("one JSON object");
        assert_eq!(doc["robot"], robot.name);
        assert_eq!(doc["links"].as_array().unwrap().len(), model.links().len());
        let pairs = success(&reflex(&["inspect", &urdf, "--disabled-pairs"]), robot.file);
        assert!(pairs.contains("adjacent"), "{}:\n{pairs}", robot.file);
    }
}

#[test]
fn plan_and_run_a_scenario_of_every_test_robot() {
    let dir = temp_dir("cli-any-urdf");
    for robot in TEST_ROBOTS {
        let scenario = robot.write_scenario(&dir).to_string_lossy().to_string();
        let (first, _) = robot.waypoints[0];
        let (second, _) = robot.waypoints[1];
        let plan: Value = serde_json::from_str(&success(
            &reflex(&[
                "plan",
                &scenario,
                "--from",
                first,
                "--to",
                second,
                "--json",
                "--budget-checks",
                "2000000",
            ]),
            robot.file,
        ))
        .expect("one JSON object");
        let waypoints = plan["waypoints"].as_array().unwrap();
        assert!(waypoints.len() >= 2, "{}", robot.file);
        assert_eq!(waypoints.last().unwrap(), &plan["to"]);
        assert_eq!(plan["to"].as_array().unwrap().len(), robot.dof);

        let run: Value =
            serde_json::from_str(&success(&reflex(&["run", &scenario, "--json"]), robot.file))
                .expect("one JSON object");
        let control = &run["control"];
        println!(
            "{}: contacts {}, stops {}, completed {}",
            robot.file, run["contacts"], control["stops"], control["task_completed"]
        );
        assert_eq!(run["contacts"], 0, "{}", robot.file);
        assert_eq!(control["stops"], 0, "{}", robot.file);
        assert_eq!(control["task_completed"], true, "{}", robot.file);
    }
    std::fs::remove_dir_all(dir).ok();
}
