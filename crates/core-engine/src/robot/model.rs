//! The robot model: links in tree order, joints, the joint vector, and collision geometry.

use crate::error::{CoreError, Result};

use super::geometry::{CollisionShape, Obb};
use super::joint::{Joint, JointKind};

/// One rigid body of the robot.
#[derive(Debug, Clone)]
pub struct Link {
    /// Name, unique in the model.
    pub name: String,
    /// The joint whose child this link is (`None` for the root).
    pub parent_joint: Option<usize>,
    /// Collision shapes in the link frame (empty for links without geometry).
    pub shapes: Vec<CollisionShape>,
    /// Bounding box of `shapes` in the link frame (`None` without shapes), unpadded.
    pub obb: Option<Obb>,
}

/// Where forward kinematics takes a joint's value from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ValueSource {
    Fixed,
    Independent(usize),
    Mimic {
        leader: usize,
        multiplier: f64,
        offset: f64,
    },
}

/// A robot: links (root first, every parent before its children), joints in URDF order, and
/// the joint vector, which holds one value per independent joint (movable, not a mimic) in
/// URDF order. Immutable once built; share it freely between threads.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub(crate) name: String,
    pub(crate) links: Vec<Link>,
    pub(crate) joints: Vec<Joint>,
    /// Joint index of each entry of the joint vector.
    pub(crate) independent: Vec<usize>,
    /// Per link (tree order), where its parent joint's value comes from.
    pub(crate) sources: Vec<ValueSource>,
}

impl RobotModel {
    /// A copy of the model with `shape` (in the link frame) added to link `link`, for a tool
    /// or a carried part that the planner must keep clear too; the link's bounding box grows
    /// to hold it. An index past the links is an error.
    pub fn with_attached_shape(&self, link: usize, shape: CollisionShape) -> Result<RobotModel> {
        let count = self.links.len();
        let mut model = self.clone();
        let Some(l) = model.links.get_mut(link) else {
            return Err(CoreError::Parameter {
                name: "link",
                value: link as f64,
                message: format!("the robot has {count} links"),
            });
        };
        l.shapes.push(shape);
        l.obb = Obb::enclosing(&l.shapes);
        Ok(model)
    }

    /// The URDF `<robot name>`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Links, root first, each parent before its children.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Joints in URDF order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Number of values in a joint vector (independent joints).
    pub fn dof(&self) -> usize {
        self.independent.len()
    }

    /// The joints that make up the joint vector, in its order.
    pub fn independent_joints(&self) -> impl ExactSizeIterator<Item = &Joint> {
        self.independent.iter().map(|&j| &self.joints[j])
    }

    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of a joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The joint vector with every value at zero (outside the limits of some robots: see
    /// [`RobotModel::home_positions`] for a robot state).
    pub fn zero_positions(&self) -> Vec<f64> {
        vec![0.0; self.dof()]
    }

    /// A valid joint vector to start from when none is given: zero clamped into each joint's
    /// limits (the Panda's fourth joint, for one, cannot be at zero). Within the limits, not
    /// necessarily free of self-collision (the Panda's fingers touch its link 5 there).
    pub fn home_positions(&self) -> Vec<f64> {
        self.independent_joints()
            .map(|j| {
                let (lo, hi) = (j.limits.lower, j.limits.upper);
                if lo <= hi { 0.0f64.clamp(lo, hi) } else { 0.0 }
            })
            .collect()
    }

    /// Builds a joint vector from named values; joints not named take their home value
    /// ([`RobotModel::home_positions`]: zero clamped into the limits), so the result is valid
    /// whatever the limits. A named value must be finite and within its joint's limits;
    /// naming a mimic joint is allowed only when its value agrees with its leader's.
    pub fn positions_from_named(&self, named: &[(String, f64)]) -> Result<Vec<f64>> {
        let mut q = self.home_positions();
        let mut mimics = Vec::new();
        for (name, value) in named {
            let index = self
                .joint_index(name)
                .ok_or_else(|| self.unknown_joint(name))?;
            let joint = &self.joints[index];
            if !value.is_finite() {
                return Err(CoreError::JointValue {
                    joint: name.clone(),
                    message: format!("value {value} is not a finite number"),
                });
            }
            if !joint.kind.is_movable() {
                return Err(CoreError::JointValue {
                    joint: name.clone(),
                    message: "is a fixed joint and takes no value".into(),
                });
            }
            if !joint.limits.contains(*value) {
                return Err(CoreError::JointValue {
                    joint: name.clone(),
                    message: format!(
                        "value {value} is outside its limits [{}, {}] (values are radians for \
                         revolute joints, metres for prismatic ones)",
                        joint.limits.lower, joint.limits.upper
                    ),
                });
            }
            match self.independent.iter().position(|&j| j == index) {
                Some(k) => q[k] = *value,
                None => mimics.push((index, *value)),
            }
        }
        for (index, value) in mimics {
            let joint = &self.joints[index];
            let mimic = joint
                .mimic
                .expect("a movable joint outside the joint vector is a mimic");
            let leader_slot = self
                .independent
                .iter()
                .position(|&j| j == mimic.leader)
                .expect("mimic leaders are independent joints");
            let implied = mimic.multiplier * q[leader_slot] + mimic.offset;
            if (implied - value).abs() > 1e-9 {
                return Err(CoreError::JointValue {
                    joint: joint.name.clone(),
                    message: format!(
                        "mimics '{}' (value = {} * leader + {}), so it is {implied} here, not \
                         {value}; set '{}' instead",
                        self.joints[mimic.leader].name,
                        mimic.multiplier,
                        mimic.offset,
                        self.joints[mimic.leader].name
                    ),
                });
            }
        }
        Ok(q)
    }

    /// Checks a joint vector: right length, finite values, within limits.
    pub fn check_positions(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(CoreError::WrongLength {
                what: "joint vector",
                expected: self.dof(),
                actual: q.len(),
            });
        }
        for (value, joint) in q.iter().zip(self.independent_joints()) {
            if !value.is_finite() || !joint.limits.contains(*value) {
                return Err(CoreError::JointValue {
                    joint: joint.name.clone(),
                    message: format!(
                        "value {value} is not finite or outside [{}, {}]",
                        joint.limits.lower, joint.limits.upper
                    ),
                });
            }
        }
        Ok(())
    }

    /// The value of every joint (URDF order) for a joint vector, mimics included.
    pub fn all_joint_values(&self, q: &[f64]) -> Result<Vec<f64>> {
        if q.len() != self.dof() {
            return Err(CoreError::WrongLength {
                what: "joint vector",
                expected: self.dof(),
                actual: q.len(),
            });
        }
        let mut out = vec![0.0; self.joints.len()];
        for (slot, &j) in self.independent.iter().enumerate() {
            out[j] = q[slot];
        }
        for (j, joint) in self.joints.iter().enumerate() {
            if let Some(m) = joint.mimic {
                out[j] = m.multiplier * out[m.leader] + m.offset;
            }
            if joint.kind == JointKind::Fixed {
                out[j] = 0.0;
            }
        }
        Ok(out)
    }

    fn unknown_joint(&self, name: &str) -> CoreError {
        CoreError::UnknownJoint {
            name: name.to_string(),
            known: self
                .joints
                .iter()
                .filter(|j| j.kind.is_movable())
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        }
    }
}
