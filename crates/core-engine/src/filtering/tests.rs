//! Cross-method tests of the static filter: the fast 3D methods against the brute-force
//! oracle (random clouds and points deliberately placed at the radius), the pixel method on
//! analytic scenes, K-frame baselines, recapture, and parameter errors.

use nalgebra::Vector3;
use proptest::prelude::*;

use super::reference;
use super::*;
use crate::math::{Pose, look_at};
use crate::sensing::{CameraModel, DepthKind, DepthProjector, FovAxis, PointCloud};

fn cloud(points: &[[f32; 3]]) -> PointCloud {
    let mut c = PointCloud::default();
    for (i, &p) in points.iter().enumerate() {
        c.push(p, i as u32);
    }
    c
}

/// The four methods' outputs for one baseline (as points), radius and input.
fn all_outputs(baseline: &[[f32; 3]], radius: f32, input: &PointCloud) -> Vec<PointCloud> {
    let mut outs = Vec::new();
    let mut out = PointCloud::default();
    reference::filter(baseline, radius, input, &mut out).unwrap();
    outs.push(out.clone());
    let mut grid = VoxelGrid::new(radius).unwrap();
    grid.build(baseline, radius, usize::MAX).unwrap();
    grid.filter(input, &mut out).unwrap();
    outs.push(out.clone());
    // Forced hashing: the sparse path must agree as well.
    grid.build(baseline, radius, 1).unwrap();
    grid.filter(input, &mut out).unwrap();
    outs.push(out.clone());
    let mut tree = KdTree::new(radius).unwrap();
    tree.build(baseline, radius).unwrap();
    tree.filter(input, &mut out).unwrap();
    outs.push(out.clone());
    for method in [
        StaticMethod::Voxel,
        StaticMethod::KdTree,
        StaticMethod::Reference,
    ] {
        let config = StaticFilterConfig {
            radius,
            ..Default::default()
        };
        let mut filter = StaticFilter::new(method, config).unwrap();
        filter.capture_baseline_points(baseline).unwrap();
        filter.filter(input, &mut out).unwrap();
        assert_eq!(filter.count_dynamic(input).unwrap(), out.len());
        outs.push(out.clone());
    }
    outs
}

/// `p = b + dir * radius * factor`, computed in `f32` like a sensor would give it.
fn at_distance(b: [f32; 3], dir: [f32; 3], radius: f32, factor: f32) -> [f32; 3] {
    let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
    let u = if n > 1e-3 {
        [dir[0] / n, dir[1] / n, dir[2] / n]
    } else {
        [1.0, 0.0, 0.0]
    };
    let s = radius * factor;
    [b[0] + u[0] * s, b[1] + u[1] * s, b[2] + u[2] * s]
}

/// Factors around 1 a few `f32` ulps apart: the oracle goes both ways on these.
const EDGE_FACTORS: [f32; 7] = [
    0.999,
    1.0 - 3e-7,
    1.0 - 1e-7,
    1.0,
    1.0 + 1e-7,
    1.0 + 3e-7,
    1.001,
];

fn point() -> impl Strategy<Value = [f32; 3]> {
    (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| [x, y, z])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(160))]

    #[test]
    fn voxel_and_kdtree_give_exactly_the_oracle_set(
        radius in 0.005f32..0.4,
        offset in prop::sample::select(vec![0.0f32, 3.7, -120.0, 1000.0]),
        baseline in prop::collection::vec(point(), 0..120),
        free in prop::collection::vec(point(), 0..80),
        edges in prop::collection::vec((any::<prop::sample::Index>(), point(), 0usize..7), 0..80),
        clustered in any::<bool>(),
    ) {
        // Clustered baselines squeeze many points into few cells (deep trees, full cells,
        // ties on the split planes).
        let squeeze = if clustered { radius * 4.0 } else { 1.0 };
        let shift = |p: [f32; 3]| [p[0] * squeeze + offset, p[1] * squeeze, p[2] * squeeze - offset];
        let baseline: Vec<[f32; 3]> = baseline.into_iter().map(shift).collect();
        let mut input: Vec<[f32; 3]> = free.into_iter().map(shift).collect();
        if !baseline.is_empty() {
            for (index, dir, f) in edges {
                let b = baseline[index.index(baseline.len())];
                input.push(at_distance(b, dir, radius, EDGE_FACTORS[f]));
                // Axis-aligned offsets of exactly the radius.
                input.push([b[0] + radius, b[1], b[2]]);
                input.push([b[0], b[1] - radius, b[2]]);
            }
        }
        let input = cloud(&input);
        let outs = all_outputs(&baseline, radius, &input);
        for (k, out) in outs.iter().enumerate().skip(1) {
            prop_assert_eq!(&outs[0], out, "implementation {} disagrees with the oracle", k);
        }
    }
}

