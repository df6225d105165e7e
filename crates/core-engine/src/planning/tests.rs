//! Planning tests across the modules: honest checks with independent oracles (dense
//! interpolation against `RobotCollider` and the brute-force point distances of
//! `collision::reference`).

use std::time::Duration;

use nalgebra::Vector3;

use super::problems::{ProblemSet, reflex_arm6_set};
use super::test_support::{arm, shared_model, shared_robots};
use super::*;
use crate::collision::{DisabledPairs, RobotCollider, SceneShape, reference};
use crate::error::CoreError;
use crate::math::{Pose, pose_from_xyz_rpy};
use crate::robot::RobotModel;

/// The budget of queries expected to succeed: a count of checks, so that no answer depends
/// on the machine's speed (far more than any of them needs).
const GENEROUS: Budget = Budget::Checks(5_000_000);

fn planner_for(model: RobotModel, set: &ProblemSet, config: PlannerConfig) -> Planner {
    let mut planner = Planner::new(model, config).unwrap();
    planner.set_scene(&set.scene);
    planner
        .set_obstacle_points(&set.cloud, set.inflation)
        .unwrap();
    planner
}

/// A checker for `model` with the default configuration and no disabled pairs.
fn default_checker(model: &RobotModel) -> Checker {
    Checker::new(
        model.clone().into(),
        &DisabledPairs::none(),
        CheckerConfig::default(),
    )
    .unwrap()
}

/// Independent check: every 2 mm of link travel (per the Lipschitz bound) along the path, the
/// exact shapes touch neither the scene, nor themselves, nor come within the inflation of any
/// point (brute force over all points).
fn assert_collision_free(
    model: &RobotModel,
    path: &[Vec<f64>],
    scene: &[SceneShape],
    cloud: &[[f32; 3]],
    inflation: f64,
) {
    let collider = RobotCollider::new(model, &DisabledPairs::none());
    let radii = SphereModel::new(model).motion_radii(model);
    let mut poses = model.pose_buffer();
    // Brute force over 20k points is slow: keep only points that can be near the robot's
    // reach (within 1.2 m of the base), which every point of this set is; no filtering by
    // the structure under test.
    for w in path.windows(2) {
        let travel: f64 = w[0]
            .iter()
            .zip(&w[1])
            .zip(&radii)
            .map(|((a, b), r)| (a - b).abs() * r)
            .sum();
        let n = ((travel / 0.002).ceil() as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let q: Vec<f64> = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| a + (b - a) * t)
                .collect();
            model.check_positions(&q).expect("within the joint limits");
            model.forward_kinematics(&q, &mut poses).unwrap();
            assert_eq!(
                collider.self_collision(model, &poses),
                None,
                "self-collision at {q:?}"
            );
            assert_eq!(
                collider.scene_collision(model, &poses, scene, 0.0),
                None,
                "scene contact at {q:?}"
            );
            if i % 4 == 0 || i == n {
                let d = reference::link_distances(model, &poses, cloud);
                let min = d.iter().copied().fold(f64::INFINITY, f64::min);
                assert!(
                    min > inflation,
                    "a point {min} m from the robot (inflation {inflation}) at {q:?}"
                );
            }
        }
    }
}

#[test]
fn planned_paths_are_collision_free_under_the_exact_shapes() {
    let model = arm();
    let set = reflex_arm6_set(6);
    let mut planner = planner_for(model.clone(), &set, PlannerConfig::default());
    let mut solved = 0;
    let mut searched = 0;
    for p in &set.problems {
        let path = planner
            .plan(&p.start, &p.goal, GENEROUS)
            .unwrap_or_else(|e| panic!("{}: {e}", p.name));
        assert_eq!(
            path.waypoints.first().unwrap(),
            &p.start,
            "starts at the start, bit for bit"
        );
        assert_eq!(
            path.waypoints.last().unwrap(),
            &p.goal,
            "ends at the goal, bit for bit"
        );
        assert!(
            path.stats.length <= path.stats.raw_length + 1e-9,
            "smoothing never lengthens"
        );
        assert_collision_free(
            &model,
            &path.waypoints,
            &set.scene,
            &set.cloud,
            set.inflation as f64,
        );
        // The trajectory starts and ends at rest at the ends of the path.
        let end = path.trajectory.sample(path.trajectory.duration()).unwrap();
        assert!(
            end.position
                .iter()
                .zip(&p.goal)
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        solved += 1;
        searched += (path.stats.iterations > 0) as usize;
    }
    assert_eq!(solved, set.problems.len());
    assert!(
        searched > 0,
        "the obstacles force a search on some problems (not all straight edges)"
    );
}

#[test]
fn a_seed_gives_the_same_path_bit_for_bit() {
    let set = reflex_arm6_set(3);
    let run = |seed: u64| {
        let config = PlannerConfig {
            seed,
            ..Default::default()
        };
        let mut planner = planner_for(arm(), &set, config);
        set.problems
            .iter()
            .map(|p| {
                let r = planner.plan(&p.start, &p.goal, GENEROUS).unwrap();
                (
                    r.waypoints,
                    r.stats.iterations,
                    r.stats.planning_checks,
                    r.trajectory,
                )
            })
            .collect::<Vec<_>>()
    };
    let a = run(7);
    let b = run(7);
    for (x, y) in a.iter().zip(&b) {
        let bits = |w: &Vec<Vec<f64>>| w.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x.0), bits(&y.0));
        assert_eq!((x.1, x.2), (y.1, y.2));
        assert_eq!(x.3, y.3);
    }
    let c = run(8);
    let searched = a.iter().zip(&c).any(|(x, y)| x.1 > 0 && x.0 != y.0);
    assert!(searched, "another seed gives another path somewhere");
}

