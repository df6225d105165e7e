//! Collision geometry of a link: parry3d shapes with their poses, and the link's oriented
//! bounding box (OBB), the fast pass of the robot filter.
//!
//! Shapes carry no pose of their own (as in parry): each [`CollisionShape`] stores its pose in
//! the link frame, and world poses come from forward kinematics.

use nalgebra::{
    Matrix3, Point3, Rotation3, SymmetricEigen, Translation3, Unit, UnitQuaternion, Vector3,
};
use parry3d::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, Cylinder, SharedShape};

use std::sync::Arc;

use crate::bounds::HullBounds;
use crate::math::Pose;
use crate::math::parry_seam::{from_parry_vec, to_parry_pose, to_parry_vec};

/// How mesh geometry becomes a collision shape.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum MeshMode {
    /// The convex hull of the mesh's vertices: solid, fast, slightly larger than the mesh.
    #[default]
    ConvexHull,
    /// The triangle mesh itself: exact surface, slower queries.
    TriMesh,
}

/// What a collision shape is, in the URDF's terms (for reports; the query shape is
/// [`CollisionShape::shape`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeKind {
    /// A box with these half extents along the shape frame's axes.
    Box { half_extents: Vector3<f64> },
    /// A sphere.
    Sphere { radius: f64 },
    /// A cylinder along the URDF shape frame's Z axis.
    Cylinder { radius: f64, half_length: f64 },
    /// A capsule along the URDF shape frame's Z axis; `half_length` excludes the caps.
    Capsule { radius: f64, half_length: f64 },
    /// The convex hull of a mesh file.
    ConvexMesh {
        source: String,
        hull_vertices: usize,
    },
    /// A mesh file used as a triangle mesh.
    TriMesh { source: String, triangles: usize },
}

impl ShapeKind {
    /// A short name: `box`, `sphere`, `cylinder`, `capsule`, `convex_mesh`, `trimesh`.
    pub fn name(&self) -> &'static str {
        match self {
            ShapeKind::Box { .. } => "box",
            ShapeKind::Sphere { .. } => "sphere",
            ShapeKind::Cylinder { .. } => "cylinder",
            ShapeKind::Capsule { .. } => "capsule",
            ShapeKind::ConvexMesh { .. } => "convex_mesh",
            ShapeKind::TriMesh { .. } => "trimesh",
        }
    }
}

/// One collision shape of a link.
#[derive(Clone)]
pub struct CollisionShape {
    /// What the URDF described.
    pub kind: ShapeKind,
    /// Pose of the parry shape in the link frame. For cylinders and capsules this includes the
    /// turn from parry's Y axis to URDF's Z axis, so it can differ from the URDF `<origin>`.
    pub pose: Pose,
    /// The query shape (parry3d, `f32`).
    pub shape: SharedShape,
    /// Vertices of the shape in its own frame where it is a mesh (hull or trimesh); used for
    /// bounding volumes and rendering.
    pub vertices: Vec<[f32; 3]>,
    /// What a camera sees where it differs from [`shape`](Self::shape): a hull's source mesh
    /// as a triangle mesh (a depth camera sees the mesh's concavities, not its hull). `None`:
    /// the camera sees the query shape.
    pub surface: Option<SharedShape>,
    /// A convex hull's planes, exact distance and distance grid, built once here (see
    /// [`crate::bounds`]); `None` for other shapes.
    pub hull: Option<Arc<HullBounds>>,
}

impl std::fmt::Debug for CollisionShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionShape")
            .field("kind", &self.kind)
            .field("pose", &self.pose)
            .finish_non_exhaustive()
    }
}

/// Rotation taking parry's Y-aligned cylinders and capsules onto URDF's Z axis.
fn y_to_z() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

