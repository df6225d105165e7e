//! Configuration and edge validity: the robot (as spheres, then exact shapes where spheres
//! say "maybe") against static scene shapes, against itself (SRDF pairs), and against the
//! obstacle points inflated by their clearance and predicted motion.
//!
//! Two levels:
//! - [`Checker::valid`], the planning check: spheres grown by half the edge resolution
//!   against the points grid; for the scene and self-collision pairs whose spheres come
//!   close, the cheap `f32` shape bounds of [`crate::bounds::proxy`] (boxes, capsules,
//!   cylinders: "surely apart" or "surely in contact"), parry only where they cannot tell
//!   (with the same padding). Self pairs proven apart in every configuration within the
//!   joint limits are left out; pairs moved by at most two joints read a table of answers
//!   proven once ([`super::pair_table`]). Conservative where the cheap bounds decide: it may
//!   refuse a configuration that is free by less than the padding, never the other way
//!   round. Where parry decides a padded test, its GJK distance can come out long (see
//!   [`crate::bounds`]), so the padding can be short there; the final validation below uses
//!   parry's intersection tests, whose "apart" is certified, and is what the path's safety
//!   rests on.
//! - [`Checker::valid_exact`], the validation check: the exact shapes (robot vs. points by
//!   parry point distance, the scene and every self pair by parry where the cheap bounds
//!   cannot prove them apart), no padding.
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
use std::time::Instant;

use parry3d::query;

use crate::collision::{DisabledPairs, RobotCollider, SceneShape};
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::math::parry_seam::{array_to_parry, from_parry_vec, to_parry_pose};
use crate::robot::RobotModel;

use super::fast_fk::{Affine32, FK_SLACK, FastFk};
use super::hull_pairs::HullPairs;
use super::obstacles::{ObstacleGrid, ObstacleGroup};
use super::pair_table::{Cell, PairTable, TableInputs};
use super::spheres::SphereModel;
use crate::bounds::proxy::{Inner, ShapeProxy, WorldProxy, apart, surely_within};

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

/// A scene shape with its parry pose and world AABB (grown by the margin).
#[derive(Clone)]
struct PlacedScene {
    shape: SceneShape,
    pose: parry3d::math::Pose,
    lo: [f32; 3],
    hi: [f32; 3],
    /// For boxes: the world-to-box transform and half extents grown by the margin, in
    /// `f32`, for an exact sphere-box test (boxes are most of a cell: floors, tables,
    /// fences). Where a sphere meets a box, the link's cheap shape bounds against the box
    /// (`proxy`, not grown) decide; other shapes get the exact parry test where a sphere
    /// meets their AABB.
    cuboid: Option<(Affine32, [f32; 3])>,
    proxy: Option<WorldProxy>,
}

/// How far past the gap GJK reports closest points between two hulls, metres: their
/// direction becomes the pair's separating axis for the next queries.
const HULL_SEARCH: f32 = 0.5;

/// Links per lane block of the scene's first test.
const LINK_LANES: usize = 8;

/// Where a lane holds no moving link: far from everything (and finite, so that its
/// squares stay finite).
const FAR_LANE: f32 = 1e18;

/// The bounding spheres of up to [`LINK_LANES`] links as lanes: x, y, z, radius.
type BoundLanes = [[f32; LINK_LANES]; 4];

impl PlacedScene {
    /// Which lanes' spheres may meet the shape, as bits: [`PlacedScene::sphere_meets`] for
    /// a block of links at once, with the same operations in the same order (so the same
    /// answers), written lane-wise for the compiler to vectorize.
    #[inline]
    fn lanes_meet(&self, lanes: &BoundLanes) -> u32 {
        let [x, y, z, r] = lanes;
        let mut hit = [false; LINK_LANES];
        match &self.cuboid {
            Some((inverse, half)) => {
                let (m, t) = (&inverse.r, &inverse.t);
                for k in 0..LINK_LANES {
                    let p = [
                        m[0] * x[k] + m[1] * y[k] + m[2] * z[k] + t[0],
                        m[3] * x[k] + m[4] * y[k] + m[5] * z[k] + t[1],
                        m[6] * x[k] + m[7] * y[k] + m[8] * z[k] + t[2],
                    ];
                    let mut d2 = 0.0f32;
                    for j in 0..3 {
                        let e = (p[j].abs() - half[j]).max(0.0);
                        d2 += e * e;
                    }
                    hit[k] = d2 <= r[k] * r[k];
                }
            }
            None => {
                for k in 0..LINK_LANES {
                    let c = [x[k], y[k], z[k]];
                    hit[k] = (0..3).all(|j| c[j] + r[k] >= self.lo[j] && c[j] - r[k] <= self.hi[j]);
                }
            }
        }
        hit.iter()
            .enumerate()
            .fold(0, |bits, (k, &h)| bits | ((h as u32) << k))
    }

    /// Whether a sphere (world centre `c`, radius `r`) may meet the shape: exact for boxes
    /// (grown by the margin), AABB overlap otherwise.
    #[inline]
    fn sphere_meets(&self, c: [f32; 3], r: f32) -> bool {
        match &self.cuboid {
            Some((inverse, half)) => {
                let p = inverse.apply(c);
                let mut d2 = 0.0f32;
                for k in 0..3 {
                    let e = (p[k].abs() - half[k]).max(0.0);
                    d2 += e * e;
                }
                d2 <= r * r
            }
            None => (0..3).all(|k| c[k] + r >= self.lo[k] && c[k] - r <= self.hi[k]),
        }
    }
}

/// The three tests of the planning check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Test {
    SelfPairs,
    Scene,
    Points,
}

impl Test {
    /// The order of the tests when `self` leads: self-collision first otherwise, since over
    /// the joint ranges it fails far more often than the scene or the points (random
    /// configurations fold the elbow and the wrist; a tally over the planning bench's random
    /// configurations, taken when this order was chosen, gave 38 %, 8 % and 5 %).
    const fn order(self) -> [Test; 3] {
        match self {
            Test::SelfPairs => [Test::SelfPairs, Test::Scene, Test::Points],
            Test::Scene => [Test::Scene, Test::SelfPairs, Test::Points],
            Test::Points => [Test::Points, Test::SelfPairs, Test::Scene],
        }
    }
}

