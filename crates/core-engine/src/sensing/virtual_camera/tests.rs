use nalgebra::{Translation3, Vector3};
use parry3d::shape::{Ball, Cuboid, SharedShape};

use super::*;
use crate::math::{look_at, pose_from_xyz_rpy};
use crate::sensing::{DepthKind, FovAxis};

fn camera_pose() -> Pose {
    look_at(
        Vector3::new(2.0, 1.0, 1.5),
        Vector3::new(0.0, 0.0, 0.5),
        Vector3::z(),
    )
    .unwrap()
}

fn model(kind: DepthKind) -> CameraModel {
    CameraModel::from_fov(160, 120, 60f64.to_radians(), FovAxis::Horizontal, kind).unwrap()
}

/// A pose `offset` in the camera frame (axes of the camera).
fn in_camera(offset: [f64; 3]) -> Pose {
    camera_pose() * Translation3::new(offset[0], offset[1], offset[2])
}

fn cuboid(h: [f64; 3]) -> SharedShape {
    SharedShape::new(Cuboid::new(parry3d::math::Vec3::new(
        h[0] as f32,
        h[1] as f32,
        h[2] as f32,
    )))
}

/// A box whose near face is the plane z = D of the camera, half extents (hx, hy).
const D: f64 = 1.6;
const HX: f64 = 0.3;
const HY: f64 = 0.4;
const HZ: f64 = 0.2;
/// A sphere in front of the box.
const SC: [f64; 3] = [0.1, -0.15, 1.2];
const SR: f64 = 0.12;

fn expected_box(cam: &CameraModel, u: f64, v: f64) -> Option<f64> {
    let ray = cam.pixel_ray(u, v);
    let t = D / ray.z;
    let p = ray * t;
    (p.x.abs() < HX - 0.01 && p.y.abs() < HY - 0.01).then_some(t)
}

fn expected_sphere(cam: &CameraModel, u: f64, v: f64) -> Option<f64> {
    let ray = cam.pixel_ray(u, v);
    let c = Vector3::from(SC);
    let a = ray.dot(&ray);
    let b = ray.dot(&c);
    let cc = c.dot(&c) - SR * SR;
    let disc = b * b - a * cc;
    // Keep away from the silhouette, where the answer is ill-conditioned.
    (disc > 0.05 * b * b * 0.01).then(|| (b - disc.sqrt()) / a)
}

fn scene(sphere_dynamic: bool) -> RenderScene {
    let mut scene = RenderScene::new();
    scene
        .add_static(3, cuboid([HX, HY, HZ]), in_camera([0.0, 0.0, D + HZ]))
        .unwrap();
    let ball = SharedShape::new(Ball::new(SR as f32));
    if sphere_dynamic {
        scene.add_dynamic(7, ball, in_camera(SC)).unwrap();
    } else {
        scene.add_static(7, ball, in_camera(SC)).unwrap();
    }
    scene
}

