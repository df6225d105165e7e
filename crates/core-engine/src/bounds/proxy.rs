//! Cheap `f32` shape bounds for shape-against-shape tests (self-collision, the scene's boxes): each collision shape of a link is bounded by an oriented
//! box (exact for boxes) and, for spheres, capsules and cylinders, also by a capsule (exact for
//! the first two, the cylinder's axis with its radius otherwise). Two shapes are proven apart
//! when some bound of one is separated from some bound of the other by more than the gap;
//! since the bounds contain the shapes, "apart" is never wrong. Only shape pairs these tests
//! cannot separate go to parry, so a folded elbow (spheres overlapping, shapes centimetres
//! apart) costs a few dozen flops instead of a GJK run.
//!
//! Separations are lower bounds of the true distance: the box pair by the 15 axes of the
//! separating axis theorem (each axis' gap bounds the distance), capsule pairs by the exact
//! segment distance, capsule vs. box by the box's face axes, then a ternary search on the convex distance
//! along the segment, corrected by its Lipschitz constant.

use nalgebra::UnitQuaternion;

use crate::robot::{CollisionShape, ShapeKind};

use super::affine::Affine32;
use super::box_box::{box_separation, boxes_apart};
use super::fit::bounding_box;
use super::segment::{dot, segment_distance, sub};
use super::segment_box::{segment_box_apart, segment_box_below};
use super::segment_cylinder::{Cylinder, segment_cylinder_apart, segment_cylinder_below};

/// Slack subtracted from every separation, metres: the `f32` FK rounding of both links
/// (see [`crate::planning::fast_fk::FK_SLACK`]) and the `f32` arithmetic of the tests, with a margin.
pub const PROXY_SLACK: f32 = 2e-4;

/// Taken off a hull's inner capsule, metres: the `f32` rounding of its placement, with a
/// margin (the capsule stays inside the hull).
const INNER_SHRINK: f32 = 2e-4;

/// The bounds of one collision shape, in its link's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeProxy {
    /// Box frame in the link frame: rotation columns are the box axes, translation its centre.
    pub frame: Affine32,
    /// Half extents of the box along its axes.
    pub half: [f32; 3],
    /// A capsule containing the shape: segment ends (link frame) and radius.
    pub capsule: Option<([f32; 3], [f32; 3], f32)>,
    /// Inside the shape, for the opposite proof (certainly in contact): the box itself is
    /// the shape (boxes), or a capsule within it (spheres, capsules, cylinders).
    pub inner: Inner,
    /// The shape is a cylinder whose axis and radius are `capsule`'s (flat caps at the
    /// segment's ends): the segment-to-cylinder distance is then exact.
    pub cylinder: bool,
    /// Radius of the box's circumscribed sphere.
    radius: f32,
    /// Where the box axes are the link's axes permuted and signed (primitives whose origin
    /// turns by multiples of 90 degrees, which is nearly every URDF primitive): box axis `i`
    /// is `sign * column j` of the link rotation, so placing the box needs no product.
    axis_map: Option<[(usize, f32); 3]>,
    /// Where the capsule's (and the inner capsule's) segment runs along box axis `k`
    /// through the box centre: `(k, half length)`, so its ends are placed from the axes.
    capsule_axis: Option<(usize, f32)>,
    inner_axis: Option<(usize, f32)>,
}

/// Box axis `i` of `r` (row-major, columns are the axes) as `sign * e_j`, where every axis
/// is one (entries within `1e-6` of 0 or of 1 in size; the box's growth covers the turn).
fn signed_permutation(r: &[f32; 9]) -> Option<[(usize, f32); 3]> {
    let mut map = [(0usize, 1.0f32); 3];
    let mut used = [false; 3];
    for (i, slot) in map.iter_mut().enumerate() {
        let column = [r[i], r[3 + i], r[6 + i]];
        let j = (0..3).find(|&j| (column[j].abs() - 1.0).abs() < 1e-6)?;
        if used[j] || (0..3).any(|m| m != j && column[m].abs() > 1e-6) {
            return None;
        }
        used[j] = true;
        *slot = (j, column[j].signum());
    }
    Some(map)
}

/// The segment `a b` as `(k, h)`: the ends at `-h` and `+h` along box axis `k` of `frame`
/// (within `1e-6` m; `h` the larger end, grown (`grow`) or shrunk by a hair).
fn segment_on_axis(frame: &Affine32, a: [f32; 3], b: [f32; 3], grow: bool) -> Option<(usize, f32)> {
    let local = |p: [f32; 3]| frame.inverse().apply(p);
    let (la, lb) = (local(a), local(b));
    let k = (0..3).max_by(|&i, &j| la[i].abs().total_cmp(&la[j].abs()))?;
    let off = (0..3).any(|m| m != k && (la[m].abs() > 1e-6 || lb[m].abs() > 1e-6));
    if off || (la[k] + lb[k]).abs() > 1e-6 {
        return None;
    }
    let h = la[k].abs().max(lb[k].abs());
    Some((
        k,
        if grow {
            h * (1.0 + 1e-6) + 1e-6
        } else {
            (h * (1.0 - 1e-6) - 1e-6).max(0.0)
        },
    ))
}

