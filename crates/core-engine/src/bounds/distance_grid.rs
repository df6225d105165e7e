//! A hull's distance sampled on a grid in its own frame: most point tests answered by one
//! lookup, exact answers kept.
//!
//! Each cell holds the distance from its centre `c` to the hull: exact where it is at most the
//! grid's margin, a lower bound (the plane bound) beyond. Distance is 1-Lipschitz, so for a
//! point `p` with `e = |p - c|` the true distance lies in `[g - e, g + e]`: the test against a
//! padding answers where that interval is on one side of it, and says "unknown" otherwise (a
//! shell about one cell thick around the padded surface), where the caller asks the exact
//! distance. The grid spans the hull's box grown by the margin; a point outside it is farther
//! than the margin.

use rayon::prelude::*;

use super::hull::HullPlanes;

/// Cell size of the grids the robot filter builds, metres: the undecided shell around the
/// padded surface is at most `sqrt(3)` cells thick.
pub const GRID_CELL: f32 = 0.01;
/// How far past the hull the grids reach, metres: paddings up to this (less half a cell's
/// diagonal) are answered by the grid.
pub const GRID_MARGIN: f32 = 0.06;
/// Cells one grid holds at most: a large hull (a user's 8 m floor given as a mesh) gets
/// coarser cells instead of hundreds of megabytes (answers stay exact; fewer come from the
/// grid).
pub const MAX_GRID_CELLS: usize = 1 << 20;

/// The distance grid of one hull.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceGrid {
    min: [f32; 3],
    cell: f32,
    inv_cell: f32,
    dims: [usize; 3],
    fdims: [f32; 3],
    margin: f32,
    values: Vec<f32>,
}

