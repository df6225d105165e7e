//! Cheap, conservative bounds of collision shapes, built once per shape and shared by every
//! query that needs them: the robot filter, the point detector, the planner's checks and the
//! renderer. One file per pair kind, as parry does; every bound is placed by an [`Affine32`].
//!
//! | file | pair kind | used by |
//! | --- | --- | --- |
//! | [`point`] | point against primitive: one branch-free distance, exact for boxes, cylinders, capsules, balls | detector (cull), robot filter |
//! | [`hull`] | point against hull: face planes, exact distance by boundary triangles, ray clip | robot filter, detector, renderer |
//! | [`distance_grid`] | point against hull: the distance sampled in the hull's frame (one lookup, Lipschitz bound) | robot filter, detector, hull pairs |
//! | [`hull_pair`] | hull against hull: a separating axis's gap, a vertex's reach | planner (self-collision of mesh links) |
//! | [`proxy`] | shape against shape: a box and a capsule around each shape, an inner part inside it | planner (self-collision, scene boxes), pair tables |
//! | [`box_box`] | box against box: the 15 separating axes | proxy |
//! | [`segment_box`] | capsule against box | proxy |
//! | [`segment_cylinder`] | capsule against cylinder | proxy |
//! | [`segment`] | capsule against capsule: closest points; convex searches along a segment | all capsule tests |
//! | [`fit`] | the oriented box around a shape that the others start from | proxy, planner spheres |
//!
//! **Why not parry's generic queries for hulls** (the one place this is said): parry answers
//! convex polyhedra by GJK, which is iterative and, near the surface, inexact. Its ray cast
//! reports hits up to centimetres in front of a hull whose face the ray grazes (seen on the
//! UR5's meshes), its point distance calls some points millimetres outside "inside", and
//! its shape distance can come out long (seen up to 11 mm for a capsule against a cylinder,
//! 8 mm between two random hulls, against a brute-force oracle). The bounds here are exact
//! or conservative; where a query still needs parry (a pair the bounds cannot settle), the
//! caller says how it uses parry's answer.

pub mod affine;
pub mod box_box;
pub mod distance_grid;
pub mod fit;
pub mod hull;
pub mod hull_pair;
pub mod point;
pub mod proxy;
pub mod segment;
pub mod segment_box;
pub mod segment_cylinder;

use std::sync::Arc;

use parry3d::shape::ConvexPolyhedron;

pub use affine::Affine32;
pub use distance_grid::DistanceGrid;
pub use hull::HullPlanes;
pub use hull_pair::HullCloud;

/// What every query keeps of a convex hull, built once when the shape is made (a link's mesh
/// at load time) and shared by the robot filter and the point detector.
#[derive(Debug, Clone, PartialEq)]
pub struct HullBounds {
    /// Face planes, exact distance and closest point.
    pub planes: HullPlanes,
    /// The distance grid in the hull's frame ([`distance_grid::GRID_CELL`] cells, reaching
    /// [`distance_grid::GRID_MARGIN`] past the hull).
    pub grid: DistanceGrid,
    /// The hull's vertices as lanes, for support values ([`hull_pair`]).
    pub cloud: HullCloud,
}

impl HullBounds {
    /// The bounds of `hull`; `None` for a hull without triangles (no volume).
    pub fn of(hull: &ConvexPolyhedron) -> Option<Arc<Self>> {
        let planes = HullPlanes::of(hull);
        if planes.triangle_count() == 0 {
            return None;
        }
        let grid = DistanceGrid::new(
            &planes,
            distance_grid::GRID_CELL,
            distance_grid::GRID_MARGIN,
        );
        let cloud = HullCloud::of_points(hull.points())?;
        Some(Arc::new(Self {
            planes,
            grid,
            cloud,
        }))
    }
}
