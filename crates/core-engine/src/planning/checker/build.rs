//! Building a checker: the spheres as flat arrays, the shapes' cheap bounds, the planning
//! pairs (less those proven apart everywhere) and their tables.

use std::sync::Arc;

use crate::bounds::proxy::{ShapeProxy, WorldProxy, link_capsule};
use crate::collision::{DisabledPairs, RobotCollider};
use crate::error::Result;
use crate::planning::fast_fk::{Affine32, FK_SLACK, FastFk};
use crate::planning::obstacles::ObstacleGrid;
use crate::planning::pair_table::{PairTable, Partner, TableInputs};
use crate::planning::spheres::SphereModel;
use crate::robot::RobotModel;

use super::hull_pairs::HullPairs;
use super::proofs::{NEVER_WITHIN_TOTAL, never_within, relative_slots};
use super::scene::{FAR_LANE, LINK_LANES};
use super::{Checker, CheckerConfig, FineSpheres, FixedLinks, Placement, SelfPairSet, Test};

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
        let pad = (config.edge_resolution * 0.5) as f32;
        let mut fine = FineSpheres::new(&spheres, pad);
        let fk = FastFk::new(&model, &config.base);
        let pairs = SelfPairSet::new(&model, disabled, &spheres, &fine, &fk, pad);
        let fixed = FixedLinks::new(&model, &fine, &fk);
        // The moving links take the scene test's lanes in order, without gaps.
        for l in 0..fine.link_bounding.len() {
            if let Some((c, r)) = fine.link_bounding[l] {
                let lane = fixed.moves[l].then_some(fine.lane_link.len());
                if lane.is_some() {
                    fine.lane_link.push(l);
                }
                fine.bounded.push((l, c, r, lane));
            }
        }
        let at = Placement::new(&model, &fine, pairs.proxies.len(), pairs.plan_pairs.len());
        Ok(Self {
            fk,
            pairs,
            fine,
            fixed,
            model,
            config,
            spheres,
            motion_radii,
            scene: Vec::new(),
            lead: Test::SelfPairs,
            grid: ObstacleGrid::empty(),
            pad,
            point_relief: 0.0,
            at,
            checks: 0,
        })
    }
}

impl FineSpheres {
    /// The sphere model as flat arrays, radii grown by the padding and the `f32` slack.
    fn new(spheres: &SphereModel, pad: f32) -> Self {
        let mut fine = Self {
            sphere_link: Vec::new(),
            lx: Vec::new(),
            ly: Vec::new(),
            lz: Vec::new(),
            sphere_radius: Vec::new(),
            exact_radius: Vec::new(),
            link_range: Vec::new(),
            link_bounding: Vec::new(),
            bounded: Vec::new(),
            lane_link: Vec::new(),
        };
        for (l, ls) in spheres.links().iter().enumerate() {
            let start = fine.sphere_link.len();
            for s in &ls.spheres {
                fine.sphere_link.push(l);
                fine.lx.push(s.center.x as f32);
                fine.ly.push(s.center.y as f32);
                fine.lz.push(s.center.z as f32);
                fine.sphere_radius.push(s.radius as f32 + pad + FK_SLACK);
                fine.exact_radius.push(s.radius as f32 + FK_SLACK);
            }
            fine.link_range.push(start..fine.sphere_link.len());
            fine.link_bounding.push(ls.bounding.map(|b| {
                (
                    [b.center.x as f32, b.center.y as f32, b.center.z as f32],
                    b.radius as f32 + pad + 2.0 * FK_SLACK,
                )
            }));
        }
        fine
    }
}

