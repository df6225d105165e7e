//! The robot's geometry for the controller (links and tool), its measured separation from the
//! obstacle points, and the look-ahead: the robot's remaining motion over a horizon against
//! the obstacles inflated by their speed times the time ahead.
//!
//! The look-ahead tests each preview configuration at time `dt` ahead against each fused
//! obstacle's box, where the obstacle may be by then:
//! - of unknown speed, anywhere within `v dt + clearance` of its box (`v` the unknown-speed
//!   default of speed and separation monitoring);
//! - tracked, on its course: its box swept along its velocity from now to `dt` (it may slow
//!   down or stop), grown by `(margin + HEADING_SPREAD |v|) dt + clearance` (it may go
//!   faster by the SSM speed margin, or turn off its course by up to 30 degrees).
//!
//! The controller takes the second reading only for a robot under way (executing or
//! slowed): one at rest, braking or ramping up from rest takes every obstacle as able to go
//! in any direction at its speed plus the margin, so the robot does not leave rest into the
//! reach of an obstacle that turns back; a detour is checked the same way before it is taken.
//! An obstacle that turns harder than that while the robot moves is not the look-ahead's to
//! catch: the protective separation distance `S_p` assumes any direction at every step.
//! Boxes contain every point of their clusters, so this is conservative with respect to the
//! points.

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

/// An obstacle as the look-ahead sees it: its box, where it is heading, and how fast the
/// region it may reach grows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InflatedBox {
    /// Box corner.
    pub min: [f64; 3],
    /// Box corner.
    pub max: [f64; 3],
    /// Tracked velocity, m/s (zero for an obstacle of unknown speed).
    pub velocity: [f64; 3],
    /// Speed at which the box grows in every direction, m/s.
    pub speed: f64,
}

/// The sine of the heading error a tracked obstacle is allowed: it may turn by up to 30
/// degrees off its tracked course within the horizon.
pub const HEADING_SPREAD: f64 = 0.5;

impl InflatedBox {
    /// An obstacle of unknown speed: it may go anywhere at `speed`.
    pub fn unknown(min: [f64; 3], max: [f64; 3], speed: f64) -> Self {
        Self {
            min,
            max,
            velocity: [0.0; 3],
            speed,
        }
    }

    /// A tracked obstacle moving at `velocity`: it may slow down or stop on its course, turn
    /// off it by [`HEADING_SPREAD`] of its speed, or go faster by `margin`.
    pub fn tracked(min: [f64; 3], max: [f64; 3], velocity: [f64; 3], margin: f64) -> Self {
        let speed = velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        Self {
            min,
            max,
            velocity,
            speed: margin + HEADING_SPREAD * speed,
        }
    }

    /// The box that holds the obstacle at every moment up to `ahead` seconds: its box swept
    /// along its velocity (from now to then), not yet grown.
    pub fn swept(&self, ahead: f64) -> ([f64; 3], [f64; 3]) {
        let mut min = self.min;
        let mut max = self.max;
        for a in 0..3 {
            let shift = self.velocity[a] * ahead;
            if shift < 0.0 {
                min[a] += shift;
            } else {
                max[a] += shift;
            }
        }
        (min, max)
    }
}

/// Checks preview configurations `(time ahead, q)` (time ahead > 0) against each box swept
/// along its velocity up to that time and grown by `speed * time_ahead + clearance`.
/// Returns the earliest prediction.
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
            let (min, max) = b.swept(*ahead);
            let (d, body) = robot.box_distance(&min, &max);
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

#[cfg(test)]
mod tests {
    use super::*;
    use reflex_core::pipeline::bench_scene::BinPickingScene;

    const CLEARANCE: f64 = 0.1;
    const MARGIN: f64 = 0.1;

    /// The arm, its preview, the box's corners and its distance.
    type Fixture = (RobotShapes, Vec<(f64, Vec<f64>)>, [f64; 3], [f64; 3], f64);

    /// The project's arm standing at zero joints for half a second, and a 0.2 m box on the
    /// +x side of it at a distance `d0` between 0.55 and 0.8 m.
    fn standing_arm_and_box() -> Fixture {
        let model = BinPickingScene::arm().unwrap();
        let dof = model.dof();
        let mut robot = RobotShapes::new(model, Pose::identity(), None).unwrap();
        let q = vec![0.0; dof];
        robot.place(&q).unwrap();
        let preview: Vec<(f64, Vec<f64>)> =
            (1..=10).map(|k| (0.05 * k as f64, q.clone())).collect();
        for k in 0..200 {
            let x = 0.2 + 0.01 * k as f64;
            let (min, max) = ([x - 0.1, -0.1, 0.4], [x + 0.1, 0.1, 0.6]);
            let d0 = robot.box_distance(&min, &max).0;
            if (0.55..0.8).contains(&d0) {
                return (robot, preview, min, max, d0);
            }
        }
        panic!("no box position 0.55 to 0.8 m from the arm");
    }

    #[test]
    fn a_tracked_obstacle_is_taken_on_its_course_and_an_unknown_one_anywhere() {
        let (mut robot, preview, min, max, d0) = standing_arm_and_box();
        // A speed the worst case reaches the arm with within the horizon and the course
        // reading, moving away, does not (see the growth rates in the module docs).
        let v = 3.0 * d0 - 0.45;
        let away = InflatedBox::tracked(min, max, [v, 0.0, 0.0], MARGIN);
        let towards = InflatedBox::tracked(min, max, [-v, 0.0, 0.0], MARGIN);
        let anywhere = InflatedBox::unknown(min, max, v + MARGIN);
        assert_eq!(
            check(&mut robot, &preview, &[away], CLEARANCE).unwrap(),
            None,
            "moving away at {v:.2} m/s from {d0:.3} m"
        );
        let worst = check(&mut robot, &preview, &[anywhere], CLEARANCE)
            .unwrap()
            .expect("the worst case reaches the arm");
        let coming = check(&mut robot, &preview, &[towards], CLEARANCE)
            .unwrap()
            .expect("coming at the arm reaches it");
        // Each answer is the first step whose grown box reaches the arm. The worst case
        // grows at v + margin in every direction: d0 = (v + margin) t + clearance, to a step.
        // The box coming at the arm closes by at most v (its sweep) plus its growth.
        let t_worst = (d0 - CLEARANCE) / (v + MARGIN);
        let t_coming = (d0 - CLEARANCE) / (v + MARGIN + HEADING_SPREAD * v);
        assert!(
            worst.time_ahead >= t_worst - 1e-9 && worst.time_ahead <= t_worst + 0.05 + 1e-9,
            "{worst:?} {t_worst}"
        );
        assert!(
            coming.time_ahead >= t_coming - 1e-9,
            "{coming:?} {t_coming}"
        );
    }

    #[test]
    fn the_swept_box_holds_the_box_now_and_then() {
        let b = InflatedBox::tracked([0.0; 3], [1.0; 3], [0.5, -2.0, 0.0], MARGIN);
        let (min, max) = b.swept(0.5);
        assert_eq!(min, [0.0, -1.0, 0.0]);
        assert_eq!(max, [1.25, 1.0, 1.0]);
        assert!((b.speed - (MARGIN + HEADING_SPREAD * 4.25f64.sqrt())).abs() < 1e-12);
        let u = InflatedBox::unknown([0.0; 3], [1.0; 3], 1.6);
        assert_eq!(u.swept(0.5), ([0.0; 3], [1.0; 3]));
        assert_eq!(u.speed, 1.6);
    }
}