impl CollisionShape {
    /// A box of full size `size` at `origin`.
    pub fn cuboid(origin: Pose, size: [f64; 3]) -> Self {
        let half = Vector3::new(size[0], size[1], size[2]) * 0.5;
        Self {
            kind: ShapeKind::Box { half_extents: half },
            pose: origin,
            shape: SharedShape::new(Cuboid::new(to_parry_vec(&half))),
            vertices: Vec::new(),
            surface: None,
            hull: None,
        }
    }

    /// A sphere at `origin`.
    pub fn sphere(origin: Pose, radius: f64) -> Self {
        Self {
            kind: ShapeKind::Sphere { radius },
            pose: origin,
            shape: SharedShape::new(Ball::new(radius as f32)),
            vertices: Vec::new(),
            surface: None,
            hull: None,
        }
    }

    /// A cylinder of full `length` along the Z axis of `origin`.
    pub fn cylinder(origin: Pose, radius: f64, length: f64) -> Self {
        let half_length = length * 0.5;
        Self {
            kind: ShapeKind::Cylinder {
                radius,
                half_length,
            },
            pose: origin * y_to_z(),
            shape: SharedShape::new(Cylinder::new(half_length as f32, radius as f32)),
            vertices: Vec::new(),
            surface: None,
            hull: None,
        }
    }

    /// A capsule whose cylindrical part has full `length` along the Z axis of `origin`.
    pub fn capsule(origin: Pose, radius: f64, length: f64) -> Self {
        let half_length = length * 0.5;
        Self {
            kind: ShapeKind::Capsule {
                radius,
                half_length,
            },
            pose: origin,
            shape: SharedShape::new(Capsule::new_z(half_length as f32, radius as f32)),
            vertices: Vec::new(),
            surface: None,
            hull: None,
        }
    }

