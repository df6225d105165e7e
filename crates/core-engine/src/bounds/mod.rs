//! Cheap, conservative bounds of collision shapes, built once per shape and shared by every
//! query that needs them (the robot filter, the renderer, the point detector).
//!
//! - [`hull`]: a convex hull's face planes (`n . x <= d`), the exact ray clip against them,
//!   the plane bound of a point's distance and its exact distance.
//! - [`distance_grid`]: a hull's distance sampled in its own frame, answering most padded
//!   point tests by one lookup and the Lipschitz bound, the rest left to the exact distance.
//!
//! Why not parry's generic queries for hulls: parry answers convex polyhedra by GJK, which is
//! iterative and, near the surface, inexact. Its ray cast reports hits up to centimetres in
//! front of a hull whose face the ray grazes (seen on the UR5's meshes), and its point
//! distance calls some points millimetres outside "inside". The planes are exact.

pub mod distance_grid;
pub mod hull;

pub use distance_grid::DistanceGrid;
pub use hull::HullPlanes;
