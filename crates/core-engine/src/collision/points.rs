//! Robot links against a point cloud: the detection step of the pipeline.

use nalgebra::Point3;

use crate::bounds::point::{POINT_SLACK, PointBound};
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::math::parry_seam::{array_to_parry, from_parry_point};
use crate::robot::RobotModel;

/// The outcome of a detection query.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Verdict {
    /// No point closer than the clearance.
    #[default]
    Clear,
    /// A point closer than the clearance, none inside a link.
    NearMiss,
    /// A point inside a link's collision shape.
    Collision,
}

impl Verdict {
    /// `clear`, `near_miss` or `collision`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Clear => "clear",
            Verdict::NearMiss => "near_miss",
            Verdict::Collision => "collision",
        }
    }
}

/// Where the robot and the obstacles come closest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPair {
    /// Index of the link (in [`RobotModel::links`]).
    pub link: usize,
    /// Closest point on the link's surface (the obstacle point itself when it is inside).
    pub on_link: Point3<f64>,
    /// The obstacle point.
    pub obstacle: Point3<f64>,
    /// Index of the obstacle point in the queried slice.
    pub point_index: usize,
}

/// Parameters of detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectionParams {
    /// Below this distance a point is a near miss, metres (default 0.10).
    pub clearance: f64,
    /// Distances are computed exactly up to this range; links with no point within it report
    /// `f64::INFINITY` (default 1.0 m, at least `clearance`).
    pub horizon: f64,
}

impl Default for DetectionParams {
    fn default() -> Self {
        Self {
            clearance: 0.10,
            horizon: 1.0,
        }
    }
}

impl DetectionParams {
    /// Checks that the parameters are usable.
    pub fn validate(&self) -> Result<()> {
        if !(self.clearance.is_finite() && self.clearance >= 0.0) {
            return Err(CoreError::Parameter {
                name: "clearance",
                value: self.clearance,
                message: "must be a finite distance >= 0 in metres".into(),
            });
        }
        if !(self.horizon.is_finite() && self.horizon >= self.clearance) {
            return Err(CoreError::Parameter {
                name: "horizon",
                value: self.horizon,
                message: format!(
                    "must be finite and at least the clearance ({})",
                    self.clearance
                ),
            });
        }
        Ok(())
    }
}

/// The result of one detection query. Reused between frames (`per_link` keeps its memory).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Detection {
    /// Clear, near miss or collision.
    pub verdict: Verdict,
    /// Smallest distance between any link and any point (0 inside), `INFINITY` when no point
    /// is within the horizon.
    pub min_distance: f64,
    /// Where that distance is reached.
    pub closest: Option<ClosestPair>,
    /// Smallest distance per link (tree order), `INFINITY` beyond the horizon or for links
    /// without shapes.
    pub per_link: Vec<f64>,
    /// Exact point-shape queries the broad phase let through (for profiling).
    pub candidates: usize,
}

/// One link with shapes at the current joint state.
#[derive(Debug, Clone)]
struct LinkShapes {
    link: usize,
    /// The link's run in `PointDetector::shapes`.
    shapes: std::ops::Range<usize>,
}

/// One shape at the current joint state.
#[derive(Debug, Clone, Copy)]
struct DistanceShape {
    link: usize,
    shape: usize,
    pose: parry3d::math::Pose,
    bound: PointBound,
}

/// Per link, the best exact answer so far.
#[derive(Debug, Clone, Copy)]
struct Best {
    distance: f32,
    point: usize,
    on_link: parry3d::math::Vec3,
}

