//! Point against shape: one branch-free `f32` distance formula for every primitive (exact for
//! boxes, cylinders, capsules and balls; a lower bound by the local box for anything else),
//! placed once per frame and evaluated per point.

/// How far apart [`PointBound::distance`] and parry's distance may be, metres: both are `f32`
/// over coordinates of a few metres (rounding near 1e-6); this is a hundred times that.
pub const POINT_SLACK: f32 = 1e-4;

/// A cheap `f32` distance from a point to a shape, one branch-free formula for every kind,
/// so that it vectorizes over points (the detector's cull and the robot filter's primitives). In the bound's frame (`local = axes * (p - origin)`),
/// with `q = max(|local| - half, 0)` per axis:
/// `distance = max(hypot(q.x, q.z) - radial, 0) hypot q.y - round`.
///
/// - box: `half` = half extents, `radial = round = 0` (exact);
/// - cylinder (parry's Y axis): `half = (0, h, 0)`, `radial = r` (exact);
/// - capsule (segment on local Y) and ball: `half = (0, h, 0)`, `round = r` (exact outside,
///   negative inside, where parry says 0);
/// - anything else: the box of its local AABB, a lower bound only.
///
/// Exact kinds agree with parry within [`POINT_SLACK`]; all kinds are at most parry's
/// distance plus that: `distance - POINT_SLACK` is a lower bound the detector culls with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointBound {
    origin: [f32; 3],
    /// Rows: the bound's axes in world coordinates.
    axes: [[f32; 3]; 3],
    half: [f32; 3],
    radial: f32,
    round: f32,
}

/// `max(x, 0)` as one `maxps` (the NaN-aware `f32::max` costs a compare and a blend).
#[inline(always)]
fn pos(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}

impl PointBound {
    /// The bound of `shape` placed at `pose`.
    pub fn new(shape: &dyn parry3d::shape::Shape, pose: &parry3d::math::Pose) -> Self {
        use parry3d::math::Vec3;
        let axes_of = |rotation: parry3d::math::Rot3| {
            let rows = [Vec3::X, Vec3::Y, Vec3::Z].map(|e| rotation * e);
            rows.map(|r| [r.x, r.y, r.z])
        };
        let world = |v: Vec3| [v.x, v.y, v.z];
        let boxed = |centre: Vec3, half: Vec3| Self {
            origin: world(pose.transform_point(centre)),
            axes: axes_of(pose.rotation),
            half: [half.x, half.y, half.z],
            radial: 0.0,
            round: 0.0,
        };
        if let Some(cuboid) = shape.as_cuboid() {
            boxed(Vec3::ZERO, cuboid.half_extents)
        } else if let Some(cylinder) = shape.as_cylinder() {
            Self {
                half: [0.0, cylinder.half_height, 0.0],
                radial: cylinder.radius,
                ..boxed(Vec3::ZERO, Vec3::ZERO)
            }
        } else if let Some(ball) = shape.as_ball() {
            Self {
                round: ball.radius,
                ..boxed(Vec3::ZERO, Vec3::ZERO)
            }
        } else if let Some(capsule) = shape.as_capsule() {
            // A frame whose Y axis runs along the segment, centred on it.
            let (a, b) = (
                pose.transform_point(capsule.segment.a),
                pose.transform_point(capsule.segment.b),
            );
            let length = (b - a).length();
            let y = if length > 0.0 {
                (b - a) / length
            } else {
                Vec3::Y
            };
            let helper = if y.x.abs() < 0.9 { Vec3::X } else { Vec3::Z };
            let x = helper.cross(y).normalize();
            let z = x.cross(y);
            Self {
                origin: world((a + b) * 0.5),
                axes: [world(x), world(y), world(z)],
                half: [0.0, 0.5 * length, 0.0],
                radial: 0.0,
                round: capsule.radius,
            }
        } else {
            let aabb = shape.compute_local_aabb();
            boxed(aabb.center(), aabb.half_extents())
        }
    }

    /// The distance of one point (see the type's documentation).
    #[inline(always)]
    pub fn distance(&self, x: f32, y: f32, z: f32) -> f32 {
        let (dx, dy, dz) = (x - self.origin[0], y - self.origin[1], z - self.origin[2]);
        let local = self.axes.map(|r| r[0] * dx + r[1] * dy + r[2] * dz);
        let q0 = pos(local[0].abs() - self.half[0]);
        let q1 = pos(local[1].abs() - self.half[1]);
        let q2 = pos(local[2].abs() - self.half[2]);
        let radial = pos((q0 * q0 + q2 * q2).sqrt() - self.radial);
        (radial * radial + q1 * q1).sqrt() - self.round
    }
}

impl PointBound {
    /// Whether [`distance`](Self::distance) is exact (within [`POINT_SLACK`]) for `shape`,
    /// rather than a lower bound: boxes, cylinders, balls and capsules.
    pub fn is_exact_for(shape: &dyn parry3d::shape::Shape) -> bool {
        shape.as_cuboid().is_some()
            || shape.as_cylinder().is_some()
            || shape.as_ball().is_some()
            || shape.as_capsule().is_some()
    }
}
