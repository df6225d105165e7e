//! The robot's geometry for the controller (links and tool), its measured separation from the
//! obstacle points, and the look-ahead: the robot's remaining motion over a horizon against
//! the obstacles inflated by their speed times the time ahead.
//!
//! The look-ahead tests each preview configuration at time `dt` ahead against each fused
//! obstacle's box grown by `v_h dt + clearance` (`v_h` as in speed and separation
//! monitoring: tracked speed plus margin, or the unknown-speed default). Boxes contain every
//! point of their clusters, so this is conservative with respect to the points.

use nalgebra::{Point3, Vector3};
use parry3d::shape::{Cuboid, SharedShape};
use reflex_core::Pose;
use reflex_core::math::parry_seam::{
    array_to_parry, from_parry_point, to_parry_pose, to_parry_vec,
};
use reflex_core::robot::{CollisionShape, JointKind, RobotModel};

use crate::error::{AppError, Result};

/// Parameters of the look-ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LookaheadParams {
    /// How far ahead the motion is checked, seconds (default 0.5).
    pub horizon: f64,
    /// Spacing of the checked configurations, seconds (default 0.05).
    pub step: f64,
}

impl Default for LookaheadParams {
    fn default() -> Self {
        Self {
            horizon: 0.5,
            step: 0.05,
        }
    }
}

#[derive(Clone)]
struct Body {
    link: usize,
    /// Whether some movable joint lies between the body and the root.
    moves: bool,
    local: Pose,
    shape: SharedShape,
    name: String,
    /// Corners of the shape's local bounding box (for point speeds).
    corners: Vec<Point3<f64>>,
}

/// The closest approach between the robot and a set of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Distance, metres (0 inside).
    pub distance: f64,
    /// Index of the robot body (see [`RobotShapes::body_name`]).
    pub body: usize,
    /// The obstacle point.
    pub point: Point3<f64>,
}

/// A predicted collision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Time ahead, seconds.
    pub time_ahead: f64,
    /// Body of the robot.
    pub body: usize,
    /// Index of the obstacle in the list checked.
    pub obstacle: usize,
    /// Centre of the obstacle's box.
    pub point: Point3<f64>,
    /// Distance from the body to the (uninflated) box, metres.
    pub distance: f64,
}

/// The robot's shapes placed at joint states.
#[derive(Clone)]
pub struct RobotShapes {
    model: RobotModel,
    base: Pose,
    bodies: Vec<Body>,
    link_poses: Vec<Pose>,
    placed: Vec<parry3d::math::Pose>,
}

impl std::fmt::Debug for RobotShapes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotShapes")
            .field("bodies", &self.bodies.len())
            .finish_non_exhaustive()
    }
}

impl RobotShapes {
    /// Every collision shape of the model's links, and a tool `(link, shape, name)` if given.
    pub fn new(
        model: RobotModel,
        base: Pose,
        tool: Option<(usize, CollisionShape, String)>,
    ) -> Result<Self> {
        let mut bodies = Vec::new();
        for (li, link) in model.links().iter().enumerate() {
            for s in &link.shapes {
                bodies.push(body(li, s, format!("robot/{}", link.name)));
            }
        }
        for b in &mut bodies {
            b.moves = link_moves(&model, b.link);
        }
        if let Some((link, shape, name)) = tool {
            if link >= model.links().len() {
                return Err(AppError::Request(format!(
                    "tool link index {link}: the robot has {} links",
                    model.links().len()
                )));
            }
            let mut b = body(link, &shape, name);
            b.moves = link_moves(&model, link);
            bodies.push(b);
        }
        Ok(Self {
            link_poses: model.pose_buffer(),
            placed: Vec::with_capacity(bodies.len()),
            model,
            base,
            bodies,
        })
    }

