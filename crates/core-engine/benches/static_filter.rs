//! Static-environment filter (Filter 2) on a full Kinect v2 frame (512 x 424).
//!
//! Baseline: a floor, three walls and a table, ray-cast into one depth frame. Frame: the same
//! plus a box on the table. The reference (brute force, O(N x M)) runs on 1 in
//! `REFERENCE_STRIDE` input points against the full baseline; multiply its time by the
//! stride for the full-frame estimate.
//!
//! `cargo bench -p reflex-core --bench static_filter`

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use reflex_core::filtering::{StaticFilter, StaticFilterConfig, StaticMethod, reference};
use reflex_core::math::look_at;
use reflex_core::sensing::{CameraModel, DepthProjector, PointCloud};

const REFERENCE_STRIDE: usize = 256;

type Aabb = ([f32; 3], [f32; 3]);

/// Depth along each pixel's ray to the nearest of: floor `z = 0`, walls `x = -1.5`,
/// `y = +-2.2`, and the boxes. Beyond the camera's range becomes 0 (no return).
fn scene_depth(projector: &DepthProjector, boxes: &[Aabb]) -> Vec<f32> {
    let o = projector.origin();
    let planes: [(usize, f32); 4] = [(2, 0.0), (0, -1.5), (1, -2.2), (1, 2.2)];
    (0..projector.model().pixel_count())
        .map(|i| {
            let r = projector.world_ray(i);
            let mut best = f32::INFINITY;
            for &(axis, at) in &planes {
                let t = (at - o[axis]) / r[axis];
                if t > 0.0 && t < best {
                    best = t;
                }
            }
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
            if best <= 4.5 { best } else { 0.0 }
        })
        .collect()
}

struct Scene {
    projector: DepthProjector,
    baseline: Vec<f32>,
    frame: Vec<f32>,
    cloud: PointCloud,
}

fn scene() -> Scene {
    let pose = look_at(
        Vector3::new(2.3, 0.8, 1.9),
        Vector3::new(-0.2, 0.0, 0.5),
        Vector3::z(),
    )
    .expect("fixed pose");
    let projector = DepthProjector::new(CameraModel::kinect_v2(), pose);
    let table: Aabb = ([-0.6, -0.6, 0.0], [0.4, 0.6, 0.75]);
    let intruder: Aabb = ([-0.1, -0.2, 0.75], [0.25, 0.15, 1.05]);
    let baseline = scene_depth(&projector, &[table]);
    let frame = scene_depth(&projector, &[table, intruder]);
    let mut cloud = PointCloud::default();
    projector.project(&frame, &mut cloud).expect("frame size");
    Scene {
        projector,
        baseline,
        frame,
        cloud,
    }
}

fn filter_for(method: StaticMethod, s: &Scene) -> StaticFilter {
    let mut f = StaticFilter::new(method, StaticFilterConfig::default()).expect("defaults");
    f.capture_baseline(&[&s.baseline], &s.projector)
        .expect("baseline");
    f
}

fn bench(c: &mut Criterion) {
    let s = scene();
    let n = s.cloud.len();
    let voxel = filter_for(StaticMethod::Voxel, &s);
    let kdtree = filter_for(StaticMethod::KdTree, &s);
    let pixel = filter_for(StaticMethod::Pixel, &s);
    let mut out = PointCloud::with_capacity(n);
    let dynamic = voxel.filter(&s.cloud, &mut out).expect("filter");
    let dynamic_pixel = pixel
        .filter_frame(&s.frame, &s.cloud, &mut out)
        .expect("filter");
    let sub = {
        let mut sub = PointCloud::default();
        for i in (0..n).step_by(REFERENCE_STRIDE) {
            sub.push(s.cloud.points[i], s.cloud.pixels[i]);
        }
        sub
    };
    eprintln!(
        "static_filter: frame {} points, baseline {} points, dynamic {} (3D) / {} (pixel); \
         reference runs on {} points (1 in {REFERENCE_STRIDE})",
        n,
        voxel.baseline_points().len(),
        dynamic,
        dynamic_pixel,
        sub.len()
    );

    let mut g = c.benchmark_group("static_filter");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("voxel_512x424", |b| {
        b.iter(|| voxel.filter(black_box(&s.cloud), &mut out).expect("filter"))
    });
    g.bench_function("kdtree_512x424", |b| {
        b.iter(|| {
            kdtree
                .filter(black_box(&s.cloud), &mut out)
                .expect("filter")
        })
    });
    g.bench_function("pixel_frame_512x424", |b| {
        b.iter(|| {
            pixel
                .filter_frame(black_box(&s.frame), black_box(&s.cloud), &mut out)
                .expect("filter")
        })
    });
    g.bench_function("pixel_points_512x424", |b| {
        b.iter(|| pixel.filter(black_box(&s.cloud), &mut out).expect("filter"))
    });
    // Static and dynamic points apart: where the time goes.
    let (mut st, mut dy) = (PointCloud::default(), PointCloud::default());
    for (&p, &px) in s.cloud.points.iter().zip(&s.cloud.pixels) {
        let mut one = PointCloud::default();
        one.push(p, px);
        if voxel.count_dynamic(&one).expect("count") == 0 {
            st.push(p, px);
        } else {
            dy.push(p, px);
        }
    }
    for (name, part) in [("static", &st), ("dynamic", &dy)] {
        g.throughput(Throughput::Elements(part.len() as u64));
        g.bench_function(format!("voxel_{name}_only"), |b| {
            b.iter(|| voxel.count_dynamic(black_box(part)).expect("count"))
        });
        g.bench_function(format!("kdtree_{name}_only"), |b| {
            b.iter(|| kdtree.count_dynamic(black_box(part)).expect("count"))
        });
    }
    g.throughput(Throughput::Elements(sub.len() as u64));
    g.sample_size(10);
    g.bench_function(format!("reference_1_in_{REFERENCE_STRIDE}_points"), |b| {
        b.iter(|| {
            reference::filter(voxel.baseline_points(), 0.02, black_box(&sub), &mut out)
                .expect("filter")
        })
    });
    g.finish();

    let mut g = c.benchmark_group("static_baseline");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for method in [
        StaticMethod::Voxel,
        StaticMethod::KdTree,
        StaticMethod::Pixel,
    ] {
        let mut f = filter_for(method, &s);
        g.bench_function(format!("capture_{method}_512x424"), |b| {
            b.iter(|| {
                f.capture_baseline(&[black_box(&s.baseline)], &s.projector)
                    .expect("baseline")
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
