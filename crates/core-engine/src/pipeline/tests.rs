//! The pipeline end to end on the synthetic bin-picking cell, scored with the renderer's
//! labels (ground truth) and the brute-force detection oracle.

use super::bench_scene::{ARM_JOINTS, BinPickingScene, INTRUDER_LABEL};
use super::*;
use crate::collision::{Verdict, reference};
use crate::sensing::virtual_camera::DepthFrame;

fn setup(method: StaticMethod) -> (BinPickingScene, Pipeline, DepthFrame) {
    let mut cell = BinPickingScene::new(BinPickingScene::arm().unwrap(), 256, 212).unwrap();
    let config = PipelineConfig {
        static_method: method,
        ..Default::default()
    };
    let mut pipeline = Pipeline::new(cell.model.clone(), Pose::identity(), config).unwrap();
    pipeline.set_joint_positions(&ARM_JOINTS).unwrap();
    let camera = pipeline
        .add_camera(*cell.camera.projector().model(), cell.camera_pose())
        .unwrap();
    let mut frame = DepthFrame::new(cell.camera.projector().model());
    cell.render(&mut frame).unwrap();
    pipeline.capture_baseline(camera, &[&frame.depth]).unwrap();
    (cell, pipeline, frame)
}

#[test]
fn an_empty_cell_is_clear_and_an_intruder_is_found_with_every_method() {
    for method in [
        StaticMethod::Voxel,
        StaticMethod::KdTree,
        StaticMethod::Pixel,
        StaticMethod::Reference,
    ] {
        let (mut cell, mut pipeline, mut frame) = setup(method);
        let quiet = pipeline.process(0, &frame.depth).unwrap();
        assert_eq!(
            quiet.obstacle_points, 0,
            "{method}: the baseline itself has no obstacle"
        );
        assert_eq!(quiet.detection.verdict, Verdict::Clear);
        assert!(
            quiet.points_generated > 20_000,
            "{method}: {}",
            quiet.points_generated
        );
        assert!(
            quiet.after_robot_filter < quiet.points_generated,
            "the arm is in view"
        );

        cell.set_intruder(true);
        cell.render(&mut frame).unwrap();
        let report = pipeline.process(0, &frame.depth).unwrap();
        let box_pixels = frame
            .labels
            .iter()
            .filter(|&&l| l == INTRUDER_LABEL)
            .count();
        assert!(box_pixels > 500, "the box is in view ({box_pixels} pixels)");
        // Every obstacle point is a box pixel (no leaks) and most box pixels survive.
        let obstacles = pipeline.obstacle_points();
        for &pixel in &obstacles.pixels {
            assert_eq!(
                frame.labels[pixel as usize], INTRUDER_LABEL,
                "{method}: pixel {pixel} leaked"
            );
        }
        assert!(
            report.obstacle_points as f64 > 0.9 * box_pixels as f64,
            "{method}: {} of {box_pixels} box points kept",
            report.obstacle_points
        );
        assert_eq!(report.clusters, 1);
        // The distance is the brute-force distance from the arm to those points.
        let oracle =
            reference::link_distances(pipeline.model(), pipeline.link_poses(), &obstacles.points);
        let best = oracle.iter().copied().fold(f64::INFINITY, f64::min);
        if best <= pipeline.config().detection.horizon {
            assert!(
                (report.detection.min_distance - best).abs() < 1e-5,
                "{method}"
            );
        }
        // Each stage only removes points, in the order the stages ran.
        let (first, second) = if report.static_first {
            (report.after_static_filter, report.after_robot_filter)
        } else {
            (report.after_robot_filter, report.after_static_filter)
        };
        assert_eq!(report.static_first, method == StaticMethod::Pixel);
        assert!(
            report.points_generated >= first && first >= second && second >= report.obstacle_points
        );
    }
}

#[test]
fn a_box_touching_the_arm_is_a_near_miss_or_collision_and_far_away_it_is_clear() {
    let (mut cell, mut pipeline, mut frame) = setup(StaticMethod::Voxel);
    let mut poses = pipeline.model().pose_buffer();
    pipeline
        .model()
        .forward_kinematics(&ARM_JOINTS, &mut poses)
        .unwrap();
    let wrist = poses[pipeline.model().link_index("link_5").unwrap()]
        .translation
        .vector;
    // A box whose top face is 5 cm below the wrist sphere's bottom.
    cell.set_intruder(true);
    cell.move_intruder([wrist.x, wrist.y, wrist.z - 0.07 - 0.05 - 0.15]);
    cell.render(&mut frame).unwrap();
    let near = pipeline.process(0, &frame.depth).unwrap();
    assert!(near.obstacle_points > 0);
    assert_ne!(
        near.detection.verdict,
        Verdict::Clear,
        "{:?}",
        near.detection.min_distance
    );
    assert!(near.detection.min_distance < 0.1);

    cell.move_intruder([-0.6, 0.9, 0.15]);
    cell.render(&mut frame).unwrap();
    let far = pipeline.process(0, &frame.depth).unwrap();
    assert!(far.obstacle_points > 0, "the box is still seen");
    assert_eq!(far.detection.verdict, Verdict::Clear);
}

