//! Rigid transforms in `f32`, the pose every cheap bound is placed by (the planner's forward
//! kinematics produces them; the bounds read them).

use crate::math::Pose;

/// A rigid transform in `f32`: row-major rotation and translation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine32 {
    /// Row-major 3x3 rotation.
    pub r: [f32; 9],
    /// Translation.
    pub t: [f32; 3],
}

impl Affine32 {
    /// The identity.
    pub const IDENTITY: Self = Self {
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        t: [0.0; 3],
    };

    /// From an `f64` pose (rounded once).
    pub fn from_pose(pose: &Pose) -> Self {
        let m = pose.rotation.to_rotation_matrix();
        let m = m.matrix();
        let mut r = [0.0f32; 9];
        for i in 0..3 {
            for j in 0..3 {
                r[3 * i + j] = m[(i, j)] as f32;
            }
        }
        let v = pose.translation.vector;
        Self {
            r,
            t: [v.x as f32, v.y as f32, v.z as f32],
        }
    }

    /// `self * p`.
    #[inline(always)]
    pub fn apply(&self, p: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + self.t[0],
            r[3] * p[0] + r[4] * p[1] + r[5] * p[2] + self.t[1],
            r[6] * p[0] + r[7] * p[1] + r[8] * p[2] + self.t[2],
        ]
    }

    /// `self * other`.
    #[inline(always)]
    pub fn compose(&self, o: &Affine32) -> Affine32 {
        let a = &self.r;
        let b = &o.r;
        let mut r = [0.0f32; 9];
        for i in 0..3 {
            for j in 0..3 {
                r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
            }
        }
        Affine32 {
            r,
            t: self.apply(o.t),
        }
    }

    /// The inverse (rotation transposed).
    pub fn inverse(&self) -> Affine32 {
        let r = &self.r;
        let rt = [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]];
        let t = self.t;
        let inv = Affine32 { r: rt, t: [0.0; 3] };
        let mt = inv.apply(t);
        Affine32 {
            r: rt,
            t: [-mt[0], -mt[1], -mt[2]],
        }
    }
}

impl Affine32 {
    /// `R v` (a direction into the outer frame).
    #[inline(always)]
    pub fn rotate(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
            r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
            r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
        ]
    }

    /// `R^T v` (a direction into this frame).
    #[inline(always)]
    pub fn rotate_back(&self, v: [f32; 3]) -> [f32; 3] {
        let r = &self.r;
        [
            r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
            r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
            r[2] * v[0] + r[5] * v[1] + r[8] * v[2],
        ]
    }

    /// `self^-1 * p` (a point into this frame).
    #[inline(always)]
    pub fn apply_inverse(&self, p: [f32; 3]) -> [f32; 3] {
        self.rotate_back([p[0] - self.t[0], p[1] - self.t[1], p[2] - self.t[2]])
    }
}
