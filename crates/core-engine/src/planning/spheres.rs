//! The robot approximated by spheres, for fast planning checks (the VAMP way: a point vs.
//! sphere test is a handful of flops, a point vs. mesh test is thousands).
//!
//! Each collision shape is boxed (the smallest of a few candidate orientations, fitted with
//! exact support functions), the box is cut into near-cubic cells and every cell that meets
//! the shape gets its circumscribed sphere. The union of the cells contains the shape, and each
//! sphere contains its cell, so the union of the spheres contains the shape: the approximation
//! is conservative (tested below on every vertex and on points sampled inside the shapes).
//! Each link also gets one bounding sphere around its spheres, the first test of a check.
//!
//! [`SphereModel::motion_radii`] gives the per-joint Lipschitz bound used for edge resolution.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use crate::bounds::fit::bounding_box;
use crate::robot::{CollisionShape, JointKind, RobotModel, ShapeKind};

/// A sphere in a link's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre in the link frame, metres.
    pub center: Vector3<f64>,
    /// Radius, metres.
    pub radius: f64,
}

/// The spheres of one link.
#[derive(Debug, Clone, Default)]
pub struct LinkSpheres {
    /// Spheres whose union contains every collision shape of the link.
    pub spheres: Vec<Sphere>,
    /// One sphere containing all of `spheres` (`None` for links without shapes).
    pub bounding: Option<Sphere>,
}

/// Spheres for every link of a model (same order as [`RobotModel::links`]).
#[derive(Debug, Clone)]
pub struct SphereModel {
    links: Vec<LinkSpheres>,
}

/// Most spheres one shape may get; the cells grow until the count fits.
const MAX_SPHERES_PER_SHAPE: usize = 32;

impl SphereModel {
    /// Builds the spheres of every link of `model`.
    pub fn new(model: &RobotModel) -> Self {
        let links = model
            .links()
            .iter()
            .map(|link| {
                let mut spheres = Vec::new();
                for shape in &link.shapes {
                    shape_spheres(
                        shape,
                        link.obb.as_ref().map(|o| o.pose.rotation),
                        &mut spheres,
                    );
                }
                let bounding = bounding_sphere(&spheres);
                LinkSpheres { spheres, bounding }
            })
            .collect();
        Self { links }
    }

    /// Per link, in [`RobotModel::links`] order.
    pub fn links(&self) -> &[LinkSpheres] {
        &self.links
    }

    /// Total number of (fine) spheres.
    pub fn sphere_count(&self) -> usize {
        self.links.iter().map(|l| l.spheres.len()).sum()
    }

    /// Largest sphere radius (0 for a model without shapes).
    pub fn max_radius(&self) -> f64 {
        self.links
            .iter()
            .flat_map(|l| l.spheres.iter())
            .map(|s| s.radius)
            .fold(0.0, f64::max)
    }

    /// The Lipschitz constants of the robot's geometry, one per entry of the joint vector:
    /// when the joint vector changes by `dq` along a straight line, no point of any link
    /// (of its spheres, so of its shapes) moves farther than `sum_j |dq_j| * r_j`.
    ///
    /// For a revolute joint `r_j` bounds the distance from the joint's axis to anything
    /// downstream of it, in every configuration: the distance from the joint origin (on the
    /// axis) to a sphere, through the chain of joint offsets below it (triangle inequality;
    /// prismatic joints below add their largest travel). A prismatic joint moves everything
    /// downstream by `|dq|`, so it counts 1. Mimic joints add `|multiplier| * r` to their
    /// leader's entry.
    pub fn motion_radii(&self, model: &RobotModel) -> Vec<f64> {
        let joints = model.joints();
        let links = model.links();
        // Per joint (URDF order): the farthest downstream geometry from its origin.
        let mut reach = vec![0.0f64; joints.len()];
        for (l, spheres) in self.links.iter().enumerate() {
            let extent = spheres
                .spheres
                .iter()
                .map(|s| s.center.norm() + s.radius)
                .fold(0.0, f64::max);
            if spheres.spheres.is_empty() {
                continue;
            }
            let mut acc = extent;
            let mut link = l;
            while let Some(k) = links[link].parent_joint {
                let joint = &joints[k];
                reach[k] = reach[k].max(acc);
                acc += joint.origin.translation.vector.norm();
                if joint.kind == JointKind::Prismatic {
                    acc += joint.limits.lower.abs().max(joint.limits.upper.abs());
                }
                link = joint.parent;
            }
        }
        let mut radii = vec![0.0; model.dof()];
        for (k, joint) in joints.iter().enumerate() {
            let per_unit = match joint.kind {
                JointKind::Fixed => continue,
                JointKind::Prismatic => {
                    if reach[k] > 0.0 {
                        1.0
                    } else {
                        0.0
                    }
                }
                JointKind::Revolute | JointKind::Continuous => reach[k],
            };
            let (slot, scale) = match joint.mimic {
                Some(m) => (
                    model.independent.iter().position(|&j| j == m.leader),
                    m.multiplier,
                ),
                None => (model.independent.iter().position(|&j| j == k), 1.0),
            };
            if let Some(slot) = slot {
                radii[slot] += scale.abs() * per_unit;
            }
        }
        radii
    }
}