/// A part of a shape known to lie inside it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inner {
    /// Nothing known (triangle meshes).
    None,
    /// The proxy's box is the shape.
    Box,
    /// A capsule inside the shape: segment ends (link frame, or world once placed) and radius.
    Capsule([f32; 3], [f32; 3], f32),
}

/// A shape's bounds placed in the world (by the link's `f32` pose).
#[derive(Debug, Clone, Copy)]
pub struct WorldProxy {
    /// Box centre.
    pub c: [f32; 3],
    /// Box axes as rows (`axes[i]` is axis `i`).
    pub axes: [[f32; 3]; 3],
    /// Half extents.
    pub half: [f32; 3],
    /// Capsule segment ends and radius.
    pub capsule: Option<([f32; 3], [f32; 3], f32)>,
    /// Radius of the box's circumscribed sphere (about `c`), the first test.
    pub radius: f32,
    /// Inside the shape (see [`ShapeProxy::inner`]).
    pub inner: Inner,
    /// See [`ShapeProxy::cylinder`].
    pub cylinder: bool,
}

impl Default for WorldProxy {
    fn default() -> Self {
        Self {
            c: [0.0; 3],
            axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            half: [0.0; 3],
            capsule: None,
            radius: 0.0,
            inner: Inner::None,
            cylinder: false,
        }
    }
}

/// The capsule along the line through `center` with unit direction `axis` that holds every
/// point of `points`, of the least radius (the largest distance from the line), its
/// segment as short as that radius allows: ends `(a, b)` and radius. `None` for no points.
///
/// Each point at `t` along the line and `rho` from it is held by every segment end within
/// `s = sqrt(R^2 - rho^2)` of `t` on the side past it, so the segment runs from the least
/// `t + s` to the greatest `t - s` (a single point, somewhere between, when those cross).
fn fit_capsule(
    points: impl Iterator<Item = nalgebra::Vector3<f64>> + Clone,
    center: &nalgebra::Vector3<f64>,
    axis: &nalgebra::Vector3<f64>,
) -> Option<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>, f64)> {
    let along = |p: &nalgebra::Vector3<f64>| {
        let d = p - center;
        let t = d.dot(axis);
        (t, (d - axis * t).norm())
    };
    let radius = points
        .clone()
        .map(|p| along(&p).1)
        .fold(None, |m: Option<f64>, r| Some(m.map_or(r, |m| m.max(r))))?;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        let (t, rho) = along(&p);
        let s = (radius * radius - rho * rho).max(0.0).sqrt();
        lo = lo.min(t + s);
        hi = hi.max(t - s);
    }
    let (lo, hi) = if lo <= hi {
        (lo, hi)
    } else {
        (0.5 * (lo + hi), 0.5 * (lo + hi))
    };
    Some((center + axis * lo, center + axis * hi, radius))
}

/// The axis of the largest half extent (the last of equals, as `Iterator::max_by`).
fn longest_axis(half: &nalgebra::Vector3<f64>) -> usize {
    (0..3)
        .max_by(|&i, &j| half[i].total_cmp(&half[j]))
        .unwrap_or(0)
}

/// A capsule: its segment's ends and its radius.
pub type Capsule = ([f32; 3], [f32; 3], f32);

/// A capsule (link frame: ends, radius) holding every shape of a link whose shapes' bounds
/// are `proxies`: the one shape's own capsule, else the capsule fitted to the corners of
/// all their boxes along the longest axis of `obb` (the link's box, link frame). `None`
/// when neither exists.
pub fn link_capsule(proxies: &[ShapeProxy], obb: Option<&crate::robot::Obb>) -> Option<Capsule> {
    if let [only] = proxies
        && only.capsule.is_some()
    {
        return only.capsule;
    }
    let obb = obb?;
    if proxies.is_empty() {
        return None;
    }
    let k = longest_axis(&obb.half_extents);
    let axis = obb.pose.rotation * nalgebra::Vector3::ith(k, 1.0);
    let center = obb.pose.translation.vector;
    // The boxes hold their shapes; their corners, in `f64`, hold the boxes.
    let corners = proxies.iter().flat_map(|p| {
        (0..8).map(move |c| {
            let local = [0, 1, 2].map(|i| {
                if c >> i & 1 == 1 {
                    p.half[i]
                } else {
                    -p.half[i]
                }
            });
            let w = p.frame.apply(local);
            nalgebra::Vector3::new(w[0] as f64, w[1] as f64, w[2] as f64)
        })
    });
    let (a, b, r) = fit_capsule(corners, &center, &axis)?;
    // Grown to cover the `f32` rounding of the corners and of the ends.
    Some((v32(&a), v32(&b), r as f32 * (1.0 + 1e-6) + 2e-6))
}

