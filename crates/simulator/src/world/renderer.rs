//! Which depth renderer draws the simulated cameras' frames.
//!
//! The simulator's default is the core's CPU ray caster ([`RayCastCamera`]): its frames are
//! the same bit for bit on every machine, which the event logs, the host loops and the sweeps
//! rely on. A host may hand in another [`DepthRenderer`] (the GPU camera of `reflex-gpu`)
//! through a [`RendererFactory`]; the simulator does not know what is behind it, so it does
//! not depend on a GPU stack.

use std::fmt;
use std::sync::Arc;

use reflex_core::Pose;
use reflex_core::sensing::{CameraModel, DepthRenderer, NoiseModel, RayCastCamera};

/// Makes one depth renderer per simulated camera.
pub trait RendererFactory: Send + Sync {
    /// What draws the frames, for logs and the run summary (e.g. the GPU adapter's name).
    fn describe(&self) -> String;

    /// A renderer for a camera with this model, true pose and noise. The error says why the
    /// camera cannot be drawn (it becomes a scenario error that names the camera).
    fn make(
        &self,
        model: CameraModel,
        camera_to_world: Pose,
        noise: NoiseModel,
    ) -> Result<Box<dyn DepthRenderer + Send>, String>;
}

/// The renderer of every simulated camera of a run.
#[derive(Clone, Default)]
pub enum CameraRenderer {
    /// The core's CPU ray caster: deterministic bit for bit on every machine.
    #[default]
    RayCast,
    /// Another renderer, made by the host's factory.
    Custom(Arc<dyn RendererFactory>),
}

impl CameraRenderer {
    /// What draws the frames, for logs and the run summary.
    pub fn describe(&self) -> String {
        match self {
            CameraRenderer::RayCast => "cpu ray caster".to_owned(),
            CameraRenderer::Custom(f) => f.describe(),
        }
    }

    /// A renderer for one camera.
    pub(crate) fn make(
        &self,
        model: CameraModel,
        camera_to_world: Pose,
        noise: NoiseModel,
    ) -> Result<Box<dyn DepthRenderer + Send>, String> {
        match self {
            CameraRenderer::RayCast => RayCastCamera::new(model, camera_to_world, noise)
                .map(|c| Box::new(c) as Box<dyn DepthRenderer + Send>)
                .map_err(|e| e.to_string()),
            CameraRenderer::Custom(f) => f.make(model, camera_to_world, noise),
        }
    }
}

impl fmt::Debug for CameraRenderer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CameraRenderer({})", self.describe())
    }
}

/// Two choices are equal when they are the ray caster, or the same factory.
impl PartialEq for CameraRenderer {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (CameraRenderer::RayCast, CameraRenderer::RayCast) => true,
            (CameraRenderer::Custom(a), CameraRenderer::Custom(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}