#[test]
fn trajectories_respect_velocity_and_acceleration_limits() {
    let model = arm();
    let set = reflex_arm6_set(2);
    let mut planner = planner_for(model.clone(), &set, PlannerConfig::default());
    let (v, a) = {
        let (v, a) = planner.limits();
        (v.to_vec(), a.to_vec())
    };
    // URDF velocities, accelerations = v / 0.25 s (documented default).
    for ((vj, aj), joint) in v.iter().zip(&a).zip(model.independent_joints()) {
        assert_eq!(*vj, joint.limits.velocity);
        assert!((aj - vj / 0.25).abs() < 1e-12);
    }
    for p in &set.problems {
        let path = planner.plan(&p.start, &p.goal, GENEROUS).unwrap();
        let traj = &path.trajectory;
        let dt = 1e-3;
        let n = (traj.duration() / dt) as usize;
        let q = |t: f64| traj.sample(t).unwrap().position;
        for i in 0..n {
            let t = i as f64 * dt;
            let (q0, q1, q2) = (q(t), q(t + dt), q(t + 2.0 * dt));
            for k in 0..6 {
                let vel = (q1[k] - q0[k]) / dt;
                let acc = (q2[k] - 2.0 * q1[k] + q0[k]) / (dt * dt);
                assert!(
                    vel.abs() <= v[k] * (1.0 + 1e-6),
                    "joint {k} at {t}: v {vel} > {}",
                    v[k]
                );
                assert!(
                    acc.abs() <= a[k] * (1.0 + 1e-3) + 1e-6,
                    "joint {k} at {t}: a {acc} > {}",
                    a[k]
                );
            }
            model.check_positions(&q0).unwrap();
        }
    }
}

#[test]
fn start_or_goal_in_collision_is_a_clear_error() {
    let model = arm();
    let set = reflex_arm6_set(1);
    let mut planner = planner_for(model.clone(), &set, PlannerConfig::default());
    // Arm reaching straight into the pillar: forearm down at x ~ 0.5.
    let into_pillar = vec![0.0, 0.6, 1.2, 0.0, 0.3, 0.0];
    assert!(!planner.is_valid(&into_pillar).unwrap());
    let ok = &set.problems[0].start;
    match planner.plan(&into_pillar, ok, GENEROUS) {
        Err(CoreError::ConfigurationInCollision {
            which: "start",
            detail,
        }) => assert!(detail.contains("link"), "{detail}"),
        other => panic!("expected a start collision, got {other:?}"),
    }
    match planner.plan(ok, &into_pillar, GENEROUS) {
        Err(e @ CoreError::ConfigurationInCollision { which: "goal", .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("goal configuration is in collision"),
                "{text}"
            );
        }
        other => panic!("expected a goal collision, got {other:?}"),
    }
    // Self-collision: the forearm folded back onto the upper arm.
    let folded = vec![0.0, 0.0, 2.36, 0.0, 2.0, 0.0];
    let mut free = Planner::new(model, PlannerConfig::default()).unwrap();
    if !free.is_valid(&folded).unwrap() {
        let err = free
            .plan(&[0.0; 6], &folded, GENEROUS)
            .unwrap_err()
            .to_string();
        assert!(err.contains("goal"), "{err}");
    }
}