impl SphereModel {
    /// [`SphereModel::motion_radii`] for the spheres of one link only: per joint-vector
    /// entry, how far a unit change can move any point of link `l` (0 for the entries that
    /// do not move it).
    pub fn link_motion_radii(&self, model: &RobotModel, l: usize) -> Vec<f64> {
        let joints = model.joints();
        let links = model.links();
        let mut radii = vec![0.0; model.dof()];
        let spheres = &self.links[l].spheres;
        if spheres.is_empty() {
            return radii;
        }
        let mut acc = spheres
            .iter()
            .map(|s| s.center.norm() + s.radius)
            .fold(0.0, f64::max);
        let mut link = l;
        while let Some(k) = links[link].parent_joint {
            let joint = &joints[k];
            let per_unit = match joint.kind {
                JointKind::Fixed => 0.0,
                JointKind::Prismatic => 1.0,
                JointKind::Revolute | JointKind::Continuous => acc,
            };
            let (slot, scale) = match joint.mimic {
                Some(m) => (
                    model.independent.iter().position(|&j| j == m.leader),
                    m.multiplier,
                ),
                None => (model.independent.iter().position(|&j| j == k), 1.0),
            };
            if let Some(slot) = slot
                && joint.kind != JointKind::Fixed
            {
                radii[slot] += scale.abs() * per_unit;
            }
            acc += joint.origin.translation.vector.norm();
            if joint.kind == JointKind::Prismatic {
                acc += joint.limits.lower.abs().max(joint.limits.upper.abs());
            }
            link = joint.parent;
        }
        radii
    }
}

/// The smallest sphere (centred on the box of the centres) that holds every sphere.
fn bounding_sphere(spheres: &[Sphere]) -> Option<Sphere> {
    let first = spheres.first()?;
    let (mut lo, mut hi) = (first.center, first.center);
    for s in spheres {
        lo = lo.inf(&s.center);
        hi = hi.sup(&s.center);
    }
    let center = (lo + hi) * 0.5;
    let radius = spheres
        .iter()
        .map(|s| (s.center - center).norm() + s.radius)
        .fold(0.0, f64::max);
    Some(Sphere { center, radius })
}

