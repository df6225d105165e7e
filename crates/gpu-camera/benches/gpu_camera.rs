//! The GPU depth camera on the synthetic bin-picking cell, beside `reflex-core`'s `camera`
//! bench of the CPU ray caster: a frame with Kinect v2 noise (draw, read back, noise) for the
//! project's arm and the UR5 and Panda meshes at 512 x 424 and 1280 x 720, on the first
//! adapter wgpu finds (lavapipe on a machine without a GPU).
//! `cargo bench -p reflex-gpu --bench gpu_camera`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use reflex_core::pipeline::bench_scene::{BenchRobot, BinPickingScene};
use reflex_core::sensing::NoiseModel;
use reflex_core::sensing::virtual_camera::{DepthFrame, DepthRenderer, KinectNoise};
use reflex_gpu::{GpuCamera, GpuContext};

fn gpu_camera(c: &mut Criterion) {
    let context = match GpuContext::new() {
        Ok(context) => context,
        Err(e) => {
            eprintln!("gpu_camera: nothing measured: {e}");
            return;
        }
    };
    eprintln!("gpu_camera: adapter {}", context.adapter());
    let robots = BenchRobot::shipped(&BenchRobot::assets_dir()).unwrap();
    for robot in &robots {
        for (w, h) in [(512u32, 424u32), (1280, 720)] {
            let mut cell =
                BinPickingScene::with_robot(robot.model.clone(), &robot.joints, w, h).unwrap();
            cell.set_intruder(true);
            let model = *cell.camera.projector().model();
            let noise = NoiseModel::KinectV2(KinectNoise::default());
            let mut camera =
                GpuCamera::new(context.clone(), model, cell.camera_pose(), noise).unwrap();
            let mut frame = DepthFrame::new(&model);
            camera.render(&cell.scene, 0, &mut frame).unwrap();
            let mut group = c.benchmark_group(format!("gpu_camera_{}_{w}x{h}", robot.name));
            group
                .sample_size(20)
                .measurement_time(Duration::from_secs(3))
                .warm_up_time(Duration::from_millis(500));
            group.throughput(Throughput::Elements((w * h) as u64));
            let mut seed = 0u64;
            group.bench_function("frame_kinect_noise", |b| {
                b.iter(|| {
                    seed += 1;
                    camera
                        .render(black_box(&cell.scene), seed, &mut frame)
                        .unwrap()
                })
            });
            group.finish();
        }
    }
}

criterion_group!(benches, gpu_camera);
criterion_main!(benches);
