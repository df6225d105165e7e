//! Disabled self-collision pairs computed from the model alone, as MoveIt's setup assistant
//! does for a robot without an SRDF: adjacent links, pairs touching at the home
//! configuration, and pairs touching always or never over seeded random configurations.
//!
//! Pairs that never touch in the samples are left unchecked, as in MoveIt: a pair that meets
//! only in a sliver of the joint space the samples missed would go unseen. More samples
//! shrink that sliver; an SRDF written for the robot removes the question.

use std::collections::BTreeMap;

use nalgebra::Point3;

use crate::error::{CoreError, Result};
use crate::planning::ik::sampling_bounds;
use crate::planning::rng::Rng;
use crate::robot::RobotModel;

use super::scene::links_touch;
use super::srdf::DisabledPairs;

/// Why a pair of links is not checked for self-collision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PairReason {
    /// Named by the robot's SRDF.
    Srdf,
    /// Parent and child of a joint, joined through links without geometry (MoveIt's rule),
    /// or joined rigidly by fixed joints only.
    Adjacent,
    /// Touching at the home configuration ([`RobotModel::home_positions`]).
    Default,
    /// Touching in at least [`PairSampling::always_fraction`] of the samples.
    Always,
    /// Touching in none of the samples.
    Never,
}

impl PairReason {
    /// `srdf`, `adjacent`, `default`, `always` or `never`.
    pub fn as_str(self) -> &'static str {
        match self {
            PairReason::Srdf => "srdf",
            PairReason::Adjacent => "adjacent",
            PairReason::Default => "default",
            PairReason::Always => "always",
            PairReason::Never => "never",
        }
    }
}

/// How [`DisabledPairs::compute`] samples the joint space.
#[derive(Debug, Clone, PartialEq)]
pub struct PairSampling {
    /// Random configurations, uniform within the joint limits (continuous joints over one
    /// turn). Default 10,000, MoveIt's setup assistant's default.
    pub samples: usize,
    /// Seed of the configurations (default 1): the same model, samples and seed give the
    /// same pairs, bit for bit.
    pub seed: u64,
    /// A pair touching in at least this fraction of the samples is `Always` (default 0.95,
    /// MoveIt's): such an overlap is the model's, not a motion the robot can make.
    pub always_fraction: f64,
}

/// Default of [`PairSampling::samples`].
pub const DEFAULT_PAIR_SAMPLES: usize = 10_000;

impl Default for PairSampling {
    fn default() -> Self {
        Self {
            samples: DEFAULT_PAIR_SAMPLES,
            seed: 1,
            always_fraction: 0.95,
        }
    }
}

impl PairSampling {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(CoreError::Parameter {
                name: "samples",
                value: 0.0,
                message: "at least one sample is needed to call a pair always or never touching"
                    .into(),
            });
        }
        if !(self.always_fraction > 0.0 && self.always_fraction <= 1.0) {
            return Err(CoreError::Parameter {
                name: "always_fraction",
                value: self.always_fraction,
                message: "must be in (0, 1]".into(),
            });
        }
        Ok(())
    }
}

/// One disabled pair (`link_a < link_b`, indices into [`RobotModel::links`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DisabledPair {
    pub link_a: usize,
    pub link_b: usize,
    pub reason: PairReason,
}

/// What [`DisabledPairs::compute`] found, to print or save as an SRDF.
#[derive(Debug, Clone, PartialEq)]
pub struct PairReport {
    /// Every disabled pair with its reason, sorted by `(link_a, link_b)`.
    pub disabled: Vec<DisabledPair>,
    /// The pairs of links with geometry that stay checked, sorted.
    pub checked: Vec<(usize, usize)>,
    /// The sampling that gave them.
    pub sampling: PairSampling,
}

impl PairReport {
    /// Number of disabled pairs with this reason.
    pub fn count(&self, reason: PairReason) -> usize {
        self.disabled.iter().filter(|p| p.reason == reason).count()
    }
}