#[test]
fn a_wall_of_points_that_blocks_everything_fails_fast_and_clearly() {
    let model = arm();
    let start = vec![-1.2, 0.7, 0.4, 0.0, 0.6, 0.0];
    let goal = vec![1.2, -0.7, 0.4, 0.0, 0.6, 0.0];
    // Fill the workspace with points every 4 cm, except pockets around the robot at the
    // start and at the goal: both are free, but no motion from one to the other is.
    let spheres = SphereModel::new(&model);
    let mut pockets = Vec::new();
    let mut poses = model.pose_buffer();
    for q in [&start, &goal] {
        model.forward_kinematics(q, &mut poses).unwrap();
        for (l, ls) in spheres.links().iter().enumerate() {
            for s in &ls.spheres {
                pockets.push((
                    poses[l] * nalgebra::Point3::from(s.center),
                    s.radius + 0.04 + 0.02,
                ));
            }
        }
    }
    let mut cloud = Vec::new();
    for i in 0..50 {
        for j in 0..50 {
            for k in 0..38 {
                let p = nalgebra::Point3::new(
                    -1.0 + 0.04 * i as f64,
                    -1.0 + 0.04 * j as f64,
                    0.04 * k as f64,
                );
                if pockets.iter().all(|(c, r)| (p - c).norm() > *r) {
                    cloud.push([p.x as f32, p.y as f32, p.z as f32]);
                }
            }
        }
    }
    let config = PlannerConfig {
        rrt: RrtConfig {
            max_iterations: 3000,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut planner = Planner::new(model, config).unwrap();
    planner.set_obstacle_points(&cloud, 0.04).unwrap();
    assert!(planner.is_valid(&start).unwrap() && planner.is_valid(&goal).unwrap());
    let err = planner.plan(&start, &goal, GENEROUS).unwrap_err();
    match &err {
        CoreError::NoPathFound { iterations, .. } => assert_eq!(*iterations, 3000),
        other => panic!("expected NoPathFound, got {other:?}"),
    }
    assert!(err.to_string().contains("iteration cap"), "{err}");
    // With no iteration cap, a check budget ends the search, after the same work on every
    // machine: the same iterations twice.
    let uncapped = PlannerConfig {
        rrt: RrtConfig {
            max_iterations: usize::MAX,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut planner = Planner::new(arm(), uncapped).unwrap();
    planner.set_obstacle_points(&cloud, 0.04).unwrap();
    let spent = |planner: &mut Planner| match planner.plan(&start, &goal, Budget::Checks(20_000)) {
        Err(CoreError::NoPathFound {
            iterations, reason, ..
        }) => (iterations, reason),
        other => panic!("expected NoPathFound, got {other:?}"),
    };
    let (iterations, reason) = spent(&mut planner);
    assert!(iterations > 0, "{reason}");
    assert!(
        reason.contains("budget of 20000 configuration checks spent"),
        "{reason}"
    );
    assert_eq!(
        spent(&mut planner).0,
        iterations,
        "the same work on every run"
    );
    // And the clock ends it too: uncapped, unbudgeted otherwise, this query returns only
    // because its 20 ms run out (a deadline ignored would hang the test).
    let err = planner
        .plan(&start, &goal, Duration::from_millis(20))
        .unwrap_err();
    assert!(
        err.to_string().contains("time budget of 20.0 ms spent"),
        "{err}"
    );
}

#[test]
fn bad_inputs_are_errors_naming_the_joint() {
    let mut planner = Planner::new(arm(), PlannerConfig::default()).unwrap();
    let ok = vec![0.0; 6];
    match planner.plan(&[0.0; 5], &ok, GENEROUS) {
        Err(CoreError::WrongLength {
            expected: 6,
            actual: 5,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let mut nan = ok.clone();
    nan[2] = f64::NAN;
    let err = planner.plan(&ok, &nan, GENEROUS).unwrap_err().to_string();
    assert!(
        err.contains("joint_3") && err.contains("goal") && err.contains("finite"),
        "{err}"
    );
    let mut out = ok.clone();
    out[1] = 2.5;
    let err = planner.plan(&out, &ok, GENEROUS).unwrap_err().to_string();
    assert!(
        err.contains("joint_2") && err.contains("start") && err.contains("limits"),
        "{err}"
    );
    assert!(planner.set_obstacle_points(&[[0.0; 3]], -1.0).is_err());
    let bad = PlannerConfig {
        checker: CheckerConfig {
            edge_resolution: 0.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(Planner::new(arm(), bad).is_err());
    let bad = PlannerConfig {
        timing: TimingConfig {
            accelerations: Some(vec![1.0; 5]),
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(Planner::new(arm(), bad).is_err());
    let err = planner
        .solve_ik(&ok, "no_such_link", &Pose::identity())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no_such_link") && err.contains("tool0"),
        "{err}"
    );
}

#[test]
fn the_sphere_check_is_conservative_against_the_exact_check() {
    // Wherever the exact shapes come within the inflation of a point (or touch the scene or
    // themselves), the sphere check must say invalid too.
    let model = arm();
    let set = reflex_arm6_set(1);
    let mut checker = default_checker(&model);
    checker.set_scene(&set.scene);
    checker
        .set_obstacles(&[ObstacleGroup {
            points: &set.cloud,
            inflation: set.inflation,
        }])
        .unwrap();
    let mut rng = Rng::new(99);
    let (mut exact_bad, mut fast_bad) = (0, 0);
    let mut poses = model.pose_buffer();
    let collider = RobotCollider::new(&model, &DisabledPairs::none());
    for _ in 0..400 {
        let q: Vec<f64> = model
            .independent_joints()
            .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
            .collect();
        let fast = checker.valid(&q);
        let exact = checker.valid_exact(&q);
        // The exact check against an independent oracle.
        model.forward_kinematics(&q, &mut poses).unwrap();
        let d = reference::link_distances(&model, &poses, &set.cloud);
        let oracle = d.iter().all(|d| *d > set.inflation as f64)
            && collider.self_collision(&model, &poses).is_none()
            && collider
                .scene_collision(&model, &poses, &set.scene, 0.0)
                .is_none();
        assert_eq!(
            exact, oracle,
            "exact check disagrees with the oracle at {q:?}"
        );
        if !exact {
            exact_bad += 1;
            assert!(
                !fast,
                "the sphere check passed a colliding configuration {q:?}"
            );
        }
        fast_bad += !fast as usize;
    }
    assert!(
        exact_bad > 20,
        "the sample hits obstacles often enough to mean something ({exact_bad})"
    );
    // Conservative, but not absurdly so.
    assert!(fast_bad < exact_bad * 2 + 40, "{fast_bad} vs {exact_bad}");
}

#[test]
fn predicted_motion_inflates_a_moving_cluster() {
    let model = arm();
    let q = vec![0.0; 6];
    // Tool at about (0.5, 0, 0.75); a point 0.2 m above the forearm's end.
    let point = [[0.45f32, 0.0, 0.95]];
    let mut planner = Planner::new(model, PlannerConfig::default()).unwrap();
    planner
        .set_obstacle_groups(&[ObstacleGroup::moving(&point, 0.05, 0.0, 0.5)])
        .unwrap();
    assert!(
        planner.is_valid(&q).unwrap(),
        "still, 0.05 m clearance: clear"
    );
    planner
        .set_obstacle_groups(&[ObstacleGroup::moving(&point, 0.05, 0.5, 0.5)])
        .unwrap();
    assert!(
        !planner.is_valid(&q).unwrap(),
        "0.5 m/s over 0.5 s can reach the arm"
    );
}

fn ik_round_trip(model: &RobotModel, link: &str, cases: usize, seed: u64) {
    let (lower, upper) = super::ik::sampling_bounds(model);
    let mut rng = Rng::new(seed);
    let mut poses = model.pose_buffer();
    let link_index = model.link_index(link).unwrap();
    let base = pose_from_xyz_rpy([0.1, -0.2, 0.3], [0.0, 0.0, 0.4]);
    let config = IkConfig::default();
    for c in 0..cases {
        // Stay a little inside the limits so targets are not on a limit.
        let q_true: Vec<f64> = lower
            .iter()
            .zip(&upper)
            .map(|(l, u)| rng.uniform(l + 0.05 * (u - l), u - 0.05 * (u - l)))
            .collect();
        model
            .forward_kinematics_from(&base, &q_true, &mut poses)
            .unwrap();
        let target = poses[link_index];
        // Seed from a different configuration: the middle of the limits.
        let mid: Vec<f64> = lower
            .iter()
            .zip(&upper)
            .map(|(l, u)| 0.5 * (l + u))
            .collect();
        let sol = solve_ik(model, &base, link, &target, &[&mid], &config)
            .unwrap_or_else(|e| panic!("case {c}: {e}"));
        model
            .check_positions(&sol.q)
            .expect("IK solutions respect the joint limits");
        model
            .forward_kinematics_from(&base, &sol.q, &mut poses)
            .unwrap();
        let got = poses[link_index];
        let dp = (got.translation.vector - target.translation.vector).norm();
        let dr = got.rotation.angle_to(&target.rotation);
        assert!(
            dp < 1e-4 && dr < 1e-4,
            "case {c}: position error {dp} m, rotation error {dr} rad"
        );
    }
}

#[test]
fn ik_reproduces_poses_on_reflex_arm6() {
    ik_round_trip(&arm(), "tool0", 30, 1);
    // An unreachable pose fails with a clear message, not a hang.
    let model = arm();
    let far = pose_from_xyz_rpy([5.0, 0.0, 0.0], [0.0; 3]);
    let config = IkConfig {
        random_seeds: 4,
        ..Default::default()
    };
    let err = solve_ik(&model, &Pose::identity(), "tool0", &far, &[], &config)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("tool0") && err.contains("out of reach"),
        "{err}"
    );
}

#[test]
fn cartesian_goals_plan_through_ik() {
    let model = arm();
    let set = reflex_arm6_set(1);
    let mut planner = planner_for(model.clone(), &set, PlannerConfig::default());
    let p = &set.problems[0];
    let mut poses = model.pose_buffer();
    model.forward_kinematics(&p.goal, &mut poses).unwrap();
    let tool = model.link_index("tool0").unwrap();
    let target = poses[tool];
    let path = planner
        .plan_to_pose(&p.start, "tool0", &target, GENEROUS)
        .unwrap();
    let last = path.waypoints.last().unwrap();
    model.forward_kinematics(last, &mut poses).unwrap();
    assert!((poses[tool].translation.vector - target.translation.vector).norm() < 1e-4);
    assert!(poses[tool].rotation.angle_to(&target.rotation) < 1e-4);
    assert_collision_free(
        &model,
        &path.waypoints,
        &set.scene,
        &set.cloud,
        set.inflation as f64,
    );
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn ik_reproduces_poses_on_ur5_and_panda() {
    let ur5 = shared_model("example-robot-data/robots/ur_description/urdf/ur5_robot.urdf");
    ik_round_trip(&ur5, "tool0", 20, 2);
    let panda = shared_model("example-robot-data/robots/panda_description/urdf/panda.urdf");
    ik_round_trip(&panda, "panda_hand", 20, 3);
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn spheres_cover_the_real_meshes_and_panda_plans_with_its_srdf() {
    let ur5 = shared_model("example-robot-data/robots/ur_description/urdf/ur5_robot.urdf");
    super::spheres::tests::assert_conservative(&ur5);
    let panda = shared_model("example-robot-data/robots/panda_description/urdf/panda.urdf");
    super::spheres::tests::assert_conservative(&panda);
    let srdf = shared_robots().join("example-robot-data/robots/panda_description/srdf/panda.srdf");
    let disabled = DisabledPairs::from_srdf_file(&srdf, &panda).unwrap();
    let config = PlannerConfig {
        disabled_pairs: disabled.clone(),
        ..Default::default()
    };
    let mut planner = Planner::new(panda.clone(), config).unwrap();
    let cloud = super::problems::box_surface_cloud([0.45, 0.0, 0.45], [0.06, 0.25, 0.06], 5000, 1);
    planner.set_obstacle_points(&cloud, 0.02).unwrap();
    let start = vec![-1.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8, 0.02];
    let goal = vec![1.0, 0.3, 0.0, -1.8, 0.0, 2.0, 0.8, 0.02];
    let path = planner.plan(&start, &goal, GENEROUS).unwrap();
    assert_eq!(path.waypoints.last().unwrap(), &goal);
    // Exact check with the SRDF pairs.
    let collider = RobotCollider::new(&panda, &disabled);
    let mut poses = panda.pose_buffer();
    for w in path.waypoints.windows(2) {
        for i in 0..=200 {
            let t = i as f64 / 200.0;
            let q: Vec<f64> = w[0]
                .iter()
                .zip(&w[1])
                .map(|(a, b)| a + (b - a) * t)
                .collect();
            panda.forward_kinematics(&q, &mut poses).unwrap();
            assert_eq!(collider.self_collision(&panda, &poses), None);
            let d = reference::link_distances(&panda, &poses, &cloud);
            assert!(d.iter().all(|d| *d > 0.02));
        }
    }
    let _ = Vector3::<f64>::zeros();
}

#[test]
fn sphere_self_collision_is_conservative_against_exact_parry() {
    let model = arm();
    let collider = RobotCollider::new(&model, &DisabledPairs::none());
    let mut checker = default_checker(&model);
    let mut poses = model.pose_buffer();
    let mut rng = Rng::new(17);
    let mut exact_hits = 0;
    for _ in 0..3000 {
        let q: Vec<f64> = model
            .independent_joints()
            .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
            .collect();
        model.forward_kinematics(&q, &mut poses).unwrap();
        if collider.self_collision(&model, &poses).is_some() {
            exact_hits += 1;
            assert!(
                checker.self_collision_spheres(&q).is_some(),
                "spheres missed a self-collision at {q:?}"
            );
            assert!(!checker.valid(&q) && !checker.valid_exact(&q));
        }
    }
    assert!(
        exact_hits > 10,
        "the sample folds the arm often enough ({exact_hits})"
    );
}

/// Smallest exact distance from the robot's shapes at `q` to the points.
fn min_point_distance(model: &RobotModel, q: &[f64], cloud: &[[f32; 3]]) -> f64 {
    let mut poses = model.pose_buffer();
    model.forward_kinematics(q, &mut poses).unwrap();
    reference::link_distances(model, &poses, cloud)
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

/// The origin of the wrist link (`link_5`) at `q`.
fn wrist_position(model: &RobotModel, q: &[f64]) -> Vector3<f64> {
    let mut poses = model.pose_buffer();
    model.forward_kinematics(q, &mut poses).unwrap();
    poses[model.link_index("link_5").unwrap()]
        .translation
        .vector
}

/// Twenty points in a 1 cm ring, 1 cm above the first point straight above the wrist at
/// `start` that is farther than `gap` from the exact shapes (2 mm steps up to 0.5 m).
fn cluster_above_wrist(model: &RobotModel, start: &[f64], gap: f64) -> Vec<[f32; 3]> {
    let wrist = wrist_position(model, start);
    let mut z = wrist.z;
    while z < wrist.z + 0.5 {
        let p = [wrist.x as f32, wrist.y as f32, z as f32];
        if min_point_distance(model, start, &[p]) > gap {
            return (0..20)
                .map(|k| {
                    let a = k as f32 * 0.3;
                    [p[0] + 0.01 * a.cos(), p[1] + 0.01 * a.sin(), p[2] + 0.01]
                })
                .collect();
        }
        z += 0.002;
    }
    Vec::new()
}

#[test]
fn a_start_inside_the_clearance_escapes_and_an_exact_contact_is_refused() {
    let model = arm();
    let start = vec![0.0, 0.3, 0.6, 0.0, 0.4, 0.0];
    let goal = vec![1.2, 0.3, 0.6, 0.0, 0.4, 0.0];
    // A small cluster above the wrist, 2 cm from the exact shapes; inflation 5 cm.
    let cluster = cluster_above_wrist(&model, &start, 0.02);
    assert!(!cluster.is_empty());
    let d0 = min_point_distance(&model, &start, &cluster);
    assert!(d0 > 0.015 && d0 < 0.04, "{d0}");
    let inflation = 0.05;
    let mut planner = Planner::new(model.clone(), PlannerConfig::default()).unwrap();
    planner.set_obstacle_points(&cluster, inflation).unwrap();
    assert!(
        !planner.is_valid(&start).unwrap(),
        "the start is within the inflation"
    );
    let path = planner.plan(&start, &goal, GENEROUS).unwrap();
    assert!(path.stats.start_relief > 0.0);
    assert_eq!(path.waypoints[0], start);
    assert_eq!(path.waypoints.last().unwrap(), &goal);
    assert!(path.waypoints.len() >= 3, "an escape edge, then the path");
    assert_eq!(path.stats.escape_waypoints, 1, "one straight escape edge");
    let exit = &path.waypoints[1];
    assert!(
        planner.is_valid(exit).unwrap(),
        "the escape ends outside the clearance"
    );
    // Along the escape the robot never comes closer to the points than at the start.
    for i in 0..=100 {
        let t = i as f64 / 100.0;
        let q: Vec<f64> = start
            .iter()
            .zip(exit)
            .map(|(a, b)| a + (b - a) * t)
            .collect();
        let d = min_point_distance(&model, &q, &cluster);
        assert!(
            d >= d0 - 1e-4,
            "closer than the start ({d} < {d0}) at t = {t}"
        );
    }
    assert!(min_point_distance(&model, exit, &cluster) > inflation as f64);
    // After the escape: the full clearance everywhere.
    assert_collision_free(
        &model,
        &path.waypoints[1..],
        &[],
        &cluster,
        inflation as f64,
    );
    // Without the tolerance the same start is refused.
    let mut strict = Planner::new(
        model.clone(),
        PlannerConfig {
            start_tolerance: false,
            ..Default::default()
        },
    )
    .unwrap();
    strict.set_obstacle_points(&cluster, inflation).unwrap();
    assert!(matches!(
        strict.plan(&start, &goal, GENEROUS),
        Err(CoreError::ConfigurationInCollision { which: "start", .. })
    ));
    // A point inside the exact shapes: refused with the tolerance on.
    let wrist = wrist_position(&model, &start);
    let inside = [[wrist.x as f32, wrist.y as f32, wrist.z as f32]];
    planner.set_obstacle_points(&inside, 0.0).unwrap();
    match planner.plan(&start, &goal, GENEROUS) {
        Err(CoreError::ConfigurationInCollision {
            which: "start",
            detail,
        }) => {
            assert!(detail.contains("link"), "{detail}")
        }
        other => panic!("expected a start collision, got {other:?}"),
    }
}

#[test]
fn a_start_deep_inside_the_clearance_escapes_by_descent_never_closer() {
    // The same cluster above the wrist, 1 cm from the exact shapes, with a 15 cm inflation:
    // no straight move of the first escape gets out, the descent does.
    let model = arm();
    let start = vec![0.0, 0.3, 0.6, 0.0, 0.4, 0.0];
    let goal = vec![1.2, 0.3, 0.6, 0.0, 0.4, 0.0];
    let cluster = cluster_above_wrist(&model, &start, 0.01);
    let d0 = min_point_distance(&model, &start, &cluster);
    assert!(d0 > 0.005 && d0 < 0.03, "{d0}");
    let inflation = 0.15;
    let mut planner = Planner::new(model.clone(), PlannerConfig::default()).unwrap();
    planner.set_obstacle_points(&cluster, inflation).unwrap();
    let path = planner.plan(&start, &goal, GENEROUS).unwrap();
    let e = path.stats.escape_waypoints;
    assert!(e > 1, "a chain of escape edges, got {e}");
    assert_eq!(path.waypoints[0], start);
    assert_eq!(path.waypoints.last().unwrap(), &goal);
    let exit = &path.waypoints[e];
    assert!(planner.is_valid(exit).unwrap(), "the escape ends outside");
    for w in &path.waypoints[1..e] {
        assert!(
            !planner.is_valid(w).unwrap(),
            "only the last escape waypoint is outside"
        );
    }
    // Along the whole escape the robot never comes closer to the points than at the start.
    for edge in path.waypoints[..=e].windows(2) {
        for i in 0..=50 {
            let t = i as f64 / 50.0;
            let q: Vec<f64> = edge[0]
                .iter()
                .zip(&edge[1])
                .map(|(a, b)| a + (b - a) * t)
                .collect();
            let d = min_point_distance(&model, &q, &cluster);
            assert!(d >= d0 - 1e-4, "closer than the start ({d} < {d0})");
        }
    }
    assert_collision_free(
        &model,
        &path.waypoints[e..],
        &[],
        &cluster,
        inflation as f64,
    );
    // Deterministic for the seed.
    let again = planner.plan(&start, &goal, GENEROUS).unwrap();
    assert_eq!(again.waypoints, path.waypoints);
}

#[test]
fn pairs_dropped_from_the_planning_self_test_never_come_close() {
    // The base and the upper arm cannot meet within the limits; sampled configurations
    // confirm every dropped pair stays farther than the edge resolution under parry.
    let model = arm();
    let mut checker = default_checker(&model);
    let all = checker.self_pairs().to_vec();
    let kept = checker.planning_self_pairs().to_vec();
    let base = model.link_index("base_link").unwrap();
    let upper = model.link_index("link_2").unwrap();
    assert!(!kept.contains(&(base, upper)) && all.contains(&(base, upper)));
    assert!(kept.len() < all.len());
    let dropped: Vec<_> = all.iter().filter(|p| !kept.contains(p)).copied().collect();
    let mut rng = Rng::new(17);
    let gap = checker.config().edge_resolution as f32;
    for _ in 0..3000 {
        let q: Vec<f64> = model
            .independent_joints()
            .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
            .collect();
        for &(a, b) in &dropped {
            assert_eq!(checker.pair_closer_than_exact(&q, a, b, gap), Some(false));
        }
    }
}

#[test]
fn the_planning_check_answers_as_its_plain_reading_whatever_the_order() {
    // `valid` runs its tests in an order that follows the last failure and answers at once
    // when a link that never moves is within the points' inflation (found when the points
    // come); `explain` reads every fine sphere of every link against the points, then runs
    // the scene and pair tests in a fixed order. They must agree everywhere, also with a
    // cloud beside the base (every configuration fails) and once a relief lets the base go.
    // (The scene's lane test is checked against the one-sphere test in `checker`.)
    let model = arm();
    let set = reflex_arm6_set(1);
    let mut checker = default_checker(&model);
    checker.set_scene(&set.scene);
    // A ring 2 cm beyond the base's spheres (padding included), halfway up the base.
    let reach = checker.spheres().links()[0]
        .spheres
        .iter()
        .map(|s| s.center.xy().norm() + s.radius)
        .fold(0.0, f64::max) as f32
        + checker.config().edge_resolution as f32;
    let beside_base: Vec<[f32; 3]> = (0..400)
        .map(|i| {
            let a = i as f32 * std::f32::consts::TAU / 400.0;
            [(reach + 0.02) * a.cos(), (reach + 0.02) * a.sin(), 0.075]
        })
        .collect();
    let mut rng = Rng::new(17);
    let mut q_of = || -> Vec<f64> {
        model
            .independent_joints()
            .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
            .collect()
    };
    for (cloud, inflation, relief, expect_all_fail, every_test_fails) in [
        (&set.cloud, set.inflation, 0.0, false, true),
        (&beside_base, 0.05, 0.0, true, false),
        (&beside_base, 0.05, 0.05, false, false),
    ] {
        checker
            .set_obstacles(&[ObstacleGroup {
                points: cloud,
                inflation,
            }])
            .unwrap();
        checker.set_point_relief(relief);
        let (mut valid, mut failures) = (0, [0usize; 3]);
        for _ in 0..3000 {
            let q = q_of();
            let fast = checker.valid(&q);
            let why = checker.explain(&q, true);
            assert_eq!(fast, why.is_none(), "at {q:?}: {why:?}");
            valid += fast as usize;
            if let Some(why) = why {
                let kind = if why.contains("obstacle point") {
                    0
                } else if why.contains("scene shape") {
                    1
                } else {
                    2
                };
                failures[kind] += 1;
            }
        }
        if expect_all_fail {
            assert_eq!(valid, 0, "the base is within the inflation");
        } else {
            assert!(
                valid > 300,
                "{valid} valid of 3000, relief {relief}: {failures:?}"
            );
        }
        if every_test_fails {
            // Each test failed somewhere, so each order was taken.
            assert!(failures.iter().all(|&n| n > 0), "{failures:?}");
        }
    }
}

/// A mesh link near a box it does not touch: the UR5 of assets/robots on its table at
/// ur5_bin_picking's pick pose, its upper arm 2.9 cm above the table top. The box bounding
/// that link's hull dips into the table there: the planning check must ask parry, not refuse
/// the pose (it refused the pick, so no replan could reach it).
#[test]
fn a_mesh_link_near_a_box_is_judged_by_its_hull_not_its_bounding_box() {
    use crate::robot::{LoadOptions, PackageRoots};
    let assets = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots");
    let ur = assets.join("example-robot-data/robots/ur_description");
    let options = LoadOptions {
        package_roots: PackageRoots::new([assets.clone()]),
        ..Default::default()
    };
    let model = RobotModel::from_urdf_file(&ur.join("urdf/ur5_robot.urdf"), &options).unwrap();
    let pairs = DisabledPairs::from_srdf_file(&ur.join("srdf/ur5.srdf"), &model).unwrap();
    // ur5_bin_picking's table, in the robot's base frame (the base stands on its top).
    let table = SceneShape {
        name: "table".into(),
        pose: Pose::translation(0.35, 0.0, -0.375),
        shape: parry3d::shape::SharedShape::cuboid(0.7, 0.7, 0.375),
    };
    let deg = |d: [f64; 6]| d.map(f64::to_radians).to_vec();
    let pick = deg([40.1, -45.8, 83.1, -127.3, -90.0, 0.0]);
    // The upper arm pitched down into the table.
    let through = deg([40.1, 20.0, 0.0, -90.0, -90.0, 0.0]);

    // Independent: the exact distance of the moving links (past the shoulder joint) to it.
    let collider = RobotCollider::new(&model, &pairs);
    let moving_distance = |q: &[f64]| {
        let mut poses = model.pose_buffer();
        model.forward_kinematics(q, &mut poses).unwrap();
        let shoulder = model.link_index("shoulder_link").unwrap();
        for (l, pose) in poses.iter_mut().enumerate() {
            if l < shoulder {
                *pose = Pose::translation(0.0, 0.0, 100.0);
            }
        }
        collider
            .scene_distance(&model, &poses, std::slice::from_ref(&table))
            .0
    };
    let clear = moving_distance(&pick);
    assert!(clear > 0.02, "{clear}");
    assert_eq!(moving_distance(&through), 0.0);

    let mut checker = Checker::new(model.clone().into(), &pairs, CheckerConfig::default()).unwrap();
    checker.set_scene(std::slice::from_ref(&table));
    assert!(checker.valid(&pick), "{:?}", checker.explain(&pick, true));
    assert!(checker.valid_exact(&pick));
    assert!(!checker.valid(&through));
    assert!(!checker.valid_exact(&through));
}

#[test]
#[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
fn mesh_self_pairs_answer_as_parry_along_edges_on_the_real_robots() {
    // The planning self-pair test of mesh links answers from remembered certificates
    // (the last separating axis, the boolean GJK) where it can. Walked along short random edges (so
    // that certificates carry from one configuration to the next) and at random jumps, its
    // answers must be parry's: agreement on nearly every query, and a disagreement only
    // where parry's own distance is within GJK's tolerance of the gap.
    const TOLERANCE: f32 = 0.01;
    for urdf in [
        "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
        "example-robot-data/robots/panda_description/urdf/panda.urdf",
    ] {
        let model = shared_model(urdf);
        let mut checker = default_checker(&model);
        let pairs = checker.self_pairs().to_vec();
        let gap = checker.config().edge_resolution as f32;
        let mut poses = model.pose_buffer();
        let mut rng = Rng::new(23);
        let random = |rng: &mut Rng| -> Vec<f64> {
            model
                .independent_joints()
                .map(|j| rng.uniform(j.limits.lower.max(-3.2), j.limits.upper.min(3.2)))
                .collect()
        };
        let (mut queries, mut agree, mut hits) = (0usize, 0usize, 0usize);
        for _ in 0..150 {
            let a = random(&mut rng);
            let b = random(&mut rng);
            for step in 0..12 {
                let t = step as f64 / 400.0;
                let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + (y - x) * t).collect();
                model.forward_kinematics(&q, &mut poses).unwrap();
                for &(la, lb) in &pairs {
                    let answer = checker.pair_closer_than(&q, la, lb, gap).unwrap();
                    let mut distance = f32::INFINITY;
                    for sa in &model.links()[la].shapes {
                        for sb in &model.links()[lb].shapes {
                            let d = parry3d::query::distance(
                                &sa.parry_pose(&poses[la]),
                                sa.shape.as_ref(),
                                &sb.parry_pose(&poses[lb]),
                                sb.shape.as_ref(),
                            )
                            .unwrap();
                            distance = distance.min(d.distance);
                        }
                    }
                    queries += 1;
                    hits += answer as usize;
                    if answer == (distance <= gap) {
                        agree += 1;
                    } else {
                        assert!(
                            (distance - gap).abs() <= TOLERANCE,
                            "{urdf}: pair {la}-{lb} at {q:?}: answered {answer}, parry's distance {distance}"
                        );
                    }
                }
            }
        }
        eprintln!("{urdf}: {agree} of {queries} answers agree with parry, {hits} contacts");
        assert!(
            hits > 0 && hits < queries,
            "{urdf}: both answers occur ({hits} of {queries})"
        );
        assert!(
            agree as f64 >= 0.99 * queries as f64,
            "{urdf}: {agree} of {queries} answers agree with parry"
        );
    }
}
