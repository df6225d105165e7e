//! Scoring a robot filter against the simulator's labels: over a whole run, how many of the
//! pixels where the camera sees the robot itself the filter keeps (each one would be a point
//! of the robot mistaken for an obstacle).

use reflex_core::filtering::RobotFilter;
use reflex_core::sensing::PointCloud;

use super::Simulation;
use crate::error::Result;
use crate::events::LabelKind;
use crate::world::DeliveryKind;

/// What [`Simulation::score_robot_filter`] counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OwnPixels {
    /// Valid pixels, over every freshly delivered frame, where a camera saw the robot (or its tool).
    pub seen: usize,
    /// Of those, the points the robot filter kept.
    pub kept: usize,
}

impl Simulation {
    /// Runs to the end; for every fresh frame a camera delivers, filters the points of the pixels
    /// labelled as the robot (and only those) with `filter` placed at that step's joints.
    /// `filter` carries the padding and any attached tool the caller chose.
    pub fn score_robot_filter(&mut self, filter: &mut RobotFilter) -> Result<OwnPixels> {
        let robot_labels: Vec<u16> = self
            .world()
            .labels()
            .iter()
            .filter(|l| l.kind == LabelKind::Robot)
            .map(|l| l.id)
            .collect();
        let model = self.world().robot().clone();
        let mut score = OwnPixels::default();
        let (mut depth, mut cloud, mut out) =
            (Vec::new(), PointCloud::default(), PointCloud::default());
        while !self.is_finished() {
            self.step()?;
            let world = self.world();
            if world.deliveries().is_empty() {
                continue;
            }
            filter.update(&model, world.link_poses())?;
            // Fresh frames only: a frozen camera's frame shows the robot where it was.
            for d in world
                .deliveries()
                .iter()
                .filter(|d| d.kind == DeliveryKind::Fresh)
            {
                let Some((frame, _)) = world.camera_frame(d.camera) else {
                    continue;
                };
                depth.clear();
                depth.extend(
                    frame
                        .depth
                        .iter()
                        .zip(&frame.labels)
                        .map(|(&v, l)| if robot_labels.contains(l) { v } else { 0.0 }),
                );
                let Some(projector) = world.camera_projector(d.camera) else {
                    continue;
                };
                projector.project(&depth, &mut cloud)?;
                filter.filter(&cloud, projector.origin(), &mut out);
                score.seen += cloud.len();
                score.kept += out.len();
            }
        }
        Ok(score)
    }
}
