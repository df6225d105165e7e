//! Configuration and edge validity: the robot (as spheres, then exact shapes where spheres
//! say "maybe") against static scene shapes, against itself (SRDF pairs), and against the
//! obstacle points inflated by their clearance and predicted motion.
//!
//! Two levels:
//! - [`Checker::valid`], the planning check: spheres grown by half the edge resolution
//!   against the points grid (the moving links' bounding spheres first against the points'
//!   box, eight at a time); for the scene and self-collision pairs whose spheres come
//!   close, the links' capsules (self pairs; each holds all of its link's shapes), then the
//!   cheap `f32` shape bounds of [`crate::bounds::proxy`] (boxes, capsules,
//!   cylinders: "surely apart" or "surely in contact"), mesh hulls against scene boxes by
//!   their extreme vertices and the boolean GJK (`hull_pairs.rs`), parry only where they
//!   cannot tell (with the same padding). Self pairs proven apart in every configuration
//!   within the joint limits are left out; pairs moved by at most two joints, and links
//!   moved by at most two joints against a scene box (a pan joint over a floor wide enough
//!   for its turn does not count), read a table of answers proven once
//!   ([`super::pair_table`]). Conservative where the cheap bounds decide: it may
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
//!
//! | file | owns |
//! | --- | --- |
//! | `mod.rs` | the [`Checker`], the current configuration's placement, the planning check |
//! | [`config`] | [`CheckerConfig`] |
//! | `build.rs` | construction: flat spheres, shape bounds, planning pairs and their tables |
//! | `proofs.rs` | which joints move which links; pairs that never come within the gap |
//! | `self_pairs.rs` | the robot against itself |
//! | `hull_pairs.rs` | mesh links' proofs before parry (last separating axis, boolean GJK; hulls against boxes) |
//! | `scene.rs` | the robot against the static scene, and its boxes' tables |
//! | `points.rs` | the robot against the obstacle points |
//! | `exact.rs` | the validation check and the explanation of a failure |
//! | `edges.rs` | edges and paths, bisection order |

use std::sync::Arc;

use crate::bounds::proxy::{Capsule, ShapeProxy, WorldProxy};
use crate::math::Pose;
use crate::robot::RobotModel;

use super::fast_fk::{Affine32, FastFk};
use super::obstacles::ObstacleGrid;
use super::pair_table::PairTable;
use super::spheres::SphereModel;

mod build;
pub mod config;
mod edges;
mod exact;
mod hull_pairs;
mod points;
mod proofs;
mod scene;
mod self_pairs;

pub use config::CheckerConfig;

use hull_pairs::HullPairs;
use scene::{BoundLanes, LINK_LANES, PlacedScene};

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
    motion_radii: Vec<f64>,
    /// The robot as flat fine spheres.
    fine: FineSpheres,
    /// Self-collision: the pairs, their tables and the shapes' cheap bounds.
    pairs: SelfPairSet,
    /// The links that never move and what is known of them.
    fixed: FixedLinks,
    scene: Vec<PlacedScene>,
    grid: ObstacleGrid,
    /// The planning test that failed last runs first in the next check (obstacles come in
    /// runs: a cloud beside the base fails every configuration on the points).
    lead: Test,
    /// Half the edge resolution: every planning test's padding.
    pad: f32,
    /// Subtracted from every point's inflation (start tolerance; 0 otherwise).
    point_relief: f32,
    /// The current configuration's placements (scratch: no allocation per check).
    at: Placement,
    /// Configurations checked since the last reset (planning and exact).
    pub checks: u64,
}

/// Flat fine spheres, link by link (SoA): link, centre (link frame), planning radius
/// (radius + padding + [`FK_SLACK`](crate::planning::fast_fk::FK_SLACK)), exact radius
/// (radius + slack).
#[derive(Clone)]
struct FineSpheres {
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
    /// The links with a bounding sphere: link, centre, radius, and for a moving link its
    /// lane in `Placement::bound_lanes` (the one pass of `update` that places them).
    bounded: Vec<(usize, [f32; 3], f32, Option<usize>)>,
    /// The link of each lane of `Placement::bound_lanes`.
    lane_link: Vec<usize>,
}

/// The self-collision pairs and what settles them.
#[derive(Clone)]
struct SelfPairSet {
    /// Self-collision pairs (SRDF and adjacency removed) with spheres on both sides: all of
    /// them for the exact test, less those proven apart everywhere within the joint limits
    /// ([`proofs::never_within`]) for the planning test.
    sphere_pairs: Vec<(usize, usize)>,
    plan_pairs: Vec<(usize, usize)>,
    /// Per planning pair: its table of precomputed answers, for pairs moved by at most two
    /// joints ([`PairTable`]).
    plan_tables: Vec<Option<PairTable>>,
    /// Per shape (link by link, in the links' shape order): the cheap `f32` bounds that
    /// settle most self-collision pairs before parry; `link_proxies[l]` is link `l`'s run.
    proxies: Vec<ShapeProxy>,
    link_proxies: Vec<std::ops::Range<usize>>,
    /// Per link: a capsule holding all its shapes (link frame; [`link_capsule`]), the self
    /// test's step before the shapes' bounds are placed.
    ///
    /// [`link_capsule`]: crate::bounds::proxy::link_capsule
    link_capsule: Vec<Option<Capsule>>,
    /// Hull pairs' last certificates (mesh links; [`HullPairs`]).
    hull_pairs: HullPairs,
}