impl DistanceGrid {
    /// Samples `hull` with cells of `cell` metres over its box grown by `margin`.
    pub fn new(hull: &HullPlanes, cell: f32, margin: f32) -> Self {
        let (lo, hi) = hull.bounds();
        let min = lo.map(|v| v - margin);
        let span: [f32; 3] = std::array::from_fn(|k| hi[k] - lo[k] + 2.0 * margin);
        let cells_at = |cell: f32| {
            span.iter()
                .map(|s| ((s / cell).ceil() as usize).max(1))
                .product::<usize>()
        };
        let mut cell = cell;
        while cells_at(cell) > MAX_GRID_CELLS {
            cell *= 1.25;
        }
        let dims: [usize; 3] = std::array::from_fn(|k| {
            (((hi[k] - lo[k] + 2.0 * margin) / cell).ceil() as usize).max(1)
        });
        let slice = dims[0] * dims[1];
        let mut values = vec![0f32; slice * dims[2]];
        values
            .par_chunks_mut(slice)
            .enumerate()
            .for_each(|(z, out)| {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        let c = [
                            min[0] + (x as f32 + 0.5) * cell,
                            min[1] + (y as f32 + 0.5) * cell,
                            min[2] + (z as f32 + 0.5) * cell,
                        ];
                        let bound = hull.plane_bound(c);
                        out[y * dims[0] + x] = if bound > margin {
                            bound
                        } else {
                            hull.distance(c)
                        };
                    }
                }
            });
        Self {
            min,
            cell,
            inv_cell: 1.0 / cell,
            dims,
            fdims: dims.map(|d| d as f32),
            margin,
            values,
        }
    }

    /// The sample nearest `p` (hull frame): `Some((g, e))`, its stored value and the distance
    /// from `p` to its centre, or `None` outside the grid (NaN included).
    #[inline]
    fn sample(&self, p: [f32; 3]) -> Option<(f32, f32)> {
        let x = (p[0] - self.min[0]) * self.inv_cell;
        let y = (p[1] - self.min[1]) * self.inv_cell;
        let z = (p[2] - self.min[2]) * self.inv_cell;
        let [fx, fy, fz] = self.fdims;
        if !(x >= 0.0 && y >= 0.0 && z >= 0.0 && x < fx && y < fy && z < fz) {
            return None;
        }
        // In range (checked above), so `as i32` truncates as `as usize` would, cheaper.
        let (ix, iy, iz) = (x as i32 as usize, y as i32 as usize, z as i32 as usize);
        let g = self.values[(iz * self.dims[1] + iy) * self.dims[0] + ix];
        let d = [
            (ix as f32 + 0.5 - x) * self.cell,
            (iy as f32 + 0.5 - y) * self.cell,
            (iz as f32 + 0.5 - z) * self.cell,
        ];
        Some((g, (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()))
    }

    /// Whether `p` (hull frame) lies within `pad` of the hull: `Some(answer)` where the grid
    /// proves it with `band` to spare on either side, `None` where only the exact distance
    /// can tell.
    #[inline]
    pub fn within(&self, p: [f32; 3], pad: f32, band: f32) -> Option<bool> {
        let Some((g, e)) = self.sample(p) else {
            // Outside the grown box: farther than the margin (NaN: unknown).
            return (p.iter().all(|c| c.is_finite()) && self.margin > pad + band).then_some(false);
        };
        if g - e > pad + band {
            Some(false)
        } else if g <= self.margin && g + e <= pad - band {
            Some(true)
        } else {
            None
        }
    }

    /// A lower bound of the distance from `p` (hull frame) to the hull: `g - e`, or the
    /// margin outside the grid (0 for NaN).
    #[inline]
    pub fn lower_bound(&self, p: [f32; 3]) -> f32 {
        match self.sample(p) {
            Some((g, e)) => g - e,
            None if p.iter().all(|c| c.is_finite()) => self.margin,
            None => 0.0,
        }
    }

    /// An upper bound of the distance from `p` (hull frame) to the hull, `g + e`, where the
    /// grid holds the exact distance at the cell's centre; `None` elsewhere.
    #[inline]
    pub fn upper_bound(&self, p: [f32; 3]) -> Option<f32> {
        self.sample(p)
            .filter(|&(g, _)| g <= self.margin)
            .map(|(g, e)| g + e)
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.values.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Vec3;
    use parry3d::shape::ConvexPolyhedron;
    use proptest::prelude::*;

    /// An irregular hull: an octahedron stretched and sheared.
    fn hull() -> HullPlanes {
        let pts = [
            [0.2, 0.0, 0.0],
            [-0.15, 0.02, 0.0],
            [0.0, 0.1, 0.03],
            [0.01, -0.12, 0.0],
            [0.0, 0.0, 0.3],
            [0.03, 0.0, -0.25],
            [0.1, 0.08, 0.1],
        ]
        .map(|p| Vec3::new(p[0], p[1], p[2]));
        HullPlanes::of(&ConvexPolyhedron::from_convex_hull(&pts).unwrap())
    }

    proptest! {
        /// Wherever the grid answers, the exact distance agrees, at any padding.
        #[test]
        fn the_grid_never_contradicts_the_exact_distance(
            p in prop::array::uniform3(-0.4f32..0.5),
            pad in 0.0f32..0.08,
        ) {
            let hull = hull();
            let grid = DistanceGrid::new(&hull, GRID_CELL, GRID_MARGIN);
            if let Some(answer) = grid.within(p, pad, 1e-4) {
                prop_assert_eq!(answer, hull.distance(p) <= pad, "p {:?} pad {}", p, pad);
            }
            prop_assert!(grid.lower_bound(p) <= hull.distance(p) + 1e-6);
            if let Some(upper) = grid.upper_bound(p) {
                prop_assert!(upper >= hull.distance(p) - 1e-6);
            }
        }
    }

    #[test]
    fn a_huge_hull_gets_coarser_cells_and_stays_exact() {
        // A 20 m x 20 m slab: at 1 cm it would take 80 M cells.
        let mut pts = Vec::new();
        for i in 0..8 {
            let s = |k: u32, h: f32| if i & (1 << k) == 0 { -h } else { h };
            pts.push(Vec3::new(s(0, 10.0), s(1, 10.0), s(2, 0.05)));
        }
        let hull = HullPlanes::of(&ConvexPolyhedron::from_convex_hull(&pts).unwrap());
        let grid = DistanceGrid::new(&hull, GRID_CELL, GRID_MARGIN);
        assert!(grid.cells() <= MAX_GRID_CELLS, "{} cells", grid.cells());
        for p in [
            [0.0, 0.0, 0.06],
            [3.0, -2.0, 0.2],
            [9.99, 9.99, 0.051],
            [0.0, 0.0, 0.0],
        ] {
            if let Some(answer) = grid.within(p, 0.02, 1e-4) {
                assert_eq!(answer, hull.distance(p) <= 0.02, "{p:?}");
            }
            assert!(grid.lower_bound(p) <= hull.distance(p) + 1e-6);
        }
    }

    #[test]
    fn most_points_are_answered_by_the_grid() {
        let hull = hull();
        let grid = DistanceGrid::new(&hull, GRID_CELL, GRID_MARGIN);
        let (mut answered, mut total) = (0, 0);
        for i in 0..40 {
            for j in 0..40 {
                for k in 0..40 {
                    let p = [i, j, k].map(|v| -0.4 + v as f32 * 0.0225);
                    total += 1;
                    answered += grid.within(p, 0.02, 1e-4).is_some() as usize;
                }
            }
        }
        // The undecided shell is about one cell thick around a hull of ~0.3 m: well under a
        // fifth of a 0.9 m cube's points.
        assert!(answered * 5 > total * 4, "{answered} of {total}");
    }
}