#[test]
fn edge_points_really_straddle_the_radius() {
    // The property test above is only meaningful if points at r +- epsilon go both ways.
    let baseline = [[0.3f32, -0.2, 0.7], [5.0, 5.0, 5.0]];
    let radius = 0.02;
    let r2 = radius * radius;
    let (mut inside, mut outside) = (0, 0);
    for i in 0..500 {
        let t = i as f32 * 0.731;
        let dir = [t.sin(), t.cos(), (t * 1.3).sin()];
        for f in EDGE_FACTORS {
            let p = at_distance(baseline[0], dir, radius, f);
            if reference::is_static(&baseline, r2, p) {
                inside += 1;
            } else {
                outside += 1;
            }
        }
    }
    assert!(
        inside > 500 && outside > 500,
        "{inside} inside, {outside} outside"
    );
    // Ulp-level neighbours of exactly r along an axis: the rule is inclusive.
    let b = [0.3f32, -0.2, 0.7];
    let p = [b[0] + radius, b[1], b[2]];
    let d = p[0] - b[0];
    assert_eq!(reference::within(p, b, r2), d * d <= r2);
}

#[test]
fn empty_baseline_and_empty_input() {
    let input = cloud(&[[0.0; 3], [1.0, 1.0, 1.0]]);
    let outs = all_outputs(&[], 0.02, &input);
    for out in &outs {
        assert_eq!(out, &input);
    }
    let outs = all_outputs(&[[0.0; 3]], 0.02, &PointCloud::default());
    for out in &outs {
        assert!(out.is_empty());
    }
    // The pixel method before any capture: everything dynamic.
    let filter = StaticFilter::new(StaticMethod::Pixel, StaticFilterConfig::default()).unwrap();
    let mut out = PointCloud::default();
    assert_eq!(filter.filter(&input, &mut out).unwrap(), 2);
    assert_eq!(filter.filter_frame(&[1.0; 3], &input, &mut out).unwrap(), 2);
}

#[test]
fn far_points_outside_the_baseline_box_are_dynamic() {
    let baseline: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
    let input = cloud(&[
        [0.5, 0.0, 0.0],
        [-50.0, 0.0, 0.0],
        [0.5, 1e9, 0.0],
        [0.5, 0.0, -3.0],
        [f32::MAX, f32::MIN, 0.0],
        [f32::NAN, 0.0, 0.0],
    ]);
    for out in all_outputs(&baseline, 0.02, &input) {
        assert_eq!(out.pixels, vec![1, 2, 3, 4, 5]);
    }
}

#[test]
fn output_keeps_input_order_and_reuses_memory() {
    let baseline: Vec<[f32; 3]> = (0..50).map(|i| [0.0, i as f32 * 0.01, 0.0]).collect();
    let mut filter = StaticFilter::new(StaticMethod::Voxel, StaticFilterConfig::default()).unwrap();
    filter.capture_baseline_points(&baseline).unwrap();
    let mut input = PointCloud::default();
    for i in 0..200u32 {
        let x = if i % 3 == 0 {
            0.001
        } else {
            0.5 + i as f32 * 0.01
        };
        input.push([x, 0.2, 0.0], 1000 - i);
    }
    let mut out = PointCloud::with_capacity(200);
    let (pts, pix) = (out.points.as_ptr(), out.pixels.as_ptr());
    for method in [
        StaticMethod::Voxel,
        StaticMethod::KdTree,
        StaticMethod::Reference,
    ] {
        filter.set_method(method).unwrap();
        filter.filter(&input, &mut out).unwrap();
        let expected: Vec<u32> = (0..200u32)
            .filter(|i| i % 3 != 0)
            .map(|i| 1000 - i)
            .collect();
        assert_eq!(out.pixels, expected, "{method}");
        assert_eq!((pts, pix), (out.points.as_ptr(), out.pixels.as_ptr()));
    }
}