/// Collision checking for one robot: configurations, edges, paths.
#[derive(Clone)]
pub struct Checker {
    model: Arc<RobotModel>,
    config: CheckerConfig,
    spheres: SphereModel,
    fk: FastFk,
    /// Flat fine spheres, link by link (SoA): link, centre (link frame), planning radius
    /// (radius + padding + [`FK_SLACK`]), exact radius (radius + [`FK_SLACK`]).
    sphere_link: Vec<usize>,
    lx: Vec<f32>,
    ly: Vec<f32>,
    lz: Vec<f32>,
    sphere_radius: Vec<f32>,
    exact_radius: Vec<f32>,
    /// Per link: its run in the flat arrays, and bounding sphere (centre in the link frame,
    /// radius + padding + slack).
    link_range: Vec<std::ops::Range<usize>>,
    link_bounding: Vec<Option<([f32; 3], f32)>>,
    /// The bounding spheres placed for the current configuration (by `update`: every test
    /// starts with them, several times per link).
    bounding_placed: Vec<Option<([f32; 3], f32)>>,
    /// The same for the moving links, as lane blocks (the scene test's first step).
    bound_lanes: Vec<BoundLanes>,
    /// Self-collision pairs (SRDF and adjacency removed) with spheres on both sides: all of
    /// them for the exact test, less those proven apart everywhere within the joint limits
    /// ([`never_within`]) for the planning test.
    sphere_pairs: Vec<(usize, usize)>,
    plan_pairs: Vec<(usize, usize)>,
    /// Per planning pair: its table of precomputed answers, for pairs moved by at most two
    /// joints ([`PairTable`]).
    plan_tables: Vec<Option<PairTable>>,
    /// Per shape (link by link, in the links' shape order): the cheap `f32` bounds that
    /// settle most self-collision pairs before parry; `link_proxies[l]` is link `l`'s run.
    proxies: Vec<ShapeProxy>,
    link_proxies: Vec<std::ops::Range<usize>>,
    /// Hull pairs' last certificates (mesh links; [`HullPairs`]).
    hull_pairs: HullPairs,
    /// The proxies placed for the current configuration, per link on first use (as the
    /// spheres: `proxy_stamp[l] == stamp`).
    world_proxies: Vec<WorldProxy>,
    proxy_stamp: Vec<u32>,
    motion_radii: Vec<f64>,
    scene: Vec<PlacedScene>,
    /// Per link: whether a movable joint lies between it and the root.
    moves: Vec<bool>,
    /// A contact of a link that never moves with the scene (then every configuration fails).
    static_contact: Option<(usize, usize)>,
    /// The fine spheres of the links that never move (index, world centre), and whether one
    /// of them is within the points' inflation (less the relief): then every configuration
    /// fails the planning check, which answers at once (an obstacle beside the base).
    static_spheres: Vec<(usize, [f32; 3])>,
    static_point_contact: bool,
    /// The planning test that failed last runs first in the next check (obstacles come in
    /// runs: a cloud beside the base fails every configuration on the points).
    lead: Test,
    grid: ObstacleGrid,
    pad: f32,
    /// Subtracted from every point's inflation (start tolerance; 0 otherwise).
    point_relief: f32,
    // Scratch (no allocation per check).
    pose32: Vec<Affine32>,
    /// World sphere centres are computed per link on first use: `link_stamp[l] == stamp`
    /// when link `l`'s run of `wx`/`wy`/`wz` belongs to the current configuration (most
    /// checks never look at most links' fine spheres).
    stamp: u32,
    link_stamp: Vec<u32>,
    wx: Vec<f32>,
    wy: Vec<f32>,
    wz: Vec<f32>,
    /// `f64` link poses for the exact tests, computed on demand from `q_cur`.
    poses: Vec<Pose>,
    poses_fresh: bool,
    q_cur: Vec<f64>,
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

/// Whether two sphere runs (SoA, world frame) overlap somewhere.
#[inline]
#[allow(clippy::too_many_arguments)]
fn runs_overlap(
    x: &[f32],
    y: &[f32],
    z: &[f32],
    r: &[f32],
    a: std::ops::Range<usize>,
    b: std::ops::Range<usize>,
) -> bool {
    for i in a {
        let (px, py, pz, pr) = (x[i], y[i], z[i], r[i]);
        let mut any = false;
        // Branch-free inner loop (vectorised), one test per sphere of `a`.
        for j in b.clone() {
            let dx = px - x[j];
            let dy = py - y[j];
            let dz = pz - z[j];
            let t = pr + r[j];
            any |= dx * dx + dy * dy + dz * dz <= t * t;
        }
        if any {
            return true;
        }
    }
    false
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
        let (mut lx, mut ly, mut lz) = (Vec::new(), Vec::new(), Vec::new());
        let mut sphere_radius = Vec::new();
        let mut exact_radius = Vec::new();
        let mut link_range = Vec::new();
        let mut link_bounding = Vec::new();
        for (l, ls) in spheres.links().iter().enumerate() {
            let start = sphere_link.len();
            for s in &ls.spheres {
                sphere_link.push(l);
                lx.push(s.center.x as f32);
                ly.push(s.center.y as f32);
                lz.push(s.center.z as f32);
                sphere_radius.push(s.radius as f32 + pad + FK_SLACK);
                exact_radius.push(s.radius as f32 + FK_SLACK);
            }
            link_range.push(start..sphere_link.len());
            link_bounding.push(ls.bounding.map(|b| {
                (
                    [b.center.x as f32, b.center.y as f32, b.center.z as f32],
                    b.radius as f32 + pad + 2.0 * FK_SLACK,
                )
            }));
        }
        let mut moves = vec![false; model.links().len()];
        for (l, link) in model.links().iter().enumerate() {
            if let Some(j) = link.parent_joint {
                let joint = &model.joints()[j];
                moves[l] = joint.kind.is_movable() || moves[joint.parent];
            }
        }
        let sphere_pairs: Vec<(usize, usize)> = collider
            .self_pairs()
            .iter()
            .copied()
            .filter(|&(a, b)| link_bounding[a].is_some() && link_bounding[b].is_some())
            .collect();
        let mut proxies = Vec::new();
        let mut link_proxies = Vec::new();
        for link in model.links() {
            let start = proxies.len();
            let axes = link.obb.as_ref().map(|o| o.pose.rotation);
            proxies.extend(link.shapes.iter().map(|s| ShapeProxy::new(s, axes)));
            link_proxies.push(start..proxies.len());
        }
        let fk = FastFk::new(&model, &config.base);
        let plan_pairs = {
            let bounds = super::ik::sampling_bounds(&model);
            let influence = slot_influence(&model);
            let mut scratch = vec![Affine32::IDENTITY; model.links().len()];
            let gap = 2.0 * pad;
            let mut budget = NEVER_WITHIN_TOTAL;
            sphere_pairs
                .iter()
                .copied()
                .filter(|&(a, b)| {
                    let ra = spheres.link_motion_radii(&model, a);
                    let rb = spheres.link_motion_radii(&model, b);
                    !never_within(
                        &mut budget,
                        &fk,
                        &bounds,
                        (&ra, &rb),
                        &influence,
                        (a, b),
                        (
                            &proxies[link_proxies[a].clone()],
                            &proxies[link_proxies[b].clone()],
                        ),
                        gap,
                        &mut scratch,
                    )
                })
                .collect::<Vec<_>>()
        };
        let plan_tables = {
            let bounds = super::ik::sampling_bounds(&model);
            let influence = slot_influence(&model);
            plan_pairs
                .iter()
                .map(|&(a, b)| {
                    let slots = relative_slots(&fk, &influence, a, b)?;
                    let ra = spheres.link_motion_radii(&model, a);
                    let rb = spheres.link_motion_radii(&model, b);
                    let radii: Vec<f64> = ra.iter().zip(&rb).map(|(x, y)| x + y).collect();
                    PairTable::build(&TableInputs {
                        fk: &fk,
                        links: (a, b),
                        proxies: (
                            &proxies[link_proxies[a].clone()],
                            &proxies[link_proxies[b].clone()],
                        ),
                        radii: &radii,
                        slots: &slots,
                        bounds: &bounds,
                        gap: 2.0 * pad,
                    })
                })
                .collect()
        };
        let static_spheres = {
            let mut pose32 = vec![Affine32::IDENTITY; model.links().len()];
            // Any configuration places the links that never move.
            let q = vec![0.0; model.dof()];
            let placed = fk.poses(&q, &mut pose32);
            (0..sphere_link.len())
                .filter(|&i| placed && !moves[sphere_link[i]])
                .map(|i| (i, pose32[sphere_link[i]].apply([lx[i], ly[i], lz[i]])))
                .collect()
        };
        let bound_lanes = vec![
            [
                [FAR_LANE; LINK_LANES],
                [FAR_LANE; LINK_LANES],
                [FAR_LANE; LINK_LANES],
                [0.0; LINK_LANES],
            ];
            model.links().len().div_ceil(LINK_LANES)
        ];
        let poses = model.pose_buffer();
        let n = sphere_link.len();
        let dof = model.dof();
        Ok(Self {
            fk,
            pose32: vec![Affine32::IDENTITY; model.links().len()],
            stamp: 1,
            link_stamp: vec![0; model.links().len()],
            proxy_stamp: vec![0; model.links().len()],
            world_proxies: vec![WorldProxy::default(); proxies.len()],
            hull_pairs: HullPairs::new(&model, &proxies),
            proxies,
            link_proxies,
            model,
            config,
            spheres,
            sphere_link,
            lx,
            ly,
            lz,
            sphere_radius,
            exact_radius,
            link_range,
            bounding_placed: link_bounding.clone(),
            bound_lanes,
            link_bounding,
            sphere_pairs,
            plan_pairs,
            plan_tables,
            motion_radii,
            scene: Vec::new(),
            moves,
            static_contact: None,
            static_spheres,
            static_point_contact: false,
            lead: Test::SelfPairs,
            grid: ObstacleGrid::empty(),
            pad,
            point_relief: 0.0,
            wx: vec![0.0; n],
            wy: vec![0.0; n],
            wz: vec![0.0; n],
            poses,
            poses_fresh: false,
            q_cur: vec![0.0; dof],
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

    /// The start tolerance in use: metres subtracted from every point's inflation (0 unless
    /// the planner is leaving a stop inside the clearance; see [`Planner::plan`](super::Planner::plan)).
    pub fn point_relief(&self) -> f32 {
        self.point_relief
    }

    /// Sets the start tolerance (clamped to >= 0; non-finite values count as 0).
    pub fn set_point_relief(&mut self, relief: f32) {
        self.point_relief = if relief.is_finite() {
            relief.max(0.0)
        } else {
            0.0
        };
        self.refresh_static_points();
    }

    /// Whether a link that never moves is within the points' inflation (less the relief).
    fn refresh_static_points(&mut self) {
        let relief = self.point_relief;
        self.static_point_contact = self
            .static_spheres
            .iter()
            .any(|&(i, c)| self.grid.hits(&c, self.sphere_radius[i] - relief));
    }

    /// Replaces the static scene shapes.
    pub fn set_scene(&mut self, scene: &[SceneShape]) {
        let grow = self.config.scene_margin as f32;
        self.scene = scene
            .iter()
            .map(|s| {
                let pose = to_parry_pose(&s.pose);
                let aabb = s.shape.compute_aabb(&pose);
                let cuboid = s.shape.as_cuboid().map(|c| {
                    let h = from_parry_vec(c.half_extents);
                    (
                        Affine32::from_pose(&s.pose).inverse(),
                        [h.x as f32 + grow, h.y as f32 + grow, h.z as f32 + grow],
                    )
                });
                let proxy = s.shape.as_cuboid().map(|c| {
                    let h = from_parry_vec(c.half_extents);
                    let f = Affine32::from_pose(&s.pose);
                    let r = &f.r;
                    let half = [h.x as f32, h.y as f32, h.z as f32];
                    WorldProxy {
                        c: f.t,
                        axes: [[r[0], r[3], r[6]], [r[1], r[4], r[7]], [r[2], r[5], r[8]]],
                        half,
                        capsule: None,
                        radius: (half[0] * half[0] + half[1] * half[1] + half[2] * half[2]).sqrt(),
                        inner: Inner::Box,
                        cylinder: false,
                    }
                });
                PlacedScene {
                    shape: s.clone(),
                    pose,
                    lo: [aabb.mins.x - grow, aabb.mins.y - grow, aabb.mins.z - grow],
                    hi: [aabb.maxs.x + grow, aabb.maxs.y + grow, aabb.maxs.z + grow],
                    cuboid,
                    proxy,
                }
            })
            .collect();
        // Links that never move (the base) are not tested against the scene: they meet it
        // the same way in every configuration, usually because the robot stands on it, and
        // no path can change that.
        self.static_contact = None;
    }

    /// Replaces the obstacle points (building the grid).
    pub fn set_obstacles(&mut self, groups: &[ObstacleGroup<'_>]) -> Result<()> {
        let reach = self.spheres.max_radius() + self.pad as f64 + FK_SLACK as f64;
        self.grid = ObstacleGrid::build(groups, self.config.grid_cell, reach)?;
        self.refresh_static_points();
        Ok(())
    }

    /// `f32` link poses and world sphere centres for `q` (the `f64` poses are computed
    /// later, only if an exact test needs them).
    #[inline]
    fn update(&mut self, q: &[f64]) -> bool {
        if !self.fk.poses(q, &mut self.pose32) {
            return false;
        }
        self.q_cur.copy_from_slice(q);
        self.poses_fresh = false;
        for ((placed, local), pose) in self
            .bounding_placed
            .iter_mut()
            .zip(&self.link_bounding)
            .zip(&self.pose32)
        {
            *placed = local.map(|(c, r)| (pose.apply(c), r));
        }
        for (l, placed) in self.bounding_placed.iter().enumerate() {
            let lanes = &mut self.bound_lanes[l / LINK_LANES];
            let k = l % LINK_LANES;
            if let (Some((c, r)), true) = (placed, self.moves[l]) {
                (lanes[0][k], lanes[1][k], lanes[2][k], lanes[3][k]) = (c[0], c[1], c[2], *r);
            }
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.link_stamp.fill(0);
            self.proxy_stamp.fill(0);
            self.stamp = 1;
        }
        true
    }

    /// World centres of link `l`'s fine spheres for the current configuration.
    #[inline]
    fn ensure_link(&mut self, l: usize) {
        if self.link_stamp[l] == self.stamp {
            return;
        }
        self.link_stamp[l] = self.stamp;
        let p = &self.pose32[l];
        let r = &p.r;
        for i in self.link_range[l].clone() {
            let (x, y, z) = (self.lx[i], self.ly[i], self.lz[i]);
            self.wx[i] = r[0] * x + r[1] * y + r[2] * z + p.t[0];
            self.wy[i] = r[3] * x + r[4] * y + r[5] * z + p.t[1];
            self.wz[i] = r[6] * x + r[7] * y + r[8] * z + p.t[2];
        }
    }

    /// Link `l`'s proxies placed for the current configuration.
    #[inline]
    fn ensure_proxies(&mut self, l: usize) {
        if self.proxy_stamp[l] == self.stamp {
            return;
        }
        self.proxy_stamp[l] = self.stamp;
        for i in self.link_proxies[l].clone() {
            self.world_proxies[i] = self.proxies[i].place(&self.pose32[l]);
        }
    }

    /// Every link's world sphere centres (for the rare paths that scan them all).
    fn ensure_all_links(&mut self) {
        for l in 0..self.link_range.len() {
            self.ensure_link(l);
        }
    }

    fn ensure_poses(&mut self) {
        if !self.poses_fresh {
            // The length was checked by `update`.
            let _ =
                self.model
                    .forward_kinematics_from(&self.config.base, &self.q_cur, &mut self.poses);
            self.poses_fresh = true;
        }
    }

    #[inline]
    fn world(&self, i: usize) -> [f32; 3] {
        [self.wx[i], self.wy[i], self.wz[i]]
    }

    #[inline]
    fn bounding_world(&self, l: usize) -> Option<([f32; 3], f32)> {
        self.bounding_placed[l]
    }

    /// The planning check (spheres, padded; see the module docs). `q` must have the model's
    /// length (checked by the planner); a wrong length is reported as invalid.
    ///
    /// Each test starts cheap: self-collision with the pair tables and one bounding sphere
    /// per link, the scene with the bounding spheres too, the points with one
    /// distance-transform read per link; only a "maybe" looks at the link's fine spheres or
    /// cheap shape bounds, and parry only where those cannot tell.
    pub fn valid(&mut self, q: &[f64]) -> bool {
        self.checks += 1;
        if self.static_point_contact || !self.update(q) {
            return false;
        }
        // The order changes no answer, only how soon a failure shows.
        for test in self.lead.order() {
            let pass = match test {
                Test::SelfPairs => self.self_spheres().is_none(),
                Test::Scene => self.scene_spheres().is_none(),
                Test::Points => self.points_clear(),
            };
            if !pass {
                self.lead = test;
                return false;
            }
        }
        true
    }

    fn points_clear(&mut self) -> bool {
        if self.grid.is_empty() {
            return true;
        }
        let relief = self.point_relief;
        for l in 0..self.link_range.len() {
            // Links that never move were found clear when the points came.
            if !self.moves[l] {
                continue;
            }
            let Some((c, r)) = self.bounding_world(l) else {
                continue;
            };
            if !self.grid.may_hit(&c, r - relief) {
                continue;
            }
            self.ensure_link(l);
            for i in self.link_range[l].clone() {
                if self
                    .grid
                    .hits(&self.world(i), self.sphere_radius[i] - relief)
                {
                    return false;
                }
            }
        }
        true
    }

    /// The planning scene test: the first (link, scene index) whose padded spheres meet a
    /// shape and whose shapes are within margin + padding of it (boxes: the cheap bounds
    /// first; then the exact parry distance).
    fn scene_spheres(&mut self) -> Option<(usize, usize)> {
        if self.static_contact.is_some() {
            return self.static_contact;
        }
        for si in 0..self.scene.len() {
            for block in 0..self.bound_lanes.len() {
                let mut bits = self.scene[si].lanes_meet(&self.bound_lanes[block]);
                while bits != 0 {
                    let l = block * LINK_LANES + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if let Some(hit) = self.link_meets_scene(l, si) {
                        return Some(hit);
                    }
                }
            }
        }
        None
    }

    /// The planning test of moving link `l` against scene shape `si`, once its bounding
    /// sphere meets the shape: the fine spheres, the cheap shape bounds (boxes), then parry.
    fn link_meets_scene(&mut self, l: usize, si: usize) -> Option<(usize, usize)> {
        self.ensure_link(l);
        let s = &self.scene[si];
        let near = self.link_range[l]
            .clone()
            .any(|i| s.sphere_meets(self.world(i), self.sphere_radius[i]));
        // Boxes: the cheap bounds settle most links; what they leave goes to parry, as for
        // other shapes (a mesh link's bounding box is loose: the UR5's upper arm 2.9 cm above
        // its table had its box in it, and the pick pose was refused).
        let hit = near
            && !(s.cuboid.is_some() && self.link_apart_from_box(l, si, true))
            && self.link_scene_exact(l, si, true);
        hit.then_some((l, si))
    }

    /// Whether every shape of link `l` is proven, by its cheap bounds, farther than the margin
    /// (`padded`: plus the padding) from scene box `si`.
    fn link_apart_from_box(&mut self, l: usize, si: usize, padded: bool) -> bool {
        let Some(bx) = self.scene[si].proxy else {
            return false;
        };
        self.ensure_proxies(l);
        let gap = self.config.scene_margin as f32 + if padded { self.pad } else { 0.0 };
        self.link_proxies[l]
            .clone()
            .all(|i| apart(&self.world_proxies[i], &bx, gap))
    }

    /// Exact parry test of link `l`'s shapes against scene shape `si` (`padded`: within the
    /// margin plus the padding; else within the margin).
    fn link_scene_exact(&mut self, l: usize, si: usize, padded: bool) -> bool {
        self.ensure_poses();
        let margin = self.config.scene_margin + if padded { self.pad as f64 } else { 0.0 };
        let s = &self.scene[si];
        for shape in &self.model.links()[l].shapes {
            let p = shape.parry_pose(&self.poses[l]);
            let hit = if margin > 0.0 {
                query::distance(&p, shape.shape.as_ref(), &s.pose, s.shape.shape.as_ref())
                    .map(|d| d.distance as f64 <= margin)
                    .unwrap_or(true)
            } else {
                query::intersection_test(&p, shape.shape.as_ref(), &s.pose, s.shape.shape.as_ref())
                    .map(|r| r.intersecting)
                    .unwrap_or(true)
            };
            if hit {
                return true;
            }
        }
        false
    }

    /// The first (link, scene index) in contact among the moving links (`static_links`:
    /// among the links that never move), exactly; `padded` grows the margin by the padding.
    /// Spheres first (they cover the link); only a "maybe" gets the exact parry test.
    fn scene_contact(&mut self, padded: bool, static_links: bool) -> Option<(usize, usize)> {
        for si in 0..self.scene.len() {
            for l in 0..self.link_range.len() {
                if self.moves[l] == static_links {
                    continue;
                }
                let Some((c, r)) = self.bounding_world(l) else {
                    continue;
                };
                // The bounding radius carries the padding: loose for the exact test, still a
                // bound.
                if !self.scene[si].sphere_meets(c, r) {
                    continue;
                }
                self.ensure_link(l);
                let s = &self.scene[si];
                let pad = if padded { self.pad } else { 0.0 };
                let near = self.link_range[l]
                    .clone()
                    .any(|i| s.sphere_meets(self.world(i), self.exact_radius[i] + pad));
                if near
                    && !self.link_apart_from_box(l, si, padded)
                    && self.link_scene_exact(l, si, padded)
                {
                    return Some((l, si));
                }
            }
        }
        None
    }

    /// The exact scene test (static links first).
    fn scene_exact(&mut self) -> Option<(usize, usize)> {
        if self.static_contact.is_some() {
            return self.static_contact;
        }
        self.scene_contact(false, false)
    }

    /// The planning self-collision test: the first SRDF pair whose shapes are closer than
    /// the edge resolution (each shape grown by half of it, like the spheres).
    ///
    /// Spheres alone would be too coarse here: a box covered by spheres bulges by a few
    /// centimetres, and a folded elbow brings the wrist that close to the upper arm in
    /// common poses. So: bounding spheres first, then the cheap `f32` box and capsule bounds
    /// ([`crate::bounds::proxy`]) per shape pair, then the fine spheres, and parry only for the
    /// shape pairs none of them settled.
    fn self_spheres(&mut self) -> Option<(usize, usize)> {
        let gap = 2.0 * self.pad;
        for k in 0..self.plan_pairs.len() {
            let (a, b) = self.plan_pairs[k];
            match self.plan_tables[k].as_ref().map(|t| t.lookup(&self.q_cur)) {
                Some(Cell::Free) => continue,
                Some(Cell::Hit) => return Some((a, b)),
                _ => {}
            }
            if self.pair_collides(a, b, gap, true) {
                return Some((a, b));
            }
        }
        None
    }

    /// Whether links `a` and `b` are closer than `gap` (`padded`: the planning test, spheres
    /// grown by the padding; else the exact test, `gap` 0, touching counts).
    fn pair_collides(&mut self, a: usize, b: usize, gap: f32, padded: bool) -> bool {
        let (Some((ca, ra)), Some((cb, rb))) = (self.bounding_world(a), self.bounding_world(b))
        else {
            return false;
        };
        // The bounding radii carry the padding; for the exact test they are merely loose.
        let d2 = (ca[0] - cb[0]).powi(2) + (ca[1] - cb[1]).powi(2) + (ca[2] - cb[2]).powi(2);
        if d2 > (ra + rb) * (ra + rb) {
            return false;
        }
        // Cheap bounds per shape pair; `open` counts the pairs they could not separate.
        self.ensure_proxies(a);
        self.ensure_proxies(b);
        let (pa, pb) = (self.link_proxies[a].clone(), self.link_proxies[b].clone());
        let mut open = 0u64;
        for (ia, i) in pa.clone().enumerate() {
            for (ib, j) in pb.clone().enumerate() {
                let (wa, wb) = (&self.world_proxies[i], &self.world_proxies[j]);
                if !apart(wa, wb, gap) {
                    // Parts inside both shapes that are already this close: a contact.
                    if surely_within(wa, wb, gap) {
                        return true;
                    }
                    // At most 64 shape pairs are tracked; beyond, every pair goes to parry.
                    let bit = ia * pb.len() + ib;
                    open |= if bit < 64 { 1 << bit } else { u64::MAX };
                }
            }
        }
        if open == 0 {
            return false;
        }
        self.ensure_link(a);
        self.ensure_link(b);
        let radius = if padded {
            &self.sphere_radius
        } else {
            &self.exact_radius
        };
        if !runs_overlap(
            &self.wx,
            &self.wy,
            &self.wz,
            radius,
            self.link_range[a].clone(),
            self.link_range[b].clone(),
        ) {
            return false;
        }
        self.pair_exact(a, b, gap, open)
    }

    /// Exact parry test of a link pair: closer than `gap` (intersecting when `gap` is 0),
    /// only for the shape pairs set in `open` (bit `ia * shapes_of_b + ib`).
    fn pair_exact(&mut self, a: usize, b: usize, gap: f32, open: u64) -> bool {
        let model = self.model.clone();
        let links = model.links();
        let nb = links[b].shapes.len();
        let (first_a, first_b) = (self.link_proxies[a].start, self.link_proxies[b].start);
        for (ia, sa) in links[a].shapes.iter().enumerate() {
            for (ib, sb) in links[b].shapes.iter().enumerate() {
                let bit = ia * nb + ib;
                if bit < 64 && open & (1 << bit) == 0 {
                    continue;
                }
                let (i, j) = (first_a + ia, first_b + ib);
                let (la, lb) = (self.pose32[a], self.pose32[b]);
                // Two hulls: the certificates first (they need no `f64` poses).
                let both = self.hull_pairs.both(i, j);
                if both && let Some(answer) = self.hull_pairs.certify(i, j, &la, &lb, gap) {
                    if answer {
                        return true;
                    }
                    continue;
                }
                self.ensure_poses();
                let (pa, pb) = (sa.parry_pose(&self.poses[a]), sb.parry_pose(&self.poses[b]));
                let hit = if both {
                    // GJK with its closest points (they renew the certificates).
                    let found = query::closest_points(
                        &pa,
                        sa.shape.as_ref(),
                        &pb,
                        sb.shape.as_ref(),
                        gap + HULL_SEARCH,
                    );
                    let hit = match &found {
                        Ok(query::ClosestPoints::Intersecting) => true,
                        Ok(query::ClosestPoints::WithinMargin(p1, p2)) => {
                            (*p2 - *p1).length() <= gap
                        }
                        Ok(query::ClosestPoints::Disjoint) => false,
                        Err(_) => true,
                    };
                    if let Ok(found) = &found {
                        self.hull_pairs.learn((i, j), &la, &lb, found, hit, gap);
                    }
                    hit
                } else if gap > 0.0 {
                    query::distance(&pa, sa.shape.as_ref(), &pb, sb.shape.as_ref())
                        .map(|d| d.distance <= gap)
                        .unwrap_or(true)
                } else {
                    query::intersection_test(&pa, sa.shape.as_ref(), &pb, sb.shape.as_ref())
                        .map(|r| r.intersecting)
                        .unwrap_or(true)
                };
                if hit {
                    return true;
                }
            }
        }
        false
    }

    /// Whether links `a` and `b` are closer than `gap` by parry alone, every shape pair (the
    /// reference for the tests of the cheap bounds); `None` for a wrong-length `q`.
    pub fn pair_closer_than_exact(
        &mut self,
        q: &[f64],
        a: usize,
        b: usize,
        gap: f32,
    ) -> Option<bool> {
        if !self.update(q) {
            return None;
        }
        Some(self.pair_exact(a, b, gap, u64::MAX))
    }

    /// Whether links `a` and `b` are closer than `gap` by the checker's layered test
    /// (bounding spheres, cheap bounds, fine spheres, parry); `None` for a wrong-length `q`.
    pub fn pair_closer_than(&mut self, q: &[f64], a: usize, b: usize, gap: f32) -> Option<bool> {
        if !self.update(q) {
            return None;
        }
        Some(self.pair_collides(a, b, gap, gap > 0.0))
    }

    /// The self-collision pairs the exact test checks (SRDF and adjacent pairs removed).
    pub fn self_pairs(&self) -> &[(usize, usize)] {
        &self.sphere_pairs
    }

    /// The pairs the planning test checks: [`Checker::self_pairs`] less those proven farther
    /// apart than the edge resolution in every configuration within the joint limits.
    pub fn planning_self_pairs(&self) -> &[(usize, usize)] {
        &self.plan_pairs
    }

    /// The planning pairs with a table of precomputed answers ([`PairTable`]), each with the
    /// shares of its cells that are free, hit and unknown.
    pub fn pair_tables(&self) -> Vec<((usize, usize), [f64; 3])> {
        self.plan_pairs
            .iter()
            .zip(&self.plan_tables)
            .filter_map(|(&pair, t)| t.as_ref().map(|t| (pair, t.shares())))
            .collect()
    }

    /// Each table's answer at `q` (see [`Checker::pair_tables`]).
    pub fn pair_table_answers(&self, q: &[f64]) -> Vec<((usize, usize), Cell)> {
        self.plan_pairs
            .iter()
            .zip(&self.plan_tables)
            .filter_map(|(&pair, t)| t.as_ref().map(|t| (pair, t.lookup(q))))
            .collect()
    }

    /// The sphere-only self-collision test: the first SRDF pair whose padded spheres overlap
    /// (conservative: tested against the exact shapes).
    pub fn self_collision_spheres(&mut self, q: &[f64]) -> Option<(usize, usize)> {
        if !self.update(q) {
            return None;
        }
        for k in 0..self.sphere_pairs.len() {
            let (a, b) = self.sphere_pairs[k];
            self.ensure_link(a);
            self.ensure_link(b);
            if runs_overlap(
                &self.wx,
                &self.wy,
                &self.wz,
                &self.sphere_radius,
                self.link_range[a].clone(),
                self.link_range[b].clone(),
            ) {
                return Some((a, b));
            }
        }
        None
    }

    /// The exact self-collision test: parry intersection tests for the pairs the cheap
    /// bounds and the (unpadded) spheres do not settle.
    fn self_exact(&mut self) -> Option<(usize, usize)> {
        for k in 0..self.sphere_pairs.len() {
            let (a, b) = self.sphere_pairs[k];
            if self.pair_collides(a, b, 0.0, false) {
                return Some((a, b));
            }
        }
        None
    }

    /// The exact check: parry shapes against the points (distance within each point's
    /// inflation, less the start tolerance), the scene and the robot itself, no padding.
    pub fn valid_exact(&mut self, q: &[f64]) -> bool {
        self.exact_free(q, false)
    }

    /// Whether the exact shapes at `q` are free: no point inside or on a shape (inflation
    /// ignored), no scene contact, no self-collision. The start tolerance requires this.
    pub fn valid_exact_raw_points(&mut self, q: &[f64]) -> bool {
        self.exact_free(q, true)
    }

    /// The exact check, with the points' inflation (`raw_points` false) or without it.
    fn exact_free(&mut self, q: &[f64], raw_points: bool) -> bool {
        self.checks += 1;
        if !self.update(q) {
            return false;
        }
        self.first_exact_point_contact(raw_points).is_none()
            && self.scene_exact().is_none()
            && self.self_exact().is_none()
    }

    /// The deepest intrusion of a padded sphere into a point's inflation at `q`, metres (0
    /// when none): with the inflation reduced by this much (plus a hair), the points test
    /// passes at `q`.
    pub fn point_penetration(&mut self, q: &[f64]) -> f32 {
        if !self.update(q) {
            return 0.0;
        }
        self.ensure_all_links();
        let mut worst = 0.0f32;
        for i in 0..self.wx.len() {
            let c = self.world(i);
            let r = self.sphere_radius[i];
            self.grid.for_each_within(&c, r, |k| {
                let (p, w) = self.grid.point(k);
                let d =
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
                worst = worst.max(r + w - d);
                true
            });
        }
        worst
    }

    /// (link, point index in the grid) of the first point within its inflation (less the
    /// start tolerance; `raw`: touching, the inflation ignored) of a shape. Candidates come
    /// from the link's fine spheres (they cover the shapes, so a point within `w` of a shape
    /// is within `r + w` of some sphere); only those get the exact parry distance, so a path
    /// that passed the planning check costs little more than grid reads.
    fn first_exact_point_contact(&mut self, raw: bool) -> Option<(usize, usize)> {
        if self.grid.is_empty() {
            return None;
        }
        let relief = if raw { 0.0 } else { self.point_relief };
        for l in 0..self.link_range.len() {
            let Some((c, r)) = self.bounding_world(l) else {
                continue;
            };
            if !self.grid.may_hit(&c, r - relief) {
                continue;
            }
            self.ensure_link(l);
            let mut found = None;
            for i in self.link_range[l].clone() {
                let c = self.world(i);
                let r = self.exact_radius[i] - relief;
                if !self.grid.may_hit(&c, r) {
                    continue;
                }
                self.ensure_poses();
                let shapes = &self.model.links()[l].shapes;
                let pose_l = &self.poses[l];
                self.grid.for_each_within(&c, r, |k| {
                    let (p, w) = self.grid.point(k);
                    let limit = if raw { 0.0 } else { w - relief };
                    let p = array_to_parry(p);
                    for shape in shapes {
                        let pose = shape.parry_pose(pose_l);
                        if shape.shape.distance_to_point(&pose, p, true) <= limit {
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

    /// Why `q` is invalid (`None` when it is valid), in words for error messages; `padded`:
    /// by the planning check, else by the exact check.
    pub fn explain(&mut self, q: &[f64], padded: bool) -> Option<String> {
        if !self.update(q) {
            return Some("the joint vector has the wrong length".into());
        }
        self.ensure_all_links();
        let point_link = if padded {
            let relief = self.point_relief;
            (0..self.wx.len())
                .find(|&i| {
                    self.grid
                        .hits(&self.world(i), self.sphere_radius[i] - relief)
                })
                .map(|i| self.sphere_link[i])
        } else {
            self.first_exact_point_contact(false).map(|(l, _)| l)
        };
        let links = self.model.links().to_vec();
        if let Some(l) = point_link {
            return Some(format!(
                "link '{}' is within the inflation (clearance + predicted motion) of an obstacle point",
                links[l].name
            ));
        }
        let scene = if padded {
            self.scene_spheres()
        } else {
            self.scene_exact()
        };
        if let Some((l, s)) = scene {
            return Some(format!(
                "link '{}' touches scene shape '{}'",
                links[l].name, self.scene[s].shape.name
            ));
        }
        let self_pair = if padded {
            self.self_spheres()
        } else {
            self.self_exact()
        };
        if let Some((a, b)) = self_pair {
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
        self.path_valid_exact_until(path, None) == Some(true)
    }

    /// [`Checker::path_valid_exact`] that gives up (`None`) once `deadline` has passed,
    /// checked between edges.
    pub fn path_valid_exact_until(
        &mut self,
        path: &[Vec<f64>],
        deadline: Option<Instant>,
    ) -> Option<bool> {
        let Some(first) = path.first() else {
            return Some(false);
        };
        if !self.valid_exact(first) {
            return Some(false);
        }
        for w in path.windows(2) {
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return None;
            }
            if !self.edge_valid(&w[0], &w[1], true) {
                return Some(false);
            }
        }
        Some(true)
    }
}

/// Per link, the joint-vector slots that move it (bit `s` for slot `s`; mimic joints count
/// for their leader), and whether the model has mimic joints; `None` past 64 slots.
fn slot_influence(model: &RobotModel) -> Option<(Vec<u64>, bool)> {
    if model.dof() > 64 {
        return None;
    }
    let joints = model.joints();
    let slot_of = |k: usize| {
        let leader = joints[k].mimic.map(|m| m.leader).unwrap_or(k);
        model.independent.iter().position(|&j| j == leader)
    };
    let mut out = vec![0u64; model.links().len()];
    for (l, slot_mask) in out.iter_mut().enumerate() {
        let mut link = l;
        while let Some(k) = model.links()[link].parent_joint {
            if joints[k].kind.is_movable()
                && let Some(s) = slot_of(k)
            {
                *slot_mask |= 1 << s;
            }
            link = joints[k].parent;
        }
    }
    Some((out, joints.iter().any(|j| j.mimic.is_some())))
}

/// The slots that move link `b` relative to link `a` (`None` when there are none or the
/// influence is unknown). Slots on the common root path move both links rigidly and can
/// stay fixed. In a chain (one link an ancestor of the other) without mimic joints they are
/// exactly the slots in both masks; otherwise every slot that moves either link counts.
fn relative_slots(
    fk: &FastFk,
    influence: &Option<(Vec<u64>, bool)>,
    a: usize,
    b: usize,
) -> Option<Vec<usize>> {
    let (influence, mimic) = influence.as_ref()?;
    let (ia, ib) = (influence[a], influence[b]);
    let ancestor = |up: usize, down: usize| {
        let mut l = down;
        loop {
            if l == up {
                return true;
            }
            match fk.parent(l) {
                Some(p) => l = p,
                None => return false,
            }
        }
    };
    let serial = !mimic && (ancestor(a, b) || ancestor(b, a));
    let relevant = if serial { ia ^ ib } else { ia | ib };
    let slots: Vec<usize> = (0..64).filter(|s| relevant & (1 << s) != 0).collect();
    (!slots.is_empty()).then_some(slots)
}

/// Most boxes one pair's proof may visit, and all pairs together (bounds the planner's
/// construction time to a few milliseconds; pairs past the total budget stay in the test).
const NEVER_WITHIN_NODES: usize = 6000;
const NEVER_WITHIN_TOTAL: usize = 24_000;

/// Whether links `a` and `b` are farther apart than `gap` in every configuration within
/// `bounds`, proven by branch and bound over the slots that move one link relative to the
/// other (at most 3; a slot moving both rigidly, on their common root path, changes
/// nothing): a box of slot values with centre `q` and half widths `w_s` is settled when the
/// cheap bounds at `q` are apart by `gap + sum_s w_s (r_as + r_bs)` (`r_as`, `r_bs` the
/// links' own motion radii, which bound how far any of their points moves), else it is
/// split along its widest slot. `false` when unproven (a contact found, or the node budget spent).
#[allow(clippy::too_many_arguments)]
fn never_within(
    budget: &mut usize,
    fk: &FastFk,
    bounds: &(Vec<f64>, Vec<f64>),
    (radii_a, radii_b): (&[f64], &[f64]),
    influence: &Option<(Vec<u64>, bool)>,
    (a, b): (usize, usize),
    (pa, pb): (&[ShapeProxy], &[ShapeProxy]),
    gap: f32,
    poses: &mut [Affine32],
) -> bool {
    if pa.is_empty() || pb.is_empty() {
        return false;
    }
    let Some(slots) = relative_slots(fk, influence, a, b) else {
        return false;
    };
    if slots.len() > 3 {
        return false;
    }
    // Relative motion: the motions of both links add up.
    let radii: Vec<f64> = radii_a.iter().zip(radii_b).map(|(x, y)| x + y).collect();
    let (lower, upper) = bounds;
    let mut q: Vec<f64> = lower
        .iter()
        .zip(upper)
        .map(|(l, u)| 0.5 * (l + u))
        .collect();
    let mut stack: Vec<Vec<(f64, f64)>> =
        vec![slots.iter().map(|&s| (lower[s], upper[s])).collect()];
    let mut nodes = 0;
    let mut wa = vec![WorldProxy::default(); pa.len()];
    let mut wb = vec![WorldProxy::default(); pb.len()];
    while let Some(cell) = stack.pop() {
        nodes += 1;
        if nodes > NEVER_WITHIN_NODES || *budget == 0 {
            return false;
        }
        *budget -= 1;
        let mut slack = 0.0f64;
        for (&s, &(lo, hi)) in slots.iter().zip(&cell) {
            q[s] = 0.5 * (lo + hi);
            slack += 0.5 * (hi - lo) * radii[s];
        }
        if !fk.poses(&q, poses) {
            return false;
        }
        for (w, p) in wa.iter_mut().zip(pa) {
            *w = p.place(&poses[a]);
        }
        for (w, p) in wb.iter_mut().zip(pb) {
            *w = p.place(&poses[b]);
        }
        let need = gap + slack as f32;
        let settled = wa.iter().all(|x| wb.iter().all(|y| apart(x, y, need)));
        if settled {
            continue;
        }
        if wa
            .iter()
            .any(|x| wb.iter().any(|y| surely_within(x, y, gap)))
        {
            return false;
        }
        // Split the slot whose half width moves the links most.
        let widest = (0..slots.len())
            .max_by(|&i, &j| {
                let wi = (cell[i].1 - cell[i].0) * radii[slots[i]];
                let wj = (cell[j].1 - cell[j].0) * radii[slots[j]];
                wi.total_cmp(&wj)
            })
            .expect("at least one slot");
        let (lo, hi) = cell[widest];
        let mid = 0.5 * (lo + hi);
        let mut left = cell.clone();
        left[widest].1 = mid;
        let mut right = cell;
        right[widest].0 = mid;
        stack.push(left);
        stack.push(right);
    }
    true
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

    /// The scene's lane test answers as the one-sphere test, lane by lane: boxes turned and
    /// not, a cylinder (its AABB), spheres across the boxes' faces and edges, empty lanes.
    #[test]
    fn lanes_meet_as_sphere_meets() {
        use crate::math::pose_from_xyz_rpy;
        use parry3d::shape::{Cuboid, Cylinder, SharedShape};
        let model = crate::planning::test_support::arm();
        let config = CheckerConfig {
            scene_margin: 0.01,
            ..Default::default()
        };
        let mut checker = Checker::new(model.into(), &DisabledPairs::none(), config).unwrap();
        let shape = |name: &str, xyz: [f64; 3], rpy: [f64; 3], s: SharedShape| SceneShape {
            name: name.into(),
            pose: pose_from_xyz_rpy(xyz, rpy),
            shape: s,
        };
        let cuboid = || SharedShape::new(Cuboid::new(parry3d::math::Vec3::new(0.2, 0.1, 0.05)));
        checker.set_scene(&[
            shape("level", [0.3, 0.0, 0.2], [0.0; 3], cuboid()),
            shape("turned", [0.0, 0.3, 0.4], [0.4, -0.3, 1.1], cuboid()),
            shape(
                "cylinder",
                [-0.2, -0.2, 0.3],
                [0.2, 0.0, 0.5],
                SharedShape::new(Cylinder::new(0.1, 0.05)),
            ),
        ]);
        let mut rng = crate::planning::Rng::new(4);
        let mut hits = [0usize; 2];
        for _ in 0..20_000 {
            let mut lanes: BoundLanes = [
                [FAR_LANE; LINK_LANES],
                [FAR_LANE; LINK_LANES],
                [FAR_LANE; LINK_LANES],
                [0.0; LINK_LANES],
            ];
            let filled = rng.below(LINK_LANES + 1);
            let spheres: Vec<([f32; 3], f32)> = (0..filled)
                .map(|_| {
                    let c = [0, 1, 2].map(|_| rng.uniform(-0.6, 0.8) as f32);
                    (c, rng.uniform(0.0, 0.3) as f32)
                })
                .collect();
            for (k, &(c, r)) in spheres.iter().enumerate() {
                (lanes[0][k], lanes[1][k], lanes[2][k], lanes[3][k]) = (c[0], c[1], c[2], r);
            }
            for scene in &checker.scene {
                let bits = scene.lanes_meet(&lanes);
                for k in 0..LINK_LANES {
                    let want = spheres
                        .get(k)
                        .is_some_and(|&(c, r)| scene.sphere_meets(c, r));
                    assert_eq!(
                        bits >> k & 1 == 1,
                        want,
                        "lane {k} of {filled}, {}",
                        scene.shape.name
                    );
                    hits[want as usize] += 1;
                }
            }
        }
        assert!(hits[1] > 10_000 && hits[0] > 10_000, "{hits:?}");
    }
}