impl DisabledPairs {
    /// Computes the pairs for a robot without an SRDF (see the [module docs](crate::collision::disabled_pairs)). Only
    /// links with geometry form pairs. Costs `samples` forward kinematics and the exact tests
    /// of the pairs still undecided: run it once per loaded model and keep the result.
    pub fn compute(model: &RobotModel, sampling: &PairSampling) -> Result<(Self, PairReport)> {
        sampling.validate()?;
        let links = model.links();
        let mut reasons = BTreeMap::new();
        for pair in adjacent_pairs(model) {
            reasons.insert(pair, PairReason::Adjacent);
        }
        let mut open = Vec::new();
        for a in 0..links.len() {
            for b in a + 1..links.len() {
                if !links[a].shapes.is_empty()
                    && !links[b].shapes.is_empty()
                    && !reasons.contains_key(&(a, b))
                {
                    open.push((a, b));
                }
            }
        }

        // Bounding spheres in the link frames settle most far-apart pairs before parry.
        let spheres: Vec<Option<(Point3<f64>, f64)>> = links
            .iter()
            .map(|l| {
                l.obb.map(|o| {
                    (
                        Point3::from(o.pose.translation.vector),
                        o.half_extents.norm() + SPHERE_SLACK,
                    )
                })
            })
            .collect();
        let mut poses = model.pose_buffer();
        let touch = |poses: &[crate::Pose], a: usize, b: usize| {
            if let (Some((ca, ra)), Some((cb, rb))) = (spheres[a], spheres[b])
                && (poses[a] * ca - poses[b] * cb).norm_squared() > (ra + rb) * (ra + rb)
            {
                return false;
            }
            links_touch(model, poses, a, b)
        };

        model.forward_kinematics(&model.home_positions(), &mut poses)?;
        open.retain(|&(a, b)| {
            let hit = touch(&poses, a, b);
            if hit {
                reasons.insert((a, b), PairReason::Default);
            }
            !hit
        });

        // Counts per open pair; a pair seen touching and apart more often than `Always`
        // allows is decided (checked) and no longer tested.
        let n = sampling.samples;
        let always_hits = sampling.always_fraction * n as f64;
        let max_misses = n as f64 - always_hits;
        let mut hits = vec![0usize; open.len()];
        let mut misses = vec![0usize; open.len()];
        let mut live: Vec<usize> = (0..open.len()).collect();
        let (lower, upper) = sampling_bounds(model);
        let mut rng = Rng::new(sampling.seed);
        let mut q = vec![0.0; model.dof()];
        for _ in 0..n {
            if live.is_empty() {
                break;
            }
            for (v, (lo, hi)) in q.iter_mut().zip(lower.iter().zip(&upper)) {
                *v = rng.uniform(*lo, *hi);
            }
            model.forward_kinematics(&q, &mut poses)?;
            live.retain(|&i| {
                let (a, b) = open[i];
                if touch(&poses, a, b) {
                    hits[i] += 1;
                } else {
                    misses[i] += 1;
                }
                !(hits[i] > 0 && misses[i] as f64 > max_misses)
            });
        }
        let mut checked = Vec::new();
        for (i, &pair) in open.iter().enumerate() {
            let decided = hits[i] > 0 && misses[i] as f64 > max_misses;
            if !decided && hits[i] == 0 {
                reasons.insert(pair, PairReason::Never);
            } else if !decided && hits[i] as f64 >= always_hits {
                reasons.insert(pair, PairReason::Always);
            } else {
                checked.push(pair);
            }
        }

        let mut pairs = DisabledPairs::none();
        let disabled = reasons
            .into_iter()
            .map(|((a, b), reason)| {
                pairs.insert(a, b);
                DisabledPair {
                    link_a: a,
                    link_b: b,
                    reason,
                }
            })
            .collect();
        Ok((
            pairs,
            PairReport {
                disabled,
                checked,
                sampling: sampling.clone(),
            },
        ))
    }
}