#[test]
fn recapture_changes_the_answer_without_reallocating() {
    for method in [
        StaticMethod::Voxel,
        StaticMethod::KdTree,
        StaticMethod::Reference,
    ] {
        let mut filter = StaticFilter::new(method, StaticFilterConfig::default()).unwrap();
        // A fixture at x = 0, then moved to x = 1.
        let at = |x: f32| -> Vec<[f32; 3]> {
            (0..400)
                .map(|i| [x + (i % 20) as f32 * 0.01, (i / 20) as f32 * 0.01, 0.0])
                .collect()
        };
        filter.capture_baseline_points(&at(0.0)).unwrap();
        let input = cloud(&[[0.05, 0.05, 0.0], [1.05, 0.05, 0.0]]);
        let mut out = PointCloud::default();
        filter.filter(&input, &mut out).unwrap();
        assert_eq!(out.pixels, vec![1], "{method}");
        let before = filter.baseline_points().as_ptr();
        filter.capture_baseline_points(&at(1.0)).unwrap();
        filter.filter(&input, &mut out).unwrap();
        assert_eq!(out.pixels, vec![0], "{method}");
        assert_eq!(before, filter.baseline_points().as_ptr());
    }
}

#[test]
fn methods_parse_and_unknown_ones_are_errors() {
    for m in StaticMethod::ALL {
        assert_eq!(m.name().parse::<StaticMethod>().unwrap(), m);
        assert_eq!(m.to_string(), m.name());
    }
    assert_eq!(
        " KdTree ".parse::<StaticMethod>().unwrap(),
        StaticMethod::KdTree
    );
    let err = "octree".parse::<StaticMethod>().unwrap_err().to_string();
    assert!(
        err.contains("'octree'") && err.contains("voxel, kdtree"),
        "{err}"
    );
}

#[test]
fn invalid_parameters_are_errors_that_name_them() {
    let bad = |config: StaticFilterConfig, name: &str| {
        let err = StaticFilter::new(StaticMethod::Voxel, config)
            .unwrap_err()
            .to_string();
        assert!(err.contains(name), "{err}");
        let mut ok = StaticFilter::new(StaticMethod::Voxel, Default::default()).unwrap();
        assert!(ok.set_config(config).is_err());
        assert_eq!(ok.config(), &StaticFilterConfig::default());
    };
    let d = StaticFilterConfig::default();
    bad(StaticFilterConfig { radius: 0.0, ..d }, "radius");
    bad(
        StaticFilterConfig {
            radius: f32::NAN,
            ..d
        },
        "radius",
    );
    bad(
        StaticFilterConfig {
            min_fraction: 0.0,
            ..d
        },
        "min_fraction",
    );
    bad(
        StaticFilterConfig {
            min_fraction: 1.5,
            ..d
        },
        "min_fraction",
    );
    bad(
        StaticFilterConfig {
            vote_voxel: Some(-1.0),
            ..d
        },
        "vote_voxel",
    );
    let noise = DepthNoiseModel { a: -0.01, b: 0.0 };
    bad(StaticFilterConfig { noise, ..d }, "tolerance a");
    let noise = DepthNoiseModel {
        a: 0.01,
        b: f32::INFINITY,
    };
    bad(StaticFilterConfig { noise, ..d }, "tolerance b");
    assert!(
        reference::filter(
            &[],
            -1.0,
            &PointCloud::default(),
            &mut PointCloud::default()
        )
        .is_err()
    );

    // A cloud whose arrays disagree.
    let mut broken = cloud(&[[0.0; 3]]);
    broken.pixels.clear();
    let filter = StaticFilter::new(StaticMethod::KdTree, d).unwrap();
    let err = filter
        .filter(&broken, &mut PointCloud::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("expected 1 values, got 0"), "{err}");
}

// ---------------------------------------------------------------- pixel method, analytic

/// A planar-depth camera at the origin looking along +Z (identity pose): a plane `Z = z`
/// has depth `z` at every pixel.
fn planar_camera() -> DepthProjector {
    let cam = CameraModel::from_fov(40, 30, 1.0, FovAxis::Horizontal, DepthKind::Planar)
        .unwrap()
        .with_range(0.3, 6.0)
        .unwrap();
    DepthProjector::new(cam, Pose::identity())
}

fn pixel_filter() -> StaticFilter {
    StaticFilter::new(StaticMethod::Pixel, StaticFilterConfig::default()).unwrap()
}

/// Pixels in the rectangle `u0..u1, v0..v1` of a 40-wide image.
fn rect(u0: usize, u1: usize, v0: usize, v1: usize) -> impl Iterator<Item = usize> {
    (v0..v1).flat_map(move |v| (u0..u1).map(move |u| v * 40 + u))
}

