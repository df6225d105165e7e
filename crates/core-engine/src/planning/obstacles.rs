//! Obstacle points in a flat, SIMD-friendly grid, for "is any point within r of this sphere
//! centre?" queries in tens of nanoseconds.
//!
//! Layout (counting sort, no per-point heap objects): points sorted by cell, stored as four
//! `f32` arrays (x, y, z, inflation), one offset per cell. Cells are numbered x fastest, so the
//! points of a row of cells are one contiguous run: a sphere query scans one run per (y, z)
//! row it touches, eight points at a time without branches.
//!
//! A per-cell lower bound of the distance to the nearest point comes from an exact Euclidean
//! distance transform over the occupied cells (Felzenszwalb and Huttenlocher, three separable
//! passes). From cell centres `d_k` apart, any two points of those two cells are at least
//! `h * (d_k - sqrt 3)` apart, so a sphere whose cell bound exceeds its radius plus the largest
//! inflation is clear after one memory read; only spheres near points scan.
//!
//! Each point carries its own inflation (clearance plus, for a moving obstacle, its speed
//! times the time ahead): a sphere of radius `r` hits point `p` when `|c - p| <= r + w_p`.

use crate::error::{CoreError, Result};

/// A set of obstacle points sharing one inflation radius.
#[derive(Debug, Clone, Copy)]
pub struct ObstacleGroup<'a> {
    /// World-frame points, metres.
    pub points: &'a [[f32; 3]],
    /// Distance kept from every point, metres (clearance, plus predicted motion).
    pub inflation: f32,
}

impl<'a> ObstacleGroup<'a> {
    /// Points that may move at up to `speed` m/s during the next `time_ahead` seconds: the
    /// inflation grows by the distance they can travel, so every position they can reach is
    /// kept at least `clearance` away.
    pub fn moving(points: &'a [[f32; 3]], clearance: f32, speed: f32, time_ahead: f32) -> Self {
        Self {
            points,
            inflation: clearance + speed.max(0.0) * time_ahead.max(0.0),
        }
    }
}

/// Grids larger than this many cells get coarser cells instead.
const MAX_CELLS: usize = 1 << 21;
const FAR: f32 = 1e6;

/// Points sorted into a uniform grid with per-cell distance lower bounds.
#[derive(Debug, Clone)]
pub struct ObstacleGrid {
    origin: [f32; 3],
    h: f32,
    inv_h: f32,
    dims: [usize; 3],
    /// Offsets into the point arrays, one per cell plus one.
    cell_start: Vec<u32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    ws: Vec<f32>,
    /// Per cell: no point is closer than this to the cell's centre (the query subtracts its
    /// distance from the centre, tighter than a bound for the whole cell).
    lower_bound: Vec<f32>,
    max_inflation: f32,
    /// Bounds of the points themselves.
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Default for ObstacleGrid {
    fn default() -> Self {
        Self::empty()
    }
}

impl ObstacleGrid {
    /// A grid with no points (every query is clear).
    pub fn empty() -> Self {
        Self {
            origin: [0.0; 3],
            h: 1.0,
            inv_h: 1.0,
            dims: [0; 3],
            cell_start: vec![0],
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
            ws: Vec::new(),
            lower_bound: Vec::new(),
            max_inflation: 0.0,
            lo: [f32::INFINITY; 3],
            hi: [f32::NEG_INFINITY; 3],
        }
    }

