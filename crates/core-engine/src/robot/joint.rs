//! Joints: their kinds, limits and mimic relations.

use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};

use crate::math::Pose;

/// How a joint moves its child link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis, unbounded.
    Continuous,
    /// Translation along the axis, within limits.
    Prismatic,
    /// No motion.
    Fixed,
}

impl JointKind {
    /// The URDF spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }

    /// Whether a value moves the child (every kind but `Fixed`).
    pub fn is_movable(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }
}

/// Position and velocity limits of a joint (radians or metres, per second).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position; `-inf` for a continuous joint.
    pub lower: f64,
    /// Highest position; `+inf` for a continuous joint.
    pub upper: f64,
    /// Largest speed magnitude; `+inf` where the URDF gives none.
    pub velocity: f64,
    /// Largest effort (N or N m); `+inf` where the URDF gives none.
    pub effort: f64,
}

impl JointLimits {
    /// No limits at all (fixed and continuous joints).
    pub const UNBOUNDED: JointLimits = JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };

    /// Whether `value` lies within `[lower, upper]`, with a tolerance for rounding.
    pub fn contains(&self, value: f64) -> bool {
        value >= self.lower - 1e-9 && value <= self.upper + 1e-9
    }
}

/// A joint whose value follows another: `value = multiplier * leader + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// Index (in [`super::RobotModel::joints`]) of the joint followed. Always an independent
    /// joint: chains of mimics are resolved at load time.
    pub leader: usize,
    /// Scale applied to the leader's value.
    pub multiplier: f64,
    /// Offset added after scaling.
    pub offset: f64,
}

/// One joint of the kinematic tree.
#[derive(Debug, Clone)]
pub struct Joint {
    /// Name, unique in the model.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Pose of the joint frame in the parent link's frame (the URDF `<origin>`).
    pub origin: Pose,
    /// Unit axis in the joint frame (revolute, continuous, prismatic).
    pub axis: Unit<Vector3<f64>>,
    /// Limits (unbounded for continuous and fixed joints).
    pub limits: JointLimits,
    /// Set when this joint follows another.
    pub mimic: Option<Mimic>,
}

impl Joint {
    /// Whether the joint has a value of its own in the joint vector (movable and not a mimic).
    pub fn is_independent(&self) -> bool {
        self.kind.is_movable() && self.mimic.is_none()
    }

    /// The child's pose in the parent's frame for a joint value: `origin * motion(value)`.
    #[inline]
    pub fn transform(&self, value: f64) -> Pose {
        match self.kind {
            JointKind::Fixed => self.origin,
            JointKind::Revolute | JointKind::Continuous => {
                self.origin * UnitQuaternion::from_axis_angle(&self.axis, value)
            }
            JointKind::Prismatic => {
                self.origin * Translation3::from(self.axis.into_inner() * value)
            }
        }
    }
}
