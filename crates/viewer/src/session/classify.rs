//! What the pipeline did with each point of a frame: a pipeline of the viewer's own, built
//! like the controller's (same robot, base, cameras, configuration and baselines of the empty
//! cell with the robot at its start joints), runs each captured frame with the robot where it
//! is, and every back-projected point gets the class of the stage that dropped it (or
//! *obstacle* when it reached the detector). The controller is never touched: what it
//! decided is read from it, what it filtered is recomputed here (the same code on the same
//! inputs; `reflex run`'s PLY stage clouds are made the same way).

use reflex_core::pipeline::Pipeline;
use reflex_core::sensing::PointCloud;
use reflex_sim::Simulation;
use reflex_sim::events::LabelKind;

use crate::error::Result;

/// What happened to a point, in pipeline order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum PointClass {
    /// Dropped by the robot filter (inside the robot's padded geometry).
    Robot = 0,
    /// Dropped by the static filter (near the empty cell's baseline).
    Static = 1,
    /// Dropped by the noise-cluster filter (a cluster too small to be an obstacle).
    Noise = 2,
    /// Kept: what the detector measures against the robot.
    Obstacle = 3,
}

impl PointClass {
    /// Every class, in pipeline order.
    pub const ALL: [PointClass; 4] = [
        PointClass::Robot,
        PointClass::Static,
        PointClass::Noise,
        PointClass::Obstacle,
    ];

    /// The class a ground-truth label kind stands for (label 0, nothing: `None`).
    pub fn from_truth(kind: Option<LabelKind>) -> Option<PointClass> {
        kind.map(|k| match k {
            LabelKind::Robot => PointClass::Robot,
            LabelKind::Static => PointClass::Static,
            LabelKind::Obstacle => PointClass::Obstacle,
        })
    }
}

/// One point of the drawn cloud.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CloudPoint {
    /// World position, metres.
    pub position: [f32; 3],
    /// What the pipeline did with it.
    pub class: PointClass,
    /// What it hit (ground truth), where the simulator knows.
    pub truth: Option<PointClass>,
}

/// The viewer's pipeline and its scratch buffers (reused from frame to frame).
pub struct Classifier {
    pipeline: Pipeline,
    raw: PointCloud,
    class_of_pixel: Vec<PointClass>,
    /// Label id to kind (index 0: nothing).
    kinds: Vec<Option<LabelKind>>,
}

impl Classifier {
    /// Built from the simulation at its start (before any step).
    pub fn new(sim: &mut Simulation) -> Result<Self> {
        let pipeline = sim.pipeline_like_controller()?;
        let world = sim.world();
        let mut kinds = vec![None];
        for l in world.labels() {
            let id = l.id as usize;
            if kinds.len() <= id {
                kinds.resize(id + 1, None);
            }
            kinds[id] = Some(l.kind);
        }
        Ok(Self {
            pipeline,
            raw: PointCloud::default(),
            class_of_pixel: Vec::new(),
            kinds,
        })
    }

    /// Classifies camera `camera`'s latest frame with the robot at its present joints into
    /// `out` (cleared first). Nothing when the camera has no frame yet.
    pub fn classify(
        &mut self,
        sim: &Simulation,
        camera: usize,
        out: &mut Vec<CloudPoint>,
    ) -> Result<()> {
        out.clear();
        let world = sim.world();
        let (Some((frame, _)), Some(projector)) =
            (world.camera_frame(camera), world.camera_projector(camera))
        else {
            return Ok(());
        };
        self.pipeline.set_joint_positions(world.joint_positions())?;
        let report = self.pipeline.process(camera, &frame.depth)?;
        projector.project(&frame.depth, &mut self.raw)?;
        // Every point starts as dropped by the first filter; each later stage's survivors are
        // promoted, so a point ends with the class of the stage that dropped it.
        let (first, second) = if report.static_first {
            (PointClass::Static, PointClass::Robot)
        } else {
            (PointClass::Robot, PointClass::Static)
        };
        self.class_of_pixel.clear();
        self.class_of_pixel.resize(frame.depth.len(), first);
        let [_, after_first, after_both] = self.pipeline.stage_clouds();
        let promote = |cells: &mut [PointClass], cloud: &PointCloud, class: PointClass| {
            for &px in &cloud.pixels {
                if let Some(c) = cells.get_mut(px as usize) {
                    *c = class;
                }
            }
        };
        // Either order, the second stage cloud holds the first filter's survivors and the
        // third the points after both (with the static filter first, the dynamic points).
        promote(&mut self.class_of_pixel, after_first, second);
        promote(&mut self.class_of_pixel, after_both, PointClass::Noise);
        promote(
            &mut self.class_of_pixel,
            self.pipeline.obstacle_points(),
            PointClass::Obstacle,
        );
        out.reserve(self.raw.points.len());
        for (p, &px) in self.raw.points.iter().zip(&self.raw.pixels) {
            let label = frame.labels.get(px as usize).copied().unwrap_or(0) as usize;
            out.push(CloudPoint {
                position: *p,
                class: self.class_of_pixel[px as usize],
                truth: PointClass::from_truth(self.kinds.get(label).copied().flatten()),
            });
        }
        Ok(())
    }
}