    /// Builds the grid. `cell_size` (metres, > 0) trades build time for query time; `reach`
    /// is the largest sphere radius that will be queried (the grid extends that far, plus
    /// the inflation, beyond the points; larger queries stay correct, only slower).
    /// Non-finite points are skipped (they are no obstacle anywhere).
    pub fn build(groups: &[ObstacleGroup<'_>], cell_size: f64, reach: f64) -> Result<Self> {
        if !(cell_size.is_finite() && cell_size > 0.0) {
            return Err(CoreError::Parameter {
                name: "cell_size",
                value: cell_size,
                message: "must be a finite length > 0 in metres".into(),
            });
        }
        for g in groups {
            if !(g.inflation.is_finite() && g.inflation >= 0.0) {
                return Err(CoreError::Parameter {
                    name: "inflation",
                    value: g.inflation as f64,
                    message: "must be a finite distance >= 0 in metres".into(),
                });
            }
        }
        let finite = |p: &[f32; 3]| p.iter().all(|v| v.is_finite());
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        let mut count = 0usize;
        let mut max_inflation = 0.0f32;
        for g in groups {
            for p in g.points.iter().filter(|p| finite(p)) {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
                count += 1;
                max_inflation = max_inflation.max(g.inflation);
            }
        }
        if count == 0 {
            return Ok(Self::empty());
        }
        if count >= u32::MAX as usize {
            return Err(CoreError::Parameter {
                name: "obstacle points",
                value: count as f64,
                message: "too many points for one grid (at most 4 billion)".into(),
            });
        }
        let margin = (reach.max(0.0) as f32) + max_inflation;
        let mut h = cell_size as f32;
        let extent = |k: usize| hi[k] - lo[k] + 2.0 * margin;
        let dims = loop {
            let d = [0, 1, 2].map(|k| ((extent(k) / h).ceil() as usize).max(1));
            if d[0] * d[1] * d[2] <= MAX_CELLS {
                break d;
            }
            h *= 1.26;
        };
        let origin = [lo[0] - margin, lo[1] - margin, lo[2] - margin];
        let cells = dims[0] * dims[1] * dims[2];
        let mut grid = Self {
            origin,
            h,
            inv_h: 1.0 / h,
            dims,
            cell_start: vec![0; cells + 1],
            xs: vec![0.0; count],
            ys: vec![0.0; count],
            zs: vec![0.0; count],
            ws: vec![0.0; count],
            lower_bound: Vec::new(),
            max_inflation,
            lo,
            hi,
        };
        // Counting sort by cell: count, prefix sums, scatter.
        for g in groups {
            for p in g.points.iter().filter(|p| finite(p)) {
                let c = grid.cell_index_clamped(p);
                grid.cell_start[c + 1] += 1;
            }
        }
        for c in 0..cells {
            grid.cell_start[c + 1] += grid.cell_start[c];
        }
        let mut cursor = grid.cell_start[..cells].to_vec();
        for g in groups {
            for p in g.points.iter().filter(|p| finite(p)) {
                let c = grid.cell_index_clamped(p);
                let i = cursor[c] as usize;
                cursor[c] += 1;
                grid.xs[i] = p[0];
                grid.ys[i] = p[1];
                grid.zs[i] = p[2];
                grid.ws[i] = g.inflation;
            }
        }
        grid.lower_bound = grid.distance_bounds();
        Ok(grid)
    }

    /// Number of points stored.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// Whether the grid holds no point.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// The cell size used (it can be coarser than asked for very large clouds).
    pub fn cell_size(&self) -> f32 {
        self.h
    }

    /// Largest inflation of any point.
    pub fn max_inflation(&self) -> f32 {
        self.max_inflation
    }

    /// Point `i` of the sorted arrays and its inflation.
    pub fn point(&self, i: usize) -> ([f32; 3], f32) {
        ([self.xs[i], self.ys[i], self.zs[i]], self.ws[i])
    }

    #[inline]
    fn axis_cell(&self, v: f32, k: usize) -> i64 {
        // floor by truncation and a correction: `f32::floor` is a libm call without SSE4.1.
        let x = (v - self.origin[k]) * self.inv_h;
        let i = x as i64;
        i - (x < i as f32) as i64
    }

    fn cell_index_clamped(&self, p: &[f32; 3]) -> usize {
        let c =
            [0, 1, 2].map(|k| self.axis_cell(p[k], k).clamp(0, self.dims[k] as i64 - 1) as usize);
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// The cell holding `c`, if inside the grid, and the distance from `c` to its centre.
    #[inline]
    fn cell_of(&self, c: &[f32; 3]) -> Option<(usize, f32)> {
        let mut idx = [0usize; 3];
        let mut d2 = 0.0f32;
        for k in 0..3 {
            let i = self.axis_cell(c[k], k);
            if i < 0 || i >= self.dims[k] as i64 {
                return None;
            }
            idx[k] = i as usize;
            let e = c[k] - (self.origin[k] + (i as f32 + 0.5) * self.h);
            d2 += e * e;
        }
        Some((
            idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2]),
            d2.sqrt(),
        ))
    }

