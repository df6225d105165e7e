//! The CPU depth camera (ray caster) on the synthetic bin-picking cell: a frame with Kinect v2
//! noise (static image cached, the robot's links and the intruding box re-cast), and the
//! static image itself (once per camera, again when the static scene changes), for the
//! project's arm and the UR5 and Panda meshes at 512 x 424 and 1280 x 720. All cores
//! (rayon's pool: rows in parallel). `cargo bench -p reflex-core --bench camera`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use reflex_core::pipeline::bench_scene::{BenchRobot, BinPickingScene};
use reflex_core::sensing::virtual_camera::{DepthFrame, DepthRenderer, KinectNoise};
use reflex_core::sensing::{NoiseModel, RayCastCamera};

fn camera(c: &mut Criterion) {
    let robots = BenchRobot::shipped(&BenchRobot::assets_dir()).unwrap();
    for robot in &robots {
        for (w, h) in [(512u32, 424u32), (1280, 720)] {
            let mut cell =
                BinPickingScene::with_robot(robot.model.clone(), &robot.joints, w, h).unwrap();
            cell.set_intruder(true);
            let model = *cell.camera.projector().model();
            let pose = cell.camera_pose();
            let noise = NoiseModel::KinectV2(KinectNoise::default());
            let fresh = RayCastCamera::new(model, pose, noise).unwrap();
            let mut frame = DepthFrame::new(&model);

            let mut group = c.benchmark_group(format!("camera_{}_{w}x{h}", robot.name));
            group
                .sample_size(20)
                .measurement_time(Duration::from_secs(3))
                .warm_up_time(Duration::from_millis(500));
            group.throughput(Throughput::Elements((w * h) as u64));

            let mut cached = fresh.clone();
            cached.render(&cell.scene, 0, &mut frame).unwrap();
            let mut seed = 0u64;
            group.bench_function("frame_kinect_noise", |b| {
                b.iter(|| {
                    seed += 1;
                    cached
                        .render(black_box(&cell.scene), seed, &mut frame)
                        .unwrap()
                })
            });
            group.bench_function("static_image", |b| {
                b.iter_batched_ref(
                    || fresh.clone(),
                    |camera| {
                        camera
                            .render(black_box(&cell.scene), 0, &mut frame)
                            .unwrap()
                    },
                    criterion::BatchSize::LargeInput,
                )
            });
            group.finish();
        }
    }
}

criterion_group!(benches, camera);
criterion_main!(benches);
