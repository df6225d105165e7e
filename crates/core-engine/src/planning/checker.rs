//! Configuration and edge validity: the robot (as spheres, then exact shapes where spheres
//! say "maybe") against static scene shapes, against itself (SRDF pairs), and against the
//! obstacle points inflated by their clearance and predicted motion.
//!
//! Two levels:
//! - [`Checker::valid`], the planning check: spheres grown by half the edge resolution
//!   against the points grid, exact parry tests for the scene and self-collision pairs whose
//!   spheres come close (with the same padding). Conservative: it may refuse a configuration
//!   that is free by less than the padding, never the other way round.
//! - [`Checker::valid_exact`], the validation check: the exact parry shapes (robot vs.
//!   points by parry point distance, [`RobotCollider`] for self-collision and the scene), no
//!   padding.
//!
//! Edge resolution: by [`SphereModel::motion_radii`], moving from `a` to `b` moves no point of
//! the robot farther than `L = sum_j |b_j - a_j| r_j`. An edge is checked at
//! `n = ceil(L / delta)` equal steps, so between two checked configurations no point moves
//! more than `delta` (the edge resolution, 1 cm by default) and every swept position lies
//! within `delta / 2` of a checked one. The planning check pads every sphere and every exact
//! test by `delta / 2`, so a checked edge is collision-free along its whole length, not only at
//! its samples. Steps are visited in bisection order (middle first), which finds collisions
//! in a few checks.

use std::sync::Arc;

use parry3d::query;

use crate::collision::{DisabledPairs, RobotCollider, SceneShape};
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::math::parry_seam::{array_to_parry, from_parry_vec, to_parry_pose};
use crate::robot::RobotModel;

use super::obstacles::{ObstacleGrid, ObstacleGroup};
use super::spheres::SphereModel;

/// Parameters of collision checking.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckerConfig {
    /// Largest motion of any point of the robot between two checks of an edge, metres
    /// (default 0.01).
    pub edge_resolution: f64,
    /// The same for the final exact validation, metres (default 0.005).
    pub validation_resolution: f64,
    /// Distance kept from static scene shapes, metres (default 0).
    pub scene_margin: f64,
    /// Cell size of the obstacle points grid, metres (default 0.03).
    pub grid_cell: f64,
    /// Pose of the robot's root link in the world (default identity).
    pub base: Pose,
}

impl Default for CheckerConfig {
    fn default() -> Self {
        Self {
            edge_resolution: 0.01,
            validation_resolution: 0.005,
            scene_margin: 0.0,
            grid_cell: 0.03,
            base: Pose::identity(),
        }
    }
}

impl CheckerConfig {
    /// Checks that every value is usable.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(CoreError::Parameter {
                    name,
                    value,
                    message: "must be a finite length > 0 in metres".into(),
                })
            }
        };
        positive("edge_resolution", self.edge_resolution)?;
        positive("validation_resolution", self.validation_resolution)?;
        positive("grid_cell", self.grid_cell)?;
        if !(self.scene_margin.is_finite() && self.scene_margin >= 0.0) {
            return Err(CoreError::Parameter {
                name: "scene_margin",
                value: self.scene_margin,
                message: "must be a finite distance >= 0 in metres".into(),
            });
        }
        Ok(())
    }
}

/// A scene shape with its parry pose and world AABB (grown by margin and padding).
#[derive(Clone)]
struct PlacedScene {
    shape: SceneShape,
    pose: parry3d::math::Pose,
    lo: [f32; 3],
    hi: [f32; 3],
    /// For boxes: the world-to-box transform and half extents, for an exact sphere-box
    /// distance (boxes are most of a cell: floors, tables, fences).
    cuboid: Option<(Pose, nalgebra::Vector3<f64>)>,
}

