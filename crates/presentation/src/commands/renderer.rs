//! `--renderer`: which depth renderer draws a scenario's cameras.
//!
//! `auto` (the default) takes the GPU depth camera only on a hardware adapter. On a software
//! one (lavapipe, llvmpipe) the CPU ray caster is several times faster (`cargo bench -p
//! reflex-gpu`), and without any adapter it is the only choice; either way one log line says
//! what was chosen and why, and `summary.json` names it (`camera_renderer`). GPU frames agree
//! with the CPU caster within a millimetre but are not the same bit for bit across drivers, so
//! runs that must be compared byte for byte (event logs, host loops, sweeps) name `cpu`.

use reflex_sim::CameraRenderer;

use crate::error::CliError;

/// The choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RendererArg {
    /// The GPU camera on a hardware adapter, else the CPU ray caster (with a log line).
    #[default]
    Auto,
    /// The CPU ray caster: the same frames bit for bit on every machine.
    Cpu,
    /// The GPU depth camera on the first adapter found, software ones included; an error
    /// where there is none.
    Gpu,
}

/// The renderer for `choice`, with the log line of an automatic choice.
pub fn choose(choice: RendererArg) -> Result<CameraRenderer, CliError> {
    match choice {
        RendererArg::Cpu => Ok(CameraRenderer::RayCast),
        RendererArg::Gpu => gpu::open(true),
        RendererArg::Auto => gpu::open(false),
    }
}

#[cfg(feature = "gpu")]
mod gpu {
    use std::sync::Arc;

    use reflex_core::Pose;
    use reflex_core::sensing::{CameraModel, DepthRenderer, NoiseModel};
    use reflex_gpu::{GpuCamera, GpuContext};
    use reflex_sim::{CameraRenderer, RendererFactory};

    use crate::error::CliError;

    /// Every camera of a run draws on one device.
    struct GpuFactory(Arc<GpuContext>);

    impl RendererFactory for GpuFactory {
        fn describe(&self) -> String {
            format!("gpu depth camera on {}", self.0.adapter())
        }

        fn make(
            &self,
            model: CameraModel,
            camera_to_world: Pose,
            noise: NoiseModel,
        ) -> Result<Box<dyn DepthRenderer + Send>, String> {
            GpuCamera::new(self.0.clone(), model, camera_to_world, noise)
                .map(|c| Box::new(c) as Box<dyn DepthRenderer + Send>)
                .map_err(|e| e.to_string())
        }
    }

    pub(super) fn open(required: bool) -> Result<CameraRenderer, CliError> {
        match GpuContext::new() {
            Ok(context) if required || !context.is_software() => {
                tracing::info!("cameras: the GPU depth camera on {}", context.adapter());
                Ok(CameraRenderer::Custom(Arc::new(GpuFactory(context))))
            }
            Ok(context) => {
                tracing::info!(
                    "cameras: the CPU ray caster (the only GPU adapter, {}, is a software one, \
                     slower than the ray caster; --renderer gpu takes it anyway)",
                    context.adapter()
                );
                Ok(CameraRenderer::RayCast)
            }
            Err(e) if required => Err(CliError::Input(format!(
                "--renderer gpu: {e}; install a Vulkan driver (Debian: mesa-vulkan-drivers) or \
                 use --renderer cpu"
            ))),
            Err(e) => {
                tracing::info!("cameras: the CPU ray caster (no GPU adapter: {e})");
                Ok(CameraRenderer::RayCast)
            }
        }
    }
}

#[cfg(not(feature = "gpu"))]
mod gpu {
    use reflex_sim::CameraRenderer;

    use crate::error::CliError;

    pub(super) fn open(required: bool) -> Result<CameraRenderer, CliError> {
        if required {
            return Err(CliError::Input(
                "--renderer gpu: this reflex was built without its `gpu` feature; rebuild with \
                 it or use --renderer cpu"
                    .into(),
            ));
        }
        tracing::info!("cameras: the CPU ray caster (built without the `gpu` feature)");
        Ok(CameraRenderer::RayCast)
    }
}
