//! The GPU camera against the CPU ray caster, pixel by pixel, on the synthetic bin-picking cell
//! (table, floor, wall, an open bin with parts, a 0.3 m box intruding) with the project's arm,
//! the UR5 and the Panda (meshes from `assets/robots`): radial depth in the report's frame and
//! planar depth in the optical frame, exact and with Kinect noise.
//!
//! Edge pixels are those whose four neighbours in either image see another body, nothing, or
//! a depth more than 5 cm away (the noise model's edge jump): there a pixel centre falls on
//! either side of an edge or a tessellated curve, and the noise model's edge dropout may go
//! either way. Everywhere else
//! the two cameras must give the same label and depths within 1 mm; hit masks may differ only
//! on edge pixels (of either image), on fewer than 0.5 % of the image.

use reflex_core::pipeline::bench_scene::{BenchRobot, BinPickingScene};
use reflex_core::sensing::virtual_camera::{DepthFrame, DepthRenderer, KinectNoise};
use reflex_core::sensing::{
    CameraModel, DepthKind, FovAxis, FrameConvention, NoiseModel, RayCastCamera,
};
use reflex_gpu::{GpuCamera, GpuContext};

const NEEDS: &str = "needs a Vulkan adapter (software: Debian's mesa-vulkan-drivers, lavapipe); .ci/run installs one and runs it with --ignored";

struct Comparison {
    both_valid: usize,
    worst_mm: f64,
    over_1mm_inside: usize,
    label_differs_inside: usize,
    mask_differs: usize,
    mask_differs_inside: usize,
    pixels: usize,
}

fn compare(cpu: (&DepthFrame, &[f32]), gpu: (&DepthFrame, &[f32])) -> Comparison {
    let ((cpu, cpu_exact), (gpu, gpu_exact)) = (cpu, gpu);
    let (w, h) = (cpu.width as usize, cpu.height as usize);
    let edge_in = |labels: &[u16], exact: &[f32], i: usize| {
        let (u, v) = (i % w, i / w);
        let (l, d) = (labels[i], exact[i]);
        let mut n = Vec::with_capacity(4);
        if u > 0 {
            n.push(i - 1);
        }
        if u + 1 < w {
            n.push(i + 1);
        }
        if v > 0 {
            n.push(i - w);
        }
        if v + 1 < h {
            n.push(i + w);
        }
        n.into_iter()
            .any(|j| labels[j] != l || !exact[j].is_finite() || (exact[j] - d).abs() > 0.05)
    };
    // An edge in either image: the noise model's dropout reads each camera's own neighbours.
    let edge = |i: usize| edge_in(&cpu.labels, cpu_exact, i) || edge_in(&gpu.labels, gpu_exact, i);
    let mut c = Comparison {
        both_valid: 0,
        worst_mm: 0.0,
        over_1mm_inside: 0,
        label_differs_inside: 0,
        mask_differs: 0,
        mask_differs_inside: 0,
        pixels: w * h,
    };
    for i in 0..w * h {
        let (a, b) = (cpu.depth[i], gpu.depth[i]);
        let inside = !edge(i);
        if (a > 0.0) != (b > 0.0) {
            c.mask_differs += 1;
            c.mask_differs_inside += inside as usize;
            continue;
        }
        if inside && cpu.labels[i] != gpu.labels[i] {
            c.label_differs_inside += 1;
        }
        if a > 0.0 {
            c.both_valid += 1;
            let mm = (a - b).abs() as f64 * 1e3;
            if inside {
                c.worst_mm = c.worst_mm.max(mm);
                c.over_1mm_inside += (mm > 1.0) as usize;
            }
        }
    }
    c
}

