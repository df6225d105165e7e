//! The robot against the static scene shapes: bounding spheres as lanes against each shape,
//! then the fine spheres, the cheap bounds of the links against scene boxes, and parry.

use crate::math::parry_seam::from_parry_vec;
use parry3d::query;

use crate::bounds::proxy::{Inner, WorldProxy, apart};
use crate::collision::SceneShape;
use crate::math::parry_seam::to_parry_pose;
use crate::robot::JointKind;

use super::Checker;
use super::hull_pairs::BoxView;
use crate::planning::fast_fk::Affine32;
use crate::planning::pair_table::{Cell, PairTable, Partner, TableInputs};

/// A scene shape with its parry pose and world AABB (grown by the margin).
#[derive(Clone)]
pub(super) struct PlacedScene {
    pub(super) shape: SceneShape,
    pub(super) pose: parry3d::math::Pose,
    pub(super) lo: [f32; 3],
    pub(super) hi: [f32; 3],
    /// For boxes: the world-to-box transform and half extents grown by the margin, in
    /// `f32`, for an exact sphere-box test (boxes are most of a cell: floors, tables,
    /// fences). Where a sphere meets a box, the link's cheap shape bounds against the box
    /// (`proxy`, not grown) decide; other shapes get the exact parry test where a sphere
    /// meets their AABB.
    pub(super) cuboid: Option<(Affine32, [f32; 3])>,
    pub(super) proxy: Option<WorldProxy>,
    /// For boxes: the box (not grown) for mesh links' hulls before parry
    /// (`HullPairs::certify_box`).
    pub(super) view: Option<BoxView>,
    /// For boxes, per link moved by at most two joints: the planning test's answers over
    /// those joints ([`PairTable`] against the box); `None` for other links and shapes.
    pub(super) tables: Vec<Option<PairTable>>,
}

/// Most proof nodes of one scene table, and of all of a scene's tables together: the UR5's
/// upper arm against a pillar spends one table's (most of the 3.4 ms of the UR5's
/// "set_scene" bench in `benches/planning.rs`), and a cell of many boxes stops building
/// tables after a few (boxes past the total keep the plain test).
const SCENE_TABLE_NODES: usize = 10_000;
const SCENE_TABLES_TOTAL: usize = 60_000;

/// Links per lane block of the scene's first test.
pub(super) const LINK_LANES: usize = 8;

/// Where a lane holds no moving link: far from everything (and finite, so that its
/// squares stay finite).
pub(super) const FAR_LANE: f32 = 1e18;

/// The bounding spheres of up to [`LINK_LANES`] links as lanes: x, y, z, radius.
pub(super) type BoundLanes = [[f32; LINK_LANES]; 4];

impl PlacedScene {
    /// Which lanes' spheres may meet the shape, as bits: [`PlacedScene::sphere_meets`] for
    /// a block of links at once, with the same operations in the same order (so the same
    /// answers), written lane-wise for the compiler to vectorize.
    #[inline]
    pub(super) fn lanes_meet(&self, lanes: &BoundLanes) -> u32 {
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
    pub(super) fn sphere_meets(&self, c: [f32; 3], r: f32) -> bool {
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

impl Checker {
    /// Replaces the static scene shapes, and proves the boxes' tables for the links moved by
    /// at most two joints (within a fixed node budget; a floor and a pillar took 3.4 ms for
    /// the UR5 and 0.11 ms for the Panda on the 2-core VM, criterion bench `planning`,
    /// "set_scene"; a scene is set once, not per frame).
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
                let view = s.shape.as_cuboid().and_then(|c| {
                    let h = from_parry_vec(c.half_extents);
                    BoxView::new(
                        Affine32::from_pose(&s.pose),
                        [h.x as f32, h.y as f32, h.z as f32],
                    )
                });
                PlacedScene {
                    shape: s.clone(),
                    pose,
                    lo: [aabb.mins.x - grow, aabb.mins.y - grow, aabb.mins.z - grow],
                    hi: [aabb.maxs.x + grow, aabb.maxs.y + grow, aabb.maxs.z + grow],
                    cuboid,
                    proxy,
                    view,
                    tables: Vec::new(),
                }
            })
            .collect();
        self.build_scene_tables();
        // Links that never move (the base) are not tested against the scene: they meet it
        // the same way in every configuration, usually because the robot stands on it, and
        // no path can change that.
        self.fixed.static_contact = None;
    }

