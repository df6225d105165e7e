//! The perception pipeline stage by stage and whole, on the synthetic bin-picking cell (the
//! robot reaching towards the bin, one 0.3 m box intruding): the project's arm at 512 x 424
//! and 1280 x 720, the UR5 and the Panda (real meshes) at 512 x 424. Single thread. `cargo bench -p reflex-core --bench pipeline`; `reflex bench` prints the
//! same stages as one table with the O(N x M) reference.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use reflex_core::Pose;
use reflex_core::collision::{
    ClusterFilter, ClusterParams, Detection, DetectionParams, PointDetector,
};
use reflex_core::filtering::{
    RobotFilter, RobotFilterParams, StaticFilter, StaticFilterConfig, StaticMethod,
};
use reflex_core::pipeline::bench_scene::{BenchRobot, BinPickingScene};
use reflex_core::pipeline::{Pipeline, PipelineConfig};
use reflex_core::sensing::PointCloud;
use reflex_core::sensing::virtual_camera::DepthFrame;

fn stages(c: &mut Criterion) {
    let robots = BenchRobot::shipped(&BenchRobot::assets_dir()).unwrap();
    let mut runs = vec![(&robots[0], 1280u32, 720u32)];
    runs.extend(robots.iter().map(|r| (r, 512, 424)));
    for (robot, w, h) in runs {
        let joints = &robot.joints;
        let mut cell = BinPickingScene::with_robot(robot.model.clone(), joints, w, h).unwrap();
        let mut empty = DepthFrame::new(cell.camera.projector().model());
        cell.render(&mut empty).unwrap();
        cell.set_intruder(true);
        let mut frame = DepthFrame::new(cell.camera.projector().model());
        cell.render(&mut frame).unwrap();
        let projector = cell.camera.projector().clone();
        let model = cell.model.clone();
        let mut poses = model.pose_buffer();
        model.forward_kinematics(joints, &mut poses).unwrap();

        let mut group = c.benchmark_group(format!("pipeline_{}_{w}x{h}", robot.name));
        group
            .sample_size(20)
            .measurement_time(Duration::from_secs(2))
            .warm_up_time(Duration::from_millis(500));
        group.throughput(Throughput::Elements((w * h) as u64));

        let mut generated = PointCloud::default();
        group.bench_function("generate", |b| {
            b.iter(|| {
                projector
                    .project(black_box(&frame.depth), &mut generated)
                    .unwrap()
            })
        });

        let mut robot = RobotFilter::new(RobotFilterParams::default()).unwrap();
        robot.update(&model, &poses).unwrap();
        let mut after_robot = PointCloud::default();
        group.bench_function("robot_filter_exact", |b| {
            b.iter(|| robot.filter(black_box(&generated), projector.origin(), &mut after_robot))
        });

        let mut after_static = PointCloud::default();
        for method in [StaticMethod::Pixel, StaticMethod::Voxel] {
            let mut filter = StaticFilter::new(method, StaticFilterConfig::default()).unwrap();
            filter
                .capture_baseline(&[&empty.depth], &projector)
                .unwrap();
            group.bench_function(format!("static_filter_{}", method.name()), |b| {
                b.iter(|| {
                    filter
                        .filter_frame(&frame.depth, black_box(&after_robot), &mut after_static)
                        .unwrap()
                })
            });
        }

        let mut clusters = ClusterFilter::new(ClusterParams::default()).unwrap();
        let mut obstacles = PointCloud::default();
        group.bench_function("clusters", |b| {
            b.iter(|| clusters.filter(black_box(&after_static), &mut obstacles))
        });

        let mut detector = PointDetector::new(DetectionParams::default()).unwrap();
        detector.update(&model, &poses).unwrap();
        let mut detection = Detection::default();
        group.bench_function("detect", |b| {
            b.iter(|| detector.detect(&model, black_box(&obstacles.points), &mut detection))
        });

        for method in [StaticMethod::Pixel, StaticMethod::Voxel] {
            let config = PipelineConfig {
                static_method: method,
                ..Default::default()
            };
            let mut pipeline = Pipeline::new(model.clone(), Pose::identity(), config).unwrap();
            pipeline.set_joint_positions(joints).unwrap();
            let id = pipeline
                .add_camera(*projector.model(), *projector.camera_to_world())
                .unwrap();
            pipeline.capture_baseline(id, &[&empty.depth]).unwrap();
            group.bench_function(format!("whole_{}", method.name()), |b| {
                b.iter(|| pipeline.process(id, black_box(&frame.depth)).unwrap())
            });
        }
        group.finish();
    }
}

criterion_group!(benches, stages);
criterion_main!(benches);
