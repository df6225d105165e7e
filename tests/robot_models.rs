//! Robot models end to end: the project's own arm (always), and the real UR5 and Panda of
//! `../shared/robots` against Pinocchio's forward kinematics (ignored unless `--ignored`).

use nalgebra::{Point3, Vector3};
use reflex_core::robot::{LoadOptions, MeshMode, PackageRoots, RobotModel, mesh::load_mesh};
use reflex_tests::{read_reference, shared_robots, shared_urdf, workspace_root};

fn own_arm() -> RobotModel {
    let path = workspace_root().join("assets/robots/reflex_arm6.urdf");
    RobotModel::from_urdf_file(&path, &LoadOptions::default()).expect("the project's arm loads")
}

fn shared_options() -> LoadOptions {
    LoadOptions {
        package_roots: PackageRoots::new([shared_robots()]),
        ..Default::default()
    }
}

fn pose_of(model: &RobotModel, q: &[f64], link: &str) -> reflex_core::Pose {
    let mut poses = model.pose_buffer();
    model.forward_kinematics(q, &mut poses).unwrap();
    poses[model.link_index(link).unwrap()]
}

#[test]
fn own_arm_matches_its_analytic_kinematics() {
    let arm = own_arm();
    assert_eq!(arm.dof(), 6);
    assert!(arm.links().iter().filter(|l| !l.shapes.is_empty()).count() >= 7);
    let tool = |q: &[f64]| pose_of(&arm, q, "tool0").translation.vector;

    // Zero: upper arm up, forearm along +X.
    assert!((tool(&[0.0; 6]) - Vector3::new(0.5, 0.0, 0.75)).norm() < 1e-12);
    // J1 turns the whole arm about Z.
    let q1 = [std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!((tool(&q1) - Vector3::new(0.0, 0.5, 0.75)).norm() < 1e-12);
    // J2 pitches about the shoulder (0.05, 0, 0.35).
    let t = 0.4f64;
    let expected = Vector3::new(
        0.05 + 0.4 * t.sin() + 0.45 * t.cos(),
        0.0,
        0.35 + 0.4 * t.cos() - 0.45 * t.sin(),
    );
    assert!((tool(&[0.0, t, 0.0, 0.0, 0.0, 0.0]) - expected).norm() < 1e-12);
    // Stretched straight up: the reach from the shoulder is 0.85 m.
    let up = tool(&[0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0]);
    assert!((up - Vector3::new(0.05, 0.0, 1.2)).norm() < 1e-12, "{up}");
    // The wrist rolls (J4, J6) do not move the flange centre; J5 does.
    assert!((tool(&[0.0, 0.0, 0.0, 1.0, 0.0, 2.0]) - tool(&[0.0; 6])).norm() < 1e-12);
    assert!((tool(&[0.0, 0.0, 0.0, 0.0, 0.5, 0.0]) - tool(&[0.0; 6])).norm() > 0.01);
}

#[test]
fn own_arm_obbs_enclose_their_shapes_at_any_pose() {
    let arm = own_arm();
    for link in arm.links() {
        let Some(obb) = link.obb else { continue };
        for shape in &link.shapes {
            for k in 0..3 {
                let mut dir = Vector3::zeros();
                dir[k] = 1.0;
                for d in [dir, -dir] {
                    // The farthest point of the shape along d is inside the box.
                    let reach = shape.support(&d);
                    let box_reach = obb
                        .corners()
                        .iter()
                        .map(|c| c.coords.dot(&d))
                        .fold(f64::MIN, f64::max);
                    assert!(
                        reach <= box_reach + 1e-6,
                        "{}: {reach} > {box_reach}",
                        link.name
                    );
                }
            }
        }
    }
}

fn check_against_reference(file: &str) {
    let (urdf, cases) = read_reference(file);
    let model = RobotModel::from_urdf_file(&shared_urdf(&urdf), &shared_options()).unwrap();
    let mut poses = model.pose_buffer();
    let mut worst_t = 0.0f64;
    let mut worst_r = 0.0f64;
    assert!(!cases.is_empty());
    for (c, case) in cases.iter().enumerate() {
        let q = model.positions_from_named(&case.joints).unwrap();
        model.forward_kinematics(&q, &mut poses).unwrap();
        assert_eq!(
            case.links.len(),
            model.links().len(),
            "case {c}: link count"
        );
        for (name, t, r) in &case.links {
            let i = model
                .link_index(name)
                .unwrap_or_else(|| panic!("reference link {name} missing from the model"));
            let got_t = poses[i].translation.vector;
            let got_r = reflex_core::math::rotation_row_major(&poses[i]);
            let dt = (got_t - Vector3::from(*t)).amax();
            let dr = got_r
                .iter()
                .zip(r)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(dt <= 1e-6, "case {c} link {name}: translation off by {dt}");
            assert!(dr <= 1e-6, "case {c} link {name}: rotation off by {dr}");
            worst_t = worst_t.max(dt);
            worst_r = worst_r.max(dr);
        }
    }
    println!(
        "{file}: {} cases, worst translation error {worst_t:e} m, rotation {worst_r:e}",
        cases.len()
    );
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn ur5_matches_pinocchio() {
    check_against_reference("fk_ur5_robot.json");
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn panda_matches_pinocchio_including_the_mimic_finger() {
    check_against_reference("fk_panda.json");
    let model = RobotModel::from_urdf_file(
        &shared_urdf("example-robot-data/robots/panda_description/urdf/panda.urdf"),
        &shared_options(),
    )
    .unwrap();
    let finger2 = model.joint_index("panda_finger_joint2").unwrap();
    assert!(
        model.joints()[finger2].mimic.is_some(),
        "finger 2 mimics finger 1"
    );
    assert_eq!(model.dof(), 8, "7 arm joints and one independent finger");
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn real_meshes_load_as_hulls_and_trimeshes_with_enclosing_obbs() {
    for (urdf, links_with_meshes) in [
        (
            "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            7,
        ),
        (
            "example-robot-data/robots/ur_description/urdf/ur5_gripper.urdf",
            7,
        ),
        (
            "example-robot-data/robots/panda_description/urdf/panda.urdf",
            10,
        ),
    ] {
        for mode in [MeshMode::ConvexHull, MeshMode::TriMesh] {
            let options = LoadOptions {
                mesh_mode: mode,
                ..shared_options()
            };
            let model = RobotModel::from_urdf_file(&shared_urdf(urdf), &options).unwrap();
            let meshed = model
                .links()
                .iter()
                .filter(|l| !l.shapes.is_empty())
                .count();
            assert!(
                meshed >= links_with_meshes,
                "{urdf}: {meshed} links with shapes"
            );
            for link in model.links() {
                let Some(obb) = link.obb else { continue };
                for shape in &link.shapes {
                    for v in &shape.vertices {
                        let p = shape.pose * Point3::new(v[0] as f64, v[1] as f64, v[2] as f64);
                        assert!(
                            obb.padded(1e-5).contains(&p),
                            "{urdf} {}: vertex outside OBB",
                            link.name
                        );
                    }
                }
            }
        }
    }
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn missing_package_root_names_the_uri_and_every_place_searched() {
    let options = LoadOptions {
        package_roots: PackageRoots::new(["/nonexistent/a", "/nonexistent/b"]),
        ..Default::default()
    };
    let err = RobotModel::from_urdf_file(
        &shared_urdf("example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"),
        &options,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains(
            "package://example-robot-data/robots/ur_description/meshes/ur5/collision/base.stl"
        ),
        "{err}"
    );
    assert!(
        err.contains("/nonexistent/a/example-robot-data/robots/ur_description"),
        "{err}"
    );
    assert!(
        err.contains("/nonexistent/b/example-robot-data/robots/ur_description"),
        "{err}"
    );
    assert!(err.contains("--package-path"), "{err}");
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn visual_dae_meshes_line_up_with_the_collision_stls() {
    // The DAE files are Z_UP in metres; their bounds must agree with the STL collision meshes
    // of the same links (a wrongly applied up axis would swap two extents).
    let robots = shared_robots().join("example-robot-data/robots");
    for (dae, stl) in [
        (
            "panda_description/meshes/visual/link1.dae",
            "panda_description/meshes/collision/link1.stl",
        ),
        (
            "panda_description/meshes/visual/link4.dae",
            "panda_description/meshes/collision/link4.stl",
        ),
        (
            "panda_description/meshes/visual/hand.dae",
            "panda_description/meshes/collision/hand.stl",
        ),
        (
            "ur_description/meshes/ur5/visual/forearm.dae",
            "ur_description/meshes/ur5/collision/forearm.stl",
        ),
    ] {
        let bounds = |path: &str| {
            let mesh = load_mesh(&robots.join(path), [1.0; 3], "test").unwrap();
            let mut lo = [f32::MAX; 3];
            let mut hi = [f32::MIN; 3];
            for v in &mesh.vertices {
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
            (lo, hi)
        };
        let (a_lo, a_hi) = bounds(dae);
        let (b_lo, b_hi) = bounds(stl);
        for k in 0..3 {
            assert!(
                (a_lo[k] - b_lo[k]).abs() < 0.02 && (a_hi[k] - b_hi[k]).abs() < 0.02,
                "{dae} vs {stl}, axis {k}: [{}, {}] vs [{}, {}]",
                a_lo[k],
                a_hi[k],
                b_lo[k],
                b_hi[k]
            );
        }
    }
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn srdf_disabled_pairs_of_ur5_and_panda_load_and_ready_poses_are_free() {
    use reflex_core::collision::{DisabledPairs, RobotCollider};
    let robots = shared_robots().join("example-robot-data/robots");
    for (urdf, srdf, ready) in [
        (
            "ur_description/urdf/ur5_robot.urdf",
            "ur_description/srdf/ur5.srdf",
            vec![0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
        ),
        (
            "panda_description/urdf/panda.urdf",
            "panda_description/srdf/panda.srdf",
            vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02],
        ),
    ] {
        let model = RobotModel::from_urdf_file(&robots.join(urdf), &shared_options()).unwrap();
        let disabled = DisabledPairs::from_srdf_file(&robots.join(srdf), &model).unwrap();
        assert!(disabled.len() >= 5, "{srdf}: {} pairs", disabled.len());
        let with_srdf = RobotCollider::new(&model, &disabled);
        let without = RobotCollider::new(&model, &DisabledPairs::none());
        assert!(with_srdf.self_pairs().len() < without.self_pairs().len());
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&ready, &mut poses).unwrap();
        assert_eq!(
            with_srdf.self_collision(&model, &poses),
            None,
            "{urdf} ready pose"
        );
    }
}
