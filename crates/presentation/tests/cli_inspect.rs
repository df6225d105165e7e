//! `reflex inspect` as a user runs it: the real binary, its output and exit codes.

use std::process::Output;

use reflex_tests::{read_reference, shared_robots, shared_urdf};
use serde_json::Value;

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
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

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("reflex-inspect-srdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// `(link1, link2, reason)` per line of `--disabled-pairs` (after the summary line).
fn pair_lines(out: &Output) -> Vec<(String, String, String)> {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(f.len(), 3, "{l}");
            (f[0].to_string(), f[1].to_string(), f[2].to_string())
        })
        .collect()
}

#[test]
fn disabled_pairs_are_computed_listed_saved_as_srdf_and_read_back() {
    let arm = "assets/robots/reflex_arm6.urdf";
    let out = reflex(&["inspect", arm, "--disabled-pairs"]);
    let head = String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(
        head.contains("computed") && head.contains("10000 samples"),
        "{head}"
    );
    let computed = pair_lines(&out);
    assert!(!computed.is_empty());
    for (a, b, reason) in &computed {
        assert!(
            ["adjacent", "default", "always", "never"].contains(&reason.as_str()),
            "{a} {b} {reason}"
        );
    }
    let has = |a: &str, b: &str, r: &str| {
        computed
            .iter()
            .any(|p| (p.0.as_str(), p.1.as_str(), p.2.as_str()) == (a, b, r))
    };
    assert!(has("base_link", "link_1", "adjacent"), "{computed:?}");
    assert!(has("link_5", "link_6", "adjacent"), "{computed:?}");
    assert!(
        !computed.iter().any(|p| p.0 == "tool0" || p.1 == "tool0"),
        "tool0 has no geometry"
    );

    // The tables say where the pairs came from.
    let out = reflex(&["inspect", arm]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(&format!(
            "self-collision: {} pairs disabled (computed",
            computed.len()
        )),
        "{text}"
    );

    // Saved as an SRDF, read back with --srdf: the same pairs, now from the file.
    let out = reflex(&["inspect", arm, "--disabled-pairs", "--format", "srdf"]);
    assert!(out.status.success());
    let srdf = String::from_utf8(out.stdout).unwrap();
    assert!(
        srdf.starts_with("<?xml") && srdf.contains("reason=\"Adjacent\""),
        "{srdf}"
    );
    let path = temp_file("arm.srdf", &srdf);
    let path = path.to_str().unwrap();
    let out = reflex(&["inspect", arm, "--srdf", path, "--disabled-pairs"]);
    let head = String::from_utf8_lossy(&out.stdout)
        .lines()
        .next()
        .unwrap_or_default()
        .to_string();
    assert!(head.contains(&format!("from the SRDF {path}")), "{head}");
    let read = pair_lines(&out);
    assert_eq!(read.len(), computed.len());
    for ((a, b, r), (c, d, _)) in read.iter().zip(&computed) {
        assert_eq!((a, b, r.as_str()), (c, d, "srdf"));
    }

    // JSON carries them too, with their source.
    let first = json_of(&reflex(&["inspect", arm, "--json"]));
    let v = &first;
    assert_eq!(v["disabled_pairs"]["source"], "computed");
    assert_eq!(v["disabled_pairs"]["samples"], 10000);
    let pairs = v["disabled_pairs"]["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), computed.len());
    assert_eq!(pairs[0]["link1"], computed[0].0.as_str());
    assert_eq!(pairs[0]["reason"], computed[0].2.as_str());
    let v = json_of(&reflex(&["inspect", arm, "--json", "--srdf", path]));
    assert_eq!(v["disabled_pairs"]["source"], "srdf");
    assert_eq!(v["disabled_pairs"]["srdf"], path);
    assert_eq!(v["disabled_pairs"]["pairs"][0]["reason"], "srdf");
    // The same inputs give the same pairs.
    let again = json_of(&reflex(&["inspect", arm, "--json"]));
    assert_eq!(again["disabled_pairs"], first["disabled_pairs"]);
}

#[test]
fn bad_srdf_is_one_line_naming_the_file_and_exit_code_2() {
    let arm = "assets/robots/reflex_arm6.urdf";
    let other = temp_file(
        "other.srdf",
        "<robot name=\"ur5\">\n  <disable_collisions link1=\"link_1\" link2=\"wrist_1_link\"/>\n</robot>",
    );
    let broken = temp_file(
        "broken.srdf",
        "<robot name=\"x\"><disable_collisions link1=\"a\"",
    );
    let missing = std::env::temp_dir().join("reflex-no-such-dir/none.srdf");
    let (other, broken, missing) = (
        other.to_str().unwrap(),
        broken.to_str().unwrap(),
        missing.to_str().unwrap(),
    );
    let cases: Vec<(Vec<&str>, Vec<String>)> = vec![
        (
            vec!["inspect", arm, "--srdf", missing],
            vec![format!("cannot read {missing}")],
        ),
        (
            vec!["inspect", arm, "--srdf", other, "--disabled-pairs"],
            vec![
                format!("SRDF {other}"),
                "line 2".into(),
                "link 'wrist_1_link' is not in robot 'reflex_arm6'".into(),
            ],
        ),
        (
            vec!["inspect", arm, "--srdf", broken, "--json"],
            vec![format!("SRDF {broken}: invalid XML")],
        ),
    ];
    for (args, expected) in cases {
        let out = reflex(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        for e in &expected {
            assert!(
                stderr.contains(e.as_str()),
                "{args:?}: expected '{e}' in {stderr}"
            );
        }
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
    // --format belongs to --disabled-pairs, and is not JSON.
    for args in [
        vec!["inspect", arm, "--format", "srdf"],
        vec![
            "inspect",
            arm,
            "--disabled-pairs",
            "--format",
            "srdf",
            "--json",
        ],
    ] {
        let out = reflex(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
}

/// The real robot's SRDF through `--srdf`, and the computed pairs beside it.
fn check_real_robot_pairs(urdf: &str, srdf: &str, srdf_pairs: usize) {
    let urdf = shared_urdf(urdf);
    let srdf = shared_robots().join(srdf);
    let roots = shared_robots();
    let (urdf, srdf, roots) = (
        urdf.to_str().unwrap(),
        srdf.to_str().unwrap(),
        roots.to_str().unwrap(),
    );
    let from_srdf = pair_lines(&reflex(&[
        "inspect",
        urdf,
        "--package-path",
        roots,
        "--srdf",
        srdf,
        "--disabled-pairs",
    ]));
    assert_eq!(from_srdf.len(), srdf_pairs);
    assert!(from_srdf.iter().all(|p| p.2 == "srdf"));
    let computed = pair_lines(&reflex(&[
        "inspect",
        urdf,
        "--package-path",
        roots,
        "--disabled-pairs",
    ]));
    let agree = from_srdf
        .iter()
        .filter(|p| computed.iter().any(|c| (&c.0, &c.1) == (&p.0, &p.1)))
        .count();
    println!(
        "{urdf}: the SRDF disables {} pairs, the computation {}, {agree} of them in both",
        from_srdf.len(),
        computed.len()
    );
    assert!(agree > 0);
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn ur5_and_panda_pairs_from_their_srdf_and_computed() {
    check_real_robot_pairs(
        "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
        "example-robot-data/robots/ur_description/srdf/ur5.srdf",
        10,
    );
    check_real_robot_pairs(
        "example-robot-data/robots/panda_description/urdf/panda.urdf",
        "example-robot-data/robots/panda_description/srdf/panda.srdf",
        35,
    );
}

const PANDA: &str = "assets/robots/example-robot-data/robots/panda_description/urdf/panda.urdf";

/// The value column of a joint's row in the table output.
fn joint_value(text: &str, joint: &str) -> String {
    let row = text
        .lines()
        .find(|l| l.split_whitespace().next() == Some(joint))
        .unwrap_or_else(|| panic!("no row for {joint} in:\n{text}"));
    row.split_whitespace().nth(5).unwrap().to_string()
}

#[test]
fn panda_without_joints_starts_at_home_within_its_limits() {
    // Its joint 4 lies in [-3.0718, -0.0698]: zero is outside, home is the upper limit.
    let out = reflex(&["inspect", PANDA, "--package-path", "assets/robots"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("outside"), "{err}");
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(joint_value(&text, "panda_joint4"), "-0.0698", "{text}");
    assert_eq!(joint_value(&text, "panda_joint1"), "0.0000", "{text}");
    // Naming some joints leaves the others at home.
    let out = reflex(&[
        "inspect",
        PANDA,
        "--package-path",
        "assets/robots",
        "--joints",
        "panda_joint1=0.5,panda_finger_joint1=0.03",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("outside"), "{err}");
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(joint_value(&text, "panda_joint1"), "0.5000");
    assert_eq!(joint_value(&text, "panda_joint4"), "-0.0698");
    assert_eq!(joint_value(&text, "panda_finger_joint2"), "0.0300");
}