    /// The convex hull of `vertices` (in the frame `origin`); `None` when they span no volume.
    pub fn convex_hull(origin: Pose, vertices: &[[f32; 3]], source: String) -> Option<Self> {
        let points: Vec<_> = vertices
            .iter()
            .map(|v| parry3d::math::Vec3::new(v[0], v[1], v[2]))
            .collect();
        let hull = ConvexPolyhedron::from_convex_hull(&points)?;
        let hull_vertices: Vec<[f32; 3]> = hull.points().iter().map(|p| [p.x, p.y, p.z]).collect();
        // parry builds hulls of flat point sets too; a collision shape needs a volume.
        let spread: Vec<Vector3<f64>> = hull_vertices
            .iter()
            .map(|v| Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64))
            .collect();
        let axes = principal_axes(&spread)?;
        let thinnest = (0..3)
            .map(|k| {
                let axis = axes.matrix().column(k).into_owned();
                let (lo, hi) = spread.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                    let d = p.dot(&axis);
                    (lo.min(d), hi.max(d))
                });
                hi - lo
            })
            .fold(f64::MAX, f64::min);
        if thinnest < 1e-6 {
            return None;
        }
        Some(Self {
            kind: ShapeKind::ConvexMesh {
                source,
                hull_vertices: hull_vertices.len(),
            },
            pose: origin,
            hull: HullBounds::of(&hull),
            shape: SharedShape::new(hull),
            vertices: hull_vertices,
            surface: None,
        })
    }

    /// A triangle mesh shape; `None` when parry rejects the mesh (for example no triangles).
    pub fn trimesh(
        origin: Pose,
        vertices: Vec<[f32; 3]>,
        triangles: Vec<[u32; 3]>,
        source: String,
    ) -> Option<Self> {
        let points = vertices
            .iter()
            .map(|v| parry3d::math::Vec3::new(v[0], v[1], v[2]))
            .collect();
        let count = triangles.len();
        let shape = SharedShape::trimesh(points, triangles).ok()?;
        Some(Self {
            kind: ShapeKind::TriMesh {
                source,
                triangles: count,
            },
            pose: origin,
            shape,
            vertices,
            surface: None,
            hull: None,
        })
    }

    /// This shape with the triangles of its source mesh as the surface cameras see (for a
    /// hull: [`surface`](Self::surface)). A mesh parry rejects leaves the hull as the surface.
    pub fn with_surface(mut self, vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> Self {
        let points = vertices
            .iter()
            .map(|v| parry3d::math::Vec3::new(v[0], v[1], v[2]))
            .collect();
        self.surface = SharedShape::trimesh(points, triangles.to_vec()).ok();
        self
    }

    /// The shape a camera sees: [`surface`](Self::surface), or the query shape.
    pub fn visible_shape(&self) -> &SharedShape {
        self.surface.as_ref().unwrap_or(&self.shape)
    }

    /// The farthest extent of the shape along unit `dir` (link frame): `max over x of dir . x`.
    pub fn support(&self, dir: &Vector3<f64>) -> f64 {
        let local_dir = self.pose.rotation.inverse() * dir;
        let local_extent = match self.shape.as_support_map() {
            Some(map) => {
                let p = map.local_support_point(to_parry_vec(&local_dir));
                from_parry_vec(p).dot(&local_dir)
            }
            None => self
                .vertices
                .iter()
                .map(|v| Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64).dot(&local_dir))
                .fold(f64::NEG_INFINITY, f64::max),
        };
        local_extent + self.pose.translation.vector.dot(dir)
    }

    /// Points on the shape's surface in the link frame, for fitting bounding volumes.
    fn sample_points(&self, out: &mut Vec<Vector3<f64>>) {
        if !self.vertices.is_empty() {
            out.extend(
                self.vertices
                    .iter()
                    .map(|v| self.pose * Point3::new(v[0] as f64, v[1] as f64, v[2] as f64))
                    .map(|p| p.coords),
            );
            return;
        }
        // Support points in 26 directions cover a primitive's extent well enough for PCA.
        for x in -1..=1 {
            for y in -1..=1 {
                for z in -1..=1 {
                    if (x, y, z) == (0, 0, 0) {
                        continue;
                    }
                    let dir = Vector3::new(x as f64, y as f64, z as f64).normalize();
                    let local = self.pose.rotation.inverse() * dir;
                    if let Some(map) = self.shape.as_support_map() {
                        let p = from_parry_vec(map.local_support_point(to_parry_vec(&local)));
                        out.push((self.pose * Point3::from(p)).coords);
                    }
                }
            }
        }
    }

    /// The shape's parry pose once its link is at `link_pose` (the seam to parry, in `f32`).
    pub fn parry_pose(&self, link_pose: &Pose) -> parry3d::math::Pose {
        to_parry_pose(&(link_pose * self.pose))
    }
}

/// An oriented bounding box: a pose (centre and axes) and half extents along its axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obb {
    /// Centre and axes of the box.
    pub pose: Pose,
    /// Half sizes along the box's X, Y and Z axes, metres.
    pub half_extents: Vector3<f64>,
}

impl Obb {
    /// The same box grown by `padding` metres on every side.
    pub fn padded(&self, padding: f64) -> Obb {
        Obb {
            pose: self.pose,
            half_extents: self.half_extents.add_scalar(padding),
        }
    }

    /// The box moved by `pose` (for example from the link frame into the world).
    pub fn transformed(&self, pose: &Pose) -> Obb {
        Obb {
            pose: pose * self.pose,
            half_extents: self.half_extents,
        }
    }

    /// Whether `point` (in the frame of `self.pose`'s parent) lies inside or on the box.
    pub fn contains(&self, point: &Point3<f64>) -> bool {
        let local = self.pose.inverse_transform_point(point);
        (0..3).all(|k| local[k].abs() <= self.half_extents[k] + 1e-12)
    }

    /// Volume of the box, cubic metres.
    pub fn volume(&self) -> f64 {
        8.0 * self.half_extents.x * self.half_extents.y * self.half_extents.z
    }

