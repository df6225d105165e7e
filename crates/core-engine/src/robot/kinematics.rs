//! Forward kinematics: every link's pose from a joint vector, in one pass over the tree order,
//! writing into a caller-owned buffer (nothing is allocated per call).

use crate::error::{CoreError, Result};
use crate::math::Pose;

use super::model::{RobotModel, ValueSource};

impl RobotModel {
    /// A buffer of link poses of the right size, for [`RobotModel::forward_kinematics`].
    pub fn pose_buffer(&self) -> Vec<Pose> {
        vec![Pose::identity(); self.links.len()]
    }

    /// Checks that `poses` has one pose per link (what every query over placed links takes).
    pub fn check_link_poses(&self, poses: &[Pose]) -> Result<()> {
        if poses.len() != self.links.len() {
            return Err(CoreError::WrongLength {
                what: "link poses",
                expected: self.links.len(),
                actual: poses.len(),
            });
        }
        Ok(())
    }

    /// Poses of every link (tree order, as [`RobotModel::links`]) in the frame of the root link.
    pub fn forward_kinematics(&self, q: &[f64], poses: &mut [Pose]) -> Result<()> {
        self.forward_kinematics_from(&Pose::identity(), q, poses)
    }

    /// Poses of every link with the root link at `base` (for example the robot's mounting pose
    /// in the cell). Values outside the joint limits are computed as given (check them with
    /// [`RobotModel::check_positions`] where that matters).
    pub fn forward_kinematics_from(
        &self,
        base: &Pose,
        q: &[f64],
        poses: &mut [Pose],
    ) -> Result<()> {
        if q.len() != self.dof() {
            return Err(CoreError::WrongLength {
                what: "joint vector",
                expected: self.dof(),
                actual: q.len(),
            });
        }
        if poses.len() != self.links.len() {
            return Err(CoreError::WrongLength {
                what: "link pose buffer",
                expected: self.links.len(),
                actual: poses.len(),
            });
        }
        poses[0] = *base;
        for i in 1..self.links.len() {
            let joint = &self.joints[self.links[i]
                .parent_joint
                .expect("only the root has no parent")];
            let value = match self.sources[i] {
                ValueSource::Fixed => 0.0,
                ValueSource::Independent(slot) => q[slot],
                ValueSource::Mimic {
                    leader,
                    multiplier,
                    offset,
                } => multiplier * q[leader] + offset,
            };
            // Parents come first in tree order, so poses[parent] is already final.
            poses[i] = poses[joint.parent] * joint.transform(value);
        }
        Ok(())
    }
}