#[test]
fn pixel_method_on_a_plane_with_an_object_and_revealed_background() {
    let projector = planar_camera();
    let n = projector.model().pixel_count();
    // Baseline: a wall at 2 m; a "robot" at 1 m hid the rectangle 5..10 x 5..10; the
    // rectangle 30..36 x 20..26 had no return at all.
    let mut base = vec![2.0f32; n];
    rect(5, 10, 5, 10).for_each(|i| base[i] = 1.0);
    rect(30, 36, 20, 26).for_each(|i| base[i] = 0.0);
    let mut filter = pixel_filter();
    filter.capture_baseline(&[&base], &projector).unwrap();

    let tol2 = DepthNoiseModel::default().tolerance(2.0);
    assert!((tol2 - 0.02).abs() < 1e-7);
    let mut frame = vec![2.0f32; n];
    // Background within the tolerance (both sides).
    frame[0] = 2.0 + 0.9 * tol2;
    frame[1] = 2.0 - 0.9 * tol2;
    // An object in front: a box at 1.5 m.
    rect(15, 20, 10, 15).for_each(|i| frame[i] = 1.5);
    // Just outside the tolerance in front: dynamic.
    frame[2] = 2.0 - 1.1 * tol2;
    // The robot moved away: the wall behind it is revealed (static).
    // Where the baseline had no return: the wall now seen (static via neighbours at the
    // rectangle's rim only) and an object (dynamic).
    rect(31, 35, 21, 25).for_each(|i| frame[i] = 1.2);
    let mut input = PointCloud::default();
    projector.project(&frame, &mut input).unwrap();
    assert_eq!(input.len(), n);
    let mut out = PointCloud::default();
    filter.filter(&input, &mut out).unwrap();
    let mut expected: Vec<u32> = std::iter::once(2)
        .chain(rect(15, 20, 10, 15))
        .chain(rect(31, 35, 21, 25))
        .map(|i| i as u32)
        .collect();
    expected.sort_unstable();
    assert_eq!(out.pixels, expected);

    // The frame variant reads the same depths from the frame.
    let mut out2 = PointCloud::default();
    filter.filter_frame(&frame, &input, &mut out2).unwrap();
    assert_eq!(out, out2);
    assert_eq!(filter.count_dynamic(&input).unwrap(), out.len());

    // Without the "farther is background" rule the revealed wall is dynamic.
    let config = StaticFilterConfig {
        accept_farther: false,
        ..Default::default()
    };
    filter.set_config(config).unwrap();
    filter.filter_frame(&frame, &input, &mut out2).unwrap();
    let revealed: Vec<u32> = rect(6, 9, 6, 9).map(|i| i as u32).collect();
    assert!(revealed.iter().all(|p| out2.pixels.contains(p)));
    // Its rim matches the neighbouring wall pixels of the baseline: static.
    assert!(!out2.pixels.contains(&(5 * 40 + 5)));
}

#[test]
fn pixel_neighbours_absorb_edge_jitter_but_not_objects() {
    let projector = planar_camera();
    let n = projector.model().pixel_count();
    // Baseline: a table edge, near (1 m) left of u = 20, far (3 m) right of it.
    let base: Vec<f32> = (0..n)
        .map(|i| if i % 40 < 20 { 1.0 } else { 3.0 })
        .collect();
    let mut filter = pixel_filter();
    filter.capture_baseline(&[&base], &projector).unwrap();
    let bg = filter.pixel_background().unwrap();
    // The edge moved one pixel right: pixel u = 20 now sees 1 m.
    assert!(bg.is_static_depth(5 * 40 + 20, 1.0));
    // Two pixels off: nothing near 1 m around u = 22.
    assert!(!bg.is_static_depth(5 * 40 + 22, 1.0));
    // In front of the far side (2 m), next to the near side (1 m): dynamic.
    assert!(!bg.is_static_depth(5 * 40 + 20, 2.0));
    // Outside the image, NaN: dynamic.
    assert!(!bg.is_static_depth(n as u32, 3.0));
    assert!(!bg.is_static_depth(0, f32::NAN));
}

