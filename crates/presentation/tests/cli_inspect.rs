//! `reflex inspect` as a user runs it: the real binary, its output and exit codes.

use std::process::{Command, Output};

use reflex_tests::{read_reference, shared_robots, shared_urdf, workspace_root};
use serde_json::Value;

fn reflex(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reflex"))
        .args(args)
        .current_dir(workspace_root())
        .env_remove("ROS_PACKAGE_PATH")
        .env_remove("AMENT_PREFIX_PATH")
        .output()
        .expect("reflex runs")
}

fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

#[test]
fn own_arm_as_json() {
    let out = reflex(&[
        "inspect",
        "assets/robots/reflex_arm6.urdf",
        "--json",
        "--joints",
        "joint_1=1.5707963267948966",
    ]);
    let v = json_of(&out);
    assert_eq!(v["robot"], "reflex_arm6");
    let joints = v["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 7);
    assert_eq!(joints[0]["name"], "joint_1");
    assert_eq!(joints[0]["type"], "revolute");
    assert_eq!(joints[0]["lower"], -2.967);
    assert_eq!(joints[6]["type"], "fixed");
    assert!(
        joints[6]["lower"].is_null(),
        "an absent limit is null, not infinity"
    );
    let links = v["links"].as_array().unwrap();
    let tool = links.iter().find(|l| l["name"] == "tool0").unwrap();
    let t: Vec<f64> = tool["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (t[0] - 0.0).abs() < 1e-12 && (t[1] - 0.5).abs() < 1e-12 && (t[2] - 0.75).abs() < 1e-12,
        "{t:?}"
    );
    assert!(tool["obb"].is_null(), "tool0 has no geometry");
    let link2 = links.iter().find(|l| l["name"] == "link_2").unwrap();
    assert_eq!(link2["shapes"], 1);
    let half: Vec<f64> = link2["obb"]["half_extents"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let mut sorted = half.clone();
    sorted.sort_by(f64::total_cmp);
    assert!(
        (sorted[0] - 0.05).abs() < 1e-6
            && (sorted[1] - 0.06).abs() < 1e-6
            && (sorted[2] - 0.24).abs() < 1e-6,
        "{half:?}"
    );
    assert_eq!(link2["rotation"].as_array().unwrap().len(), 9);
}

#[test]
fn table_output_names_joints_and_shapes() {
    let out = reflex(&["inspect", "assets/robots/reflex_arm6.urdf"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("robot reflex_arm6: 8 links, 7 joints, 6 degrees of freedom"),
        "{text}"
    );
    assert!(text.contains("capsule r 0.045"), "{text}");
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let bad_xml = std::env::temp_dir().join(format!("reflex-bad-{}.urdf", std::process::id()));
    std::fs::write(&bad_xml, "<robot name='x'><link name='a'>").unwrap();
    let bad_xml = bad_xml.to_string_lossy().to_string();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["inspect", "no/such/file.urdf"],
            "cannot read no/such/file.urdf",
        ),
        (vec!["inspect", &bad_xml], "invalid URDF"),
        (
            vec![
                "inspect",
                "assets/robots/reflex_arm6.urdf",
                "--joints",
                "elbow=1",
            ],
            "unknown joint 'elbow'",
        ),
        (
            vec![
                "inspect",
                "assets/robots/reflex_arm6.urdf",
                "--joints",
                "joint_1=abc",
            ],
            "is not a number",
        ),
        (
            vec![
                "inspect",
                "assets/robots/reflex_arm6.urdf",
                "--joints",
                "joint_1",
            ],
            "is not NAME=VALUE",
        ),
        (
            vec![
                "inspect",
                "assets/robots/reflex_arm6.urdf",
                "--joints",
                "joint_1=90",
            ],
            "outside its limits",
        ),
    ];
    for (args, expected) in cases {
        let out = reflex(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{args:?}: expected '{expected}' in {stderr}"
        );
        assert_eq!(
            stderr.trim_end().lines().count(),
            1,
            "{args:?}: one line, got {stderr}"
        );
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
}

fn check_cli_against_reference(file: &str) {
    let (urdf, cases) = read_reference(file);
    let urdf_path = shared_urdf(&urdf);
    let roots = shared_robots();
    for case in cases.iter().take(5) {
        let joints = case
            .joints
            .iter()
            .map(|(n, v)| format!("{n}={v:?}"))
            .collect::<Vec<_>>()
            .join(",");
        let out = reflex(&[
            "inspect",
            urdf_path.to_str().unwrap(),
            "--package-path",
            roots.to_str().unwrap(),
            "--joints",
            &joints,
            "--json",
        ]);
        let v = json_of(&out);
        let links = v["links"].as_array().unwrap();
        assert_eq!(links.len(), case.links.len());
        for (name, t, r) in &case.links {
            let link = links
                .iter()
                .find(|l| l["name"] == name.as_str())
                .unwrap_or_else(|| panic!("{name}"));
            let num = |x: &Value| x.as_f64().unwrap();
            for k in 0..3 {
                assert!(
                    (num(&link["translation"][k]) - t[k]).abs() <= 1e-6,
                    "{file} {name} translation"
                );
            }
            for k in 0..9 {
                assert!(
                    (num(&link["rotation"][k]) - r[k]).abs() <= 1e-6,
                    "{file} {name} rotation"
                );
            }
        }
    }
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn inspect_ur5_matches_pinocchio() {
    check_cli_against_reference("fk_ur5_robot.json");
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn inspect_panda_matches_pinocchio() {
    check_cli_against_reference("fk_panda.json");
}