    /// Number of bodies.
    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    /// Whether the robot has no shapes.
    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    /// `robot/LINK` or the tool's name.
    pub fn body_name(&self, body: usize) -> &str {
        self.bodies.get(body).map_or("?", |b| b.name.as_str())
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Places every body at joint state `q`.
    pub fn place(&mut self, q: &[f64]) -> Result<()> {
        self.model
            .forward_kinematics_from(&self.base, q, &mut self.link_poses)?;
        self.placed.clear();
        for b in &self.bodies {
            self.placed
                .push(to_parry_pose(&(self.link_poses[b.link] * b.local)));
        }
        Ok(())
    }

    /// World positions of the bodies' box corners at the last placement, into `out`.
    pub fn corner_points(&self, out: &mut Vec<Point3<f64>>) {
        out.clear();
        for b in &self.bodies {
            let pose = self.link_poses[b.link] * b.local;
            out.extend(b.corners.iter().map(|c| pose * c));
        }
    }

    /// Distance of one point to the placed robot (closest body), capped at `cap`.
    pub fn point_distance(&self, p: [f32; 3], cap: f64) -> (f64, usize) {
        let q = array_to_parry(p);
        let mut best = (cap, usize::MAX);
        for (k, (b, pose)) in self.bodies.iter().zip(&self.placed).enumerate() {
            let proj = b.shape.project_point(pose, q, true);
            let d = if proj.is_inside {
                0.0
            } else {
                (proj.point - q).length() as f64
            };
            if d < best.0 {
                best = (d, k);
            }
        }
        best
    }

    /// Distance from the placed robot to an axis-aligned box (closest body).
    pub fn box_distance(&self, min: &[f64; 3], max: &[f64; 3]) -> (f64, usize) {
        self.box_distance_over(min, max, false)
    }

    /// As [`RobotShapes::box_distance`], over the bodies that can move only (a base fixed to
    /// its table cannot get out of the way).
    pub fn box_distance_moving(&self, min: &[f64; 3], max: &[f64; 3]) -> (f64, usize) {
        self.box_distance_over(min, max, true)
    }

    fn box_distance_over(&self, min: &[f64; 3], max: &[f64; 3], moving_only: bool) -> (f64, usize) {
        let half = Vector3::new(
            (max[0] - min[0]) * 0.5,
            (max[1] - min[1]) * 0.5,
            (max[2] - min[2]) * 0.5,
        )
        .map(|h| h.max(1e-4));
        let centre = Vector3::new(
            (max[0] + min[0]) * 0.5,
            (max[1] + min[1]) * 0.5,
            (max[2] + min[2]) * 0.5,
        );
        let cuboid = Cuboid::new(to_parry_vec(&half));
        let pose = parry3d::math::Pose::from_translation(to_parry_vec(&centre));
        let mut best = (f64::INFINITY, usize::MAX);
        for (k, (b, bp)) in self.bodies.iter().zip(&self.placed).enumerate() {
            if moving_only && !b.moves {
                continue;
            }
            if let Ok(d) = parry3d::query::distance(bp, &*b.shape, &pose, &cuboid) {
                let d = d.distance as f64;
                if d < best.0 {
                    best = (d, k);
                }
            }
        }
        best
    }

    /// The closest of `points` to the placed robot (capped at `cap`), and for each point its
    /// distance into `distances` (same order).
    pub fn closest(
        &self,
        points: &[[f32; 3]],
        cap: f64,
        distances: &mut Vec<f64>,
    ) -> Option<Closest> {
        distances.clear();
        let mut best: Option<Closest> = None;
        for p in points {
            let (d, body) = self.point_distance(*p, cap);
            distances.push(d);
            if body != usize::MAX && best.is_none_or(|b| d < b.distance) {
                best = Some(Closest {
                    distance: d,
                    body,
                    point: Point3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                });
            }
        }
        best
    }
}

fn link_moves(model: &RobotModel, link: usize) -> bool {
    let mut l = link;
    while let Some(j) = model.links().get(l).and_then(|x| x.parent_joint) {
        let joint = &model.joints()[j];
        if joint.kind != JointKind::Fixed {
            return true;
        }
        l = joint.parent;
    }
    false
}

fn body(link: usize, s: &CollisionShape, name: String) -> Body {
    let aabb = s.shape.compute_local_aabb();
    let (lo, hi) = (from_parry_point(aabb.mins), from_parry_point(aabb.maxs));
    let mut corners = Vec::with_capacity(8);
    for k in 0..8 {
        corners.push(Point3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        ));
    }
    Body {
        link,
        moves: true,
        local: s.pose,
        shape: s.shape.clone(),
        name,
        corners,
    }
}

/// An obstacle as the look-ahead sees it: a box and a speed to inflate it with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InflatedBox {
    /// Box corner.
    pub min: [f64; 3],
    /// Box corner.
    pub max: [f64; 3],
    /// Speed used to grow it, m/s.
    pub speed: f64,
}

/// Checks preview configurations `(time ahead, q)` (time ahead > 0) against the boxes grown
/// by `speed * time_ahead + clearance`. Returns the earliest prediction.
pub fn check(
    robot: &mut RobotShapes,
    preview: &[(f64, Vec<f64>)],
    boxes: &[InflatedBox],
    clearance: f64,
) -> Result<Option<Prediction>> {
    if boxes.is_empty() {
        return Ok(None);
    }
    for (ahead, q) in preview {
        if *ahead <= 0.0 {
            continue;
        }
        robot.place(q)?;
        for (oi, b) in boxes.iter().enumerate() {
            let (d, body) = robot.box_distance(&b.min, &b.max);
            if body != usize::MAX && d < b.speed * ahead + clearance {
                return Ok(Some(Prediction {
                    time_ahead: *ahead,
                    body,
                    obstacle: oi,
                    point: Point3::new(
                        (b.min[0] + b.max[0]) * 0.5,
                        (b.min[1] + b.max[1]) * 0.5,
                        (b.min[2] + b.max[2]) * 0.5,
                    ),
                    distance: d,
                }));
            }
        }
    }
    Ok(None)
}