fn v32(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl ShapeProxy {
    /// The bounds of `shape` (`link_axes`: the link OBB's orientation, a candidate box frame).
    pub fn new(shape: &CollisionShape, link_axes: Option<UnitQuaternion<f64>>) -> Self {
        let (axes, center, half) = bounding_box(shape, link_axes);
        let m = axes.matrix();
        let mut r = [0.0f32; 9];
        for i in 0..3 {
            for j in 0..3 {
                r[3 * i + j] = m[(i, j)] as f32;
            }
        }
        // Rounded up a hair so the f32 box still contains the f64 one.
        let grow = |h: f64| (h as f32) * (1.0 + 1e-6) + 1e-6;
        let frame = Affine32 { r, t: v32(&center) };
        let end = |local: nalgebra::Vector3<f64>| {
            v32(&(shape.pose * nalgebra::Point3::from(local)).coords)
        };
        let capsule = match shape.kind {
            ShapeKind::Sphere { radius } => {
                let c = v32(&shape.pose.translation.vector);
                Some((c, c, radius as f32))
            }
            ShapeKind::Capsule { .. } => shape.shape.as_capsule().map(|cap| {
                let a = cap.segment.a;
                let b = cap.segment.b;
                (
                    end(nalgebra::Vector3::new(a.x as f64, a.y as f64, a.z as f64)),
                    end(nalgebra::Vector3::new(b.x as f64, b.y as f64, b.z as f64)),
                    cap.radius,
                )
            }),
            // The cylinder lies within its axis grown by its radius (parry's cylinders run
            // along their local Y).
            ShapeKind::Cylinder { .. } => shape.shape.as_cylinder().map(|cyl| {
                let h = cyl.half_height as f64;
                (
                    end(nalgebra::Vector3::new(0.0, -h, 0.0)),
                    end(nalgebra::Vector3::new(0.0, h, 0.0)),
                    cyl.radius,
                )
            }),
            // A hull lies in the capsule fitted along its box's longest axis.
            ShapeKind::ConvexMesh { .. } => shape.hull.as_ref().and_then(|hull| {
                let k = longest_axis(&half);
                let axis = axes.matrix().column(k).into_owned();
                let vertices = (0..hull.cloud.len()).map(|i| {
                    let v = hull.cloud.vertex(i).map(f64::from);
                    (shape.pose * nalgebra::Point3::new(v[0], v[1], v[2])).coords
                });
                fit_capsule(vertices, &center, &axis).map(|(a, b, r)| (v32(&a), v32(&b), r as f32))
            }),
            _ => None,
        };
        // Shrunk a hair so the f32 part stays inside the f64 shape.
        let shrink = |r: f32| (r * (1.0 - 1e-6) - 1e-6).max(0.0);
        let inner = match shape.kind {
            ShapeKind::Box { .. } if shape.shape.as_cuboid().is_some() => Inner::Box,
            ShapeKind::Sphere { .. } | ShapeKind::Capsule { .. } => match capsule {
                Some((a, b, r)) => Inner::Capsule(a, b, shrink(r)),
                None => Inner::None,
            },
            // The cylinder holds the capsule of its radius (or half height, if smaller)
            // whose segment stops that far from the caps.
            ShapeKind::Cylinder { .. } => match shape.shape.as_cylinder() {
                Some(cyl) => {
                    let r = cyl.radius.min(cyl.half_height) as f64;
                    let h = (cyl.half_height as f64 - r).max(0.0);
                    Inner::Capsule(
                        end(nalgebra::Vector3::new(0.0, -h, 0.0)),
                        end(nalgebra::Vector3::new(0.0, h, 0.0)),
                        shrink(r as f32),
                    )
                }
                None => Inner::None,
            },
            // A hull holds a capsule along its box's longest axis (the deepest such; see
            // [`crate::bounds::HullPlanes::inner_capsule`]), computed in the hull's frame.
            ShapeKind::ConvexMesh { .. } => match &shape.hull {
                Some(hull) => {
                    let k = longest_axis(&half);
                    let axis = shape.pose.rotation.inverse() * axes.matrix().column(k);
                    let c = shape.pose.inverse() * nalgebra::Point3::from(center);
                    match hull.planes.inner_capsule(
                        v32(&c.coords),
                        v32(&axis.into_owned()),
                        half[k] as f32,
                        INNER_SHRINK,
                    ) {
                        Some((a, b, r)) => {
                            let link = |p: [f32; 3]| {
                                let local =
                                    nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                                end(local)
                            };
                            Inner::Capsule(link(a), link(b), shrink(r))
                        }
                        None => Inner::None,
                    }
                }
                None => Inner::None,
            },
            _ => Inner::None,
        };
        let half = [grow(half.x), grow(half.y), grow(half.z)];
        Self {
            frame,
            half,
            capsule: capsule.map(|(a, b, r)| (a, b, r * (1.0 + 1e-6) + 1e-6)),
            inner,
            cylinder: matches!(shape.kind, ShapeKind::Cylinder { .. }) && capsule.is_some(),
            radius: (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt(),
            axis_map: signed_permutation(&frame.r),
            capsule_axis: capsule.and_then(|(a, b, _)| segment_on_axis(&frame, a, b, true)),
            inner_axis: match inner {
                Inner::Capsule(a, b, _) => segment_on_axis(&frame, a, b, false),
                _ => None,
            },
        }
    }

    /// The bounds placed by the link pose `link` (the shortcuts of `axis_map` and the
    /// segments on an axis where they apply; [`ShapeProxy::place_general`] otherwise).
    #[inline]
    pub fn place(&self, link: &Affine32) -> WorldProxy {
        let Some(map) = self.axis_map else {
            return self.place_general(link);
        };
        let r = &link.r;
        let column = |(j, s): (usize, f32)| [s * r[j], s * r[3 + j], s * r[6 + j]];
        let axes = [column(map[0]), column(map[1]), column(map[2])];
        let c = link.apply(self.frame.t);
        let along = |(k, h): (usize, f32)| {
            let a = axes[k];
            (
                [c[0] - h * a[0], c[1] - h * a[1], c[2] - h * a[2]],
                [c[0] + h * a[0], c[1] + h * a[1], c[2] + h * a[2]],
            )
        };
        let ends = |axis: Option<(usize, f32)>, a: [f32; 3], b: [f32; 3]| match axis {
            Some(on) => along(on),
            None => (link.apply(a), link.apply(b)),
        };
        WorldProxy {
            c,
            axes,
            half: self.half,
            capsule: self.capsule.map(|(a, b, rad)| {
                let (p0, p1) = ends(self.capsule_axis, a, b);
                (p0, p1, rad)
            }),
            radius: self.radius,
            inner: match self.inner {
                Inner::Capsule(a, b, rad) => {
                    let (p0, p1) = ends(self.inner_axis, a, b);
                    Inner::Capsule(p0, p1, rad)
                }
                other => other,
            },
            cylinder: self.cylinder,
        }
    }

    /// The bounds placed by the link pose `link`, by the full products.
    pub fn place_general(&self, link: &Affine32) -> WorldProxy {
        let f = link.compose(&self.frame);
        let r = &f.r;
        WorldProxy {
            c: f.t,
            // Columns of the rotation are the axes.
            axes: [[r[0], r[3], r[6]], [r[1], r[4], r[7]], [r[2], r[5], r[8]]],
            half: self.half,
            capsule: self
                .capsule
                .map(|(a, b, rad)| (link.apply(a), link.apply(b), rad)),
            radius: self.radius,
            inner: match self.inner {
                Inner::Capsule(a, b, r) => Inner::Capsule(link.apply(a), link.apply(b), r),
                other => other,
            },
            cylinder: self.cylinder,
        }
    }
}

/// Whether the two shapes are proven farther apart than `gap` (never true for shapes closer
/// than `gap`).
#[inline]
pub fn apart(a: &WorldProxy, b: &WorldProxy, gap: f32) -> bool {
    let need = gap + PROXY_SLACK;
    let t = sub(a.c, b.c);
    let reach = need + a.radius + b.radius;
    if dot(t, t) > reach * reach {
        return true;
    }
    if let (Some(ca), Some(cb)) = (a.capsule, b.capsule)
        && segment_distance(ca.0, ca.1, cb.0, cb.1) - ca.2 - cb.2 > need
    {
        return true;
    }
    if boxes_apart(a, b, need) {
        return true;
    }
    if let Some(ca) = a.capsule
        && segment_box_apart(ca.0, ca.1, b, need + ca.2)
    {
        return true;
    }
    if let Some(cb) = b.capsule
        && segment_box_apart(cb.0, cb.1, a, need + cb.2)
    {
        return true;
    }
    // A cylinder against the other shape's capsule: exact for capsules and spheres (a
    // wrist disc beside the forearm's capsule was most of the pairs left to parry).
    if let (Some(ca), Some(cb)) = (a.capsule, b.capsule) {
        if let Some(cyl) = Cylinder::of(b)
            && segment_cylinder_apart(ca.0, ca.1, &cyl, need + ca.2)
        {
            return true;
        }
        if let Some(cyl) = Cylinder::of(a)
            && segment_cylinder_apart(cb.0, cb.1, &cyl, need + cb.2)
        {
            return true;
        }
    }
    false
}

/// Whether the two shapes are certainly closer than `gap` (`gap` 0: certainly
/// intersecting), by the parts known to lie inside them; never true for shapes farther
/// apart. `false` means "not known".
#[inline]
pub fn surely_within(a: &WorldProxy, b: &WorldProxy, gap: f32) -> bool {
    // Distances of inner parts bound the shapes' distance from above.
    let limit = gap - PROXY_SLACK;
    let known = match (a.inner, b.inner) {
        (Inner::Capsule(a0, a1, ra), Inner::Capsule(b0, b1, rb)) => {
            segment_distance(a0, a1, b0, b1) - ra - rb < limit
        }
        // Two boxes: the separating axis theorem is exact for intersection.
        (Inner::Box, Inner::Box) => box_separation(a, b) < -PROXY_SLACK,
        (Inner::Capsule(p0, p1, r), Inner::Box) => segment_box_below(p0, p1, b, r, limit),
        (Inner::Box, Inner::Capsule(p0, p1, r)) => segment_box_below(p0, p1, a, r, limit),
        _ => false,
    };
    // Else one shape's inner capsule against the other where that is a cylinder (taken
    // whole, grown by a hair that the slack covers).
    let to_cylinder = |inner: Inner, other: &WorldProxy| match (inner, Cylinder::of(other)) {
        (Inner::Capsule(p0, p1, r), Some(cyl)) => segment_cylinder_below(p0, p1, &cyl, r, limit),
        _ => false,
    };
    known || to_cylinder(a.inner, b) || to_cylinder(b.inner, a)
}

/// Whether the two shapes are certainly closer than `gap` even after their points move by
/// up to `motion` in all (the proofs of [`crate::planning::pair_table`]): the tests of
/// [`surely_within`] on distances, which change by at most the motion, with `gap - motion`;
/// two boxes by their overlap on every separating axis, which shrinks by at most the motion
/// too.
pub fn surely_within_moved(a: &WorldProxy, b: &WorldProxy, gap: f32, motion: f32) -> bool {
    match (a.inner, b.inner) {
        (Inner::Box, Inner::Box) => box_separation(a, b) < -PROXY_SLACK - motion,
        _ => surely_within(a, b, gap - motion),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::segment_box::{segment_box_distance, segment_box_upper};
    use crate::math::Pose;
    use crate::planning::test_support::convex_min_f64;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use proptest::prelude::*;

    /// Distance from `x` to the segment `a b`, in `f64` (the oracles' point distance).
    fn point_to_segment_f64(x: Vector3<f64>, a: Vector3<f64>, b: Vector3<f64>) -> f64 {
        let d = b - a;
        let t = if d.norm_squared() > 0.0 {
            ((x - a).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (x - (a + d * t)).norm()
    }

    #[test]
    fn link_capsules_hold_every_shape_on_the_shipped_robots() {
        use crate::planning::Rng;
        use crate::planning::test_support::{arm, vendored_model};
        let models = [
            ("arm", arm()),
            ("ur5", vendored_model("ur_description/urdf/ur5_robot.urdf")),
            ("panda", vendored_model("panda_description/urdf/panda.urdf")),
        ];
        let mut rng = Rng::new(21);
        let mut fitted = 0;
        for (name, model) in &models {
            for link in model.links() {
                let axes = link.obb.as_ref().map(|o| o.pose.rotation);
                let proxies: Vec<ShapeProxy> = link
                    .shapes
                    .iter()
                    .map(|s| ShapeProxy::new(s, axes))
                    .collect();
                let Some((a, b, r)) = link_capsule(&proxies, link.obb.as_ref()) else {
                    assert!(link.shapes.is_empty(), "{name} {}: no capsule", link.name);
                    continue;
                };
                fitted += 1;
                for shape in &link.shapes {
                    // The shape's surface: its hull's vertices, and its support points along
                    // many directions (a box's corners, a cylinder's rims, a sphere's
                    // surface), in the link frame.
                    let mut surface: Vec<Vector3<f64>> = Vec::new();
                    if let Some(hull) = &shape.hull {
                        for i in 0..hull.cloud.len() {
                            let v = hull.cloud.vertex(i).map(f64::from);
                            surface.push((shape.pose * nalgebra::Point3::from(v)).coords);
                        }
                    }
                    let support = shape.shape.as_support_map().expect("a convex shape");
                    for _ in 0..400 {
                        let d = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0) as f32);
                        let v = support.local_support_point(parry3d::math::Vec3::from(d));
                        let v = [v.x, v.y, v.z].map(f64::from);
                        surface.push((shape.pose * nalgebra::Point3::from(v)).coords);
                    }
                    for p in surface {
                        let d = point_to_segment_f64(
                            p,
                            Vector3::from(a.map(f64::from)),
                            Vector3::from(b.map(f64::from)),
                        );
                        assert!(
                            d <= r as f64,
                            "{name} {}: a point {d} m from the axis, radius {r}",
                            link.name
                        );
                    }
                }
            }
        }
        assert!(fitted >= 20, "{fitted} capsules");
    }

    /// A primitive from a kind index and sizes (full sizes as the URDF gives them).
    fn shape(kind: u8, dims: [f64; 3], pose: Pose) -> CollisionShape {
        let (a, b, c) = (dims[0], dims[1], dims[2]);
        match kind % 4 {
            0 => CollisionShape::cuboid(pose, [2.0 * a, 2.0 * b, 2.0 * c]),
            1 => CollisionShape::sphere(pose, a),
            2 => CollisionShape::cylinder(pose, a, 2.0 * b),
            _ => CollisionShape::capsule(pose, a, 2.0 * b),
        }
    }

    fn pose(xyz: [f64; 3], axis: [f64; 3], angle: f64) -> Pose {
        let axis = Vector3::new(axis[0], axis[1], axis[2]);
        let rot = if axis.norm() > 1e-3 {
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle)
        } else {
            UnitQuaternion::identity()
        };
        Pose::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rot)
    }

    /// The distance between two segments in f64, by ternary search over the first one's
    /// parameter (the distance from a point moving along a segment to a segment is convex)
    /// with the exact point-to-segment distance inside: an oracle independent of
    /// [`segment_distance`].
    fn segment_distance_f64(p0: [f32; 3], p1: [f32; 3], q0: [f32; 3], q1: [f32; 3]) -> f64 {
        let v = |p: [f32; 3]| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let (p0, p1, q0, q1) = (v(p0), v(p1), v(q0), v(q1));
        convex_min_f64(|s| point_to_segment_f64(p0 + (p1 - p0) * s, q0, q1))
    }

    /// The distance from segment `p0 p1` to a cylinder (axis ends `c0 c1`, radius `r`) in
    /// f64: ternary search along the segment (convex) over the exact point-to-cylinder
    /// distance, written from the definition (radial and axial excess), independent of
    /// [`Cylinder`].
    fn segment_cylinder_distance_f64(
        p0: [f32; 3],
        p1: [f32; 3],
        c0: [f32; 3],
        c1: [f32; 3],
        r: f32,
    ) -> f64 {
        let v = |p: [f32; 3]| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let (p0, p1, c0, c1) = (v(p0), v(p1), v(c0), v(c1));
        let axis = c1 - c0;
        let (half, u) = (0.5 * axis.norm(), axis.normalize());
        let mid = 0.5 * (c0 + c1);
        let to_cylinder = |x: Vector3<f64>| {
            let d = x - mid;
            let y = d.dot(&u);
            let radial = ((d - u * y).norm() - r as f64).max(0.0);
            let axial = (y.abs() - half).max(0.0);
            radial.hypot(axial)
        };
        convex_min_f64(|s| to_cylinder(p0 + (p1 - p0) * s))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// The segment-to-cylinder tests against the f64 oracle: "apart" only beyond the
        /// distance, "below" only short of it, and both decided away from the threshold.
        #[test]
        fn segment_cylinder_tests_match_the_oracle(
            p0 in prop::array::uniform3(-0.3f32..0.3), p1 in prop::array::uniform3(-0.3f32..0.3),
            axis in prop::array::uniform3(-1.0f64..1.0), angle in -3.2f64..3.2,
            centre in prop::array::uniform3(-0.1f64..0.1),
            radius in 0.005f64..0.15, half in 0.002f64..0.15,
            need in -0.02f32..0.1, r in 0.0f32..0.05,
        ) {
            let cyl = CollisionShape::cylinder(pose(centre, axis, angle), radius, 2.0 * half);
            let w = ShapeProxy::new(&cyl, None).place(&Affine32::IDENTITY);
            let c = Cylinder::of(&w).expect("a cylinder proxy");
            let (c0, c1, cr) = w.capsule.expect("cylinders carry their axis");
            let d = segment_cylinder_distance_f64(p0, p1, c0, c1, cr);
            // The grown proxy against the true cylinder: within 1e-5 of the oracle's.
            let truth = segment_cylinder_distance_f64(p0, p1, c0, c1, radius as f32);
            prop_assert!((d - truth).abs() < 1e-5);
            let apart = segment_cylinder_apart(p0, p1, &c, need);
            if apart {
                prop_assert!(d > need as f64, "apart at {need} but the distance is {d}");
            } else if need >= 0.0 {
                prop_assert!(d < need as f64 + 2e-4, "not apart at {need}, distance {d}");
            }
            let limit = need;
            if segment_cylinder_below(p0, p1, &c, r, limit) {
                prop_assert!(d - (r as f64) < limit as f64 + 1e-6, "below but {d} - {r} >= {limit}");
            } else {
                prop_assert!(d - (r as f64) > limit as f64 - 2e-4, "not below, {d} - {r} < {limit}");
            }
        }
    }

    fn parry_distance(a: &CollisionShape, pa: &Pose, b: &CollisionShape, pb: &Pose) -> f32 {
        parry3d::query::distance(
            &a.parry_pose(pa),
            a.shape.as_ref(),
            &b.parry_pose(pb),
            b.shape.as_ref(),
        )
        .expect("supported shapes")
        .distance
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// The cheap tests never call "apart" two shapes that parry finds within the gap, nor
        /// "surely within" two that parry finds farther apart.
        #[test]
        fn apart_never_contradicts_parry(
            ka in 0u8..4, kb in 0u8..4,
            da in prop::array::uniform3(0.01f64..0.25),
            db in prop::array::uniform3(0.01f64..0.25),
            sa in prop::array::uniform3(-0.1f64..0.1), sb in prop::array::uniform3(-0.1f64..0.1),
            ra in prop::array::uniform3(-1.0f64..1.0), rb in prop::array::uniform3(-1.0f64..1.0),
            aa in -3.2f64..3.2, ab in -3.2f64..3.2,
            la in prop::array::uniform3(-0.5f64..0.5), lb in prop::array::uniform3(-0.5f64..0.5),
            lra in prop::array::uniform3(-1.0f64..1.0), lrb in prop::array::uniform3(-1.0f64..1.0),
            laa in -3.2f64..3.2, lab in -3.2f64..3.2,
            gap in prop::sample::select(vec![0.0f32, 0.01]),
        ) {
            let a = shape(ka, da, pose(sa, ra, aa));
            let b = shape(kb, db, pose(sb, rb, ab));
            let (pa, pb) = (pose(la, lra, laa), pose(lb, lrb, lab));
            let (xa, xb) = (ShapeProxy::new(&a, None), ShapeProxy::new(&b, None));
            let (wa, wb) = (xa.place(&Affine32::from_pose(&pa)), xb.place(&Affine32::from_pose(&pb)));
            // Two capsules have an exact distance (their axes' distance less the radii);
            // parry's GJK on such round shapes was seen 3.5 mm long (fat capsules: 8.1 mm
            // apart, parry 11.5 mm), so it is no oracle there.
            let d = match (wa.inner, wb.inner) {
                (Inner::Capsule(a0, a1, r0), Inner::Capsule(b0, b1, r1)) if ka % 4 == 3 && kb % 4 == 3 => {
                    (segment_distance_f64(a0, a1, b0, b1) - r0 as f64 - r1 as f64) as f32
                }
                // A round shape (sphere, capsule) against a cylinder: GJK's answer on these
                // can be long as well, so the oracle is the f64 segment-to-cylinder distance
                // less the round shape's radius (its true size, not the proxy's).
                (Inner::Capsule(a0, a1, _), _) if matches!(ka % 4, 1 | 3) && kb % 4 == 2 => {
                    let (c0, c1, _) = wb.capsule.expect("cylinders carry their axis");
                    (segment_cylinder_distance_f64(a0, a1, c0, c1, db[0] as f32) - da[0]) as f32
                }
                (_, Inner::Capsule(b0, b1, _)) if matches!(kb % 4, 1 | 3) && ka % 4 == 2 => {
                    let (c0, c1, _) = wa.capsule.expect("cylinders carry their axis");
                    (segment_cylinder_distance_f64(b0, b1, c0, c1, da[0] as f32) - db[0]) as f32
                }
                _ => parry_distance(&a, &pa, &b, &pb),
            };
            if apart(&wa, &wb, gap) {
                prop_assert!(d > gap, "apart but parry distance {d} <= gap {gap}");
            }
            if surely_within(&wa, &wb, gap) {
                prop_assert!(d <= gap, "surely within but parry distance {d} > gap {gap}");
                prop_assert!(!apart(&wa, &wb, gap));
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        /// The early-exit test answers as the full ternary search does (its "true" always
        /// is the full search's; its early "false" only where the full search is not within
        /// the rounding margin of the limit).
        #[test]
        fn segment_box_below_equals_the_full_search(
            db in prop::array::uniform3(0.01f64..0.25),
            p0 in prop::array::uniform3(-0.5f32..0.5), p1 in prop::array::uniform3(-0.5f32..0.5),
            rb in prop::array::uniform3(-1.0f64..1.0), ab in -3.2f64..3.2,
            lb in prop::array::uniform3(-0.2f64..0.2),
            r in 0.0f32..0.1, limit in -0.05f32..0.05,
        ) {
            let bx = shape(0, db, Pose::identity());
            let w = ShapeProxy::new(&bx, None).place(&Affine32::from_pose(&pose(lb, rb, ab)));
            let full = segment_box_upper(p0, p1, &w);
            let fast = segment_box_below(p0, p1, &w, r, limit);
            // The early-exit box test agrees with the full SAT bound (but for rounding at
            // the threshold).
            let other = ShapeProxy::new(&shape(0, [0.05, 0.1, 0.02], Pose::identity()), None)
                .place(&Affine32::from_pose(&pose([p0[0] as f64, p0[1] as f64, p0[2] as f64], rb, -ab)));
            let need = r.abs() * 0.5;
            let sep = box_separation(&w, &other);
            if (sep - need).abs() > 1e-5 {
                prop_assert_eq!(boxes_apart(&w, &other, need), sep > need);
            }
            if fast {
                prop_assert!(full - r < limit);
            } else if full - r < limit {
                prop_assert!(full - r > limit - 2e-4, "full {full} r {r} limit {limit}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Shapes turned by multiples of 90 degrees (as URDF primitives are) take the
        /// placement shortcuts, and the shortcuts place every part where the full products
        /// do (within 2e-6 m; the slack is 2e-4).
        #[test]
        fn placement_shortcuts_match_the_full_products(
            kind in 0u8..4,
            dims in prop::array::uniform3(0.01f64..0.25),
            xyz in prop::array::uniform3(-0.2f64..0.2),
            quarter in prop::array::uniform3(0i32..4),
            link in prop::array::uniform3(-1.0f64..1.0),
            link_axis in prop::array::uniform3(-1.0f64..1.0), link_angle in -3.2f64..3.2,
        ) {
            let q = |k: i32| k as f64 * std::f64::consts::FRAC_PI_2;
            let turn = crate::math::pose_from_xyz_rpy(xyz, [q(quarter[0]), q(quarter[1]), q(quarter[2])]);
            let x = ShapeProxy::new(&shape(kind, dims, turn), None);
            prop_assert!(x.axis_map.is_some(), "a quarter-turned primitive has permuted axes");
            prop_assert!(x.capsule.is_none() || x.capsule_axis.is_some());
            prop_assert!(!matches!(x.inner, Inner::Capsule(..)) || x.inner_axis.is_some());
            let l = Affine32::from_pose(&pose(link, link_axis, link_angle));
            let (fast, full) = (x.place(&l), x.place_general(&l));
            let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 2e-6);
            prop_assert!(close(fast.c, full.c));
            for i in 0..3 {
                prop_assert!(close(fast.axes[i], full.axes[i]), "axis {i}: {:?} vs {:?}", fast.axes[i], full.axes[i]);
            }
            // The segments may come out reversed; their ends must match as sets.
            let same_segment = |a: ([f32; 3], [f32; 3]), b: ([f32; 3], [f32; 3])| {
                (close(a.0, b.0) && close(a.1, b.1)) || (close(a.0, b.1) && close(a.1, b.0))
            };
            match (fast.capsule, full.capsule) {
                (Some(a), Some(b)) => {
                    prop_assert!(same_segment((a.0, a.1), (b.0, b.1)));
                    prop_assert_eq!(a.2, b.2);
                }
                (None, None) => {}
                _ => prop_assert!(false, "capsule on one path only"),
            }
            match (fast.inner, full.inner) {
                (Inner::Capsule(a0, a1, ra), Inner::Capsule(b0, b1, rb)) => {
                    prop_assert!(same_segment((a0, a1), (b0, b1)));
                    prop_assert_eq!(ra, rb);
                }
                (a, b) => prop_assert_eq!(a, b),
            }
            prop_assert_eq!(fast.radius, full.radius);
        }
    }

    /// Every shape of the project's arm (URDF primitives, quarter turns) takes the placement
    /// shortcuts: the box ties of round shapes go to their own frame.
    #[test]
    fn the_arm_places_every_shape_by_the_shortcuts() {
        let model = crate::planning::test_support::arm();
        let mut shapes = 0;
        for link in model.links() {
            let axes = link.obb.as_ref().map(|o| o.pose.rotation);
            for s in &link.shapes {
                let x = ShapeProxy::new(s, axes);
                assert!(x.axis_map.is_some(), "{}: {:?}", link.name, x.frame);
                assert_eq!(
                    x.capsule.is_some(),
                    x.capsule_axis.is_some(),
                    "{}",
                    link.name
                );
                shapes += 1;
            }
        }
        assert_eq!(shapes, 9);
    }

    #[test]
    fn apart_decides_clear_cases() {
        // Two unit boxes 5 cm apart face to face; a capsule beside a box; crossed capsules.
        let bx = shape(0, [0.1, 0.1, 0.1], Pose::identity());
        let near = pose([0.25, 0.0, 0.0], [0.0, 0.0, 1.0], 0.3);
        let far = Affine32::from_pose(&pose([0.0; 3], [0.0; 3], 0.0));
        let a = ShapeProxy::new(&bx, None).place(&far);
        let b = ShapeProxy::new(&bx, None).place(&Affine32::from_pose(&near));
        let d = parry_distance(&bx, &Pose::identity(), &bx, &near);
        assert!(d > 0.01);
        // The SAT bound is exact for face contacts.
        assert!(
            (box_separation(&a, &b) - d).abs() < 1e-3,
            "{} vs {d}",
            box_separation(&a, &b)
        );
        assert!(apart(&a, &b, 0.01));
        let cap = shape(
            3,
            [0.03, 0.1, 0.0],
            pose([0.0, 0.25, 0.0], [1.0, 0.0, 0.0], 1.0),
        );
        let c = ShapeProxy::new(&cap, None).place(&far);
        let dc = parry_distance(&bx, &Pose::identity(), &cap, &Pose::identity());
        let lower = segment_box_distance(c.capsule.unwrap().0, c.capsule.unwrap().1, &a)
            - c.capsule.unwrap().2;
        assert!(dc > 0.02);
        assert!(lower <= dc + 1e-5 && lower > dc - 1e-3, "{lower} vs {dc}");
        assert!(apart(&a, &c, dc - 0.002));
        assert!(!apart(&a, &c, dc + 0.001));
    }
}
