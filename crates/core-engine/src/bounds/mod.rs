//! Cheap, conservative bounds of collision shapes, built once per shape and shared by every
//! query that needs them (the robot filter, the renderer, the point detector).
//!
//! - [`hull`]: a convex hull's face planes (`n . x <= d`), the exact ray clip against them,
//!   the plane bound of a point's distance and its exact distance.
//! - [`affine`]: the `f32` rigid transform the bounds are placed by.
//! - [`hull_pair`]: hull against hull before GJK, a separating axis's gap (a lower bound of
//!   the distance) and a vertex's reach (an upper bound).
//! - [`segment`]: the closest points of two segments (capsules).
//! - [`distance_grid`]: a hull's distance sampled in its own frame, answering most padded
//!   point tests by one lookup and the Lipschitz bound, the rest left to the exact distance.
//!
//! Why not parry's generic queries for hulls: parry answers convex polyhedra by GJK, which is
//! iterative and, near the surface, inexact. Its ray cast reports hits up to centimetres in
//! front of a hull whose face the ray grazes (seen on the UR5's meshes), and its point
//! distance calls some points millimetres outside "inside". The planes are exact.

pub mod affine;
pub mod distance_grid;
pub mod hull;
pub mod hull_pair;
pub mod segment;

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
        let points: Vec<[f32; 3]> = hull.points().iter().map(|p| [p.x, p.y, p.z]).collect();
        let cloud = HullCloud::new(&points)?;
        Some(Arc::new(Self {
            planes,
            grid,
            cloud,
        }))
    }
}