/// Collision checking for one robot: configurations, edges, paths.
#[derive(Clone)]
pub struct Checker {
    model: Arc<RobotModel>,
    config: CheckerConfig,
    spheres: SphereModel,
    collider: RobotCollider,
    /// Flat fine spheres: link, centre (link frame), radius + padding.
    sphere_link: Vec<usize>,
    sphere_local: Vec<nalgebra::Point3<f64>>,
    sphere_radius: Vec<f32>,
    /// Per link: its run in the flat arrays, and bounding sphere (centre, radius + padding).
    link_range: Vec<std::ops::Range<usize>>,
    link_bounding: Vec<Option<(nalgebra::Point3<f64>, f32)>>,
    motion_radii: Vec<f64>,
    scene: Vec<PlacedScene>,
    /// Per link: whether a movable joint lies between it and the root.
    moves: Vec<bool>,
    /// A contact of a link that never moves with the scene (then every configuration fails).
    static_contact: Option<(usize, usize)>,
    grid: ObstacleGrid,
    pad: f32,
    // Scratch (no allocation per check).
    poses: Vec<Pose>,
    world: Vec<[f32; 3]>,
    q_tmp: Vec<f64>,
    /// Configurations checked since the last reset (planning and exact).
    pub checks: u64,
}

impl std::fmt::Debug for Checker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checker")
            .field("robot", &self.model.name())
            .field("spheres", &self.sphere_radius.len())
            .field("scene", &self.scene.len())
            .field("points", &self.grid.len())
            .finish_non_exhaustive()
    }
}

impl Checker {
    /// A checker for `model` with the SRDF's `disabled` pairs; no scene, no points.
    pub fn new(
        model: Arc<RobotModel>,
        disabled: &DisabledPairs,
        config: CheckerConfig,
    ) -> Result<Self> {
        config.validate()?;
        let spheres = SphereModel::new(&model);
        let motion_radii = spheres.motion_radii(&model);
        let collider = RobotCollider::new(&model, disabled);
        let pad = (config.edge_resolution * 0.5) as f32;
        let mut sphere_link = Vec::new();
        let mut sphere_local = Vec::new();
        let mut sphere_radius = Vec::new();
        let mut link_range = Vec::new();
        let mut link_bounding = Vec::new();
        for (l, ls) in spheres.links().iter().enumerate() {
            let start = sphere_link.len();
            for s in &ls.spheres {
                sphere_link.push(l);
                sphere_local.push(nalgebra::Point3::from(s.center));
                sphere_radius.push(s.radius as f32 + pad);
            }
            link_range.push(start..sphere_link.len());
            link_bounding.push(
                ls.bounding
                    .map(|b| (nalgebra::Point3::from(b.center), b.radius as f32 + pad)),
            );
        }
        let mut moves = vec![false; model.links().len()];
        for (l, link) in model.links().iter().enumerate() {
            if let Some(j) = link.parent_joint {
                let joint = &model.joints()[j];
                moves[l] = joint.kind.is_movable() || moves[joint.parent];
            }
        }
        let poses = model.pose_buffer();
        let world = vec![[0.0; 3]; sphere_link.len()];
        let dof = model.dof();
        Ok(Self {
            model,
            config,
            spheres,
            collider,
            sphere_link,
            sphere_local,
            sphere_radius,
            link_range,
            link_bounding,
            motion_radii,
            scene: Vec::new(),
            moves,
            static_contact: None,
            grid: ObstacleGrid::empty(),
            pad,
            poses,
            world,
            q_tmp: vec![0.0; dof],
            checks: 0,
        })
    }

    /// The robot.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// The parameters.
    pub fn config(&self) -> &CheckerConfig {
        &self.config
    }

    /// The sphere approximation in use.
    pub fn spheres(&self) -> &SphereModel {
        &self.spheres
    }

    /// Per joint-vector entry, the Lipschitz radius of the edge resolution bound.
    pub fn motion_radii(&self) -> &[f64] {
        &self.motion_radii
    }

    /// The obstacle points grid.
    pub fn grid(&self) -> &ObstacleGrid {
        &self.grid
    }

    /// The largest motion of any robot point from `a` to `b` (the Lipschitz bound).
    pub fn travel(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .zip(&self.motion_radii)
            .map(|((x, y), r)| (x - y).abs() * r)
            .sum()
    }