#[test]
fn depth_of_a_box_and_a_sphere_matches_the_analytic_depth_radial_and_planar() {
    for kind in [DepthKind::Radial, DepthKind::Planar] {
        let cam = model(kind);
        let mut renderer = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
        let mut frame = DepthFrame::new(&cam);
        renderer.render(&scene(true), 1, &mut frame).unwrap();
        let (mut box_px, mut sphere_px, mut empty_px) = (0, 0, 0);
        let mut worst: f64 = 0.0;
        for v in 0..cam.height() {
            for u in 0..cam.width() {
                let i = (v * cam.width() + u) as usize;
                let (uf, vf) = (u as f64, v as f64);
                let got = frame.depth[i] as f64;
                if let Some(expected) = expected_sphere(&cam, uf, vf) {
                    worst = worst.max((got - expected).abs());
                    assert!(
                        (got - expected).abs() < 1e-5,
                        "{kind:?} sphere ({u},{v}): {got} vs {expected}"
                    );
                    assert_eq!(frame.labels[i], 7);
                    sphere_px += 1;
                } else if let Some(expected) = expected_box(&cam, uf, vf) {
                    let near_sphere = {
                        let ray = cam.pixel_ray(uf, vf).normalize();
                        let c = Vector3::from(SC);
                        (c - ray * ray.dot(&c)).norm() < SR + 0.02
                    };
                    if !near_sphere {
                        assert!(
                            (got - expected).abs() < 1e-5,
                            "{kind:?} box ({u},{v}): {got} vs {expected}"
                        );
                        worst = worst.max((got - expected).abs());
                        assert_eq!(frame.labels[i], 3);
                        box_px += 1;
                    }
                } else {
                    let ray = cam.pixel_ray(uf, vf);
                    let p = ray * (D / ray.z);
                    if p.x.abs() > HX + 0.3 || p.y.abs() > HY + 0.3 {
                        assert_eq!(got, 0.0, "nothing there: invalid is 0");
                        assert_eq!(frame.labels[i], NO_LABEL);
                        empty_px += 1;
                    }
                }
            }
        }
        assert!(
            box_px > 2000 && sphere_px > 300 && empty_px > 1000,
            "{box_px} {sphere_px} {empty_px}"
        );
        assert!(worst < 1e-5, "worst error {worst}");
    }
}

#[test]
fn moving_bodies_render_like_static_ones_and_cull_to_their_rectangle() {
    let cam = model(DepthKind::Radial);
    let mut a = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
    let mut b = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
    let (mut fa, mut fb) = (DepthFrame::new(&cam), DepthFrame::new(&cam));
    let stats = a.render(&scene(true), 1, &mut fa).unwrap();
    b.render(&scene(false), 1, &mut fb).unwrap();
    assert_eq!(fa.labels, fb.labels);
    for (x, y) in fa.depth.iter().zip(&fb.depth) {
        assert!((x - y).abs() < 1e-6, "{x} vs {y}");
    }
    assert!(stats.static_rendered);
    assert!(
        stats.candidate_pixels < cam.pixel_count() / 4,
        "the sphere's rectangle is small: {} candidates",
        stats.candidate_pixels
    );
    // The second frame reuses the static image.
    let again = a.render(&scene(true), 1, &mut fb).unwrap();
    assert!(!again.static_rendered);
    assert_eq!(fa, fb);
}

#[test]
fn bodies_behind_the_camera_or_around_it() {
    let cam = model(DepthKind::Planar);
    let mut r = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
    let mut scene = RenderScene::new();
    let behind = scene
        .add_dynamic(
            2,
            SharedShape::new(Ball::new(0.2)),
            in_camera([0.0, 0.0, -1.0]),
        )
        .unwrap();
    let mut frame = DepthFrame::new(&cam);
    let stats = r.render(&scene, 0, &mut frame).unwrap();
    assert_eq!(stats.candidate_pixels, 0);
    assert_eq!(frame.valid_count(), 0);
    // A large box straddling the camera plane (in front of and behind it) is seen everywhere.
    scene.set_pose(behind, in_camera([0.0, 0.0, 0.0]));
    scene.set_visible(behind, false);
    scene
        .add_dynamic(4, cuboid([3.0, 3.0, 0.5]), in_camera([0.0, 0.0, 0.8]))
        .unwrap();
    r.render(&scene, 0, &mut frame).unwrap();
    assert!(frame.labels.iter().all(|&l| l == 4));
    assert!(frame.depth.iter().all(|&d| (d - 0.3).abs() < 1e-5));
}

fn wall_frame(distance: f64, noise: NoiseModel, seed: u64) -> (CameraModel, DepthFrame) {
    let cam = CameraModel::from_fov(
        200,
        200,
        40f64.to_radians(),
        FovAxis::Horizontal,
        DepthKind::Planar,
    )
    .unwrap();
    let mut r = RayCastCamera::new(cam, camera_pose(), noise).unwrap();
    let mut scene = RenderScene::new();
    scene
        .add_static(
            1,
            cuboid([10.0, 10.0, 0.5]),
            in_camera([0.0, 0.0, distance + 0.5]),
        )
        .unwrap();
    let mut frame = DepthFrame::new(&cam);
    r.render(&scene, seed, &mut frame).unwrap();
    (cam, frame)
}