#[test]
#[ignore = "needs a Vulkan adapter (software: Debian's mesa-vulkan-drivers, lavapipe); .ci/run installs one and runs it with --ignored"]
fn gpu_frames_agree_with_the_cpu_ray_caster() {
    let context = GpuContext::new().unwrap_or_else(|e| panic!("{e}: this test {NEEDS}"));
    eprintln!("adapter: {}", context.adapter());
    let robots = BenchRobot::shipped(&BenchRobot::assets_dir()).unwrap();
    for robot in &robots {
        let mut cell =
            BinPickingScene::with_robot(robot.model.clone(), &robot.joints, 512, 424).unwrap();
        cell.set_intruder(true);
        let pose = cell.camera_pose();
        let radial = *cell.camera.projector().model();
        let planar = CameraModel::from_fov(
            320,
            240,
            70f64.to_radians(),
            FovAxis::Horizontal,
            DepthKind::Planar,
        )
        .unwrap()
        .with_range(0.3, 6.0)
        .unwrap()
        .with_frame(FrameConvention::Optical);
        // The optical frame looks along its Z: turn the report camera's pose to it.
        let optical_pose = pose * optical_to_report();
        let kinect = NoiseModel::KinectV2(KinectNoise::default());
        for (name, model, pose, noise) in [
            ("radial", radial, pose, NoiseModel::None),
            ("radial+noise", radial, pose, kinect),
            ("planar optical", planar, optical_pose, NoiseModel::None),
        ] {
            let mut cpu = RayCastCamera::new(model, pose, noise).unwrap();
            let mut gpu = GpuCamera::new(context.clone(), model, pose, noise).unwrap();
            let (mut a, mut b) = (DepthFrame::new(&model), DepthFrame::new(&model));
            for seed in [3, 4] {
                cpu.render(&cell.scene, seed, &mut a).unwrap();
                gpu.render(&cell.scene, seed, &mut b).unwrap();
                let c = compare((&a, cpu.exact_depth()), (&b, gpu.exact_depth()));
                let fraction = c.mask_differs as f64 / c.pixels as f64;
                eprintln!(
                    "{} {name} seed {seed}: {} px valid in both, worst {:.4} mm off edges, masks differ on {} px ({:.3} %)",
                    robot.name,
                    c.both_valid,
                    c.worst_mm,
                    c.mask_differs,
                    fraction * 100.0
                );
                assert!(
                    c.both_valid > c.pixels / 4,
                    "{}: the cell fills the image",
                    robot.name
                );
                assert_eq!(
                    c.over_1mm_inside, 0,
                    "{} {name}: worst {} mm",
                    robot.name, c.worst_mm
                );
                assert_eq!(c.label_differs_inside, 0, "{} {name}", robot.name);
                assert_eq!(c.mask_differs_inside, 0, "{} {name}", robot.name);
                assert!(fraction < 0.005, "{} {name}: {fraction}", robot.name);
            }
        }
    }
}

/// The optical frame (X right, Y down, Z forward) in the report's (X down, Y left, Z forward).
fn optical_to_report() -> reflex_core::Pose {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
    // Report axes of the optical ones: x_opt = -y_rep, y_opt = x_rep, z_opt = z_rep.
    let m = Matrix3::new(0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
    reflex_core::Pose::from_parts(nalgebra::Translation3::identity(), r)
}

#[test]
#[ignore = "needs a Vulkan adapter (software: Debian's mesa-vulkan-drivers, lavapipe); .ci/run installs one and runs it with --ignored"]
fn the_same_scene_and_seed_give_the_same_gpu_frame() {
    let context = GpuContext::new().unwrap_or_else(|e| panic!("{e}: this test {NEEDS}"));
    let mut cell = BinPickingScene::new(BinPickingScene::arm().unwrap(), 256, 212).unwrap();
    cell.set_intruder(true);
    let model = *cell.camera.projector().model();
    let noise = NoiseModel::KinectV2(KinectNoise::default());
    let mut gpu = GpuCamera::new(context, model, cell.camera_pose(), noise).unwrap();
    let (mut a, mut b, mut c) = (
        DepthFrame::new(&model),
        DepthFrame::new(&model),
        DepthFrame::new(&model),
    );
    gpu.render(&cell.scene, 9, &mut a).unwrap();
    gpu.render(&cell.scene, 9, &mut b).unwrap();
    gpu.render(&cell.scene, 10, &mut c).unwrap();
    assert_eq!(a.digest(), b.digest());
    assert_ne!(a.digest(), c.digest());
    // Moving the box moves its pixels.
    cell.move_intruder([0.3, 0.6, 0.15]);
    gpu.render(&cell.scene, 9, &mut c).unwrap();
    assert_ne!(a.labels, c.labels);
}

#[test]
#[ignore = "needs a Vulkan adapter (software: Debian's mesa-vulkan-drivers, lavapipe); .ci/run installs one and runs it with --ignored"]
fn a_shape_it_cannot_draw_is_refused_with_its_label_and_what_to_do() {
    use parry3d::math::Vec3;
    use parry3d::shape::{HalfSpace, SharedShape};
    let context = GpuContext::new().unwrap_or_else(|e| panic!("{e}: this test {NEEDS}"));
    let mut cell = BinPickingScene::new(BinPickingScene::arm().unwrap(), 64, 53).unwrap();
    let model = *cell.camera.projector().model();
    let plane = SharedShape::new(HalfSpace::new(Vec3::Z));
    cell.scene
        .add_dynamic(77, plane, reflex_core::Pose::identity())
        .unwrap();
    let mut gpu =
        GpuCamera::new(context.clone(), model, cell.camera_pose(), NoiseModel::None).unwrap();
    let mut frame = DepthFrame::new(&model);
    let e = gpu
        .render(&cell.scene, 0, &mut frame)
        .unwrap_err()
        .to_string();
    assert!(e.contains("label 77") && e.contains("CPU camera"), "{e}");
}