/// Added to every bounding sphere radius, metres: parry's shapes are `f32`.
const SPHERE_SLACK: f64 = 1e-4;

/// Pairs (`a < b`) of links with geometry that never need a check: joined by a joint, joined
/// through links without geometry (MoveIt's "adjacent"), or joined by fixed joints only
/// (they never move against each other).
fn adjacent_pairs(model: &RobotModel) -> Vec<(usize, usize)> {
    let links = model.links();
    let mut neighbours: Vec<Vec<(usize, bool)>> = vec![Vec::new(); links.len()];
    for (child, link) in links.iter().enumerate() {
        if let Some(j) = link.parent_joint {
            let joint = &model.joints()[j];
            let fixed = !joint.kind.is_movable();
            neighbours[joint.parent].push((child, fixed));
            neighbours[child].push((joint.parent, fixed));
        }
    }
    let has_shapes = |l: usize| !links[l].shapes.is_empty();
    let mut out = Vec::new();
    for start in (0..links.len()).filter(|&l| has_shapes(l)) {
        // (link, the link it was reached from, joints so far all fixed, links strictly
        // between `start` and it all without geometry); the tree has no cycles.
        let mut stack = vec![(start, usize::MAX, true, true)];
        while let Some((at, from, fixed, empty_between)) = stack.pop() {
            for &(next, joint_fixed) in &neighbours[at] {
                if next == from {
                    continue;
                }
                let fixed = fixed && joint_fixed;
                if has_shapes(next) && next > start && (fixed || empty_between) {
                    out.push((start, next));
                }
                let empty = empty_between && !has_shapes(next);
                if fixed || empty {
                    stack.push((next, at, fixed, empty));
                }
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::RobotCollider;
    use crate::planning::test_support::{shared_model, shared_robots};
    use crate::robot::LoadOptions;

    /// Boxes around a base, each pair built for one reason (world Z up, metres):
    /// - `fence` (x 0..2 at z 1) and `sign` (z 3) are fixed to the base;
    /// - `slider` slides along x (0..1 m) at z 1 and overlaps the fence once past 1 cm: apart
    ///   at home (q = 0), touching in about 99 % of the samples;
    /// - `swing` turns about z and lies across the fence at home, elsewhere mostly clear;
    /// - `far` (z -2) and `spin` (z 5, behind `hub`, a link without geometry) never meet
    ///   anything.
    const CELL: &str = r#"<robot name="cell">
        <link name="base"><collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
        <link name="fence"><collision><origin xyz="1 0 1"/><geometry><box size="2 0.2 0.2"/></geometry></collision></link>
        <link name="sign"><collision><origin xyz="0 0 3"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
        <link name="slider"><collision><origin xyz="-0.06 0 1"/><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
        <link name="swing"><collision><origin xyz="0.8 0 1"/><geometry><box size="0.4 0.4 0.4"/></geometry></collision></link>
        <link name="far"><collision><origin xyz="0 0 -2"/><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
        <link name="hub"/>
        <link name="spin"><collision><origin xyz="0 0 5"/><geometry><sphere radius="0.1"/></geometry></collision></link>
        <joint name="fence_mount" type="fixed"><parent link="base"/><child link="fence"/></joint>
        <joint name="sign_mount" type="fixed"><parent link="fence"/><child link="sign"/></joint>
        <joint name="slide" type="prismatic"><parent link="base"/><child link="slider"/>
          <axis xyz="1 0 0"/><limit lower="0" upper="1" velocity="1" effort="1"/></joint>
        <joint name="swing" type="revolute"><parent link="base"/><child link="swing"/>
          <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
        <joint name="far" type="revolute"><parent link="base"/><child link="far"/>
          <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
        <joint name="hub" type="revolute"><parent link="base"/><child link="hub"/>
          <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
        <joint name="spin" type="continuous"><parent link="hub"/><child link="spin"/>
          <axis xyz="1 0 0"/></joint>
    </robot>"#;

    fn cell() -> RobotModel {
        RobotModel::from_urdf_str(CELL, None, &LoadOptions::default()).unwrap()
    }

    fn index(model: &RobotModel, a: &str, b: &str) -> (usize, usize) {
        let (a, b) = (model.link_index(a).unwrap(), model.link_index(b).unwrap());
        (a.min(b), a.max(b))
    }

    fn reason_of(model: &RobotModel, report: &PairReport, a: &str, b: &str) -> Option<PairReason> {
        let pair = index(model, a, b);
        report
            .disabled
            .iter()
            .find(|p| (p.link_a, p.link_b) == pair)
            .map(|p| p.reason)
    }

    #[test]
    fn each_pair_gets_its_reason() {
        let model = cell();
        let sampling = PairSampling {
            samples: 2000,
            ..Default::default()
        };
        let (pairs, report) = DisabledPairs::compute(&model, &sampling).unwrap();
        let r = |a, b| reason_of(&model, &report, a, b);
        use PairReason::{Adjacent, Always, Never};
        for (a, b, reason) in [
            ("base", "fence", Adjacent),
            ("base", "slider", Adjacent),
            ("base", "spin", Adjacent), // through `hub`, which has no geometry
            ("base", "sign", Adjacent), // fixed joints only, through `fence`
            ("fence", "swing", PairReason::Default),
            ("fence", "slider", Always),
            ("far", "fence", Never),
            ("far", "slider", Never),
            ("spin", "swing", Never),
            ("sign", "slider", Never),
        ] {
            assert_eq!(r(a, b), Some(reason), "{a}-{b}: {report:?}");
        }
        // Touching only when the swing points at the slider's far end: still checked.
        assert_eq!(report.checked, vec![index(&model, "slider", "swing")]);
        assert_eq!(r("slider", "swing"), None);
        // Every pair of links with geometry is disabled or checked, once.
        let shaped = model
            .links()
            .iter()
            .filter(|l| !l.shapes.is_empty())
            .count();
        assert_eq!(
            report.disabled.len() + report.checked.len(),
            shaped * (shaped - 1) / 2
        );
        assert_eq!(pairs.len(), report.disabled.len());
        assert!(
            report
                .disabled
                .iter()
                .all(|p| pairs.contains(p.link_b, p.link_a))
        );
        // The collider then checks exactly the pairs left.
        let collider = RobotCollider::new(&model, &pairs);
        assert_eq!(collider.self_pairs(), report.checked.as_slice());
    }

    #[test]
    fn same_inputs_same_pairs_and_bad_parameters_are_refused() {
        let model = cell();
        let sampling = PairSampling {
            samples: 500,
            seed: 7,
            ..Default::default()
        };
        let first = DisabledPairs::compute(&model, &sampling).unwrap();
        let second = DisabledPairs::compute(&model, &sampling).unwrap();
        assert_eq!(first, second);
        for bad in [
            PairSampling {
                samples: 0,
                ..Default::default()
            },
            PairSampling {
                always_fraction: 0.0,
                ..Default::default()
            },
            PairSampling {
                always_fraction: f64::NAN,
                ..Default::default()
            },
        ] {
            let e = DisabledPairs::compute(&model, &bad)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("samples") || e.contains("always_fraction"),
                "{e}"
            );
        }
    }

    /// The SRDF's pairs with their `reason` attributes (`None` where it gives none).
    fn srdf_pairs(model: &RobotModel, relative: &str) -> Vec<((usize, usize), Option<String>)> {
        let text = std::fs::read_to_string(shared_robots().join(relative)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("disable_collisions"))
            .map(|n| {
                let pair = index(
                    model,
                    n.attribute("link1").unwrap(),
                    n.attribute("link2").unwrap(),
                );
                (pair, n.attribute("reason").map(str::to_string))
            })
            .collect()
    }

    /// Against the robot's published SRDF: its adjacent pairs are disabled here too, and no
    /// pair called `never` touches in a fresh sample set with another seed.
    fn check_against_srdf(urdf: &str, srdf: &str) {
        let model = shared_model(urdf);
        let started = std::time::Instant::now();
        let (pairs, report) = DisabledPairs::compute(&model, &PairSampling::default()).unwrap();
        let elapsed = started.elapsed();
        let links = model.links();
        let name = |(a, b): (usize, usize)| format!("{}-{}", links[a].name, links[b].name);
        let srdf = srdf_pairs(&model, srdf);
        for (pair, reason) in &srdf {
            // Without a reason (the UR5's SRDF), a parent and child pair is the adjacent one.
            let adjacent = match reason {
                Some(r) => r == "Adjacent",
                None => {
                    let parent = |l: usize| links[l].parent_joint.map(|j| model.joints()[j].parent);
                    parent(pair.1) == Some(pair.0) || parent(pair.0) == Some(pair.1)
                }
            };
            if adjacent {
                assert!(
                    pairs.contains(pair.0, pair.1),
                    "SRDF's adjacent {} not disabled",
                    name(*pair)
                );
            }
        }
        let shaped: Vec<_> = srdf
            .iter()
            .filter(|(p, _)| !links[p.0].shapes.is_empty() && !links[p.1].shapes.is_empty())
            .collect();
        let agree = shaped
            .iter()
            .filter(|(p, _)| pairs.contains(p.0, p.1))
            .count();
        let only_srdf: Vec<String> = shaped
            .iter()
            .filter(|(p, _)| !pairs.contains(p.0, p.1))
            .map(|(p, _)| name(*p))
            .collect();
        let only_here: Vec<String> = report
            .disabled
            .iter()
            .filter(|d| !shaped.iter().any(|(p, _)| *p == (d.link_a, d.link_b)))
            .map(|d| format!("{} ({})", name((d.link_a, d.link_b)), d.reason.as_str()))
            .collect();
        println!(
            "{}: {} samples in {:.0} ms: {} disabled (adjacent {}, default {}, always {}, never {}), {} checked; \
             the SRDF disables {} pairs of links with geometry, {agree} of them disabled here too; \
             only in the SRDF: {only_srdf:?}; only here: {only_here:?}",
            model.name(),
            report.sampling.samples,
            elapsed.as_secs_f64() * 1e3,
            report.disabled.len(),
            report.count(PairReason::Adjacent),
            report.count(PairReason::Default),
            report.count(PairReason::Always),
            report.count(PairReason::Never),
            report.checked.len(),
            shaped.len(),
        );

        // Fresh configurations, another seed, the exact test without the bounding spheres.
        let never: Vec<_> = report
            .disabled
            .iter()
            .filter(|d| d.reason == PairReason::Never)
            .map(|d| (d.link_a, d.link_b))
            .collect();
        let (lower, upper) = sampling_bounds(&model);
        let mut rng = Rng::new(0x5eed_f5e7);
        let mut poses = model.pose_buffer();
        let mut q = vec![0.0; model.dof()];
        for _ in 0..PairSampling::default().samples {
            for (v, (lo, hi)) in q.iter_mut().zip(lower.iter().zip(&upper)) {
                *v = rng.uniform(*lo, *hi);
            }
            model.forward_kinematics(&q, &mut poses).unwrap();
            for &(a, b) in &never {
                assert!(
                    !links_touch(&model, &poses, a, b),
                    "{} was called never touching, but touches at {q:?}",
                    name((a, b))
                );
            }
        }
    }

    #[test]
    #[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
    fn ur5_pairs_against_its_srdf() {
        check_against_srdf(
            "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            "example-robot-data/robots/ur_description/srdf/ur5.srdf",
        );
    }

    #[test]
    #[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
    fn panda_pairs_against_its_srdf() {
        check_against_srdf(
            "example-robot-data/robots/panda_description/urdf/panda.urdf",
            "example-robot-data/robots/panda_description/srdf/panda.srdf",
        );
    }
}