    /// The scene boxes' tables: per box, per moving link whose pose depends on at most two
    /// joint slots, its planning test's answers over those slots (proven from the cheap
    /// bounds with the gap of [`Checker::link_meets_scene`], margin plus padding, as the
    /// self pairs' tables are).
    fn build_scene_tables(&mut self) {
        let model = self.model.clone();
        let bounds = crate::planning::ik::sampling_bounds(&model);
        let gap = self.config.scene_margin as f32 + self.pad;
        let mut budget = SCENE_TABLES_TOTAL;
        for si in 0..self.scene.len() {
            let s = &self.scene[si];
            let tables = (0..model.links().len())
                .map(|l| {
                    if budget == 0 {
                        return None;
                    }
                    let (boxed, view) = (s.proxy?, s.view.as_ref()?);
                    let first = self.pairs.link_proxies[l].start;
                    let proxies = &self.pairs.proxies[self.pairs.link_proxies[l].clone()];
                    if !self.fixed.moves[l] || self.fine.link_bounding[l].is_none() {
                        return None;
                    }
                    let mut slots = super::proofs::relative_slots(&model, 0, l)?;
                    let radii = self.spheres.link_motion_radii(&model, l);
                    if slots.len() == 2 {
                        // A slot that only turns the link about the box's own axis, over a
                        // box wide enough for the whole turn (the pan joint over a floor or
                        // a table), changes nothing: the table spans the other slot.
                        slots.retain(|&k| !self.turn_keeps_distance(si, l, k, radii[k], gap));
                    }
                    // Mesh links: their hulls where the cheap bounds cannot tell.
                    let hulls = &self.pairs.hull_pairs;
                    let refine = |poses: &[Affine32], motion: f32| {
                        let mut free = true;
                        for k in 0..proxies.len() {
                            match hulls.certify_box_moved(first + k, &poses[l], view, gap, motion) {
                                Some(true) => return Cell::Hit,
                                Some(false) => {}
                                None => free = false,
                            }
                        }
                        if free { Cell::Free } else { Cell::Unknown }
                    };
                    let table = PairTable::build(&TableInputs {
                        fk: &self.fk,
                        link: (l, proxies),
                        partner: Partner::Fixed(std::slice::from_ref(&boxed)),
                        radii: &radii,
                        slots: &slots,
                        bounds: &bounds,
                        gap,
                        refine: (slots.len() == 1).then_some(&refine as _),
                        max_nodes: SCENE_TABLE_NODES.min(budget),
                    })?;
                    budget = budget.saturating_sub(table.nodes());
                    Some(table)
                })
                .collect();
            self.scene[si].tables = tables;
        }
    }

