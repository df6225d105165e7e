//! Proofs made once at construction: which joint slots move which links, and which
//! self-collision pairs can never come within the gap inside the joint limits.

use crate::bounds::proxy::{ShapeProxy, apart};
use crate::bounds::proxy::{WorldProxy, surely_within};
use crate::robot::RobotModel;

use crate::planning::fast_fk::{Affine32, FastFk};

/// The joint-vector slots that move link `b` relative to link `a`, sorted (`None` when
/// there are none): the slots driving the movable joints on the tree path between them
/// (through their nearest common ancestor; a mimic joint counts for its leader). Joints on
/// the common root path move both links rigidly and are left out, whatever else their slot
/// drives: a slot that also drives a joint on the path is on the path.
pub(super) fn relative_slots(model: &RobotModel, a: usize, b: usize) -> Option<Vec<usize>> {
    let (joints, links) = (model.joints(), model.links());
    let up = |mut l: usize| {
        let mut chain = vec![l];
        while let Some(k) = links[l].parent_joint {
            l = joints[k].parent;
            chain.push(l);
        }
        chain
    };
    let (up_a, up_b) = (up(a), up(b));
    let common = *up_a.iter().find(|l| up_b.contains(l))?;
    let mut slots: Vec<usize> = Vec::new();
    for chain in [&up_a, &up_b] {
        for &l in chain.iter().take_while(|&&l| l != common) {
            let Some(k) = links[l].parent_joint else {
                continue;
            };
            if !joints[k].kind.is_movable() {
                continue;
            }
            let leader = joints[k].mimic.map(|m| m.leader).unwrap_or(k);
            if let Some(s) = model.independent.iter().position(|&j| j == leader) {
                slots.push(s);
            }
        }
    }
    slots.sort_unstable();
    slots.dedup();
    (!slots.is_empty()).then_some(slots)
}

/// Most boxes one pair's proof may visit, and all pairs together (bounds the planner's
/// construction time to a few milliseconds; pairs past the total budget stay in the test).
pub(super) const NEVER_WITHIN_NODES: usize = 6000;

pub(super) const NEVER_WITHIN_TOTAL: usize = 24_000;

/// Whether links `a` and `b` are farther apart than `gap` in every configuration within
/// `bounds`, proven by branch and bound over the slots that move one link relative to the
/// other (at most 3; a slot moving both rigidly, on their common root path, changes
/// nothing): a box of slot values with centre `q` and half widths `w_s` is settled when the
/// cheap bounds at `q` are apart by `gap + sum_s w_s (r_as + r_bs)` (`r_as`, `r_bs` the
/// links' own motion radii, which bound how far any of their points moves), else it is
/// split along its widest slot. `false` when unproven (a contact found, or the node budget spent).
#[allow(clippy::too_many_arguments)]
pub(super) fn never_within(
    budget: &mut usize,
    model: &RobotModel,
    fk: &FastFk,
    bounds: &(Vec<f64>, Vec<f64>),
    (radii_a, radii_b): (&[f64], &[f64]),
    (a, b): (usize, usize),
    (pa, pb): (&[ShapeProxy], &[ShapeProxy]),
    gap: f32,
    poses: &mut [Affine32],
) -> bool {
    if pa.is_empty() || pb.is_empty() {
        return false;
    }
    let Some(slots) = relative_slots(model, a, b) else {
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
