//! Robot links against a point cloud: the detection step of the pipeline.

use nalgebra::Point3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::query::PointQuery;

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
    /// Points that passed the broad phase of at least one link (for profiling).
    pub candidates: usize,
}

/// World-frame bounds of one link's shapes at the current joint state.
#[derive(Debug, Clone)]
struct LinkBounds {
    link: usize,
    /// AABB of the link's shapes.
    aabb: Aabb,
    /// AABB of the link's shapes, grown by the horizon.
    reach: Aabb,
    /// The link's run in `PointDetector::shapes`.
    shapes: std::ops::Range<usize>,
}

/// One shape at the current joint state.
#[derive(Debug, Clone, Copy)]
struct PlacedShape {
    link: usize,
    shape: usize,
    pose: parry3d::math::Pose,
    aabb: Aabb,
}

/// Detects points near the robot. Call [`PointDetector::update`] with the link poses whenever
/// the robot moves, then [`PointDetector::detect`] per frame. Nothing is allocated per call
/// after the first.
#[derive(Debug, Clone)]
pub struct PointDetector {
    params: DetectionParams,
    bounds: Vec<LinkBounds>,
    /// Every shape at the current state, link by link.
    shapes: Vec<PlacedShape>,
    robot_reach: Aabb,
    link_count: usize,
}

impl PointDetector {
    /// A detector with checked parameters.
    pub fn new(params: DetectionParams) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            params,
            bounds: Vec::new(),
            shapes: Vec::new(),
            robot_reach: Aabb::new_invalid(),
            link_count: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &DetectionParams {
        &self.params
    }

    /// Takes the robot's link poses (world frame, from forward kinematics).
    pub fn update(&mut self, model: &RobotModel, poses: &[Pose]) -> Result<()> {
        model.check_link_poses(poses)?;
        self.bounds.clear();
        self.shapes.clear();
        self.link_count = model.links().len();
        let mut robot = Aabb::new_invalid();
        let horizon = self.params.horizon as f32;
        for (link_index, (link, pose)) in model.links().iter().zip(poses).enumerate() {
            if link.shapes.is_empty() {
                continue;
            }
            let start = self.shapes.len();
            let mut aabb = Aabb::new_invalid();
            for (shape_index, shape) in link.shapes.iter().enumerate() {
                let parry_pose = shape.parry_pose(pose);
                let shape_aabb = shape.shape.compute_aabb(&parry_pose);
                aabb.merge(&shape_aabb);
                self.shapes.push(PlacedShape {
                    link: link_index,
                    shape: shape_index,
                    pose: parry_pose,
                    aabb: shape_aabb,
                });
            }
            let reach = aabb.loosened(horizon);
            robot.merge(&reach);
            self.bounds.push(LinkBounds {
                link: link_index,
                aabb,
                reach,
                shapes: start..self.shapes.len(),
            });
        }
        self.robot_reach = robot;
        Ok(())
    }

    /// One point against every link it may be near; returns whether it passed a broad phase.
    #[inline]
    fn visit(
        &self,
        model: &RobotModel,
        points: &[[f32; 3]],
        point_index: usize,
        out: &mut Detection,
    ) -> bool {
        let horizon = self.params.horizon as f32;
        let p = &points[point_index];
        let q = array_to_parry(*p);
        // Cheap reject: the whole robot's reach.
        if !self.robot_reach.contains_local_point(q) {
            return false;
        }
        let mut candidate = false;
        for bounds in &self.bounds {
            if !bounds.reach.contains_local_point(q) {
                continue;
            }
            candidate = true;
            // The link's own bounds are a lower bound for all of its shapes.
            let link_best = (out.per_link[bounds.link].min(horizon as f64)) as f32;
            if bounds.aabb.distance_to_local_point(q, true) > link_best {
                continue;
            }
            for placed in &self.shapes[bounds.shapes.clone()] {
                let link = placed.link;
                // A lower bound first: the distance to the shape's AABB.
                let best = out.per_link[link].min(horizon as f64) as f32;
                if placed.aabb.distance_to_local_point(q, true) > best {
                    continue;
                }
                let shape = &model.links()[link].shapes[placed.shape].shape;
                let projection = shape.project_point(&placed.pose, q, true);
                let d = if projection.is_inside {
                    0.0
                } else {
                    (projection.point - q).length()
                };
                if d <= horizon && (d as f64) < out.per_link[link] {
                    out.per_link[link] = d as f64;
                    if (d as f64) < out.min_distance {
                        out.min_distance = d as f64;
                        out.closest = Some(ClosestPair {
                            link,
                            on_link: from_parry_point(projection.point),
                            obstacle: Point3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                            point_index,
                        });
                    }
                }
            }
        }
        candidate
    }

    /// Robot links against `points` (world frame). Writes into `out`.
    pub fn detect(&self, model: &RobotModel, points: &[[f32; 3]], out: &mut Detection) {
        out.per_link.clear();
        out.per_link.resize(self.link_count, f64::INFINITY);
        out.min_distance = f64::INFINITY;
        out.closest = None;
        out.verdict = Verdict::Clear;
        out.candidates = 0;
        // A sparse first pass finds near points early, so that the full pass can skip most
        // links and shapes by their bounds alone. The answer is the same exact minimum.
        const STRIDE: usize = 16;
        if points.len() > 4 * STRIDE {
            for point_index in (0..points.len()).step_by(STRIDE) {
                self.visit(model, points, point_index, out);
            }
        }
        for point_index in 0..points.len() {
            out.candidates += self.visit(model, points, point_index, out) as usize;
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
}