    /// The eight corners, in the parent frame of `self.pose`.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let h = self.half_extents;
        let mut out = [Point3::origin(); 8];
        for (i, corner) in out.iter_mut().enumerate() {
            let s = |bit: usize| if i & (1 << bit) == 0 { -1.0 } else { 1.0 };
            *corner = self.pose * Point3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z);
        }
        out
    }

    /// The tightest box with the given axes around every shape, using exact support functions
    /// (so primitives are enclosed exactly, not by samples).
    fn fit_with_axes(shapes: &[CollisionShape], axes: &Rotation3<f64>) -> Obb {
        let mut center = Vector3::zeros();
        let mut half = Vector3::zeros();
        for k in 0..3 {
            let axis = axes.matrix().column(k).into_owned();
            let hi = shapes
                .iter()
                .map(|s| s.support(&axis))
                .fold(f64::NEG_INFINITY, f64::max);
            let lo = -shapes
                .iter()
                .map(|s| s.support(&-axis))
                .fold(f64::NEG_INFINITY, f64::max);
            center += axis * (0.5 * (hi + lo));
            half[k] = 0.5 * (hi - lo).max(0.0);
        }
        Obb {
            pose: Pose::from_parts(
                Translation3::from(center),
                UnitQuaternion::from_rotation_matrix(axes),
            ),
            half_extents: half,
        }
    }

    /// An OBB enclosing every shape (link frame). Orientation: starting from the link's axes
    /// and from the principal axes of the shapes' surface points, a few rounds of turning the
    /// box about each of its own axes to the smallest volume (PCA alone leaves the free turn of
    /// a rod or a disc arbitrary). Extents come from exact support functions, so the box always
    /// encloses the shapes. `None` without shapes.
    pub fn enclosing(shapes: &[CollisionShape]) -> Option<Obb> {
        if shapes.is_empty() {
            return None;
        }
        let mut points = Vec::new();
        for s in shapes {
            s.sample_points(&mut points);
        }
        let mut starts = vec![Rotation3::identity()];
        starts.extend(principal_axes(&points));
        starts
            .iter()
            .map(|axes| Obb::descend(shapes, Obb::fit_with_axes(shapes, axes)))
            .min_by(|a, b| a.volume().total_cmp(&b.volume()))
    }

    /// Coordinate descent on orientation: turn about each box axis to the best angle.
    fn descend(shapes: &[CollisionShape], mut best: Obb) -> Obb {
        const COARSE: usize = 36;
        let step = std::f64::consts::FRAC_PI_2 / COARSE as f64;
        for _round in 0..3 {
            let before = best.volume();
            for k in 0..3 {
                let axes = best.pose.rotation.to_rotation_matrix();
                let axis = Unit::new_normalize(axes.matrix().column(k).into_owned());
                let at = |angle: f64| {
                    Obb::fit_with_axes(shapes, &(Rotation3::from_axis_angle(&axis, angle) * axes))
                };
                // A box repeats every quarter turn: coarse over it, then three finer levels.
                let mut best_angle = 0.0;
                for i in 1..COARSE {
                    let candidate = at(i as f64 * step);
                    if candidate.volume() < best.volume() {
                        best = candidate;
                        best_angle = i as f64 * step;
                    }
                }
                let mut fine = step;
                for _level in 0..3 {
                    fine /= 10.0;
                    let centre = best_angle;
                    for i in -10..=10 {
                        let angle = centre + i as f64 * fine;
                        let candidate = at(angle);
                        if candidate.volume() < best.volume() {
                            best = candidate;
                            best_angle = angle;
                        }
                    }
                }
            }
            if best.volume() > before * (1.0 - 1e-6) {
                break;
            }
        }
        best
    }
}

