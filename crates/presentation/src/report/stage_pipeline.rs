//! The pipeline's stages for `reflex run`'s snapshots: a pipeline of its own, built like the
//! controller's (same robot, base, cameras, configuration and baselines of the empty cell, the
//! robot at its start joints), runs a snapshot frame with the robot where it is, so that the
//! clouds per stage can be written for any camera at any time without reaching into the
//! controller. Snapshots only: the controller's decisions are untouched.

use std::path::{Path, PathBuf};

use reflex_core::pipeline::Pipeline;
use reflex_sim::Simulation;

use super::stage_clouds::{Labels, write_stages};
use crate::error::CliError;

/// Points with their ground-truth label (0: none).
pub type LabelledCloud = Vec<([f32; 3], u16)>;

pub struct StagePipeline {
    pipeline: Pipeline,
}

impl StagePipeline {
    /// Built from the simulation at its start (before any step).
    pub fn new(sim: &mut Simulation) -> Result<Self, CliError> {
        let pipeline = sim.pipeline_like_controller()?;
        Ok(Self { pipeline })
    }

    /// Runs camera `camera`'s latest frame with the robot at its present joints: the four
    /// stage clouds (raw, after the robot filter, after the static filter, obstacles) with each
    /// point's ground-truth label. `None` when the camera has no frame yet.
    pub fn stages(
        &mut self,
        sim: &Simulation,
        camera: usize,
    ) -> Result<Option<[LabelledCloud; 4]>, CliError> {
        let world = sim.world();
        let (Some((frame, _)), Some(projector)) =
            (world.camera_frame(camera), world.camera_projector(camera))
        else {
            return Ok(None);
        };
        self.pipeline.set_joint_positions(world.joint_positions())?;
        let report = self.pipeline.process(camera, &frame.depth)?;
        let mut raw = reflex_core::sensing::PointCloud::default();
        projector.project(&frame.depth, &mut raw)?;
        let [_, first, second] = self.pipeline.stage_clouds();
        let after_robot = if report.static_first { second } else { first };
        let label = |c: &reflex_core::sensing::PointCloud| {
            c.points
                .iter()
                .zip(&c.pixels)
                .map(|(p, &px)| (*p, frame.labels.get(px as usize).copied().unwrap_or(0)))
                .collect::<Vec<_>>()
        };
        Ok(Some([
            label(&raw),
            label(after_robot),
            label(second),
            label(self.pipeline.obstacle_points()),
        ]))
    }

    /// Runs camera `camera`'s latest frame with the robot at its present joints and writes its
    /// four stage clouds as `STEM_N_STAGE.ply`. Nothing when the camera has no frame yet.
    pub fn write(
        &mut self,
        sim: &Simulation,
        camera: usize,
        stem: &Path,
    ) -> Result<Vec<PathBuf>, CliError> {
        let world = sim.world();
        let (Some((frame, _)), Some(projector)) =
            (world.camera_frame(camera), world.camera_projector(camera))
        else {
            return Ok(Vec::new());
        };
        self.pipeline.set_joint_positions(world.joint_positions())?;
        let report = self.pipeline.process(camera, &frame.depth)?;
        let labels = Labels {
            per_pixel: Some(&frame.labels),
            table: world.labels(),
        };
        write_stages(
            &self.pipeline,
            &report,
            projector,
            &frame.depth,
            &labels,
            stem,
        )
    }
}