    /// Distance from `c` to the box of the points.
    #[inline]
    fn distance_to_bounds(&self, c: &[f32; 3]) -> f32 {
        let mut d2 = 0.0;
        for ((lo, hi), v) in self.lo.iter().zip(&self.hi).zip(c) {
            let e = (lo - v).max(v - hi).max(0.0);
            d2 += e * e;
        }
        d2.sqrt()
    }

    /// Which of eight spheres (centres `x`, `y`, `z`, radii `r` less `relief`) may come within
    /// reach of a point, as bits: those whose distance to the points' bounding box is at
    /// most their radius plus the largest inflation (a lane test before [`Self::may_hit`]).
    #[inline]
    pub fn near_bounds(&self, [x, y, z, r]: &[[f32; 8]; 4], relief: f32) -> u32 {
        if self.xs.is_empty() {
            return 0;
        }
        let mut d2 = [0.0f32; 8];
        for (axis, v) in [x, y, z].into_iter().enumerate() {
            let (lo, hi) = (self.lo[axis], self.hi[axis]);
            for k in 0..8 {
                let e = (lo - v[k]).max(v[k] - hi).max(0.0);
                d2[k] += e * e;
            }
        }
        let mut bits = 0;
        for k in 0..8 {
            let reach = (r[k] - relief + self.max_inflation).max(0.0);
            bits |= ((d2[k] <= reach * reach) as u32) << k;
        }
        bits
    }

    /// `true` unless a quick test proves no point within `r + w_p` of `c` (one read): for
    /// bounding spheres, which are refined when this says "maybe".
    #[inline]
    pub fn may_hit(&self, c: &[f32; 3], r: f32) -> bool {
        if self.xs.is_empty() {
            return false;
        }
        let rr = r + self.max_inflation;
        match self.cell_of(c) {
            Some((k, off)) => self.lower_bound[k] - off <= rr,
            None => self.distance_to_bounds(c) <= rr,
        }
    }

    /// Whether any point `p` lies within `r + w_p` of `c` (exact, in `f32`).
    #[inline]
    pub fn hits(&self, c: &[f32; 3], r: f32) -> bool {
        if !self.may_hit(c, r) {
            return false;
        }
        let mut hit = false;
        self.scan(c, r, |_| {
            hit = true;
            false
        });
        hit
    }

    /// Calls `f(i)` for every point `i` with `|c - p_i| <= r + w_i`, until `f` returns false.
    pub fn for_each_within(&self, c: &[f32; 3], r: f32, mut f: impl FnMut(usize) -> bool) {
        if !self.may_hit(c, r) {
            return;
        }
        self.scan(c, r, &mut f);
    }

    fn scan(&self, c: &[f32; 3], r: f32, mut f: impl FnMut(usize) -> bool) {
        let rr = r + self.max_inflation;
        let range = |k: usize| {
            let a = self.axis_cell(c[k] - rr, k).max(0);
            let b = self.axis_cell(c[k] + rr, k).min(self.dims[k] as i64 - 1);
            (a, b)
        };
        let (x0, x1) = range(0);
        let (y0, y1) = range(1);
        let (z0, z1) = range(2);
        if x0 > x1 || y0 > y1 || z0 > z1 {
            return;
        }
        let (nx, ny) = (self.dims[0], self.dims[1]);
        let rr2 = rr * rr;
        // Distance from c to the slab of cell i along axis k.
        let gap = |i: i64, k: usize| {
            let a = self.origin[k] + i as f32 * self.h;
            (a - c[k]).max(c[k] - a - self.h).max(0.0)
        };
        for iz in z0..=z1 {
            let dz = gap(iz, 2);
            for iy in y0..=y1 {
                let dy = gap(iy, 1);
                let across = dy * dy + dz * dz;
                if across > rr2 {
                    continue;
                }
                let w2 = rr2 - across;
                // A point of this row within `rr` of `c` is within `w` of it along x (its
                // y and z distances are at least the row's), so only those cells are read;
                // `w` is grown a hair against the rounding of the square root.
                let w = w2.sqrt() * (1.0 + 1e-6) + 1e-6;
                let xa = self.axis_cell(c[0] - w, 0).max(x0);
                let xb = self.axis_cell(c[0] + w, 0).min(x1);
                if xa > xb {
                    continue;
                }
                let base = nx * (iy as usize + ny * iz as usize);
                let start = self.cell_start[base + xa as usize] as usize;
                let end = self.cell_start[base + xb as usize + 1] as usize;
                if start == end {
                    continue;
                }
                if !self.scan_run(c, r, start, end, &mut f) {
                    return;
                }
            }
        }
    }