    /// Replaces the static scene shapes.
    pub fn set_scene(&mut self, scene: &[SceneShape]) {
        let grow = (self.config.scene_margin as f32) + self.pad;
        self.scene = scene
            .iter()
            .map(|s| {
                let pose = to_parry_pose(&s.pose);
                let aabb = s.shape.compute_aabb(&pose);
                let cuboid = s
                    .shape
                    .as_cuboid()
                    .map(|c| (s.pose.inverse(), from_parry_vec(c.half_extents)));
                PlacedScene {
                    shape: s.clone(),
                    pose,
                    lo: [aabb.mins.x - grow, aabb.mins.y - grow, aabb.mins.z - grow],
                    hi: [aabb.maxs.x + grow, aabb.maxs.y + grow, aabb.maxs.z + grow],
                    cuboid,
                }
            })
            .collect();
        // Links that never move meet the scene the same way in every configuration: test
        // them once here (at the base pose; any joint vector gives the same poses for them).
        self.static_contact = None;
        let zero = vec![0.0; self.model.dof()];
        if self.update(&zero) {
            self.static_contact = self.scene_contact(true, true);
        }
    }

    /// Replaces the obstacle points (building the grid).
    pub fn set_obstacles(&mut self, groups: &[ObstacleGroup<'_>]) -> Result<()> {
        let reach = self.spheres.max_radius() + self.pad as f64;
        self.grid = ObstacleGrid::build(groups, self.config.grid_cell, reach)?;
        Ok(())
    }

    fn update(&mut self, q: &[f64]) -> bool {
        if self
            .model
            .forward_kinematics_from(&self.config.base, q, &mut self.poses)
            .is_err()
        {
            return false;
        }
        for i in 0..self.sphere_link.len() {
            let p = self.poses[self.sphere_link[i]] * self.sphere_local[i];
            self.world[i] = [p.x as f32, p.y as f32, p.z as f32];
        }
        true
    }

    /// The planning check (spheres, padded; see the module docs). `q` must have the model's
    /// length (checked by the planner); a wrong length is reported as invalid.
    pub fn valid(&mut self, q: &[f64]) -> bool {
        self.checks += 1;
        if !self.update(q) {
            return false;
        }
        self.points_clear() && self.scene_clear(true).is_none() && self.self_clear(true).is_none()
    }

    fn points_clear(&self) -> bool {
        if self.grid.is_empty() {
            return true;
        }
        for (l, bounding) in self.link_bounding.iter().enumerate() {
            let Some((c, r)) = bounding else { continue };
            let c = self.poses[l] * c;
            if !self.grid.may_hit(&[c.x as f32, c.y as f32, c.z as f32], *r) {
                continue;
            }
            for i in self.link_range[l].clone() {
                if self.grid.hits(&self.world[i], self.sphere_radius[i]) {
                    return false;
                }
            }
        }
        true
    }

    /// The first (link, scene index) in contact; `padded` grows the margin by the padding.
    fn scene_clear(&self, padded: bool) -> Option<(usize, usize)> {
        if self.static_contact.is_some() {
            return self.static_contact;
        }
        self.scene_contact(padded, false)
    }

    /// The first (link, scene index) in contact among the moving links (`static_links`:
    /// among the links that never move).
    fn scene_contact(&self, padded: bool, static_links: bool) -> Option<(usize, usize)> {
        let margin = self.config.scene_margin + if padded { self.pad as f64 } else { 0.0 };
        let links = self.model.links();
        for (si, s) in self.scene.iter().enumerate() {
            for (l, range) in self.link_range.iter().enumerate() {
                if self.moves[l] == static_links {
                    continue;
                }
                // Spheres first (they cover the link): exact sphere-box distance for boxes,
                // AABB overlap otherwise; only a "maybe" gets the exact parry test.
                let near = range.clone().any(|i| {
                    let c = &self.world[i];
                    let r = self.sphere_radius[i];
                    match &s.cuboid {
                        Some((inverse, half)) => {
                            let p = inverse
                                * nalgebra::Point3::new(c[0] as f64, c[1] as f64, c[2] as f64);
                            let gap = (p.coords.abs() - half).sup(&nalgebra::Vector3::zeros());
                            gap.norm() <= r as f64 + self.config.scene_margin + 1e-6
                        }
                        None => (0..3).all(|k| c[k] + r >= s.lo[k] && c[k] - r <= s.hi[k]),
                    }
                });
                if !near {
                    continue;
                }
                for shape in &links[l].shapes {
                    let p = shape.parry_pose(&self.poses[l]);
                    let hit = if margin > 0.0 {
                        query::distance(&p, shape.shape.as_ref(), &s.pose, s.shape.shape.as_ref())
                            .map(|d| d.distance as f64 <= margin)
                            .unwrap_or(true)
                    } else {
                        query::intersection_test(
                            &p,
                            shape.shape.as_ref(),
                            &s.pose,
                            s.shape.shape.as_ref(),
                        )
                        .map(|r| r.intersecting)
                        .unwrap_or(true)
                    };
                    if hit {
                        return Some((l, si));
                    }
                }
            }
        }
        None
    }

    /// The first self-colliding link pair; `padded` counts shapes closer than the edge
    /// resolution as touching (each of the two moves up to half of it).
    fn self_clear(&self, padded: bool) -> Option<(usize, usize)> {
        let links = self.model.links();
        for &(a, b) in self.collider.self_pairs() {
            let (Some((ca, ra)), Some((cb, rb))) = (self.link_bounding[a], self.link_bounding[b])
            else {
                continue;
            };
            let (ca, cb) = (self.poses[a] * ca, self.poses[b] * cb);
            if (ca - cb).norm() > (ra + rb) as f64 {
                continue;
            }
            let close = self.link_range[a].clone().any(|i| {
                self.link_range[b].clone().any(|j| {
                    let (p, q) = (&self.world[i], &self.world[j]);
                    let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    let t = self.sphere_radius[i] + self.sphere_radius[j];
                    d2 <= t * t
                })
            });
            if !close {
                continue;
            }
            let gap = if padded { 2.0 * self.pad } else { 0.0 };
            for sa in &links[a].shapes {
                let pa = sa.parry_pose(&self.poses[a]);
                for sb in &links[b].shapes {
                    let pb = sb.parry_pose(&self.poses[b]);
                    let hit = if gap > 0.0 {
                        query::distance(&pa, sa.shape.as_ref(), &pb, sb.shape.as_ref())
                            .map(|d| d.distance <= gap)
                            .unwrap_or(true)
                    } else {
                        query::intersection_test(&pa, sa.shape.as_ref(), &pb, sb.shape.as_ref())
                            .map(|r| r.intersecting)
                            .unwrap_or(true)
                    };
                    if hit {
                        return Some((a, b));
                    }
                }
            }
        }
        None
    }

    /// The exact check: parry shapes against the points (distance within each point's
    /// inflation), the scene and the robot itself, no padding.
    pub fn valid_exact(&mut self, q: &[f64]) -> bool {
        self.checks += 1;
        if !self.update(q) {
            return false;
        }
        self.first_exact_point_contact().is_none()
            && self.scene_clear(false).is_none()
            && self.self_clear(false).is_none()
    }

    /// (link, point index in the grid) of the first point within its inflation of a shape.
    /// Candidates come from the link's fine spheres (they cover the shapes, so a point within
    /// `w` of a shape is within `r + w` of some sphere); only those get the exact parry
    /// distance, so a path that passed the planning check costs little more than grid reads.
    fn first_exact_point_contact(&self) -> Option<(usize, usize)> {
        if self.grid.is_empty() {
            return None;
        }
        let links = self.model.links();
        for (l, bounding) in self.link_bounding.iter().enumerate() {
            let Some((c, r)) = bounding else { continue };
            let c = self.poses[l] * c;
            if !self.grid.may_hit(&[c.x as f32, c.y as f32, c.z as f32], *r) {
                continue;
            }
            let mut found = None;
            for i in self.link_range[l].clone() {
                self.grid
                    .for_each_within(&self.world[i], self.sphere_radius[i], |k| {
                        let (p, w) = self.grid.point(k);
                        let p = array_to_parry(p);
                        for shape in &links[l].shapes {
                            let pose = shape.parry_pose(&self.poses[l]);
                            if shape.shape.distance_to_point(&pose, p, true) <= w {
                                found = Some((l, k));
                                return false;
                            }
                        }
                        true
                    });
                if found.is_some() {
                    return found;
                }
            }
        }
        None
    }

    /// Why `q` is invalid (`None` when it is valid), in words for error messages.
    pub fn explain(&mut self, q: &[f64], padded: bool) -> Option<String> {
        if !self.update(q) {
            return Some("the joint vector has the wrong length".into());
        }
        let links = self.model.links();
        if padded {
            for i in 0..self.world.len() {
                if self.grid.hits(&self.world[i], self.sphere_radius[i]) {
                    return Some(format!(
                        "link '{}' is within the inflation (clearance + predicted motion) of an obstacle point",
                        links[self.sphere_link[i]].name
                    ));
                }
            }
        } else if let Some((l, _)) = self.first_exact_point_contact() {
            return Some(format!(
                "link '{}' is within the inflation (clearance + predicted motion) of an obstacle point",
                links[l].name
            ));
        }
        if let Some((l, s)) = self.scene_clear(padded) {
            return Some(format!(
                "link '{}' touches scene shape '{}'",
                links[l].name, self.scene[s].shape.name
            ));
        }
        if let Some((a, b)) = self.self_clear(padded) {
            return Some(format!(
                "links '{}' and '{}' collide (self-collision)",
                links[a].name, links[b].name
            ));
        }
        None
    }

    /// Whether the straight joint-space edge `a -> b` is valid: every step (see the module
    /// docs) passes [`Checker::valid`] (`exact = false`, with the edge resolution) or
    /// [`Checker::valid_exact`] (`exact = true`, with the validation resolution). The end
    /// `a` is assumed checked; `b` is checked.
    pub fn edge_valid(&mut self, a: &[f64], b: &[f64], exact: bool) -> bool {
        let delta = if exact {
            self.config.validation_resolution
        } else {
            self.config.edge_resolution
        };
        let steps = ((self.travel(a, b) / delta).ceil() as usize).max(1);
        let mut q = std::mem::take(&mut self.q_tmp);
        let ok = bisection_order(steps, |i| {
            let t = i as f64 / steps as f64;
            for ((qk, x), y) in q.iter_mut().zip(a).zip(b) {
                *qk = x + (y - x) * t;
            }
            if i == steps {
                q.copy_from_slice(b);
            }
            if exact {
                self.valid_exact(&q)
            } else {
                self.valid(&q)
            }
        });
        self.q_tmp = q;
        ok
    }

    /// Whether every edge of `path` passes the exact check at the validation resolution
    /// (the first waypoint included).
    pub fn path_valid_exact(&mut self, path: &[Vec<f64>]) -> bool {
        let Some(first) = path.first() else {
            return false;
        };
        if !self.valid_exact(first) {
            return false;
        }
        path.windows(2).all(|w| self.edge_valid(&w[0], &w[1], true))
    }
}

/// Visits `1..=n` coarse to fine (the end, then midpoints of ever smaller intervals); stops at
/// the first `false`.
fn bisection_order(n: usize, mut f: impl FnMut(usize) -> bool) -> bool {
    if !f(n) {
        return false;
    }
    let mut stride = n.next_power_of_two();
    while stride > 1 {
        let half = stride / 2;
        let mut i = half;
        while i < n {
            if !f(i) {
                return false;
            }
            i += stride;
        }
        stride = half;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_order_visits_each_step_once() {
        for n in 1..70 {
            let mut seen = vec![0; n + 1];
            assert!(bisection_order(n, |i| {
                seen[i] += 1;
                true
            }));
            assert_eq!(seen[0], 0);
            assert!(seen[1..].iter().all(|&c| c == 1), "n {n}: {seen:?}");
        }
        let mut calls = 0;
        assert!(!bisection_order(16, |i| {
            calls += 1;
            i != 8
        }));
        assert_eq!(calls, 2, "the end first, then the middle");
    }
}