#[test]
fn bad_calls_are_errors() {
    let (_cell, mut pipeline, frame) = setup(StaticMethod::Voxel);
    assert!(pipeline.process(1, &frame.depth).is_err(), "unknown camera");
    assert!(
        pipeline.process(0, &frame.depth[1..]).is_err(),
        "wrong length"
    );
    assert!(pipeline.set_joint_positions(&[0.0; 5]).is_err());
    assert!(
        pipeline
            .set_joint_positions(&[9.0, 0.0, 0.0, 0.0, 0.0, 0.0])
            .is_err()
    );
    assert_eq!(
        pipeline.joint_positions(),
        &ARM_JOINTS,
        "a refused state changes nothing"
    );
    let model = CameraModel::kinect_v2();
    let id = pipeline.add_camera(model, Pose::identity()).unwrap();
    let err = pipeline
        .process(id, &vec![1.0; model.pixel_count()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("no static baseline"), "{err}");
}

#[test]
fn the_same_joints_again_keep_the_answer_and_a_changed_filter_is_still_applied() {
    let (_cell, mut pipeline, frame) = setup(StaticMethod::Voxel);
    let before = pipeline.process(0, &frame.depth).unwrap();
    // The same vector again (as a controller sets it per joint state): the same answer.
    pipeline.set_joint_positions(&ARM_JOINTS).unwrap();
    let again = pipeline.process(0, &frame.depth).unwrap();
    assert_eq!(again.after_robot_filter, before.after_robot_filter);
    assert_eq!(again.obstacle_points, before.obstacle_points);
    // A wider padding through `robot_filter_mut`, then the same joints: the padding counts
    // (more points fall inside the padded robot), though the joints did not change.
    pipeline.robot_filter_mut().set_padding(0.15).unwrap();
    pipeline.set_joint_positions(&ARM_JOINTS).unwrap();
    let wider = pipeline.process(0, &frame.depth).unwrap();
    assert!(
        wider.after_robot_filter < before.after_robot_filter,
        "padding 0.15 m keeps {} points, the default {}",
        wider.after_robot_filter,
        before.after_robot_filter
    );
    // Other joints still move the robot (nothing is stuck at the first vector).
    let mut moved = ARM_JOINTS;
    moved[0] += 0.5;
    pipeline.set_joint_positions(&moved).unwrap();
    let elsewhere = pipeline.process(0, &frame.depth).unwrap();
    assert_ne!(elsewhere.after_robot_filter, wider.after_robot_filter);
}

/// A baseline taken at one pose holds nothing where the robot stood (it is masked): once the
/// robot moves, what it hid is seen and taken for an obstacle. A view at the new pose fills
/// those pixels, for every method, and a box that enters the cell is still found.
#[test]
fn a_baseline_view_at_another_pose_fills_what_the_robot_hid() {
    const OTHER: [f64; 6] = [1.2, -0.3, 0.9, 0.0, -0.4, 0.0];
    for method in [
        StaticMethod::Voxel,
        StaticMethod::KdTree,
        StaticMethod::Pixel,
        StaticMethod::Reference,
    ] {
        let (_cell, mut pipeline, frame_a) = setup(method);
        let mut cell_b =
            BinPickingScene::with_robot(BinPickingScene::arm().unwrap(), &OTHER, 256, 212).unwrap();
        let mut frame_b = DepthFrame::new(cell_b.camera.projector().model());
        cell_b.render(&mut frame_b).unwrap();

        pipeline.set_joint_positions(&OTHER).unwrap();
        let one_view = pipeline.process(0, &frame_b.depth).unwrap();
        assert!(
            one_view.obstacle_points > 100,
            "{method}: what the arm hid at the first pose is seen ({} points)",
            one_view.obstacle_points
        );
        assert_eq!(pipeline.baseline_views(0).unwrap(), 1);

        pipeline.add_baseline_view(0, &[&frame_b.depth]).unwrap();
        assert_eq!(pipeline.baseline_views(0).unwrap(), 2);
        let two_views = pipeline.process(0, &frame_b.depth).unwrap();
        assert_eq!(two_views.obstacle_points, 0, "{method}: at the second pose");
        pipeline.set_joint_positions(&ARM_JOINTS).unwrap();
        let first = pipeline.process(0, &frame_a.depth).unwrap();
        assert_eq!(first.obstacle_points, 0, "{method}: back at the first pose");

        cell_b.move_intruder([0.25, -0.2, 0.2]);
        cell_b.set_intruder(true);
        cell_b.render(&mut frame_b).unwrap();
        pipeline.set_joint_positions(&OTHER).unwrap();
        let intruder = pipeline.process(0, &frame_b.depth).unwrap();
        assert!(
            intruder.obstacle_points > 200,
            "{method}: the box is found ({} points)",
            intruder.obstacle_points
        );
        // Refused views keep the baseline.
        assert!(pipeline.add_baseline_view(0, &[]).is_err());
        assert!(
            pipeline
                .add_baseline_view(0, &[&frame_b.depth[1..]])
                .is_err()
        );
        assert!(pipeline.add_baseline_view(3, &[&frame_b.depth]).is_err());
        assert_eq!(pipeline.baseline_views(0).unwrap(), 2);
    }
}