    /// Scans points `start..end`; false once `f` asked to stop.
    #[inline]
    fn scan_run(
        &self,
        c: &[f32; 3],
        r: f32,
        start: usize,
        end: usize,
        f: &mut impl FnMut(usize) -> bool,
    ) -> bool {
        let (xs, ys, zs, ws) = (
            &self.xs[start..end],
            &self.ys[start..end],
            &self.zs[start..end],
            &self.ws[start..end],
        );
        const LANES: usize = 8;
        let full = xs.len() / LANES * LANES;
        let mut i = 0;
        while i < full {
            // Branch-free over eight lanes (vectorised by the compiler), then one test.
            let mut any = false;
            for l in 0..LANES {
                let dx = xs[i + l] - c[0];
                let dy = ys[i + l] - c[1];
                let dz = zs[i + l] - c[2];
                let t = r + ws[i + l];
                any |= dx * dx + dy * dy + dz * dz <= t * t;
            }
            if any {
                for l in 0..LANES {
                    if self.within(c, r, start + i + l) && !f(start + i + l) {
                        return false;
                    }
                }
            }
            i += LANES;
        }
        for j in full..xs.len() {
            if self.within(c, r, start + j) && !f(start + j) {
                return false;
            }
        }
        true
    }

    #[inline]
    fn within(&self, c: &[f32; 3], r: f32, i: usize) -> bool {
        let dx = self.xs[i] - c[0];
        let dy = self.ys[i] - c[1];
        let dz = self.zs[i] - c[2];
        let t = r + self.ws[i];
        dx * dx + dy * dy + dz * dz <= t * t
    }