#[test]
fn k_frame_pixel_baseline_ignores_noisy_frames_and_dropouts() {
    let projector = planar_camera();
    let n = projector.model().pixel_count();
    let clean = vec![2.0f32; n];
    // Five frames: small noise everywhere, two frames with spikes (a person walking
    // through at 1 m) and dropouts in different places.
    let frames: Vec<Vec<f32>> = (0..5)
        .map(|k| {
            (0..n)
                .map(|i| {
                    let noise = (((i * 7 + k * 13) % 11) as f32 - 5.0) * 0.0005;
                    match (k, i % 97) {
                        (1, 0..=20) => 1.0,
                        (3, 30..=60) => 1.0,
                        (2, 70..=80) | (4, 70..=90) => 0.0,
                        _ => 2.0 + noise,
                    }
                })
                .collect()
        })
        .collect();
    let refs: Vec<&[f32]> = frames.iter().map(|f| f.as_slice()).collect();
    let mut filter = pixel_filter();
    filter.capture_baseline(&refs, &projector).unwrap();
    let depth = filter.pixel_background().unwrap().baseline_depth();
    assert!(
        depth.iter().all(|&d| (d - 2.0).abs() < 0.003),
        "median rejects spikes"
    );
    // A clean frame is all static; an object at 1 m is dynamic everywhere.
    let mut input = PointCloud::default();
    let mut out = PointCloud::default();
    projector.project(&clean, &mut input).unwrap();
    assert_eq!(filter.filter(&input, &mut out).unwrap(), 0);
    projector.project(&vec![1.0f32; n], &mut input).unwrap();
    assert_eq!(filter.filter(&input, &mut out).unwrap(), n);

    // Single-frame baseline with the spikes: the spiked pixels would hide objects in front
    // of the wall (at 1.5 m they are behind the 1 m spike, "revealed background").
    let mut single = pixel_filter();
    single.capture_baseline(&refs[1..2], &projector).unwrap();
    projector.project(&vec![1.5f32; n], &mut input).unwrap();
    assert!(single.filter(&input, &mut out).unwrap() < n);
    assert_eq!(filter.filter(&input, &mut out).unwrap(), n);

    // min_fraction 1: a pixel with a dropout in any frame has no baseline.
    let config = StaticFilterConfig {
        min_fraction: 1.0,
        ..Default::default()
    };
    let mut strict = StaticFilter::new(StaticMethod::Pixel, config).unwrap();
    strict.capture_baseline(&refs, &projector).unwrap();
    let depth = strict.pixel_background().unwrap().baseline_depth();
    assert!(depth[70].is_nan() && depth[85].is_nan() && !depth[69].is_nan());
}

#[test]
fn pixel_method_needs_frames_of_the_right_size() {
    let projector = planar_camera();
    let mut filter = pixel_filter();
    let err = filter
        .capture_baseline(&[], &projector)
        .unwrap_err()
        .to_string();
    assert!(err.contains("at least one depth frame"), "{err}");
    let err = filter
        .capture_baseline(&[&[2.0; 10]], &projector)
        .unwrap_err()
        .to_string();
    assert!(err.contains("expected 1200 values, got 10"), "{err}");
    let err = filter
        .capture_baseline_points(&[[0.0; 3]])
        .unwrap_err()
        .to_string();
    assert!(err.contains("capture_baseline"), "{err}");
    // A 3D baseline from points cannot serve the pixel method.
    let mut voxel = StaticFilter::new(StaticMethod::Voxel, Default::default()).unwrap();
    voxel.capture_baseline_points(&[[0.0; 3]]).unwrap();
    assert!(voxel.set_method(StaticMethod::Pixel).is_err());
    assert_eq!(voxel.method(), StaticMethod::Voxel);
    // After a frame capture every method works; frame size is checked when filtering.
    filter
        .capture_baseline(&[&vec![2.0; 1200]], &projector)
        .unwrap();
    let err = filter
        .filter_frame(
            &[2.0; 5],
            &PointCloud::default(),
            &mut PointCloud::default(),
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("expected 1200"), "{err}");
}

// ---------------------------------------------------------------- 3D methods from frames

/// Ray-casts a floor (`z = 0`) and axis-aligned boxes into a depth frame.
fn scene_depth(projector: &DepthProjector, boxes: &[([f32; 3], [f32; 3])]) -> Vec<f32> {
    let o = projector.origin();
    (0..projector.model().pixel_count())
        .map(|i| {
            let r = projector.world_ray(i);
            let mut best = if r[2] < 0.0 {
                -o[2] / r[2]
            } else {
                f32::INFINITY
            };
            for &(lo, hi) in boxes {
                let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
                for a in 0..3 {
                    let (ta, tb) = ((lo[a] - o[a]) / r[a], (hi[a] - o[a]) / r[a]);
                    t0 = t0.max(ta.min(tb));
                    t1 = t1.min(ta.max(tb));
                }
                if t0 <= t1 && t0 < best {
                    best = t0;
                }
            }
            if best.is_finite() { best } else { 0.0 }
        })
        .collect()
}

