//! `reflex process` and `reflex bench` as a user runs them: files in, report out.

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reflex-process-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const W: usize = 160;
const H: usize = 120;
const HEIGHT: f64 = 2.5;
const CAM_X: f64 = 0.3;

/// A camera 2.5 m above the floor looking straight down (planar depth, 60 degrees across).
const CAMERA_RON: &str = "(
    name: \"top\",
    rate_hz: 30.0,
    model: Fov(width: 160, height: 120, fov_deg: 60.0, fov_axis: Horizontal),
    depth: Planar,
    pose: Matrix([1, 0, 0, 0.3,  0, -1, 0, 0,  0, 0, -1, 2.5,  0, 0, 0, 1]),
    range: (0.3, 5.0),
)";

fn floor() -> Vec<f32> {
    vec![HEIGHT as f32; W * H]
}

/// A horizontal square of side `size` at world (x, y, z).
fn add_patch(depth: &mut [f32], x: f64, y: f64, z: f64, size: f64) {
    let f = (W as f64 / 2.0) / 30f64.to_radians().tan();
    let (cx, cy) = ((W as f64 - 1.0) / 2.0, (H as f64 - 1.0) / 2.0);
    let d = HEIGHT - z;
    for v in 0..H {
        for u in 0..W {
            let xw = CAM_X + (v as f64 - cy) / f * d;
            let yw = -((cx - u as f64) / f * d);
            if (xw - x).abs() <= size / 2.0 && (yw - y).abs() <= size / 2.0 {
                depth[v * W + u] = d as f32;
            }
        }
    }
}

