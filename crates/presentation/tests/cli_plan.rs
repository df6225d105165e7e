//! `reflex plan`: paths for shipped scenarios, JSON output, one-line errors with exit code 2.

use std::process::Output;

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

#[test]
fn plan_prints_a_path_and_json_is_one_object() {
    let o = reflex(&[
        "plan",
        "scenarios/bin_picking.ron",
        "--from",
        "home",
        "--to",
        "place",
        "--time",
        "1",
        "--budget-checks",
        "2000000",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("length") && text.contains("planning"),
        "{text}"
    );
    let o = reflex(&[
        "plan",
        "scenarios/bin_picking.ron",
        "--from",
        "home",
        "--to",
        "place",
        "--json",
        "--seed",
        "3",
        "--budget-checks",
        "2000000",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    assert_eq!(
        (&v["schema"], &v["version"]),
        (&"reflex.plan".into(), &1.into())
    );
    let w = v["waypoints"].as_array().unwrap();
    assert!(w.len() >= 2);
    assert_eq!(w[0], v["from"]);
    assert_eq!(w[w.len() - 1], v["to"]);
    assert!(v["length"].as_f64().unwrap() > 0.0);
    assert!(v["planning_checks"].as_u64().unwrap() > 0);
    // Deterministic for a seed.
    let again = reflex(&[
        "plan",
        "scenarios/bin_picking.ron",
        "--from",
        "home",
        "--to",
        "place",
        "--json",
        "--seed",
        "3",
        "--budget-checks",
        "2000000",
    ]);
    let u: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(u["waypoints"], v["waypoints"]);
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    for args in [
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "home",
            "--to",
            "nowhere",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "1,2",
            "--to",
            "home",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "1,x,3,4,5,6",
            "--to",
            "home",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "9,0,0,0,0,0",
            "--to",
            "home",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "home",
            "--to",
            "home",
            "--time=-1",
        ],
        vec!["plan", "no_such.ron", "--from", "home", "--to", "home"],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "home",
            "--to",
            "place",
            "--budget-checks",
            "0",
        ],
    ] {
        let o = reflex(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error:"), "{err}");
    }
}

#[test]
fn srdf_overrides_the_scenario_and_without_one_the_pairs_are_computed() {
    let plan = |extra: &[&str]| {
        let mut args = vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "home",
            "--to",
            "place",
            "--json",
            "--budget-checks",
            "2000000",
        ];
        args.extend_from_slice(extra);
        reflex(&args)
    };
    let o = plan(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pair_source"], "computed");
    assert!(v["disabled_pairs"].as_u64().unwrap() > 0);

    let dir = std::env::temp_dir().join(format!("reflex-plan-srdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let srdf = dir.join("arm.srdf");
    std::fs::write(
        &srdf,
        r#"<robot name="reflex_arm6">
             <disable_collisions link1="base_link" link2="link_2"/>
             <disable_collisions link1="link_4" link2="link_6"/>
           </robot>"#,
    )
    .unwrap();
    let srdf = srdf.to_str().unwrap();
    let o = plan(&["--srdf", srdf]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["pair_source"], format!("SRDF {srdf}"));
    assert_eq!(v["disabled_pairs"], 2);

    let other = dir.join("other.srdf");
    std::fs::write(
        &other,
        r#"<robot name="ur5"><disable_collisions link1="link_1" link2="wrist_1_link"/></robot>"#,
    )
    .unwrap();
    let broken = dir.join("broken.srdf");
    std::fs::write(&broken, "<robot name=\"reflex_arm6\"><disable_collisions").unwrap();
    let missing = dir.join("missing.srdf");
    for (path, expected) in [
        (
            other.to_str().unwrap(),
            "link 'wrist_1_link' is not in robot 'reflex_arm6'",
        ),
        (broken.to_str().unwrap(), "invalid XML"),
        (missing.to_str().unwrap(), "no such file"),
    ] {
        let o = plan(&["--srdf", path]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{path}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{path}: {err}");
        assert!(
            err.contains(path) && err.contains(expected),
            "{path}: {err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plans_on_the_real_robot_cells() {
    // The Panda's joint 4 cannot be 0 and its finger is in metres; the UR5's waypoints are
    // degrees. Each path starts and ends at the waypoints named.
    for (scenario, from, to) in [
        ("scenarios/panda_cell.ron", "above_in", "place"),
        ("scenarios/panda_cell.ron", "ready", "pick"),
        ("scenarios/ur5_bin_picking.ron", "approach", "place"),
        ("scenarios/ur5_bin_picking.ron", "return", "lift"),
        // The UR5's upper arm is 2.9 cm above the table at pick.
        ("scenarios/ur5_bin_picking.ron", "return", "pick"),
    ] {
        let o = reflex(&["plan", scenario, "--from", from, "--to", to, "--json"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{scenario} {from} -> {to}: {err}");
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
        let w = v["waypoints"].as_array().unwrap();
        let dof = if scenario.contains("panda") { 8 } else { 6 };
        assert_eq!(v["from"].as_array().unwrap().len(), dof);
        assert!(w.len() >= 2, "{scenario}");
        assert_eq!(w[0], v["from"]);
        assert_eq!(w[w.len() - 1], v["to"]);
        assert!(v["length"].as_f64().unwrap() > 0.0, "{scenario}");
    }
}

#[test]
fn a_ur5_stopped_deep_inside_the_agvs_clearance_escapes_and_plans() {
    // At 7 s of `ur5_bin_picking` the lifted UR5's spheres are 118 mm inside the AGV's
    // inflated camera points. The escape's descent on the deepest intrusion alone stalls
    // near 50 mm there; the summed squares of every sphere's intrusion lead it out. A check
    // budget, so the outcome does not depend on the machine's speed.
    let o = reflex(&[
        "plan",
        "scenarios/ur5_bin_picking.ron",
        "--from",
        "lift",
        "--to",
        "place",
        "--time",
        "7",
        "--obstacles",
        "points",
        "--budget-checks",
        "400000",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let relief = v["start_relief"].as_f64().unwrap();
    assert!(
        relief > 0.1,
        "the start is deep inside the clearance: {relief}"
    );
    let w = v["waypoints"].as_array().unwrap();
    assert_eq!((&w[0], &w[w.len() - 1]), (&v["from"], &v["to"]));
}