    /// Whether joint slot `k` moves link `l` only by turning it about an axis fixed in the
    /// world and parallel to an axis of scene box `si`, with every point of the link (at
    /// most `reach` from the joint's origin) staying over the box's face across that axis
    /// (`gap` within): then the slot changes none of the link's distances to the box.
    fn turn_keeps_distance(&self, si: usize, l: usize, k: usize, reach: f64, gap: f32) -> bool {
        let model = &self.model;
        let (joints, links) = (model.joints(), model.links());
        let Some(half) = self.scene[si]
            .shape
            .shape
            .as_cuboid()
            .map(|c| c.half_extents)
        else {
            return false;
        };
        // The one joint on the link's chain that the slot drives.
        let slot_of = |j: usize| {
            let leader = joints[j].mimic.map(|m| m.leader).unwrap_or(j);
            model.independent.iter().position(|&i| i == leader)
        };
        let mut driving = Vec::new();
        let mut link = l;
        while let Some(j) = links[link].parent_joint {
            if joints[j].kind.is_movable() && slot_of(j) == Some(k) {
                driving.push(j);
            }
            link = joints[j].parent;
        }
        let [j] = driving[..] else {
            return false;
        };
        let joint = &joints[j];
        if !matches!(joint.kind, JointKind::Revolute | JointKind::Continuous)
            || self.fixed.moves[joint.parent]
        {
            return false;
        }
        // The joint's frame in the world (its parent never moves: any configuration).
        let mut poses = model.pose_buffer();
        let q = vec![0.0; model.dof()];
        if model
            .forward_kinematics_from(&self.config.base, &q, &mut poses)
            .is_err()
        {
            return false;
        }
        let frame = poses[joint.parent] * joint.origin;
        let into_box = self.scene[si].shape.pose.inverse() * frame;
        let axis = into_box.rotation * joint.axis.into_inner();
        let centre = into_box.translation.vector;
        let half = [half.x as f64, half.y as f64, half.z as f64];
        let room = reach + gap as f64 + self.config.scene_margin;
        (0..3).any(|a| {
            axis[a].abs() >= 1.0 - 1e-12
                && (0..3).all(|b| b == a || centre[b].abs() + room <= half[b])
        })
    }