/// Detects points near the robot. Call [`PointDetector::update`] with the link poses whenever
/// the robot moves, then [`PointDetector::detect`] per frame. Nothing is allocated per call
/// once the buffers have grown.
///
/// Per link, blocks of consecutive points whose bounding sphere cannot come within the best
/// exact distance so far (or the horizon) are skipped whole; in the others a vectorized pass
/// gives every point a cheap lower bound on its distance ([`PointBound`]), and only points
/// whose bound does not exceed the best so far get the exact parry query. The nearest
/// block's most promising point goes first, so the cut is tight from the start. Every point that could reach or tie the minimum is queried exactly,
/// so the per-link distances are parry's, and ties go to the smallest point index.
#[derive(Debug, Clone)]
pub struct PointDetector {
    params: DetectionParams,
    links: Vec<LinkShapes>,
    /// Every shape at the current state, link by link.
    shapes: Vec<DistanceShape>,
    link_count: usize,
    /// The points, coordinate by coordinate (vectorizes), and one lower bound per point.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    bounds: Vec<f32>,
    /// Per block of [`BLOCK`] points: bounding sphere (centre, radius), and its lower bound
    /// for the link at hand.
    spheres: Vec<[f32; 4]>,
    block_bounds: Vec<f32>,
}

/// Points per block of the block-level cull.
const BLOCK: usize = 32;

impl PointDetector {
    /// A detector with checked parameters.
    pub fn new(params: DetectionParams) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params,
            links: Vec::new(),
            shapes: Vec::new(),
            link_count: 0,
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
            bounds: Vec::new(),
            spheres: Vec::new(),
            block_bounds: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DetectionParams {
        &self.params
    }

    /// Takes the robot's link poses (world frame, from forward kinematics).
    pub fn update(&mut self, model: &RobotModel, poses: &[Pose]) -> Result<()> {
        model.check_link_poses(poses)?;
        self.links.clear();
        self.shapes.clear();
        self.link_count = model.links().len();
        for (link_index, (link, pose)) in model.links().iter().zip(poses).enumerate() {
            if link.shapes.is_empty() {
                continue;
            }
            let start = self.shapes.len();
            for (shape_index, shape) in link.shapes.iter().enumerate() {
                let parry_pose = shape.parry_pose(pose);
                self.shapes.push(DistanceShape {
                    link: link_index,
                    shape: shape_index,
                    pose: parry_pose,
                    bound: PointBound::new(shape.shape.as_ref(), &parry_pose),
                });
            }
            self.links.push(LinkShapes {
                link: link_index,
                shapes: start..self.shapes.len(),
            });
        }
        Ok(())
    }

    /// Writes, for the points in `range`, the smallest [`PointBound::distance`] over `shapes`
    /// into `self.bounds`; returns the first of those points with the smallest bound.
    fn lower_bounds(
        &mut self,
        shapes: std::ops::Range<usize>,
        range: std::ops::Range<usize>,
    ) -> usize {
        let out = &mut self.bounds[range.clone()];
        out.fill(f32::INFINITY);
        let (xs, ys, zs) = (
            &self.xs[range.clone()],
            &self.ys[range.clone()],
            &self.zs[range.clone()],
        );
        for placed in &self.shapes[shapes] {
            let bound = placed.bound;
            for (((out, &x), &y), &z) in out.iter_mut().zip(xs).zip(ys).zip(zs) {
                let d = bound.distance(x, y, z);
                *out = if d < *out { d } else { *out };
            }
        }
        let least = out
            .iter()
            .fold(f32::INFINITY, |m, &d| if d < m { d } else { m });
        range.start + out.iter().position(|&d| d == least).unwrap_or(0)
    }

