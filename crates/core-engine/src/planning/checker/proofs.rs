//! Proofs made once at construction: which joint slots move which links, and which
//! self-collision pairs can never come within the gap inside the joint limits.

use crate::bounds::proxy::{ShapeProxy, apart};
use crate::bounds::proxy::{WorldProxy, surely_within};
use crate::robot::RobotModel;

use crate::planning::fast_fk::{Affine32, FastFk};

/// Per link, the joint-vector slots that move it (bit `s` for slot `s`; mimic joints count
/// for their leader), and whether the model has mimic joints; `None` past 64 slots.
pub(super) fn slot_influence(model: &RobotModel) -> Option<(Vec<u64>, bool)> {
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
pub(super) fn relative_slots(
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