    /// The planning scene test: the first (link, scene index) whose padded spheres meet a
    /// shape and whose shapes are within margin + padding of it (boxes: the cheap bounds
    /// first; then the exact parry distance).
    pub(super) fn scene_spheres(&mut self) -> Option<(usize, usize)> {
        if self.fixed.static_contact.is_some() {
            return self.fixed.static_contact;
        }
        for si in 0..self.scene.len() {
            for block in 0..self.at.bound_lanes.len() {
                let mut bits = self.scene[si].lanes_meet(&self.at.bound_lanes[block]);
                while bits != 0 {
                    let l =
                        self.fine.lane_link[block * LINK_LANES + bits.trailing_zeros() as usize];
                    bits &= bits - 1;
                    if let Some(t) = self.scene[si].tables.get(l).and_then(Option::as_ref) {
                        match t.lookup(&self.at.q_cur) {
                            Cell::Free => continue,
                            Cell::Hit => return Some((l, si)),
                            Cell::Unknown => {}
                        }
                    }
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
    pub(super) fn link_meets_scene(&mut self, l: usize, si: usize) -> Option<(usize, usize)> {
        self.ensure_link(l);
        let s = &self.scene[si];
        let near = self.fine.link_range[l]
            .clone()
            .any(|i| s.sphere_meets(self.world(i), self.fine.sphere_radius[i]));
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
    pub(super) fn link_apart_from_box(&mut self, l: usize, si: usize, padded: bool) -> bool {
        let Some(bx) = self.scene[si].proxy else {
            return false;
        };
        self.ensure_proxies(l);
        let gap = self.config.scene_margin as f32 + if padded { self.pad } else { 0.0 };
        self.pairs.link_proxies[l]
            .clone()
            .all(|i| apart(&self.at.world_proxies[i], &bx, gap))
    }

    /// Exact test of link `l`'s shapes against scene shape `si` (`padded`: within the
    /// margin plus the padding; else within the margin): a mesh hull against a box by the
    /// hull proofs first (`HullPairs::certify_box`, exact up to the `f32` slack, as for the
    /// self pairs), parry for what they leave and for every other shape.
    pub(super) fn link_scene_exact(&mut self, l: usize, si: usize, padded: bool) -> bool {
        let margin = self.config.scene_margin + if padded { self.pad as f64 } else { 0.0 };
        let first = self.pairs.link_proxies[l].start;
        for k in 0..self.model.links()[l].shapes.len() {
            let s = &self.scene[si];
            if let Some(view) = &s.view
                && let Some(answer) = self.pairs.hull_pairs.certify_box(
                    first + k,
                    &self.at.pose32[l],
                    view,
                    margin as f32,
                )
            {
                if answer {
                    return true;
                }
                continue;
            }
            self.ensure_poses();
            let (s, shape) = (&self.scene[si], &self.model.links()[l].shapes[k]);
            let p = shape.parry_pose(&self.at.poses[l]);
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
    pub(super) fn scene_contact(
        &mut self,
        padded: bool,
        static_links: bool,
    ) -> Option<(usize, usize)> {
        for si in 0..self.scene.len() {
            for l in 0..self.fine.link_range.len() {
                if self.fixed.moves[l] == static_links {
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
                let near = self.fine.link_range[l]
                    .clone()
                    .any(|i| s.sphere_meets(self.world(i), self.fine.exact_radius[i] + pad));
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
    pub(super) fn scene_exact(&mut self) -> Option<(usize, usize)> {
        if self.fixed.static_contact.is_some() {
            return self.fixed.static_contact;
        }
        self.scene_contact(false, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::DisabledPairs;
    use crate::planning::checker::CheckerConfig;

    /// The scene's lane test answers as the one-sphere test, lane by lane: boxes turned and
    /// not, a cylinder (its AABB), spheres across the boxes' faces and edges, empty lanes.
    #[test]
    pub(super) fn lanes_meet_as_sphere_meets() {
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

    /// Mesh links against boxes, as the scene test settles them before parry
    /// (`HullPairs::certify_box`: the box's axes, the nearest vertex, segments through the
    /// box, the boolean GJK): on the UR5's and the Panda's hulls, against slabs, pillars and
    /// small boxes at random poses, every proof must agree with parry's distance (up to the
    /// slack and GJK's tolerance), and nearly every query must be settled without parry.
    #[test]
    fn mesh_links_against_boxes_answer_as_parry_on_the_real_robots() {
        use crate::math::pose_from_xyz_rpy;
        use crate::planning::test_support::vendored_model;
        const TOLERANCE: f32 = 1e-3;
        for urdf in [
            "ur_description/urdf/ur5_robot.urdf",
            "panda_description/urdf/panda.urdf",
        ] {
            let model = vendored_model(urdf);
            let mut checker = Checker::new(
                model.clone().into(),
                &DisabledPairs::none(),
                CheckerConfig::default(),
            )
            .unwrap();
            let mut rng = crate::planning::Rng::new(31);
            let mut poses = model.pose_buffer();
            let (mut settled, mut queries, mut close) = (0usize, 0usize, 0usize);
            for _ in 0..400 {
                let q: Vec<f64> = model
                    .independent_joints()
                    .map(|j| rng.uniform(j.limits.lower.max(-3.2), j.limits.upper.min(3.2)))
                    .collect();
                // A slab (a floor or a table top), a pillar, or a small box.
                let half = match rng.below(3) {
                    0 => [
                        rng.uniform(0.3, 1.0),
                        rng.uniform(0.3, 1.0),
                        rng.uniform(0.005, 0.06),
                    ],
                    1 => [
                        rng.uniform(0.02, 0.1),
                        rng.uniform(0.02, 0.1),
                        rng.uniform(0.2, 0.6),
                    ],
                    _ => [0, 1, 2].map(|_| rng.uniform(0.01, 0.15)),
                };
                let xyz = [0, 1, 2].map(|_| rng.uniform(-0.7, 0.7));
                let rpy = [0, 1, 2].map(|_| rng.uniform(-3.2, 3.2));
                let pose = pose_from_xyz_rpy(xyz, rpy);
                let gap = [0.0f32, 0.005, 0.02][rng.below(3)];
                let shape = parry3d::shape::SharedShape::cuboid(
                    half[0] as f32,
                    half[1] as f32,
                    half[2] as f32,
                );
                checker.set_scene(&[SceneShape {
                    name: "box".into(),
                    pose,
                    shape: shape.clone(),
                }]);
                assert!(checker.update(&q));
                model
                    .forward_kinematics_from(&checker.config.base, &q, &mut poses)
                    .unwrap();
                let parry_box = to_parry_pose(&pose);
                let view = checker.scene[0].view.clone().expect("a box has a view");
                for (l, link) in model.links().iter().enumerate() {
                    let first = checker.pairs.link_proxies[l].start;
                    for (k, s) in link.shapes.iter().enumerate() {
                        let Some(answer) = checker.pairs.hull_pairs.certify_box(
                            first + k,
                            &checker.at.pose32[l],
                            &view,
                            gap,
                        ) else {
                            queries += s.hull.is_some() as usize;
                            continue;
                        };
                        queries += 1;
                        settled += 1;
                        close += answer as usize;
                        let distance = parry3d::query::distance(
                            &s.parry_pose(&poses[l]),
                            s.shape.as_ref(),
                            &parry_box,
                            shape.as_ref(),
                        )
                        .unwrap()
                        .distance;
                        assert!(
                            if answer {
                                distance <= gap + TOLERANCE
                            } else {
                                distance > gap - TOLERANCE
                            },
                            "{urdf}: link {} at {q:?}, box {half:?} at {xyz:?} {rpy:?}: \
                             answered {answer} for gap {gap}, parry's distance {distance}",
                            link.name
                        );
                    }
                }
            }
            eprintln!("{urdf}: {settled} of {queries} hull-box queries settled, {close} close");
            assert!(
                close > 100 && settled - close > 100,
                "{urdf}: both answers occur"
            );
            assert!(
                settled as f64 >= 0.97 * queries as f64,
                "{urdf}: only {settled} of {queries} settled without parry"
            );
        }
    }

    /// The segment-box test against dense samples of the segment.
    #[test]
    fn segment_meets_box_as_its_samples() {
        use crate::bounds::hull_pair::segment_meets_box;
        let mut rng = crate::planning::Rng::new(8);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..20_000 {
            let half = [0, 1, 2].map(|_| rng.uniform(0.05, 0.5) as f32);
            let p = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0) as f32);
            let q = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0) as f32);
            let inside = |t: f32| (0..3).all(|a| (p[a] + t * (q[a] - p[a])).abs() <= half[a]);
            let sampled = (0..=2000).any(|i| inside(i as f32 / 2000.0));
            let answer = segment_meets_box(p, q, half);
            // A sample inside is a meeting; a meeting the samples miss only grazes the box.
            if sampled {
                assert!(answer, "{p:?} {q:?} {half:?}");
                hits += 1;
            } else if answer {
                let grown = half.map(|h| h + 2e-3);
                let near = (0..=2000).any(|i| {
                    let t = i as f32 / 2000.0;
                    (0..3).all(|a| (p[a] + t * (q[a] - p[a])).abs() <= grown[a])
                });
                assert!(near, "{p:?} {q:?} {half:?}");
            } else {
                misses += 1;
            }
        }
        assert!(hits > 1000 && misses > 1000, "{hits} {misses}");
    }

    /// The scene tables change no answer: on the UR5 and the Panda over a floor under the
    /// robot (the pan joint's turn is dropped from their tables), a pillar and a tilted box,
    /// the planning check with the tables answers as without them at random configurations.
    #[test]
    fn scene_tables_change_no_planning_answer_on_the_real_robots() {
        use crate::math::pose_from_xyz_rpy;
        use crate::planning::test_support::vendored_model;
        let cuboid = |name: &str, xyz: [f64; 3], rpy: [f64; 3], h: [f32; 3]| SceneShape {
            name: name.into(),
            pose: pose_from_xyz_rpy(xyz, rpy),
            shape: parry3d::shape::SharedShape::cuboid(h[0], h[1], h[2]),
        };
        let scene = [
            cuboid("floor", [0.0, 0.0, -0.06], [0.0; 3], [2.0, 2.0, 0.05]),
            cuboid(
                "pillar",
                [0.5, 0.1, 0.3],
                [0.0, 0.0, 0.4],
                [0.06, 0.08, 0.3],
            ),
            cuboid(
                "tilted",
                [-0.2, 0.45, 0.5],
                [0.5, -0.3, 0.2],
                [0.15, 0.1, 0.05],
            ),
        ];
        let robots = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/robots/example-robot-data/robots");
        for (urdf, srdf) in [
            (
                "ur_description/urdf/ur5_robot.urdf",
                "ur_description/srdf/ur5.srdf",
            ),
            (
                "panda_description/urdf/panda.urdf",
                "panda_description/srdf/panda.srdf",
            ),
        ] {
            let model = vendored_model(urdf);
            let pairs = DisabledPairs::from_srdf_file(&robots.join(srdf), &model).unwrap();
            let mut with =
                Checker::new(model.clone().into(), &pairs, CheckerConfig::default()).unwrap();
            with.set_scene(&scene);
            let tables: usize = with
                .scene
                .iter()
                .map(|s| s.tables.iter().flatten().count())
                .sum();
            assert!(tables >= 4, "{urdf}: {tables} scene tables");
            let mut without = with.clone();
            for s in &mut without.scene {
                s.tables.clear();
            }
            let mut rng = crate::planning::Rng::new(77);
            let (mut valid, mut scene_fails) = (0, 0);
            for _ in 0..4000 {
                let q: Vec<f64> = model
                    .independent_joints()
                    .map(|j| rng.uniform(j.limits.lower.max(-3.2), j.limits.upper.min(3.2)))
                    .collect();
                with.update(&q);
                without.update(&q);
                let (a, b) = (with.scene_spheres(), without.scene_spheres());
                assert_eq!(a.is_some(), b.is_some(), "{urdf} at {q:?}: {a:?} vs {b:?}");
                scene_fails += a.is_some() as usize;
                let ok = with.valid(&q);
                assert_eq!(ok, without.valid(&q), "{urdf} at {q:?}");
                valid += ok as usize;
            }
            assert!(
                scene_fails > 200 && valid > 200,
                "{urdf}: {scene_fails} scene failures, {valid} valid"
            );
        }
    }

    /// A cell of many boxes: the tables stop at the total budget (the planner's construction
    /// stays bounded), the boxes past it keep the plain test.
    #[test]
    fn scene_tables_keep_to_their_total_budget() {
        use crate::math::pose_from_xyz_rpy;
        use crate::planning::test_support::vendored_model;
        let model = vendored_model("ur_description/urdf/ur5_robot.urdf");
        let mut checker = Checker::new(
            model.into(),
            &DisabledPairs::none(),
            CheckerConfig::default(),
        )
        .unwrap();
        let pillars: Vec<SceneShape> = (0..40)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 40.0;
                SceneShape {
                    name: format!("pillar {i}"),
                    pose: pose_from_xyz_rpy([0.45 * a.cos(), 0.45 * a.sin(), 0.3], [0.0, 0.0, a]),
                    shape: parry3d::shape::SharedShape::cuboid(0.03, 0.03, 0.3),
                }
            })
            .collect();
        checker.set_scene(&pillars);
        let tables: Vec<usize> = checker
            .scene
            .iter()
            .map(|s| s.tables.iter().flatten().map(PairTable::nodes).sum())
            .collect();
        let total: usize = tables.iter().sum();
        assert!(total <= SCENE_TABLES_TOTAL, "{total} nodes");
        assert!(tables[0] > 0, "the first boxes get tables");
        assert_eq!(
            *tables.last().unwrap(),
            0,
            "the last boxes get none: {tables:?}"
        );
    }
}