/// The links that never move.
#[derive(Clone)]
struct FixedLinks {
    /// Per link: whether a movable joint lies between it and the root.
    moves: Vec<bool>,
    /// A contact of a link that never moves with the scene (then every configuration fails).
    static_contact: Option<(usize, usize)>,
    /// The fine spheres of the links that never move (index, world centre), and whether one
    /// of them is within the points' inflation (less the relief): then every configuration
    /// fails the planning check, which answers at once (an obstacle beside the base).
    static_spheres: Vec<(usize, [f32; 3])>,
    static_point_contact: bool,
}

/// Everything placed for the current configuration, computed on first use per link.
#[derive(Clone)]
struct Placement {
    pose32: Vec<Affine32>,
    /// World sphere centres are computed per link on first use: `link_stamp[l] == stamp`
    /// when link `l`'s run of `wx`/`wy`/`wz` belongs to the current configuration (most
    /// checks never look at most links' fine spheres).
    stamp: u32,
    link_stamp: Vec<u32>,
    wx: Vec<f32>,
    wy: Vec<f32>,
    wz: Vec<f32>,
    /// The bounding spheres placed (by `update`: every test starts with them, several
    /// times per link), as structure of arrays (x, y, z, radius; a link without spheres far
    /// away with radius 0), the self test's first pass over all its pairs.
    bounding_soa: [Vec<f32>; 4],
    /// The same for the moving links, as lane blocks (the scene test's first step; the
    /// link of each lane in `FineSpheres::lane_link`).
    bound_lanes: Vec<BoundLanes>,
    /// The proxies placed, per link on first use (as the spheres: `proxy_stamp[l] ==
    /// stamp`).
    world_proxies: Vec<WorldProxy>,
    proxy_stamp: Vec<u32>,
    /// `f64` link poses for the exact tests, computed on demand from `q_cur`.
    poses: Vec<Pose>,
    poses_fresh: bool,
    q_cur: Vec<f64>,
    q_tmp: Vec<f64>,
    /// The self pairs the cheap tests left open in this check (planning pair index, shape
    /// pairs), and the planning pair whose exact test failed last.
    open_pairs: Vec<(usize, u64)>,
    last_failed_pair: usize,
}

impl std::fmt::Debug for Checker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checker")
            .field("robot", &self.model.name())
            .field("spheres", &self.fine.sphere_radius.len())
            .field("scene", &self.scene.len())
            .field("points", &self.grid.len())
            .finish_non_exhaustive()
    }
}

impl Checker {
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

    /// `f32` link poses and world sphere centres for `q` (the `f64` poses are computed
    /// later, only if an exact test needs them).
    #[inline]
    fn update(&mut self, q: &[f64]) -> bool {
        if !self.fk.poses(q, &mut self.at.pose32) {
            return false;
        }
        self.at.q_cur.copy_from_slice(q);
        self.at.poses_fresh = false;
        let [x, y, z, radius] = &mut self.at.bounding_soa;
        for &(l, c, r, lane) in &self.fine.bounded {
            let c = self.at.pose32[l].apply(c);
            (x[l], y[l], z[l], radius[l]) = (c[0], c[1], c[2], r);
            if let Some(lane) = lane {
                let (lanes, k) = (
                    &mut self.at.bound_lanes[lane / LINK_LANES],
                    lane % LINK_LANES,
                );
                (lanes[0][k], lanes[1][k], lanes[2][k], lanes[3][k]) = (c[0], c[1], c[2], r);
            }
        }
        self.at.stamp = self.at.stamp.wrapping_add(1);
        if self.at.stamp == 0 {
            self.at.link_stamp.fill(0);
            self.at.proxy_stamp.fill(0);
            self.at.stamp = 1;
        }
        true
    }

    /// World centres of link `l`'s fine spheres for the current configuration.
    #[inline]
    fn ensure_link(&mut self, l: usize) {
        if self.at.link_stamp[l] == self.at.stamp {
            return;
        }
        self.at.link_stamp[l] = self.at.stamp;
        let p = &self.at.pose32[l];
        let r = &p.r;
        for i in self.fine.link_range[l].clone() {
            let (x, y, z) = (self.fine.lx[i], self.fine.ly[i], self.fine.lz[i]);
            self.at.wx[i] = r[0] * x + r[1] * y + r[2] * z + p.t[0];
            self.at.wy[i] = r[3] * x + r[4] * y + r[5] * z + p.t[1];
            self.at.wz[i] = r[6] * x + r[7] * y + r[8] * z + p.t[2];
        }
    }

    /// Link `l`'s proxies placed for the current configuration.
    #[inline]
    fn ensure_proxies(&mut self, l: usize) {
        if self.at.proxy_stamp[l] == self.at.stamp {
            return;
        }
        self.at.proxy_stamp[l] = self.at.stamp;
        for i in self.pairs.link_proxies[l].clone() {
            self.at.world_proxies[i] = self.pairs.proxies[i].place(&self.at.pose32[l]);
        }
    }

    /// Every link's world sphere centres (for the rare paths that scan them all).
    fn ensure_all_links(&mut self) {
        for l in 0..self.fine.link_range.len() {
            self.ensure_link(l);
        }
    }

    fn ensure_poses(&mut self) {
        if !self.at.poses_fresh {
            // The length was checked by `update`.
            let _ = self.model.forward_kinematics_from(
                &self.config.base,
                &self.at.q_cur,
                &mut self.at.poses,
            );
            self.at.poses_fresh = true;
        }
    }

    #[inline]
    fn world(&self, i: usize) -> [f32; 3] {
        [self.at.wx[i], self.at.wy[i], self.at.wz[i]]
    }

    #[inline]
    fn bounding_world(&self, l: usize) -> Option<([f32; 3], f32)> {
        let [x, y, z, _] = &self.at.bounding_soa;
        self.fine.link_bounding[l].map(|(_, r)| ([x[l], y[l], z[l]], r))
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
        if self.fixed.static_point_contact || !self.update(q) {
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
}