/// Principal axes of a point set as a proper rotation (columns = axes), if it has any spread.
fn principal_axes(points: &[Vector3<f64>]) -> Option<Rotation3<f64>> {
    if points.len() < 4 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - mean;
        cov += d * d.transpose();
    }
    cov /= n;
    let eigen = SymmetricEigen::new(cov);
    let mut axes = eigen.eigenvectors;
    if axes.iter().any(|v| !v.is_finite()) {
        return None;
    }
    if axes.determinant() < 0.0 {
        axes.column_mut(2).neg_mut();
    }
    Some(Rotation3::from_matrix_unchecked(axes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::pose_from_xyz_rpy;

    fn sample_inside(shape: &CollisionShape, seed: u64, count: usize) -> Vec<Point3<f64>> {
        // Deterministic points spread over a cube around the shape; keep those inside it.
        let mut state = seed;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let identity = Pose::identity();
        let mut out = Vec::new();
        while out.len() < count {
            let p = Point3::new(next(), next(), next()) * 0.6;
            if shape
                .shape
                .contains_point(&shape.parry_pose(&identity), to_parry_vec(&p.coords))
            {
                out.push(p);
            }
        }
        out
    }

    #[test]
    fn obb_encloses_every_primitive_exactly() {
        let shapes = vec![
            CollisionShape::cylinder(
                pose_from_xyz_rpy([0.0, 0.0, 0.2], [0.4, 0.0, 0.0]),
                0.06,
                0.4,
            ),
            CollisionShape::sphere(pose_from_xyz_rpy([0.1, 0.0, 0.45], [0.0; 3]), 0.08),
            CollisionShape::cuboid(
                pose_from_xyz_rpy([-0.05, 0.02, 0.0], [0.0, 0.0, 0.7]),
                [0.1, 0.2, 0.05],
            ),
            CollisionShape::capsule(
                pose_from_xyz_rpy([0.0, 0.1, 0.1], [0.0, 1.2, 0.0]),
                0.03,
                0.2,
            ),
        ];
        let obb = Obb::enclosing(&shapes).unwrap();
        for (i, s) in shapes.iter().enumerate() {
            for p in sample_inside(s, i as u64 + 1, 300) {
                assert!(obb.contains(&p), "shape {i}: {p} outside {obb:?}");
            }
        }
        // Tight: every face of the box touches some shape (support meets the face).
        let r = obb.pose.rotation.to_rotation_matrix();
        for k in 0..3 {
            let axis = r.matrix().column(k).into_owned();
            let reach = shapes
                .iter()
                .map(|s| s.support(&axis))
                .fold(f64::MIN, f64::max);
            let face = obb.pose.translation.vector.dot(&axis) + obb.half_extents[k];
            assert!(
                (reach - face).abs() < 1e-5,
                "axis {k}: face {face} vs reach {reach}"
            );
        }
    }

    #[test]
    fn pca_box_beats_the_axis_aligned_box_for_a_tilted_rod() {
        let rod = CollisionShape::cuboid(
            pose_from_xyz_rpy([0.0; 3], [0.0, 0.0, 0.6]),
            [0.5, 0.04, 0.04],
        );
        let obb = Obb::enclosing(std::slice::from_ref(&rod)).unwrap();
        let exact = 0.5 * 0.04 * 0.04;
        assert!(
            obb.volume() < exact * 1.01,
            "volume {} vs {exact}",
            obb.volume()
        );
    }

    #[test]
    fn convex_hull_of_a_degenerate_mesh_is_refused() {
        let flat = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        assert!(CollisionShape::convex_hull(Pose::identity(), &flat, "flat".into()).is_none());
        let tetra = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let hull = CollisionShape::convex_hull(Pose::identity(), &tetra, "t".into()).unwrap();
        assert!((hull.support(&Vector3::x()) - 1.0).abs() < 1e-6);
        assert!((hull.support(&-Vector3::x())).abs() < 1e-6);
    }

    #[test]
    fn padding_grows_every_side() {
        let obb = Obb {
            pose: Pose::identity(),
            half_extents: Vector3::new(0.1, 0.2, 0.3),
        };
        let p = obb.padded(0.03);
        assert!(p.contains(&Point3::new(0.129, 0.0, 0.0)));
        assert!(!p.contains(&Point3::new(0.131, 0.0, 0.0)));
        assert!((p.volume() - 8.0 * 0.13 * 0.23 * 0.33).abs() < 1e-12);
    }
}