#[test]
fn noise_statistics_match_the_formula_at_two_ranges() {
    let k = KinectNoise::default();
    for distance in [1.0, 3.5] {
        let (cam, frame) = wall_frame(distance, NoiseModel::KinectV2(k), 99);
        let n = cam.pixel_count() as f64;
        assert_eq!(
            frame.valid_count(),
            cam.pixel_count(),
            "no edges, all in range"
        );
        let mean = frame.depth.iter().map(|&d| d as f64).sum::<f64>() / n;
        let var = frame
            .depth
            .iter()
            .map(|&d| (d as f64 - mean).powi(2))
            .sum::<f64>()
            / n;
        let sigma = k.sigma(distance);
        assert!(
            (mean - distance).abs() < 4.0 * sigma / n.sqrt(),
            "d = {distance}: mean {mean}"
        );
        assert!(
            (var.sqrt() / sigma - 1.0).abs() < 0.03,
            "d = {distance}: std {} vs sigma {sigma}",
            var.sqrt()
        );
    }
}

#[test]
fn noise_is_deterministic_per_seed_and_independent_of_threads() {
    let noise = NoiseModel::KinectV2(KinectNoise::default());
    let (_, a) = wall_frame(2.0, noise, 5);
    let (_, b) = wall_frame(2.0, noise, 5);
    let (_, c) = wall_frame(2.0, noise, 6);
    assert_eq!(a.digest(), b.digest());
    assert_ne!(a.digest(), c.digest());
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| wall_frame(2.0, noise, 5).1);
    assert_eq!(single, a);
    let (_, exact) = wall_frame(2.0, NoiseModel::None, 5);
    assert!(exact.depth.iter().all(|&d| (d - 2.0).abs() < 1e-5));
}

#[test]
fn range_limits_and_edge_dropouts() {
    let k = KinectNoise::default();
    // Beyond 4.5 m: invalid, but the label still says what is there.
    let (_, far) = wall_frame(5.0, NoiseModel::KinectV2(k), 1);
    assert_eq!(far.valid_count(), 0);
    assert!(far.labels.iter().all(|&l| l == 1));
    // Nearer than 0.5 m: invalid too.
    let (_, near) = wall_frame(0.3, NoiseModel::KinectV2(k), 1);
    assert_eq!(near.valid_count(), 0);

    // A small box in front of a wall: its outline is an edge, dropped with probability 1/2.
    let cam = model(DepthKind::Radial);
    let mut scene = RenderScene::new();
    scene
        .add_static(1, cuboid([10.0, 10.0, 0.5]), in_camera([0.0, 0.0, 3.5]))
        .unwrap();
    scene
        .add_static(2, cuboid([0.2, 0.2, 0.2]), in_camera([0.0, 0.0, 1.7]))
        .unwrap();
    let mut exact = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
    let mut noisy = RayCastCamera::new(cam, camera_pose(), NoiseModel::KinectV2(k)).unwrap();
    let (mut fe, mut fnoisy) = (DepthFrame::new(&cam), DepthFrame::new(&cam));
    exact.render(&scene, 3, &mut fe).unwrap();
    noisy.render(&scene, 3, &mut fnoisy).unwrap();
    let w = cam.width() as usize;
    let (mut edges, mut dropped, mut interior_dropped) = (0, 0, 0);
    for v in 1..cam.height() as usize - 1 {
        for u in 1..w - 1 {
            let i = v * w + u;
            let d = fe.depth[i];
            let edge = [i - 1, i + 1, i - w, i + w]
                .iter()
                .any(|&j| (fe.depth[j] - d).abs() > 0.05);
            if edge {
                edges += 1;
                dropped += (fnoisy.depth[i] == 0.0) as usize;
            } else {
                interior_dropped += (fnoisy.depth[i] == 0.0) as usize;
            }
        }
    }
    assert!(edges > 100, "{edges} edge pixels");
    let rate = dropped as f64 / edges as f64;
    assert!(
        (rate - 0.5).abs() < 0.12,
        "dropout rate {rate} over {edges} edges"
    );
    assert_eq!(interior_dropped, 0);
    assert_eq!(
        fe.labels, fnoisy.labels,
        "labels are ground truth, noise leaves them"
    );
}