fn overhead_camera() -> DepthProjector {
    let cam = CameraModel::from_fov(128, 96, 1.2, FovAxis::Diagonal, DepthKind::Radial)
        .unwrap()
        .with_range(0.3, 6.0)
        .unwrap();
    let pose = look_at(
        Vector3::new(1.2, 0.3, 2.2),
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::z(),
    )
    .unwrap();
    DepthProjector::new(cam, pose)
}

#[test]
fn three_d_methods_find_a_box_and_agree_with_the_oracle_on_frames() {
    let projector = overhead_camera();
    let fixture = ([-0.4, -0.4, 0.0], [-0.2, -0.2, 0.3]);
    let intruder = ([0.1, 0.0, 0.0], [0.3, 0.2, 0.25]);
    let base = scene_depth(&projector, &[fixture]);
    let frame = scene_depth(&projector, &[fixture, intruder]);
    let mut input = PointCloud::default();
    projector.project(&frame, &mut input).unwrap();
    let mut outs = Vec::new();
    for method in StaticMethod::ALL {
        let mut filter = StaticFilter::new(method, Default::default()).unwrap();
        filter.capture_baseline(&[&base], &projector).unwrap();
        let mut out = PointCloud::default();
        filter.filter_frame(&frame, &input, &mut out).unwrap();
        outs.push((method, out));
    }
    // Dynamic points lie on the intruder (its top and sides, minus what touches the floor).
    let on_box =
        |p: &[f32; 3]| (0..3).all(|a| p[a] >= intruder.0[a] - 1e-3 && p[a] <= intruder.1[a] + 1e-3);
    for (method, out) in &outs {
        assert!(out.len() > 40, "{method}: {} dynamic", out.len());
        assert!(out.points.iter().all(on_box), "{method}");
    }
    // The radius methods agree exactly.
    assert_eq!(outs[0].1, outs[1].1);
    assert_eq!(outs[0].1, outs[3].1);

    // Recapture with the intruder in place: it becomes background.
    let mut filter = StaticFilter::new(StaticMethod::Voxel, Default::default()).unwrap();
    filter.capture_baseline(&[&base], &projector).unwrap();
    filter.capture_baseline(&[&frame], &projector).unwrap();
    let mut out = PointCloud::default();
    assert_eq!(filter.filter(&input, &mut out).unwrap(), 0);
}

#[test]
fn cloud_baselines_vote_out_what_few_frames_saw() {
    let floor: Vec<[f32; 3]> = (0..900)
        .map(|i| [(i % 30) as f32 * 0.01, (i / 30) as f32 * 0.01, 0.0])
        .collect();
    // Five clouds of the floor; cloud 2 also saw a transient blob at z = 0.5.
    let clouds: Vec<PointCloud> = (0..5)
        .map(|k| {
            let mut pts = floor.clone();
            if k == 2 {
                pts.extend((0..50).map(|i| [0.1 + i as f32 * 0.002, 0.1, 0.5]));
            }
            cloud(&pts)
        })
        .collect();
    let refs: Vec<&PointCloud> = clouds.iter().collect();
    let mut filter = StaticFilter::new(StaticMethod::KdTree, Default::default()).unwrap();
    filter.capture_baseline_clouds(&refs).unwrap();
    assert_eq!(filter.baseline_points().len(), 5 * 900);
    let probe = cloud(&[[0.15, 0.1, 0.5], [0.15, 0.1, 0.005]]);
    let mut out = PointCloud::default();
    filter.filter(&probe, &mut out).unwrap();
    assert_eq!(out.pixels, vec![0]);
    // A single cloud is taken as it is, blob included.
    filter.capture_baseline_clouds(&refs[2..3]).unwrap();
    assert_eq!(filter.filter(&probe, &mut out).unwrap(), 0);
    // Errors: no clouds; a point too far for the voting grid.
    assert!(filter.capture_baseline_clouds(&[]).is_err());
    let far = cloud(&[[1e9, 0.0, 0.0]]);
    let err = filter
        .capture_baseline_clouds(&[&far, &far, &far])
        .unwrap_err()
        .to_string();
    assert!(err.contains("too far for the voting grid"), "{err}");
}