/// Appends the spheres of one shape (link frame).
fn shape_spheres(
    shape: &CollisionShape,
    link_axes: Option<UnitQuaternion<f64>>,
    out: &mut Vec<Sphere>,
) {
    match shape.kind {
        ShapeKind::Sphere { radius } => {
            out.push(Sphere {
                center: shape.pose.translation.vector,
                radius,
            });
            return;
        }
        ShapeKind::Capsule {
            radius,
            half_length,
        } => {
            // Balls along the segment: spaced s apart, radius sqrt(r^2 + (s/2)^2) covers the
            // capsule's cylinder between two centres and the end balls cover the caps.
            let n =
                ((2.0 * half_length / radius).ceil() as usize).clamp(1, MAX_SPHERES_PER_SHAPE - 1);
            let s = 2.0 * half_length / n as f64;
            let r = (radius * radius + 0.25 * s * s).sqrt();
            for i in 0..=n {
                let z = -half_length + s * i as f64;
                out.push(Sphere {
                    center: shape.pose * Vector3::new(0.0, 0.0, z) + shape.pose.translation.vector,
                    radius: r,
                });
            }
            return;
        }
        _ => {}
    }
    let (axes, center, half) = bounding_box(shape, link_axes);
    let h_max = half.max().max(1e-6);
    let h_min = half.min().max(1e-6);
    // Near-cubic cells no thinner than the box's thinnest side; grow until the count fits.
    let mut tau = h_min.max(h_max / 16.0);
    let counts = loop {
        let n = half.map(|h| ((h / tau).ceil() as usize).max(1));
        if n.x * n.y * n.z <= MAX_SPHERES_PER_SHAPE {
            break n;
        }
        tau *= 1.25;
    };
    let cell_half = Vector3::new(
        half.x / counts.x as f64,
        half.y / counts.y as f64,
        half.z / counts.z as f64,
    );
    let radius = cell_half.norm();
    // Candidate separating directions (box frame): the 13 directions of a cube's faces,
    // edges and corners, turned into the link frame.
    let mut directions = Vec::new();
    for x in -1i32..=1 {
        for y in -1i32..=1 {
            for z in -1i32..=1 {
                if (x, y, z) > (0, 0, 0) {
                    let d = Vector3::new(x as f64, y as f64, z as f64).normalize();
                    directions.push(axes * d);
                }
            }
        }
    }
    // Cells away from a trimesh's surface may be inside it: keep every cell of a trimesh.
    let prune = !matches!(shape.kind, ShapeKind::TriMesh { .. });
    for i in 0..counts.x {
        for j in 0..counts.y {
            for k in 0..counts.z {
                let local = Vector3::new(
                    -half.x + cell_half.x * (2 * i + 1) as f64,
                    -half.y + cell_half.y * (2 * j + 1) as f64,
                    -half.z + cell_half.z * (2 * k + 1) as f64,
                );
                let c = center + axes * local;
                if prune && separated(shape, &c, &axes, &cell_half, &directions) {
                    continue;
                }
                out.push(Sphere { center: c, radius });
            }
        }
    }
}