#[test]
fn bad_inputs_are_refused() {
    let mut scene = RenderScene::new();
    assert!(
        scene
            .add_static(0, cuboid([1.0; 3]), Pose::identity())
            .is_err()
    );
    let bad = NoiseModel::KinectV2(KinectNoise {
        sigma_a: -1.0,
        ..Default::default()
    });
    assert!(RayCastCamera::new(model(DepthKind::Radial), camera_pose(), bad).is_err());
    let id = scene
        .add_dynamic(1, cuboid([0.1; 3]), Pose::identity())
        .unwrap();
    let mut nan = pose_from_xyz_rpy([0.0; 3], [0.0; 3]);
    nan.translation.vector.x = f64::NAN;
    scene.set_pose(id, nan);
    let cam = model(DepthKind::Radial);
    let mut r = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
    let mut frame = DepthFrame::new(&cam);
    assert!(r.render(&scene, 0, &mut frame).is_err());
}

#[test]
fn analytic_cylinders_agree_with_parry() {
    use parry3d::shape::Cylinder;
    let cam = model(DepthKind::Radial);
    let shape = SharedShape::new(Cylinder::new(0.25, 0.12));
    let pose = in_camera([0.05, 0.02, 1.4]) * pose_from_xyz_rpy([0.0; 3], [0.7, 0.3, 0.2]);
    let mut scene = RenderScene::new();
    scene.add_dynamic(5, shape.clone(), pose).unwrap();
    let mut r = RayCastCamera::new(cam, camera_pose(), NoiseModel::None).unwrap();
    let mut frame = DepthFrame::new(&cam);
    r.render(&scene, 0, &mut frame).unwrap();
    let projector = r.projector();
    let origin = crate::math::parry_seam::array_to_parry(projector.origin());
    let parry_pose = crate::math::parry_seam::to_parry_pose(&pose);
    let (mut hits, mut disagree, mut far_from_parry) = (0, 0, 0);
    for i in 0..cam.pixel_count() {
        let ray = Ray::new(
            origin,
            crate::math::parry_seam::array_to_parry(projector.world_ray(i)),
        );
        let expected = shape.cast_ray(&parry_pose, &ray, f32::MAX, true);
        match (expected, frame.depth[i]) {
            (Some(t), d) if d > 0.0 => {
                hits += 1;
                // parry casts rays on cylinders iteratively (GJK): millimetres near rims.
                if (t - d).abs() > 1e-3 {
                    far_from_parry += 1;
                }
                // The exact answer, in f64.
                let (u, v) = ((i % 160) as f64, (i / 160) as f64);
                let world_dir = camera_pose().rotation * cam.pixel_ray(u, v);
                let local_o = pose.inverse_transform_point(&nalgebra::Point3::from(
                    camera_pose().translation.vector,
                ));
                let local_d = pose.rotation.inverse() * world_dir;
                let exact = exact_cylinder(local_o.coords, local_d, 0.25, 0.12).unwrap();
                assert!(
                    (exact - d as f64).abs() < 1e-5,
                    "pixel {i}: exact {exact}, analytic {d}"
                );
            }
            (None, 0.0) => {}
            _ => disagree += 1, // grazing rays at the silhouette
        }
    }
    assert!(hits > 500, "{hits}");
    assert!(disagree < hits / 100 + 3, "{disagree} of {hits}");
    assert!(
        far_from_parry < hits / 20,
        "{far_from_parry} of {hits} differ from parry by > 1 mm"
    );
}