    /// The exact distance of point `i` to each shape of a link, folded into `best`; returns
    /// the number of queries run.
    fn exact(
        &self,
        model: &RobotModel,
        shapes: std::ops::Range<usize>,
        points: &[[f32; 3]],
        i: usize,
        best: &mut Option<Best>,
    ) -> usize {
        let horizon = self.params.horizon as f32;
        let q = array_to_parry(points[i]);
        let mut queries = 0;
        for placed in &self.shapes[shapes] {
            let limit = best.map_or(horizon, |b| b.distance.min(horizon));
            // A second, per-shape cull (links of several shapes).
            if placed.bound.distance(q.x, q.y, q.z) - POINT_SLACK > limit {
                continue;
            }
            let source = &model.links()[placed.link].shapes[placed.shape];
            let (d, on_link) = if let Some(hull) = &source.hull {
                // Hulls: the grid's lower bound culls, then the exact triangle distance
                // (parry's GJK projection is inexact near a hull's surface).
                let local = placed.pose.inverse_transform_point(q);
                let local = [local.x, local.y, local.z];
                if hull.grid.lower_bound(local) - POINT_SLACK > limit {
                    continue;
                }
                queries += 1;
                let Some((c, d)) = hull.planes.closest_within(local, limit + POINT_SLACK) else {
                    continue;
                };
                (
                    d,
                    placed
                        .pose
                        .transform_point(parry3d::math::Vec3::new(c[0], c[1], c[2])),
                )
            } else {
                queries += 1;
                let projection = source.shape.project_point(&placed.pose, q, true);
                let d = if projection.is_inside {
                    0.0
                } else {
                    (projection.point - q).length()
                };
                (d, projection.point)
            };
            // Ties go to the smallest point index (and, within a point, the first shape).
            let better = match best {
                None => true,
                Some(b) => d < b.distance || (d == b.distance && i < b.point),
            };
            if d <= horizon && better {
                *best = Some(Best {
                    distance: d,
                    point: i,
                    on_link,
                });
            }
        }
        queries
    }

