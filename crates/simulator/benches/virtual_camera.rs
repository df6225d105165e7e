//! Frame time of the virtual depth camera on the default scenario (`bin_picking`, the robot
//! and the AGV box in view, Kinect-like noise), at the report's 512 x 424 and at 1280 x 720.
//! The static image is cached; each frame re-casts the moving bodies' pixels and adds noise.

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use reflex_sim::{SimOptions, Simulation};

fn bench(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/bin_picking.ron");
    let mut group = c.benchmark_group("virtual_camera_frame");
    group.sample_size(20);
    group.measurement_time(std::time::Duration::from_secs(4));
    for (w, h) in [(512u32, 424u32), (1280, 720)] {
        let options = SimOptions {
            capture: false,
            camera_size: Some((w, h)),
            ..Default::default()
        };
        let mut sim = Simulation::open_with(&path, &options).expect("the default scenario");
        while sim.time() < 5.2 {
            sim.step().expect("steps");
        }
        sim.world_mut().capture_now(0).expect("renders"); // static image, once
        group.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| {
                sim.world_mut().capture_now(0).expect("renders");
                sim.drain_events();
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
