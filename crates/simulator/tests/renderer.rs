//! The simulator's cameras draw through the renderer a host gives (`SimOptions::renderer`):
//! a factory's renderer is what captures every frame, the default is the CPU ray caster, and a
//! factory that cannot draw a camera is refused with the camera named.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use reflex_core::Pose;
use reflex_core::sensing::{
    CameraModel, DepthFrame, DepthRenderer, NoiseModel, RayCastCamera, RenderScene, RenderStats,
};
use reflex_sim::{CameraRenderer, RendererFactory, SimError, SimOptions, Simulation};

fn scenario() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/bin_picking.ron")
}

/// The ray caster, counting the frames it draws.
struct Counting {
    inner: RayCastCamera,
    frames: Arc<AtomicUsize>,
}

impl DepthRenderer for Counting {
    fn model(&self) -> &CameraModel {
        self.inner.model()
    }
    fn camera_to_world(&self) -> &Pose {
        self.inner.camera_to_world()
    }
    fn noise(&self) -> &NoiseModel {
        self.inner.noise()
    }
    fn render(
        &mut self,
        scene: &RenderScene,
        frame_seed: u64,
        out: &mut DepthFrame,
    ) -> reflex_core::Result<RenderStats> {
        self.frames.fetch_add(1, Ordering::Relaxed);
        self.inner.render(scene, frame_seed, out)
    }
}

struct CountingFactory(Arc<AtomicUsize>);

impl RendererFactory for CountingFactory {
    fn describe(&self) -> String {
        "counting ray caster".into()
    }
    fn make(
        &self,
        model: CameraModel,
        pose: Pose,
        noise: NoiseModel,
    ) -> Result<Box<dyn DepthRenderer + Send>, String> {
        let inner = RayCastCamera::new(model, pose, noise).map_err(|e| e.to_string())?;
        Ok(Box::new(Counting {
            inner,
            frames: self.0.clone(),
        }))
    }
}

struct Refusing;

impl RendererFactory for Refusing {
    fn describe(&self) -> String {
        "a renderer without a device".into()
    }
    fn make(
        &self,
        _: CameraModel,
        _: Pose,
        _: NoiseModel,
    ) -> Result<Box<dyn DepthRenderer + Send>, String> {
        Err("no device".into())
    }
}

fn options(renderer: CameraRenderer) -> SimOptions {
    SimOptions {
        duration: Some(1.0),
        camera_size: Some((128, 106)),
        react: true,
        renderer,
        ..Default::default()
    }
}

#[test]
fn a_hosts_renderer_draws_every_frame_and_is_named_in_the_summary() {
    let frames = Arc::new(AtomicUsize::new(0));
    let factory = CameraRenderer::Custom(Arc::new(CountingFactory(frames.clone())));
    let mut custom = Simulation::open_with(&scenario(), &options(factory)).unwrap();
    let summary = custom.run_to_end().unwrap();
    let captured: u64 = summary.cameras.iter().map(|c| c.frames).sum();
    assert!(captured > 20, "{captured} frames in 1 s at 30 Hz");
    // Every captured frame, and before them the static baseline the controller learns from
    // each camera's empty-cell frames.
    let baseline = reflex_sim::simulation::BASELINE_FRAMES as u64 * summary.cameras.len() as u64;
    assert_eq!(frames.load(Ordering::Relaxed) as u64, captured + baseline);
    assert_eq!(summary.camera_renderer, "counting ray caster");

    // The same renderer behind the factory gives the default run, bit for bit.
    let mut default = Simulation::open_with(&scenario(), &options(Default::default())).unwrap();
    let expected = default.run_to_end().unwrap();
    assert_eq!(expected.camera_renderer, "cpu ray caster");
    assert_eq!(
        reflex_sim::Summary {
            camera_renderer: expected.camera_renderer.clone(),
            ..summary
        },
        expected
    );
}

#[test]
fn a_renderer_that_cannot_draw_a_camera_is_refused_naming_it() {
    let Err(err) = Simulation::open_with(
        &scenario(),
        &options(CameraRenderer::Custom(Arc::new(Refusing))),
    ) else {
        panic!("a camera nothing can draw was accepted");
    };
    let text = err.to_string();
    assert!(matches!(err, SimError::App(_)), "a scenario error: {err:?}");
    for part in [
        "cameras[0] 'kinect'",
        "a renderer without a device",
        "no device",
    ] {
        assert!(text.contains(part), "{part:?} missing from: {text}");
    }
}