impl SelfPairSet {
    /// The pairs the SRDF leaves (with spheres on both sides), the shapes' cheap bounds,
    /// the planning pairs (less those proven apart everywhere) and their tables.
    fn new(
        model: &RobotModel,
        disabled: &DisabledPairs,
        spheres: &SphereModel,
        fine: &FineSpheres,
        fk: &FastFk,
        pad: f32,
    ) -> Self {
        let collider = RobotCollider::new(model, disabled);
        let sphere_pairs: Vec<(usize, usize)> = collider
            .self_pairs()
            .iter()
            .copied()
            .filter(|&(a, b)| fine.link_bounding[a].is_some() && fine.link_bounding[b].is_some())
            .collect();
        let mut proxies = Vec::new();
        let mut link_proxies = Vec::new();
        for link in model.links() {
            let start = proxies.len();
            let axes = link.obb.as_ref().map(|o| o.pose.rotation);
            proxies.extend(link.shapes.iter().map(|s| ShapeProxy::new(s, axes)));
            link_proxies.push(start..proxies.len());
        }
        let bounds = crate::planning::ik::sampling_bounds(model);
        let gap = 2.0 * pad;
        let of_link = |l: usize| &proxies[link_proxies[l].clone()];
        let plan_pairs: Vec<(usize, usize)> = {
            let mut scratch = vec![Affine32::IDENTITY; model.links().len()];
            let mut budget = NEVER_WITHIN_TOTAL;
            sphere_pairs
                .iter()
                .copied()
                .filter(|&(a, b)| {
                    let ra = spheres.link_motion_radii(model, a);
                    let rb = spheres.link_motion_radii(model, b);
                    !never_within(
                        &mut budget,
                        model,
                        fk,
                        &bounds,
                        (&ra, &rb),
                        (a, b),
                        (of_link(a), of_link(b)),
                        gap,
                        &mut scratch,
                    )
                })
                .collect()
        };
        let plan_tables = plan_pairs
            .iter()
            .map(|&(a, b)| {
                let slots = relative_slots(model, a, b)?;
                let ra = spheres.link_motion_radii(model, a);
                let rb = spheres.link_motion_radii(model, b);
                let radii: Vec<f64> = ra.iter().zip(&rb).map(|(x, y)| x + y).collect();
                PairTable::build(&TableInputs {
                    fk,
                    link: (a, of_link(a)),
                    partner: Partner::Link(b, of_link(b)),
                    refine: None,
                    max_nodes: crate::planning::pair_table::MAX_NODES,
                    radii: &radii,
                    slots: &slots,
                    bounds: &bounds,
                    gap,
                })
            })
            .collect();
        let link_capsule = link_proxies
            .iter()
            .zip(model.links())
            .map(|(run, link)| link_capsule(&proxies[run.clone()], link.obb.as_ref()))
            .collect();
        Self {
            sphere_pairs,
            plan_pairs,
            plan_tables,
            hull_pairs: HullPairs::new(model, &proxies),
            proxies,
            link_proxies,
            link_capsule,
        }
    }
}

impl FixedLinks {
    /// Which links move, and the world spheres of those that never do.
    fn new(model: &RobotModel, fine: &FineSpheres, fk: &FastFk) -> Self {
        let mut moves = vec![false; model.links().len()];
        for (l, link) in model.links().iter().enumerate() {
            if let Some(j) = link.parent_joint {
                let joint = &model.joints()[j];
                moves[l] = joint.kind.is_movable() || moves[joint.parent];
            }
        }
        let mut pose32 = vec![Affine32::IDENTITY; model.links().len()];
        // Any configuration places the links that never move.
        let placed = fk.poses(&vec![0.0; model.dof()], &mut pose32);
        let static_spheres = (0..fine.sphere_link.len())
            .filter(|&i| placed && !moves[fine.sphere_link[i]])
            .map(|i| {
                let c = [fine.lx[i], fine.ly[i], fine.lz[i]];
                (i, pose32[fine.sphere_link[i]].apply(c))
            })
            .collect();
        Self {
            moves,
            static_contact: None,
            static_spheres,
            static_point_contact: false,
        }
    }
}

impl Placement {
    /// Buffers for `model` (nothing placed yet).
    fn new(model: &RobotModel, fine: &FineSpheres, shapes: usize, plan_pairs: usize) -> Self {
        let links = model.links().len();
        let n = fine.sphere_link.len();
        Self {
            pose32: vec![Affine32::IDENTITY; links],
            stamp: 1,
            link_stamp: vec![0; links],
            wx: vec![0.0; n],
            wy: vec![0.0; n],
            wz: vec![0.0; n],
            bounding_soa: [
                vec![FAR_LANE; links],
                vec![FAR_LANE; links],
                vec![FAR_LANE; links],
                vec![0.0; links],
            ],
            bound_lanes: vec![
                [
                    [FAR_LANE; LINK_LANES],
                    [FAR_LANE; LINK_LANES],
                    [FAR_LANE; LINK_LANES],
                    [0.0; LINK_LANES],
                ];
                fine.lane_link.len().div_ceil(LINK_LANES)
            ],
            world_proxies: vec![WorldProxy::default(); shapes],
            proxy_stamp: vec![0; links],
            poses: model.pose_buffer(),
            poses_fresh: false,
            q_cur: vec![0.0; model.dof()],
            q_tmp: vec![0.0; model.dof()],
            open_pairs: Vec::with_capacity(plan_pairs),
            last_failed_pair: usize::MAX,
        }
    }
}