fn write_f32(path: &Path, depth: &[f32]) {
    let bytes: Vec<u8> = depth.iter().flat_map(|d| d.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn frames_from_files_give_a_report_per_frame() {
    let dir = temp_dir("ok");
    std::fs::write(dir.join("camera.ron"), CAMERA_RON).unwrap();
    write_f32(&dir.join("empty.f32"), &floor());
    let mut near = floor();
    add_patch(&mut near, 0.45, 0.0, 0.85, 0.10); // 5 cm above the wrist sphere
    write_f32(&dir.join("near.f32"), &near);
    let mut far = floor();
    add_patch(&mut far, -0.6, 0.6, 0.3, 0.10);
    write_f32(&dir.join("far.f32"), &far);
    let p = |name: &str| dir.join(name).to_string_lossy().to_string();
    for method in ["voxel", "kdtree", "pixel", "reference"] {
        let out = reflex(&[
            "process",
            "--camera",
            &p("camera.ron"),
            "--robot",
            "assets/robots/reflex_arm6.urdf",
            "--baseline",
            &p("empty.f32"),
            "--frame",
            &p("empty.f32"),
            "--frame",
            &p("near.f32"),
            "--frame",
            &p("far.f32"),
            "--method",
            method,
            "--repeat",
            "3",
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["method"], method);
        let frames = v["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 3);
        assert_eq!(frames[0]["points_generated"], W * H);
        assert_eq!(frames[0]["obstacle_points"], 0, "{method}: the empty cell");
        assert_eq!(frames[0]["detection"]["state"], "clear");
        assert!(frames[0]["detection"]["min_distance"].is_null());
        assert_eq!(frames[1]["detection"]["state"], "near_miss", "{method}");
        assert_eq!(frames[1]["detection"]["link"], "link_5");
        let d = frames[1]["detection"]["min_distance"].as_f64().unwrap();
        assert!((0.04..0.06).contains(&d), "{method}: {d}");
        assert!(frames[1]["obstacle_points"].as_u64().unwrap() > 20);
        assert_eq!(frames[2]["detection"]["state"], "clear");
        assert!(
            frames[2]["obstacle_points"].as_u64().unwrap() > 20,
            "the far object is still seen"
        );
        for f in frames {
            assert!(f["times_ms"]["total"].as_f64().unwrap() >= 0.0);
        }
    }
    // The table output names the stages.
    let out = reflex(&[
        "process",
        "--camera",
        &p("camera.ron"),
        "--robot",
        "assets/robots/reflex_arm6.urdf",
        "--baseline",
        &p("empty.f32"),
        "--frame",
        &p("near.f32"),
    ]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("after robot filter") && text.contains("near_miss"),
        "{text}"
    );
    // An SRDF is checked against the robot and reported; a wrong one fails before any frame.
    std::fs::write(
        dir.join("arm.srdf"),
        r#"<robot name="reflex_arm6"><disable_collisions link1="link_4" link2="link_6"/></robot>"#,
    )
    .unwrap();
    std::fs::write(
        dir.join("other.srdf"),
        r#"<robot name="ur5"><disable_collisions link1="link_4" link2="wrist_1_link"/></robot>"#,
    )
    .unwrap();
    let with_srdf = |srdf: &str| {
        reflex(&[
            "process",
            "--camera",
            &p("camera.ron"),
            "--robot",
            "assets/robots/reflex_arm6.urdf",
            "--srdf",
            srdf,
            "--baseline",
            &p("empty.f32"),
            "--frame",
            &p("near.f32"),
            "--json",
        ])
    };
    let out = with_srdf(&p("arm.srdf"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["srdf"]["file"], p("arm.srdf"));
    assert_eq!(v["srdf"]["disabled_pairs"], 1);
    for (srdf, expected) in [
        (p("other.srdf"), "link 'wrist_1_link' is not in robot"),
        (p("none.srdf"), "cannot read"),
    ] {
        let out = with_srdf(&srdf);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(&srdf) && err.contains(expected), "{err}");
        assert!(out.stdout.is_empty());
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_panda_without_joints_is_processed_at_home() {
    // Its joint 4 cannot be 0: without --joints the robot stands at home (zero clamped into
    // the limits), so the run neither fails nor warns.
    let dir = temp_dir("panda");
    std::fs::write(dir.join("camera.ron"), CAMERA_RON).unwrap();
    write_f32(&dir.join("empty.f32"), &floor());
    let mut frame = floor();
    add_patch(&mut frame, 0.0, 0.0, 0.25, 0.04); // inside the Panda's link 1
    add_patch(&mut frame, -0.6, 0.6, 0.3, 0.10); // 0.8 m away from it
    write_f32(&dir.join("frame.f32"), &frame);
    let p = |name: &str| dir.join(name).to_string_lossy().to_string();
    let out = reflex(&[
        "process",
        "--camera",
        &p("camera.ron"),
        "--robot",
        "assets/robots/example-robot-data/robots/panda_description/urdf/panda.urdf",
        "--package-path",
        "assets/robots",
        "--baseline",
        &p("empty.f32"),
        "--frame",
        &p("frame.f32"),
        "--json",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("outside"), "{err}");
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let frame = &v["frames"][0];
    assert_eq!(frame["points_generated"], W * H);
    // The patch inside the robot is its own; the far one is an obstacle, clear of it.
    let seen = frame["obstacle_points"].as_u64().unwrap();
    let far = {
        let mut only_far = floor();
        add_patch(&mut only_far, -0.6, 0.6, 0.3, 0.10);
        only_far
            .iter()
            .filter(|d| (**d as f64) < HEIGHT - 1e-3)
            .count() as u64
    };
    assert!(far > 20, "{far}");
    assert_eq!(seen, far, "{frame}");
    assert_eq!(frame["detection"]["state"], "clear");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_files_are_one_line_errors_with_exit_code_2() {
    let dir = temp_dir("bad");
    let p = |name: &str| dir.join(name).to_string_lossy().to_string();
    std::fs::write(dir.join("camera.ron"), CAMERA_RON).unwrap();
    std::fs::write(
        dir.join("both.ron"),
        CAMERA_RON.replace("fov_axis: Horizontal", "fov_axis: Horizontal, fx: 100.0"),
    )
    .unwrap();
    std::fs::write(dir.join("typo.ron"), CAMERA_RON.replace("depth:", "dept:")).unwrap();
    std::fs::write(
        dir.join("skewed.json"),
        r#"{"name": "top", "rate_hz": 30, "model": {"Fov": {"width": 160, "height": 120, "fov_deg": 60}}, "pose": {"Matrix": [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}}"#,
    )
    .unwrap();
    write_f32(&dir.join("empty.f32"), &floor());
    write_f32(&dir.join("short.f32"), &floor()[1..]);
    let robot = "assets/robots/reflex_arm6.urdf";
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![p("missing.ron"), p("empty.f32"), p("empty.f32")],
            "cannot read camera file",
        ),
        (
            vec![p("both.ron"), p("empty.f32"), p("empty.f32")],
            "unknown field `fx`",
        ),
        (
            vec![p("typo.ron"), p("empty.f32"), p("empty.f32")],
            "unknown field `dept`",
        ),
        (
            vec![p("skewed.json"), p("empty.f32"), p("empty.f32")],
            "not a rigid transform",
        ),
        (
            vec![p("camera.ron"), p("short.f32"), p("empty.f32")],
            "expected 76800",
        ),
        (
            vec![p("camera.ron"), p("empty.f32"), p("short.f32")],
            "expected 76800",
        ),
        (
            vec![p("camera.ron"), p("empty.f32"), p("nothing.f32")],
            "cannot read",
        ),
    ];
    for (files, expected) in cases {
        let out = reflex(&[
            "process",
            "--camera",
            &files[0],
            "--robot",
            robot,
            "--baseline",
            &files[1],
            "--frame",
            &files[2],
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{files:?}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{files:?}: expected '{expected}' in {stderr}"
        );
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(out.stdout.is_empty());
    }
    let out = reflex(&[
        "process",
        "--camera",
        &p("camera.ron"),
        "--robot",
        robot,
        "--baseline",
        &p("empty.f32"),
        "--method",
        "octree",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown static filter method 'octree'"));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bench_prints_every_stage_and_the_reference() {
    let out = reflex(&["bench", "--quick", "--frames", "1", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (&v["schema"], &v["version"]),
        (&"reflex.bench".into(), &1.into())
    );
    let rows = v["rows"].as_array().unwrap();
    // The arm, the UR5 and the Panda (real meshes), each with three static methods.
    assert_eq!(rows.len(), 9, "three robots x pixel, voxel, kdtree");
    for robot in ["arm", "ur5", "panda"] {
        let methods: Vec<&str> = rows
            .iter()
            .filter(|r| r["robot"] == robot)
            .map(|r| r["method"].as_str().unwrap())
            .collect();
        assert_eq!(methods, ["pixel", "voxel", "kdtree"], "{robot}");
    }
    for row in rows {
        assert_eq!(row["width"], 512);
        assert!(
            row["obstacle_points"].as_u64().unwrap() > 100,
            "the intruder is found"
        );
        assert!(row["median_ms"]["total"].as_f64().unwrap() > 0.0);
    }
    let reference = &v["reference"][0];
    assert!(
        reference["extrapolated_full_ms"].as_f64().unwrap()
            > reference["sample_ms"].as_f64().unwrap()
    );
}

#[test]
fn planning_bench_reports_success_times_and_checks() {
    let out = reflex(&["bench", "--planning", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (&v["schema"], &v["version"]),
        (&"reflex.bench.planning".into(), &1.into())
    );
    let robots = v["robots"].as_array().unwrap();
    let names: Vec<&str> = robots
        .iter()
        .map(|r| r["robot"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["arm", "ur5", "panda"]);
    for robot in robots {
        let rows = robot["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 2, "obstacles as shapes and as points");
        for row in rows {
            assert!(row["problems"].as_u64().unwrap() > 5, "{row}");
            // How many succeed within the wall-clock budget is the benchmark's figure, and
            // depends on the machine: only its range is checked here.
            let rate = row["success_rate"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&rate), "{row}");
            assert!(row["median_ms"].as_f64().unwrap() >= 0.0, "{row}");
        }
        assert!(
            robot["random_configuration_checks_per_second"]
                .as_f64()
                .unwrap()
                > 0.0
        );
    }
}

#[test]
fn bench_measures_any_robot_given_as_urdf() {
    // The Panda at joints of the user's choosing (joint 4 cannot be 0: its home value is
    // used where not named); the pipeline and the planner.
    let urdf = "assets/robots/example-robot-data/robots/panda_description/urdf/panda.urdf";
    let out = reflex(&[
        "bench",
        "--quick",
        "--frames",
        "1",
        "--json",
        "--robot",
        urdf,
        "--package-path",
        "assets/robots",
        "--joints",
        "panda_joint1=-0.79,panda_joint6=2.6",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (&v["schema"], &v["version"]),
        (&"reflex.bench".into(), &1.into())
    );
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert!(rows.iter().all(|r| r["robot"] == "panda"));
    let out = reflex(&[
        "bench",
        "--planning",
        "--json",
        "--robot",
        "assets/robots/reflex_arm6.urdf",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let robot = &v["robots"][0];
    assert_eq!(robot["robot"], "reflex_arm6");
    let rows = robot["rows"].as_array().unwrap();
    assert!(rows.iter().any(|r| r["problems"].as_u64().unwrap() > 10));
    // --joints without --robot, and a joint the robot lacks: one-line errors, exit code 2.
    let out = reflex(&["bench", "--joints", "a=1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--robot"));
    let out = reflex(&[
        "bench",
        "--quick",
        "--robot",
        "assets/robots/reflex_arm6.urdf",
        "--joints",
        "elbow=1",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("'elbow' is not a movable joint"));
}