/// Solid Y-axis cylinder against a ray, f64, for reference (the turn to Z in `CollisionShape`
/// does not apply: this is parry's own frame).
fn exact_cylinder(o: Vector3<f64>, d: Vector3<f64>, h: f64, r: f64) -> Option<f64> {
    let mut best = f64::INFINITY;
    let a = d.x * d.x + d.z * d.z;
    let b = o.x * d.x + o.z * d.z;
    let c = o.x * o.x + o.z * o.z - r * r;
    let disc = b * b - a * c;
    if a > 0.0 && disc >= 0.0 {
        let t = (-b - disc.sqrt()) / a;
        if t >= 0.0 && (o.y + t * d.y).abs() <= h {
            best = t;
        }
    }
    for y in [-h, h] {
        let t = (y - o.y) / d.y;
        let p = o + d * t;
        if t >= 0.0 && t < best && p.x * p.x + p.z * p.z <= r * r {
            best = t;
        }
    }
    best.is_finite().then_some(best)
}

/// `Z_d` from the noise model holds on rendered frames: at four ranges, with a fixed seed, a
/// pixel's back-projected point lies within the budget's noise term of the exact one in all
/// but a Gaussian tail (3 sigma: 0.27 %; allowed 0.5 %), never beyond 5 sigma, and every
/// point of the wall lies within the footprint term of an exact sample.
#[test]
fn rendered_depth_errors_stay_within_the_sensing_budget() {
    use crate::sensing::sensing_budget;
    let k = KinectNoise::default();
    for distance in [1.0, 2.0, 3.0, 4.0] {
        let (cam, noisy) = wall_frame(distance, NoiseModel::KinectV2(k), 2024);
        let (_, exact) = wall_frame(distance, NoiseModel::None, 2024);
        let (w, h) = (cam.width() as usize, cam.height() as usize);
        let point = |frame: &DepthFrame, u: usize, v: usize| {
            let d = frame.depth[v * w + u] as f64;
            cam.pixel_to_point(u as f64, v as f64, d)
        };
        // The farthest point of the wall from the camera: the budget's working range.
        let far = point(&exact, 0, 0).coords.norm();
        let budget = sensing_budget(&cam, &NoiseModel::KinectV2(k), far, 0.0);
        let (mut beyond, mut worst) = (0usize, 0.0f64);
        for v in 0..h {
            for u in 0..w {
                let e = (point(&noisy, u, v) - point(&exact, u, v)).norm();
                if e > budget.noise {
                    beyond += 1;
                }
                worst = worst.max(e);
            }
        }
        let share = beyond as f64 / (w * h) as f64;
        assert!(
            share < 0.005,
            "d = {distance}: {share} of the points err by more than {} m",
            budget.noise
        );
        assert!(
            worst < budget.noise * 5.0 / 3.0,
            "d = {distance}: worst error {worst} m"
        );
        // The sampling footprint: the centre of every pixel cell is the wall point farthest
        // from the four samples around it.
        let mut footprint = 0.0f64;
        for v in 0..h - 1 {
            for u in 0..w - 1 {
                let (a, b) = (point(&exact, u, v), point(&exact, u + 1, v + 1));
                let (c, d) = (point(&exact, u + 1, v), point(&exact, u, v + 1));
                let centre = nalgebra::center(&a, &b);
                let nearest = [a, b, c, d]
                    .iter()
                    .map(|p| (p - centre).norm())
                    .fold(f64::INFINITY, f64::min);
                footprint = footprint.max(nearest);
            }
        }
        assert!(
            footprint <= budget.footprint * (1.0 + 1e-6),
            "d = {distance}: footprint {footprint} vs {}",
            budget.footprint
        );
        // Tight on axis, where the wall is `distance` away.
        let on_axis = distance / cam.intrinsics().fx * std::f64::consts::FRAC_1_SQRT_2;
        assert!(footprint > 0.99 * on_axis, "{footprint} vs {on_axis}");
    }
}