/// Whether the cell (centre `c`, axes, half extents) and the shape are provably apart: some
/// direction separates their extents (exact support functions on both sides). Finding none
/// keeps the cell, the safe answer.
fn separated(
    shape: &CollisionShape,
    c: &Vector3<f64>,
    axes: &Rotation3<f64>,
    half: &Vector3<f64>,
    directions: &[Vector3<f64>],
) -> bool {
    directions.iter().any(|d| {
        let local = axes.inverse() * d;
        let reach = half.x * local.x.abs() + half.y * local.y.abs() + half.z * local.z.abs();
        let centre = c.dot(d);
        // A small slack so f32 support points never prune a touching cell.
        shape.support(d) < centre - reach - 1e-4 || -shape.support(&-d) > centre + reach + 1e-4
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::math::Pose;
    use crate::math::parry_seam::to_parry_vec;
    use crate::planning::rng::Rng;
    use crate::planning::test_support::arm;
    use nalgebra::Point3;

    /// Every vertex, every support point in 200 directions and 2000 points sampled inside
    /// each shape lie in the union of the link's spheres; the bounding sphere holds them all.
    pub(crate) fn assert_conservative(model: &RobotModel) {
        let spheres = SphereModel::new(model);
        let mut rng = Rng::new(3);
        for (link, ls) in model.links().iter().zip(spheres.links()) {
            for shape in &link.shapes {
                let mut probes: Vec<Vector3<f64>> = shape
                    .vertices
                    .iter()
                    .map(|v| {
                        (shape.pose * Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)).coords
                    })
                    .collect();
                for _ in 0..200 {
                    let d = Vector3::new(
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                    );
                    if d.norm() < 1e-3 {
                        continue;
                    }
                    let d = d.normalize();
                    let local = shape.pose.rotation.inverse() * d;
                    if let Some(map) = shape.shape.as_support_map() {
                        let p = map.local_support_point(to_parry_vec(&local));
                        let p = crate::math::parry_seam::from_parry_point(p);
                        probes.push((shape.pose * p).coords);
                    }
                }
                let exact_probes = probes.len();
                // Points inside the shape. Meshes: random convex combinations of hull
                // vertices (inside the hull by definition; parry's point containment on some
                // real hulls accepts points beyond the hull's own support extents).
                // Primitives: rejection sampling in the AABB with parry's exact test.
                if shape.vertices.len() >= 4 {
                    let n = probes.len().min(shape.vertices.len());
                    for _ in 0..2000 {
                        let w: Vec<f64> = (0..4).map(|_| rng.next_f64() + 1e-9).collect();
                        let total: f64 = w.iter().sum();
                        let mut p = Vector3::zeros();
                        for wk in &w {
                            p += probes[rng.below(n)] * (wk / total);
                        }
                        probes.push(p);
                    }
                } else {
                    let pose = shape.parry_pose(&Pose::identity());
                    let aabb = shape.shape.compute_aabb(&pose);
                    let mut inside = 0;
                    let mut tries = 0;
                    while inside < 2000 && tries < 200_000 {
                        tries += 1;
                        let p = parry3d::math::Vec3::new(
                            rng.uniform(aabb.mins.x as f64, aabb.maxs.x as f64) as f32,
                            rng.uniform(aabb.mins.y as f64, aabb.maxs.y as f64) as f32,
                            rng.uniform(aabb.mins.z as f64, aabb.maxs.z as f64) as f32,
                        );
                        if shape.shape.contains_point(&pose, p) {
                            inside += 1;
                            probes.push(crate::math::parry_seam::from_parry_vec(p));
                        }
                    }
                }
                assert!(!probes.is_empty());
                let b = ls
                    .bounding
                    .expect("a link with shapes has a bounding sphere");
                for (pi, p) in probes.iter().enumerate() {
                    // Vertices and support points are exact; interior samples carry f32
                    // rounding of parry's containment test.
                    let tolerance = if pi < exact_probes { 1e-6 } else { 1e-5 };
                    let covered = |spheres: &[Sphere], p: &Vector3<f64>| {
                        spheres
                            .iter()
                            .any(|s| (s.center - p).norm() <= s.radius + tolerance)
                    };
                    let gap = ls
                        .spheres
                        .iter()
                        .map(|s| (s.center - p).norm() - s.radius)
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        covered(&ls.spheres, p),
                        "link {}: {p:?} ({:?}) not covered, {gap} m out",
                        link.name,
                        shape.kind
                    );
                    assert!(
                        (b.center - p).norm() <= b.radius + tolerance,
                        "bounding sphere of {}",
                        link.name
                    );
                }
            }
        }
    }

    #[test]
    fn spheres_cover_every_shape_of_reflex_arm6() {
        let model = arm();
        assert_conservative(&model);
        let spheres = SphereModel::new(&model);
        // Not absurdly many, not absurdly fat.
        assert!(spheres.sphere_count() <= 80, "{}", spheres.sphere_count());
        assert!(spheres.max_radius() < 0.15, "{}", spheres.max_radius());
    }

    #[test]
    fn motion_radii_bound_the_displacement_of_every_sphere() {
        let model = arm();
        let spheres = SphereModel::new(&model);
        let radii = spheres.motion_radii(&model);
        assert_eq!(radii.len(), 6);
        assert!(radii.iter().all(|r| *r > 0.0 && r.is_finite()));
        let mut rng = Rng::new(11);
        let mut pa = model.pose_buffer();
        let mut pb = model.pose_buffer();
        for _ in 0..500 {
            let qa: Vec<f64> = model
                .independent_joints()
                .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
                .collect();
            let qb: Vec<f64> = qa.iter().map(|q| q + rng.uniform(-0.05, 0.05)).collect();
            model.forward_kinematics(&qa, &mut pa).unwrap();
            model.forward_kinematics(&qb, &mut pb).unwrap();
            let bound: f64 = qa
                .iter()
                .zip(&qb)
                .zip(&radii)
                .map(|((a, b), r)| (a - b).abs() * r)
                .sum();
            for (l, ls) in spheres.links().iter().enumerate() {
                for s in &ls.spheres {
                    // The sphere's farthest point moves at most centre motion + rotation * radius,
                    // which the bound must also cover; check the centre and six surface points.
                    for d in [
                        Vector3::zeros(),
                        Vector3::x(),
                        -Vector3::x(),
                        Vector3::y(),
                        -Vector3::y(),
                        Vector3::z(),
                        -Vector3::z(),
                    ] {
                        let p = Point3::from(s.center + d * s.radius);
                        let moved = (pa[l] * p - pb[l] * p).norm();
                        assert!(
                            moved <= bound + 1e-9,
                            "link {l}: moved {moved} > bound {bound}"
                        );
                    }
                }
            }
        }
    }
}