    /// Robot links against `points` (world frame). Writes into `out`.
    pub fn detect(&mut self, model: &RobotModel, points: &[[f32; 3]], out: &mut Detection) {
        out.per_link.clear();
        out.per_link.resize(self.link_count, f64::INFINITY);
        out.min_distance = f64::INFINITY;
        out.closest = None;
        out.verdict = Verdict::Clear;
        out.candidates = 0;
        self.xs.clear();
        self.ys.clear();
        self.zs.clear();
        for p in points {
            self.xs.push(p[0]);
            self.ys.push(p[1]);
            self.zs.push(p[2]);
        }
        self.bounds.clear();
        self.bounds.resize(points.len(), f32::INFINITY);
        // A bounding sphere per block of consecutive points (neighbouring pixels, so compact):
        // the bound is 1-Lipschitz, so `bound(centre) - radius` bounds the whole block.
        self.spheres.clear();
        for ((xs, ys), zs) in self
            .xs
            .chunks(BLOCK)
            .zip(self.ys.chunks(BLOCK))
            .zip(self.zs.chunks(BLOCK))
        {
            let span = |v: &[f32]| {
                v.iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &c| {
                        (if c < lo { c } else { lo }, if c > hi { c } else { hi })
                    })
            };
            let (x, y, z) = (span(xs), span(ys), span(zs));
            let half = [x.1 - x.0, y.1 - y.0, z.1 - z.0].map(|e| 0.5 * e);
            let radius = (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt();
            self.spheres.push([
                0.5 * (x.0 + x.1),
                0.5 * (y.0 + y.1),
                0.5 * (z.0 + z.1),
                // Past the rounding of the centre and the radius.
                radius * (1.0 + 1e-5) + 1e-6,
            ]);
        }
        let horizon = self.params.horizon as f32;
        let limit_of = |best: Option<Best>| best.map_or(horizon, |b| b.distance.min(horizon));
        let block_range = |b: usize| b * BLOCK..((b + 1) * BLOCK).min(points.len());
        let mut overall: Option<(usize, Best)> = None;
        for k in 0..self.links.len() {
            let LinkShapes { link, ref shapes } = self.links[k];
            let shapes = shapes.clone();
            self.block_bounds.clear();
            let (mut least, mut nearest) = (f32::INFINITY, 0);
            for (b, sphere) in self.spheres.iter().enumerate() {
                let d = self.shapes[shapes.clone()]
                    .iter()
                    .map(|placed| placed.bound.distance(sphere[0], sphere[1], sphere[2]))
                    .fold(f32::INFINITY, f32::min)
                    - sphere[3];
                self.block_bounds.push(d);
                if d < least {
                    (least, nearest) = (d, b);
                }
            }
            if self.spheres.is_empty() || least - POINT_SLACK > horizon {
                continue;
            }
            // The most promising point of the most promising block first: its exact
            // distance makes the cull tight from the start.
            let first = self.lower_bounds(shapes.clone(), block_range(nearest));
            let mut best = None;
            out.candidates += self.exact(model, shapes.clone(), points, first, &mut best);
            for b in 0..self.spheres.len() {
                if self.block_bounds[b] - POINT_SLACK > limit_of(best) {
                    continue;
                }
                let range = block_range(b);
                if b != nearest {
                    self.lower_bounds(shapes.clone(), range.clone());
                }
                // Bounds at or under the cut may reach or tie the best: exact queries.
                let mut cut = limit_of(best) + POINT_SLACK;
                for i in range {
                    if self.bounds[i] <= cut && i != first {
                        out.candidates += self.exact(model, shapes.clone(), points, i, &mut best);
                        cut = limit_of(best) + POINT_SLACK;
                    }
                }
            }
            if let Some(b) = best {
                out.per_link[link] = b.distance as f64;
                // Links in tree order; a tie keeps the earlier link.
                if overall.is_none_or(|(_, o)| b.distance < o.distance) {
                    overall = Some((link, b));
                }
            }
        }
        if let Some((link, b)) = overall {
            let p = points[b.point];
            out.min_distance = b.distance as f64;
            out.closest = Some(ClosestPair {
                link,
                on_link: from_parry_point(b.on_link),
                obstacle: Point3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                point_index: b.point,
            });
        }
        out.verdict = if out.min_distance <= 0.0 {
            Verdict::Collision
        } else if out.min_distance < self.params.clearance {
            Verdict::NearMiss
        } else {
            Verdict::Clear
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::reference;
    use crate::robot::LoadOptions;
    use proptest::prelude::*;

    fn arm() -> RobotModel {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/robots/reflex_arm6.urdf");
        RobotModel::from_urdf_file(&path, &LoadOptions::default()).unwrap()
    }

    fn poses(model: &RobotModel, q: &[f64]) -> Vec<Pose> {
        let mut p = model.pose_buffer();
        model.forward_kinematics(q, &mut p).unwrap();
        p
    }

    #[test]
    fn verdicts_follow_the_distance() {
        let model = arm();
        let poses = poses(&model, &[0.0; 6]);
        let mut detector = PointDetector::new(DetectionParams::default()).unwrap();
        detector.update(&model, &poses).unwrap();
        let mut out = Detection::default();

        // The wrist sphere (link_5, radius 0.05) is centred 0.02 m past the link_5 origin.
        let sphere_centre =
            poses[model.link_index("link_5").unwrap()] * Point3::new(0.02, 0.0, 0.0);
        let above = |h: f64| {
            let p = sphere_centre + nalgebra::Vector3::new(0.0, 0.0, h);
            [p.x as f32, p.y as f32, p.z as f32]
        };
        detector.detect(&model, &[above(0.5)], &mut out);
        assert_eq!(out.verdict, Verdict::Clear);
        detector.detect(&model, &[above(0.05 + 0.04)], &mut out);
        assert_eq!(out.verdict, Verdict::NearMiss);
        assert!(
            (out.min_distance - 0.04).abs() < 1e-5,
            "{}",
            out.min_distance
        );
        let closest = out.closest.unwrap();
        assert_eq!(model.links()[closest.link].name, "link_5");
        assert!(
            (closest.on_link - (sphere_centre + nalgebra::Vector3::new(0.0, 0.0, 0.05))).norm()
                < 1e-5
        );
        detector.detect(&model, &[above(0.01)], &mut out);
        assert_eq!(out.verdict, Verdict::Collision);
        assert_eq!(out.min_distance, 0.0);
        detector.detect(&model, &[], &mut out);
        assert_eq!(
            (out.verdict, out.min_distance, out.closest),
            (Verdict::Clear, f64::INFINITY, None)
        );
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(
            PointDetector::new(DetectionParams {
                clearance: -0.1,
                horizon: 1.0
            })
            .is_err()
        );
        assert!(
            PointDetector::new(DetectionParams {
                clearance: 0.2,
                horizon: 0.1
            })
            .is_err()
        );
        assert!(
            PointDetector::new(DetectionParams {
                clearance: f64::NAN,
                horizon: 1.0
            })
            .is_err()
        );
        let model = arm();
        let mut detector = PointDetector::new(DetectionParams::default()).unwrap();
        assert!(detector.update(&model, &[]).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn matches_the_brute_force_oracle(
            q in proptest::collection::vec(-1.5f64..1.5, 6),
            seed in any::<u64>(),
            count in 1usize..400,
        ) {
            let model = arm();
            let poses = poses(&model, &q);
            let params = DetectionParams { clearance: 0.1, horizon: 0.6 };
            let mut detector = PointDetector::new(params).unwrap();
            detector.update(&model, &poses).unwrap();
            // Points in a box around the arm's workspace.
            let mut state = seed | 1;
            let mut next = || {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 24) as f32
            };
            let points: Vec<[f32; 3]> = (0..count)
                .map(|_| [next() * 2.4 - 1.2, next() * 2.4 - 1.2, next() * 1.6])
                .collect();
            let mut out = Detection::default();
            detector.detect(&model, &points, &mut out);
            let oracle = reference::link_distances(&model, &poses, &points);
            for (link, (&got, &want)) in out.per_link.iter().zip(&oracle).enumerate() {
                if want <= params.horizon {
                    prop_assert!((got - want).abs() < 1e-5, "link {}: {} vs {}", link, got, want);
                } else {
                    prop_assert!(got == f64::INFINITY || (got - want).abs() < 1e-5, "link {}: {} vs {}", link, got, want);
                }
            }
            let best = oracle.iter().copied().fold(f64::INFINITY, f64::min);
            if best <= params.horizon {
                prop_assert!((out.min_distance - best).abs() < 1e-5);
                let c = out.closest.unwrap();
                // The obstacle point really is that far from the reported point on the link.
                prop_assert!(((c.obstacle - c.on_link).norm() - out.min_distance).abs() < 1e-4);
            }
            let expected = if best <= 0.0 { Verdict::Collision } else if best < 0.1 { Verdict::NearMiss } else { Verdict::Clear };
            prop_assert_eq!(out.verdict, expected);
        }
    }

    /// The definition, brute force: every point against every shape (hulls by their exact
    /// triangle distance, other shapes by parry), ties to the smallest point index, then the
    /// first shape, then the first link.
    fn exact_oracle(
        model: &RobotModel,
        poses: &[Pose],
        points: &[[f32; 3]],
        horizon: f64,
    ) -> (Vec<f64>, Option<ClosestPair>) {
        let mut per_link = vec![f64::INFINITY; model.links().len()];
        let mut closest: Option<(f32, ClosestPair)> = None;
        for (link, (l, pose)) in model.links().iter().zip(poses).enumerate() {
            let mut best: Option<(f32, ClosestPair)> = None;
            for (i, p) in points.iter().enumerate() {
                let q = array_to_parry(*p);
                for shape in &l.shapes {
                    let shape_pose = shape.parry_pose(pose);
                    // Hulls by their exact triangle distance (the detector's definition; the
                    // plain parry oracle below checks it within 1e-5), the rest by parry.
                    let (d, on_link) = match &shape.hull {
                        Some(hull) => {
                            let local = shape_pose.inverse_transform_point(q);
                            let (c, d) = hull.planes.closest([local.x, local.y, local.z]);
                            let c = parry3d::math::Vec3::new(c[0], c[1], c[2]);
                            (d, shape_pose.transform_point(c))
                        }
                        None => {
                            let projection = shape.shape.project_point(&shape_pose, q, true);
                            let d = if projection.is_inside {
                                0.0
                            } else {
                                (projection.point - q).length()
                            };
                            (d, projection.point)
                        }
                    };
                    if d <= horizon as f32 && best.is_none_or(|(b, _)| d < b) {
                        best = Some((
                            d,
                            ClosestPair {
                                link,
                                on_link: from_parry_point(on_link),
                                obstacle: Point3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                                point_index: i,
                            },
                        ));
                    }
                }
            }
            if let Some((d, pair)) = best {
                per_link[link] = d as f64;
                if closest.is_none_or(|(c, _)| d < c) {
                    closest = Some((d, pair));
                }
            }
        }
        (per_link, closest.map(|(_, c)| c))
    }

    /// The arm with a convex hull and a triangle mesh attached (the bounds' fallback kind).
    fn arm_with_meshes() -> RobotModel {
        use crate::robot::CollisionShape;
        let model = arm();
        let hull = CollisionShape::convex_hull(
            crate::math::pose_from_xyz_rpy([0.0, 0.05, 0.1], [0.3, 0.2, 0.1]),
            &[
                [0.0, 0.0, 0.0],
                [0.08, 0.0, 0.0],
                [0.0, 0.06, 0.0],
                [0.0, 0.0, 0.1],
                [0.07, 0.05, 0.09],
            ],
            "hull".into(),
        )
        .unwrap();
        let mesh = CollisionShape::trimesh(
            crate::math::pose_from_xyz_rpy([0.05, 0.0, 0.0], [0.0, 0.4, 0.0]),
            vec![
                [0.0, 0.0, 0.0],
                [0.1, 0.0, 0.0],
                [0.0, 0.1, 0.0],
                [0.0, 0.0, 0.1],
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
            "mesh".into(),
        )
        .unwrap();
        let tool = model.link_index("link_6").unwrap();
        let model = model.with_attached_shape(tool, hull).unwrap();
        let elbow = model.link_index("link_3").unwrap();
        model.with_attached_shape(elbow, mesh).unwrap()
    }

    /// The real meshes (UR5, Panda hulls): per link, the detector's minimum distance is the
    /// one an independent oracle finds (each hull as a parry triangle mesh, inside by f64
    /// facet planes), at random joint states against points that stress the cull.
    #[test]
    #[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
    fn real_meshes_give_the_oracle_distances() {
        use crate::planning::test_support::shared_model;
        for urdf in [
            "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            "example-robot-data/robots/panda_description/urdf/panda.urdf",
        ] {
            let model = shared_model(urdf);
            // Per link, per shape: the hull as a triangle mesh and its f64 facet planes.
            type Oracle = Option<(parry3d::shape::TriMesh, Vec<[f64; 4]>)>;
            let meshes: Vec<Vec<Oracle>> = model
                .links()
                .iter()
                .map(|l| {
                    l.shapes
                        .iter()
                        .map(|s| {
                            let hull = s.shape.as_convex_polyhedron()?;
                            let (v, i) = parry3d::transformation::convex_hull(hull.points());
                            let f: Vec<[f64; 3]> = v
                                .iter()
                                .map(|p| [p.x as f64, p.y as f64, p.z as f64])
                                .collect();
                            let centroid: [f64; 3] = std::array::from_fn(|k| {
                                f.iter().map(|p| p[k]).sum::<f64>() / f.len() as f64
                            });
                            let planes = i
                                .iter()
                                .map(|t| {
                                    let [a, b, c] =
                                        t.map(|k| nalgebra::Vector3::from(f[k as usize]));
                                    let mut n = (b - a).cross(&(c - a)).normalize();
                                    if n.dot(&(a - nalgebra::Vector3::from(centroid))) < 0.0 {
                                        n = -n;
                                    }
                                    [n.x, n.y, n.z, n.dot(&a)]
                                })
                                .collect();
                            Some((parry3d::shape::TriMesh::new(v, i).unwrap(), planes))
                        })
                        .collect()
                })
                .collect();
            for seed in 0..6u64 {
                let mut q = model.home_positions();
                for (k, (qk, j)) in q.iter_mut().zip(model.independent_joints()).enumerate() {
                    let t = ((seed * 7 + k as u64 * 13) % 17) as f64 / 16.0;
                    let (lo, hi) = (j.limits.lower.max(-3.0), j.limits.upper.min(3.0));
                    *qk = lo + t * (hi - lo);
                }
                let poses = poses(&model, &q);
                let points = stress_points(&model, &poses, seed, 600);
                let mut detector = PointDetector::new(DetectionParams::default()).unwrap();
                detector.update(&model, &poses).unwrap();
                let mut out = Detection::default();
                detector.detect(&model, &points, &mut out);
                for (l, (link, pose)) in model.links().iter().zip(&poses).enumerate() {
                    let mut want = f64::INFINITY;
                    for (shape, mesh) in link.shapes.iter().zip(&meshes[l]) {
                        let sp = shape.parry_pose(pose);
                        for p in &points {
                            let q = array_to_parry(*p);
                            let d = match mesh {
                                Some((mesh, planes)) => {
                                    let local = sp.inverse_transform_point(q);
                                    let x = [local.x as f64, local.y as f64, local.z as f64];
                                    let inside = planes
                                        .iter()
                                        .all(|n| n[0] * x[0] + n[1] * x[1] + n[2] * x[2] <= n[3]);
                                    if inside {
                                        0.0
                                    } else {
                                        parry3d::query::PointQuery::distance_to_local_point(
                                            mesh, local, false,
                                        ) as f64
                                    }
                                }
                                None => shape.shape.distance_to_point(&sp, q, true) as f64,
                            };
                            want = want.min(d);
                        }
                    }
                    if link.shapes.is_empty() || want > 1.0 {
                        continue;
                    }
                    let got = out.per_link[l];
                    assert!(
                        (got - want).abs() < 1e-5,
                        "{urdf} seed {seed} link {}: detector {got}, oracle {want}",
                        link.name
                    );
                }
            }
        }
    }

    /// Points that stress the cull: around every shape (inside, on and just off the
    /// surface), far ones, and exact duplicates (ties between point indices).
    fn stress_points(model: &RobotModel, poses: &[Pose], seed: u64, count: usize) -> Vec<[f32; 3]> {
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let centres: Vec<[f32; 3]> = model
            .links()
            .iter()
            .zip(poses)
            .flat_map(|(l, pose)| {
                l.shapes.iter().map(move |s| {
                    let t = s.parry_pose(pose).translation;
                    [t.x, t.y, t.z]
                })
            })
            .collect();
        let mut points: Vec<[f32; 3]> = Vec::with_capacity(count);
        while points.len() < count {
            let kind = next();
            let p = if kind < 0.5 && !centres.is_empty() {
                let c = centres[(next() * centres.len() as f32) as usize % centres.len()];
                let r = [0.02, 0.1, 0.3][(next() * 3.0) as usize % 3];
                [
                    c[0] + (next() * 2.0 - 1.0) * r,
                    c[1] + (next() * 2.0 - 1.0) * r,
                    c[2] + (next() * 2.0 - 1.0) * r,
                ]
            } else if kind < 0.6 && !points.is_empty() {
                points[(next() * points.len() as f32) as usize % points.len()]
            } else {
                [next() * 3.0 - 1.5, next() * 3.0 - 1.5, next() * 2.0 - 0.2]
            };
            points.push(p);
        }
        points
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn the_cull_changes_nothing_against_brute_force_parry(
            q in proptest::collection::vec(-2.0f64..2.0, 6),
            seed in any::<u64>(),
            count in 0usize..700,
            horizon in prop_oneof![Just(1.0f64), 0.1f64..0.8],
            meshes in any::<bool>(),
            coherent in any::<bool>(),
        ) {
            let model = if meshes { arm_with_meshes() } else { arm() };
            let poses = poses(&model, &q);
            let params = DetectionParams { clearance: 0.1, horizon };
            let mut detector = PointDetector::new(params).unwrap();
            detector.update(&model, &poses).unwrap();
            let mut points = stress_points(&model, &poses, seed, count);
            if coherent {
                // Compact blocks, as a camera's pixel order gives: the block cull then skips
                // whole blocks, which random order hardly allows.
                let cell = |p: &[f32; 3]| p.map(|c| (c / 0.03).floor() as i32);
                points.sort_by_key(cell);
            }
            let mut out = Detection::default();
            // Twice, a different cloud in between: reused buffers change nothing.
            detector.detect(&model, &points, &mut out);
            detector.detect(&model, &points[..count / 3], &mut out);
            detector.detect(&model, &points, &mut out);
            let (per_link, closest) = exact_oracle(&model, &poses, &points, horizon);
            prop_assert_eq!(&out.per_link, &per_link);
            prop_assert_eq!(out.closest, closest);
            let best = per_link.iter().copied().fold(f64::INFINITY, f64::min);
            prop_assert_eq!(out.min_distance, best);
            // And parry agrees with the plain distance oracle.
            let oracle = reference::link_distances(&model, &poses, &points);
            for (&got, &want) in out.per_link.iter().zip(&oracle) {
                if want <= horizon - 1e-4 {
                    prop_assert!((got - want).abs() < 1e-5, "{} vs {}", got, want);
                }
            }
        }

        #[test]
        fn fast_bounds_never_exceed_parry_and_are_exact_for_primitives(
            q in proptest::collection::vec(-2.0f64..2.0, 6),
            seed in any::<u64>(),
        ) {
            let model = arm_with_meshes();
            let poses = poses(&model, &q);
            let points = stress_points(&model, &poses, seed, 200);
            for (l, pose) in model.links().iter().zip(&poses) {
                for shape in &l.shapes {
                    let parry_pose = shape.parry_pose(pose);
                    let bound = PointBound::new(shape.shape.as_ref(), &parry_pose);
                    let exact_kind = shape.shape.as_cuboid().is_some()
                        || shape.shape.as_cylinder().is_some()
                        || shape.shape.as_ball().is_some()
                        || shape.shape.as_capsule().is_some();
                    for p in &points {
                        let d = shape.shape.distance_to_point(&parry_pose, array_to_parry(*p), true);
                        let fast = bound.distance(p[0], p[1], p[2]);
                        // Inside a capsule or ball the bound is negative, parry says 0.
                        prop_assert!(fast - POINT_SLACK / 10.0 <= d, "{} > {}", fast, d);
                        if exact_kind && d > 0.0 {
                            prop_assert!((fast - d).abs() <= POINT_SLACK / 10.0, "{} vs {}", fast, d);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn ties_go_to_the_first_point_and_an_empty_cloud_is_clear() {
        let model = arm();
        let poses = poses(&model, &[0.0; 6]);
        let mut detector = PointDetector::new(DetectionParams::default()).unwrap();
        detector.update(&model, &poses).unwrap();
        let sphere_centre =
            poses[model.link_index("link_5").unwrap()] * Point3::new(0.02, 0.0, 0.0);
        let p = [
            sphere_centre.x as f32,
            sphere_centre.y as f32,
            sphere_centre.z as f32 + 0.2,
        ];
        let far = [5.0f32, 5.0, 5.0];
        let mut out = Detection::default();
        detector.detect(&model, &[far, far, p, far, p, p], &mut out);
        assert_eq!(out.closest.unwrap().point_index, 2);
        let (per_link, closest) = exact_oracle(&model, &poses, &[far, far, p, far, p, p], 1.0);
        assert_eq!((out.per_link.clone(), out.closest), (per_link, closest));
        // Beyond the horizon of every link.
        detector.detect(&model, &[far; 40], &mut out);
        assert!(out.per_link.iter().all(|d| d.is_infinite()));
        assert_eq!((out.verdict, out.closest), (Verdict::Clear, None));
        detector.detect(&model, &[], &mut out);
        assert_eq!(out.candidates, 0);
        assert_eq!(out.per_link.len(), model.links().len());
    }
}