    /// Per-cell lower bounds from the squared Euclidean distance transform of the occupied
    /// cells (in cell units): the nearest occupied cell's centre is `h * sqrt(d2)` from this
    /// cell's centre and its points lie within `h * sqrt(3) / 2` of it, so no point is
    /// closer to the centre than `h * (sqrt(d2) - sqrt(3) / 2)`.
    fn distance_bounds(&self) -> Vec<f32> {
        let [nx, ny, nz] = self.dims;
        let cells = nx * ny * nz;
        let mut d2: Vec<f32> = (0..cells)
            .map(|c| {
                if self.cell_start[c + 1] > self.cell_start[c] {
                    0.0
                } else {
                    FAR
                }
            })
            .collect();
        let n_max = nx.max(ny).max(nz);
        let mut line = vec![0.0f32; n_max];
        let mut out = vec![0.0f32; n_max];
        let mut v = vec![0usize; n_max];
        let mut z = vec![0.0f64; n_max + 1];
        // x lines are contiguous.
        for row in d2.chunks_mut(nx) {
            line[..nx].copy_from_slice(row);
            edt_1d(&line[..nx], &mut out[..nx], &mut v, &mut z);
            row.copy_from_slice(&out[..nx]);
        }
        for iz in 0..nz {
            for ix in 0..nx {
                for iy in 0..ny {
                    line[iy] = d2[ix + nx * (iy + ny * iz)];
                }
                edt_1d(&line[..ny], &mut out[..ny], &mut v, &mut z);
                for iy in 0..ny {
                    d2[ix + nx * (iy + ny * iz)] = out[iy];
                }
            }
        }
        for iy in 0..ny {
            for ix in 0..nx {
                for iz in 0..nz {
                    line[iz] = d2[ix + nx * (iy + ny * iz)];
                }
                edt_1d(&line[..nz], &mut out[..nz], &mut v, &mut z);
                for iz in 0..nz {
                    d2[ix + nx * (iy + ny * iz)] = out[iz];
                }
            }
        }
        let half_diagonal = 0.5 * 3.0f32.sqrt();
        // A small slack keeps the bound a bound despite f32 rounding (of the bound and of
        // the query's distance to the centre). Not clamped at 0: the query subtracts.
        d2.iter()
            .map(|&d| self.h * (d.sqrt() - half_diagonal) * 0.999 - 1e-5)
            .collect()
    }
}

/// One pass of the squared-distance transform (lower envelope of parabolas).
fn edt_1d(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let val = |q: usize| f[q] as f64 + (q * q) as f64;
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let mut s = (val(q) - val(v[k])) / (2.0 * (q as f64 - v[k] as f64));
        while s <= z[k] {
            k -= 1;
            s = (val(q) - val(v[k])) / (2.0 * (q as f64 - v[k] as f64));
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let dx = q as f64 - v[k] as f64;
        *dq = (dx * dx + f[v[k]] as f64).min(FAR as f64) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::rng::Rng;

    fn brute(points: &[[f32; 3]], w: f32, c: &[f32; 3], r: f32) -> bool {
        points.iter().any(|p| {
            let d2 = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
            d2 <= (r + w) * (r + w)
        })
    }

    #[test]
    fn queries_match_brute_force_and_bounds_are_bounds() {
        let mut rng = Rng::new(5);
        for trial in 0..6 {
            let n = [1, 7, 100, 1000, 5000, 20_000][trial];
            // A clustered cloud: a slab plus scattered points.
            let points: Vec<[f32; 3]> = (0..n)
                .map(|i| {
                    if i % 3 == 0 {
                        [
                            rng.uniform(-1.0, 1.0) as f32,
                            rng.uniform(-1.0, 1.0) as f32,
                            rng.uniform(0.0, 1.5) as f32,
                        ]
                    } else {
                        [
                            rng.uniform(0.3, 0.5) as f32,
                            rng.uniform(-0.2, 0.2) as f32,
                            rng.uniform(0.2, 0.8) as f32,
                        ]
                    }
                })
                .collect();
            let w = 0.03;
            let grid = ObstacleGrid::build(
                &[ObstacleGroup {
                    points: &points,
                    inflation: w,
                }],
                0.03,
                0.1,
            )
            .unwrap();
            assert_eq!(grid.len(), n);
            for _ in 0..3000 {
                let c = [
                    rng.uniform(-1.5, 1.5) as f32,
                    rng.uniform(-1.5, 1.5) as f32,
                    rng.uniform(-0.5, 2.0) as f32,
                ];
                let r = rng.uniform(0.0, 0.3) as f32;
                let want = brute(&points, w, &c, r);
                assert_eq!(grid.hits(&c, r), want, "n {n} c {c:?} r {r}");
                if want {
                    assert!(
                        grid.may_hit(&c, r),
                        "a lower bound said clear next to a point"
                    );
                }
                let mut count = 0;
                grid.for_each_within(&c, r, |_| {
                    count += 1;
                    true
                });
                let expected = points
                    .iter()
                    .filter(|p| brute(std::slice::from_ref(p), w, &c, r))
                    .count();
                assert_eq!(count, expected);
            }
        }
    }

    #[test]
    fn per_group_inflation_and_bad_input() {
        let near = [[0.0f32, 0.0, 0.0]];
        let far = [[1.0f32, 0.0, 0.0], [f32::NAN, 0.0, 0.0]];
        let grid = ObstacleGrid::build(
            &[
                ObstacleGroup {
                    points: &near,
                    inflation: 0.0,
                },
                ObstacleGroup::moving(&far, 0.1, 2.0, 0.2),
            ],
            0.05,
            0.1,
        )
        .unwrap();
        assert_eq!(grid.len(), 2, "the NaN point is skipped");
        // The moving group keeps 0.1 + 0.4 = 0.5 m.
        assert!(grid.hits(&[0.45, 0.0, 0.0], 0.06));
        assert!(!grid.hits(&[0.45, 0.0, 0.0], 0.04));
        assert!(grid.hits(&[0.0, 0.05, 0.0], 0.05));
        assert!(!ObstacleGrid::empty().hits(&[0.0; 3], 10.0));
        assert!(ObstacleGrid::build(&[], 0.0, 0.1).is_err());
        assert!(
            ObstacleGrid::build(
                &[ObstacleGroup {
                    points: &near,
                    inflation: -1.0
                }],
                0.05,
                0.1
            )
            .is_err()
        );
    }
}
