//! The 3D static filter on a uniform grid: O(N) per frame after an O(M) build.
//!
//! The grid covers the baseline's bounding box plus one cell of margin, with cells of side
//! slightly above the radius `r`, so every baseline point within `r` of a query lies in the
//! query's cell or one of its 26 neighbours; points outside the grid are dynamic at once.
//! Baseline points are stored sorted by cell (CSR layout: one start offset per cell and one
//! flat point array), so the three cells of a grid row are one contiguous run.
//!
//! Each cell also keeps an 8-bit mask of its octants that hold a baseline point. An octant's
//! diagonal is `0.867 r`, so a query in a marked octant is within `r` of that point whatever
//! the rounding: it is static after one byte load. Otherwise the query scans its own cell
//! first (early exit), then the 3 x 3 rows around it. Every distance test is
//! [`within`](super::reference::within), so the answer is the brute force's, bit for bit.
//!
//! In front of that sits a [`ClassGrid`]: a finer dense grid (side `s = 0.9999 r / sqrt(3)`,
//! 2 bits a cell) classified once per build. A cell holding a baseline point is "drop": any
//! two points of one cell are at most `sqrt(3) s < r` apart, so every query in it is static.
//! A cell more than two cells from every occupied one is farther than `1.15 r` from every
//! baseline point: "keep". Only the "border" cells between go on to the exact search above. The margins (1e-4 and 1e-3 of
//! `r`) are thousands of times larger than the `f32` rounding of [`within`] (below 1e-6
//! relative) and the `f64` rounding of locating a cell, so the classes are proofs, not
//! guesses: the answers stay the brute force's, bit for bit. Most queries are one load.
//!
//! Memory: a dense grid costs 5 bytes per cell. Above [`DEFAULT_MAX_DENSE_CELLS`] cells (a
//! limit of the caller's choosing) the same CSR arrays are indexed through a hash map of the
//! non-empty cells instead: O(M) memory, slower queries, the same answers.

use crate::error::{CoreError, Result};
use crate::sensing::PointCloud;

use super::reference::{radius_squared, within};
use super::util::{CellMap, check_cloud, retain_dynamic};

/// Dense grids up to this many cells (about 84 MB at 5 bytes a cell); larger ones are hashed.
pub const DEFAULT_MAX_DENSE_CELLS: usize = 1 << 24;

/// Most cells along one axis: cell keys pack three axes into 63 bits.
const MAX_CELLS_PER_AXIS: u64 = 1 << 21;

/// Cells are this much larger than the radius, so that `f32` rounding in the distance test
/// can never make a point two cells away pass (the rounding is below 1e-6 relative).
const CELL_GROWTH: f64 = 1.0 + 1.0 / 1024.0;

/// Shrink of the class cell below `r / sqrt(3)`: a cell's diagonal stays `1e-4 r` short of
/// the radius, far above any rounding of the distance test or of locating a cell.
const CLASS_SHRINK: f64 = 1.0 - 1e-4;
/// A "keep" cell's box is farther than this many radii from every baseline point: the slack
/// over 1 covers rounding (a border cell is only slower, never wrong).
const BORDER_REACH: f64 = 1.0 + 1e-3;
/// Empty cells around the baseline's box: a point outside the class grid is at least this
/// many cells (over `r`) from every baseline point.
const CLASS_MARGIN: f64 = 3.0;
/// The class grid may have this many times more cells than the dense limit of the CSR grid
/// (it costs 2 bits a cell, not 5 bytes); beyond, queries go to the CSR grid directly.
const CLASS_CELLS_PER_DENSE_CELL: u64 = 4;

/// Class of a cell of the [`ClassGrid`] (2 bits; "drop" includes the "border" bit, so
/// marking is an OR in any order).
const KEEP: u64 = 0;
const BORDER: u64 = 1;
const DROP: u64 = 3;
/// "Border" in each of the 8 cells of a brick row (16 bits).
const BORDER_ROW: u64 = BORDER * 0x5555;

/// A brick of 8 x 8 x 4 class cells (x fastest), 2 bits each: one aligned cache line. A
/// surface crosses few bricks, so a frame's queries touch few lines (row-major cells would
/// put each step in y or z on another line).
#[derive(Debug, Clone, Copy, Default)]
#[repr(align(64))]
struct Brick([u64; 8]);

/// Brick sides in cells, as shifts (x, y, z).
const BRICK_SHIFT: [usize; 3] = [3, 3, 2];

/// The per-cell classes in front of the CSR search (see the module documentation). Disabled
/// (`bricks` empty) above the memory limit or for an empty baseline.
#[derive(Debug, Clone, Default)]
struct ClassGrid {
    origin: [f64; 3],
    inv_cell: f64,
    /// Cells along each axis (whole bricks) as `f64`, for the range test.
    limit: [f64; 3],
    /// Bricks along x and y.
    bricks_x: usize,
    bricks_y: usize,
    bricks: Vec<Brick>,
    /// Build scratch: the occupied cells.
    occupied: Vec<[usize; 3]>,
}

impl ClassGrid {
    fn clear(&mut self) {
        self.bricks.clear();
        self.limit = [0.0; 3];
    }

    fn enabled(&self) -> bool {
        !self.bricks.is_empty()
    }

    /// Classifies the cells for the finite points of `baseline` (bounds `lo..hi`). Leaves the
    /// grid disabled above `max_cells`.
    fn build(
        &mut self,
        baseline: &[[f32; 3]],
        radius: f32,
        lo: [f64; 3],
        hi: [f64; 3],
        max_cells: u64,
    ) {
        self.clear();
        let cell = radius as f64 / 3f64.sqrt() * CLASS_SHRINK;
        let mut bricks = [0usize; 3];
        let mut cells = 1f64;
        for a in 0..3 {
            self.origin[a] = lo[a] - CLASS_MARGIN * cell;
            // The baseline's last cell, then CLASS_MARGIN more (and one for rounding); the
            // cells that round this up to whole bricks are farther still.
            let n = ((hi[a] - self.origin[a]) / cell).floor() + CLASS_MARGIN + 1.0;
            let side = (1usize << BRICK_SHIFT[a]) as f64;
            let b = (n / side).ceil();
            cells *= b * side;
            bricks[a] = b as usize;
            self.limit[a] = b * side;
        }
        // i32 cell coordinates (see `cell_index`), and the memory limit.
        if cells > max_cells as f64 || self.limit.iter().any(|&n| n >= i32::MAX as f64) {
            self.limit = [0.0; 3];
            return;
        }
        self.inv_cell = 1.0 / cell;
        self.bricks_x = bricks[0];
        self.bricks_y = bricks[1];
        let dims = self.limit.map(|n| n as usize);
        self.bricks
            .resize(bricks[0] * bricks[1] * bricks[2], Brick::default());
        // Occupied cells ("drop"), each once, located exactly as queries are.
        self.occupied.clear();
        let finite = |p: &&[f32; 3]| p.iter().all(|c| c.is_finite());
        for p in baseline.iter().filter(finite) {
            if let Some(c) = self.cell_of(*p) {
                let (brick, word, shift) = self.slot(c);
                let bits = &mut self.bricks[brick].0[word];
                if (*bits >> shift) & 3 != DROP {
                    *bits |= DROP << shift;
                    self.occupied.push(c);
                }
            }
        }
        // Everything within two cells of an occupied cell is at least "border": a cell three
        // or more away along an axis is two cell sides (2 s = 1.1546 r > BORDER_REACH r) from
        // every point of it. Per occupied cell, not per point: a few times fewer marks.
        debug_assert!(2.0 * cell >= radius as f64 * BORDER_REACH);
        let occupied = std::mem::take(&mut self.occupied);
        for &[x, y, z] in &occupied {
            // CLASS_MARGIN (3) cells around the baseline: x - 2 and x + 2 stay in the grid.
            let (x0, x1) = (x.saturating_sub(2), (x + 2).min(dims[0] - 1));
            for zz in z.saturating_sub(2)..=(z + 2).min(dims[2] - 1) {
                for yy in y.saturating_sub(2)..=(y + 2).min(dims[1] - 1) {
                    let (row, word, row_shift) = self.slot([0, yy, zz]);
                    // The run x0..=x1 as at most two masks, one per brick it touches.
                    let mut xx = x0;
                    while xx <= x1 {
                        let last = (xx | 7).min(x1);
                        let (first, len) = ((xx & 7) as u32, (last - xx + 1) as u32);
                        let run = BORDER_ROW & ((1u64 << (2 * len)) - 1);
                        self.bricks[row + (xx >> BRICK_SHIFT[0])].0[word] |=
                            run << (row_shift + 2 * first);
                        xx = last + 1;
                    }
                }
            }
        }
        self.occupied = occupied;
    }

    /// Brick index, word in the brick and bit shift of a cell.
    #[inline]
    fn slot(&self, [x, y, z]: [usize; 3]) -> (usize, usize, u32) {
        let brick = ((z >> BRICK_SHIFT[2]) * self.bricks_y + (y >> BRICK_SHIFT[1])) * self.bricks_x
            + (x >> BRICK_SHIFT[0]);
        // 32 cells a word: a word is 4 rows of 8 cells.
        let word = ((z & 3) << 1) | ((y & 7) >> 2);
        let shift = ((((y & 3) << 3) | (x & 7)) << 1) as u32;
        (brick, word, shift)
    }

    /// The cell holding `p`, `None` outside the grid (or not finite).
    #[inline]
    fn cell_of(&self, p: [f32; 3]) -> Option<[usize; 3]> {
        let x = (p[0] as f64 - self.origin[0]) * self.inv_cell;
        let y = (p[1] as f64 - self.origin[1]) * self.inv_cell;
        let z = (p[2] as f64 - self.origin[2]) * self.inv_cell;
        // One combined test, written so that NaN fails too.
        let [lx, ly, lz] = self.limit;
        if !(x >= 0.0 && y >= 0.0 && z >= 0.0 && x < lx && y < ly && z < lz) {
            return None;
        }
        // SAFETY: each value is in [0, limit) and limit < i32::MAX (checked at build), so the
        // truncating conversion is defined; it is one instruction where `as` takes several.
        unsafe {
            Some([
                x.to_int_unchecked::<i32>() as usize,
                y.to_int_unchecked::<i32>() as usize,
                z.to_int_unchecked::<i32>() as usize,
            ])
        }
    }

    /// The class of the cell holding `p`: outside the grid (or not finite) is "keep".
    #[inline]
    fn class_of(&self, p: [f32; 3]) -> u64 {
        match self.cell_of(p) {
            Some(c) => {
                let (brick, word, shift) = self.slot(c);
                (self.bricks[brick].0[word] >> shift) & 3
            }
            None => KEEP,
        }
    }
}

/// Baseline points bucketed on a grid of cells of side about `r`, answering "is this point
/// within `r` of a baseline point" in O(1) expected time.
#[derive(Debug, Clone)]
pub struct VoxelGrid {
    radius: f32,
    r2: f32,
    /// Two per cell side: `floor((x - origin) * inv_half)` is twice the cell index plus the
    /// octant bit, one conversion per axis.
    inv_half: f64,
    /// `2 * dims`, as `f64`: the grid's extent in half cells.
    limit: [f64; 3],
    origin: [f64; 3],
    dims: [usize; 3],
    dense: bool,
    /// Baseline points sorted by cell.
    points: Vec<[f32; 3]>,
    /// Dense: `start[c]..start[c + 1]` are cell `c`'s points. Sparse: the same per slot.
    start: Vec<u32>,
    /// Octant occupancy per cell (dense) or per slot (sparse).
    mask: Vec<u8>,
    /// Sparse only: cell key to slot.
    slots: CellMap<u32>,
    /// Build scratch: (cell key, baseline index, octant bit) of each finite point.
    keys: Vec<(u64, u32, u8)>,
    /// Per-cell classes answering most queries in one load (disabled when hashed).
    class: ClassGrid,
}

impl VoxelGrid {
    /// An empty grid (every point dynamic) for `radius` metres.
    pub fn new(radius: f32) -> Result<Self> {
        Ok(Self {
            radius,
            r2: radius_squared(radius)?,
            inv_half: 0.0,
            limit: [0.0; 3],
            origin: [0.0; 3],
            dims: [0; 3],
            dense: true,
            points: Vec::new(),
            start: Vec::new(),
            mask: Vec::new(),
            slots: CellMap::default(),
            keys: Vec::new(),
            class: ClassGrid::default(),
        })
    }

    /// Rebuilds the grid over `baseline` (non-finite points are skipped: they are within no
    /// distance of anything), reusing the memory of the previous build. A grid of more than
    /// `max_dense_cells` cells is hashed instead of dense.
    ///
    /// Errors: a bad radius, more than 2^32 points, or a baseline so spread out that it would
    /// need more than 2^21 cells along an axis. On error the grid is left empty.
    pub fn build(
        &mut self,
        baseline: &[[f32; 3]],
        radius: f32,
        max_dense_cells: usize,
    ) -> Result<()> {
        let r2 = radius_squared(radius)?;
        self.clear();
        self.radius = radius;
        self.r2 = r2;
        if baseline.len() > u32::MAX as usize {
            return Err(CoreError::StaticFilter(format!(
                "a baseline of {} points is too large for the voxel grid (at most {}); \
                 capture it from fewer frames",
                baseline.len(),
                u32::MAX
            )));
        }
        let finite = |p: &&[f32; 3]| p.iter().all(|c| c.is_finite());
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in baseline.iter().filter(finite) {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a] as f64);
                hi[a] = hi[a].max(p[a] as f64);
            }
        }
        if lo[0] > hi[0] {
            return Ok(()); // no finite point: an empty grid
        }
        let cell = radius as f64 * CELL_GROWTH;
        let mut dims = [0usize; 3];
        let mut origin = [0f64; 3];
        for a in 0..3 {
            origin[a] = lo[a] - cell;
            // One cell of margin on both sides: a query within r of the box lies inside.
            let n = ((hi[a] - origin[a]) / cell).floor() + 2.0;
            // Finite by construction (finite points, a normal radius); only the size can fail.
            if n > MAX_CELLS_PER_AXIS as f64 {
                return Err(CoreError::StaticFilter(format!(
                    "the baseline spans {:.3} m along {} ({} to {}); at a radius of {radius} m \
                     that is more than {MAX_CELLS_PER_AXIS} grid cells: remove far-away points \
                     from the baseline or use a larger radius",
                    hi[a] - lo[a],
                    ["x", "y", "z"][a],
                    lo[a],
                    hi[a]
                )));
            }
            dims[a] = n as usize;
        }
        let cells = dims[0] as u64 * dims[1] as u64 * dims[2] as u64;
        self.origin = origin;
        self.dims = dims;
        self.inv_half = 2.0 / cell;
        self.limit = dims.map(|n| 2.0 * n as f64);
        self.dense = cells <= max_dense_cells as u64;

        self.keys.clear();
        for (i, p) in baseline.iter().enumerate().filter(|(_, p)| finite(p)) {
            // Inside by construction of the box; `locate` only fails on non-finite input.
            if let Some((key, octant)) = self.locate(*p) {
                self.keys.push((key, i as u32, octant));
            }
        }
        if self.dense {
            self.fill_dense(baseline, cells as usize);
            let max_class_cells =
                (max_dense_cells as u64).saturating_mul(CLASS_CELLS_PER_DENSE_CELL);
            self.class.build(baseline, radius, lo, hi, max_class_cells);
        } else {
            self.fill_sparse(baseline);
        }
        tracing::debug!(
            points = self.points.len(),
            cells,
            dense = self.dense,
            radius,
            "static filter voxel grid built"
        );
        Ok(())
    }

    /// Counting sort of the points by cell: `start` ends as the CSR offsets, and points keep
    /// their baseline order within a cell.
    fn fill_dense(&mut self, baseline: &[[f32; 3]], cells: usize) {
        self.start.resize(cells + 1, 0);
        self.mask.resize(cells, 0);
        for &(key, _, _) in &self.keys {
            self.start[key as usize] += 1;
        }
        for c in 1..=cells {
            self.start[c] += self.start[c - 1];
        }
        // start[c] is now the end of cell c; walking backwards turns it into the beginning.
        self.points.resize(self.keys.len(), [0.0; 3]);
        for &(key, i, octant) in self.keys.iter().rev() {
            let c = key as usize;
            self.start[c] -= 1;
            self.points[self.start[c] as usize] = baseline[i as usize];
            self.mask[c] |= octant;
        }
    }

    /// Sort by (cell key, index), then one slot per run of equal keys.
    fn fill_sparse(&mut self, baseline: &[[f32; 3]]) {
        self.keys.sort_unstable();
        for (n, &(key, i, octant)) in self.keys.iter().enumerate() {
            let slot = match self.slots.get(&key) {
                Some(&slot) => slot as usize,
                None => {
                    let slot = self.mask.len();
                    self.slots.insert(key, slot as u32);
                    self.start.push(n as u32);
                    self.mask.push(0);
                    slot
                }
            };
            self.mask[slot] |= octant;
            self.points.push(baseline[i as usize]);
        }
        self.start.push(self.keys.len() as u32);
    }

    fn clear(&mut self) {
        self.dims = [0; 3];
        self.limit = [0.0; 3];
        self.points.clear();
        self.start.clear();
        self.mask.clear();
        self.slots.clear();
        self.class.clear();
    }

    /// The cell key and octant bit of a point, `None` outside the grid (or not finite).
    #[inline]
    fn locate(&self, p: [f32; 3]) -> Option<(u64, u8)> {
        let (i, octant) = self.cell_of(p)?;
        Some((self.key(i), octant))
    }

    #[inline]
    fn cell_of(&self, p: [f32; 3]) -> Option<([usize; 3], u8)> {
        let mut cell = [0usize; 3];
        let mut octant = 0u32;
        for a in 0..3 {
            let t = (p[a] as f64 - self.origin[a]) * self.inv_half;
            // Written so that NaN fails too.
            if !(t >= 0.0 && t < self.limit[a]) {
                return None;
            }
            // Below 2^22: `i64` converts in one instruction where `usize` takes several.
            let h = t as i64;
            cell[a] = (h >> 1) as usize;
            octant |= ((h & 1) as u32) << a;
        }
        Some((cell, 1u8 << octant))
    }

    #[inline]
    fn key(&self, [x, y, z]: [usize; 3]) -> u64 {
        ((z * self.dims[1] + y) * self.dims[0] + x) as u64
    }

    #[inline]
    fn scan(&self, lo: u32, hi: u32, p: [f32; 3]) -> bool {
        self.points[lo as usize..hi as usize]
            .iter()
            .any(|&b| within(p, b, self.r2))
    }

    /// Whether `p` is within the radius of some baseline point (exactly the brute force's
    /// answer for the same baseline and radius).
    #[inline]
    pub fn is_static(&self, p: [f32; 3]) -> bool {
        if self.class.enabled() {
            return match self.class.class_of(p) {
                KEEP => false,
                DROP => true,
                _ => self.is_static_border(p),
            };
        }
        self.is_static_searched(p)
    }

    /// A border cell's query: the exact search, out of the hot loop.
    #[inline(never)]
    fn is_static_border(&self, p: [f32; 3]) -> bool {
        self.is_static_searched(p)
    }

    /// The CSR grid's answer: octant fast path, then the neighbour search.
    #[inline]
    fn is_static_searched(&self, p: [f32; 3]) -> bool {
        let Some((cell, octant)) = self.cell_of(p) else {
            return false;
        };
        if self.dense {
            // The common case inline: the point's octant holds a baseline point.
            let c = self.key(cell) as usize;
            self.mask[c] & octant != 0 || self.search_dense(p, cell, c)
        } else {
            self.query_sparse(p, cell, octant)
        }
    }

    /// Own cell first, then the rest of the 3 x 3 x 3 block as nine contiguous row runs.
    #[inline(never)]
    fn search_dense(&self, p: [f32; 3], [x, y, z]: [usize; 3], c: usize) -> bool {
        let [nx, ny, nz] = self.dims;
        let s = &self.start;
        if self.scan(s[c], s[c + 1], p) {
            return true;
        }
        let (x0, x1) = (x.saturating_sub(1), (x + 1).min(nx - 1));
        for zz in z.saturating_sub(1)..=(z + 1).min(nz - 1) {
            for yy in y.saturating_sub(1)..=(y + 1).min(ny - 1) {
                let row = (zz * ny + yy) * nx;
                let hit = if zz == z && yy == y {
                    // The own cell is done: its left and right neighbours only.
                    (x > 0 && self.scan(s[c - 1], s[c], p))
                        || (x + 1 < nx && self.scan(s[c + 1], s[c + 2], p))
                } else {
                    self.scan(s[row + x0], s[row + x1 + 1], p)
                };
                if hit {
                    return true;
                }
            }
        }
        false
    }

    #[inline(never)]
    fn query_sparse(&self, p: [f32; 3], [x, y, z]: [usize; 3], octant: u8) -> bool {
        let slot_scan = |cell: [usize; 3], octant: u8| -> bool {
            match self.slots.get(&self.key(cell)) {
                Some(&slot) => {
                    let slot = slot as usize;
                    self.mask[slot] & octant != 0
                        || self.scan(self.start[slot], self.start[slot + 1], p)
                }
                None => false,
            }
        };
        if slot_scan([x, y, z], octant) {
            return true;
        }
        let [nx, ny, nz] = self.dims;
        for zz in z.saturating_sub(1)..=(z + 1).min(nz - 1) {
            for yy in y.saturating_sub(1)..=(y + 1).min(ny - 1) {
                for xx in x.saturating_sub(1)..=(x + 1).min(nx - 1) {
                    if (xx, yy, zz) != (x, y, z) && slot_scan([xx, yy, zz], 0) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Writes the dynamic points of `input` into `out` (cleared first, capacity kept), in
    /// input order with their pixels; returns how many.
    pub fn filter(&self, input: &PointCloud, out: &mut PointCloud) -> Result<usize> {
        check_cloud(input)?;
        Ok(retain_dynamic(input, out, |p| self.is_static(p)))
    }

    /// Counts the dynamic points of `input`.
    pub fn count_dynamic(&self, input: &PointCloud) -> usize {
        input.points.iter().filter(|&&p| !self.is_static(p)).count()
    }

    /// The radius, metres.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Baseline points held (finite ones only).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the grid holds no baseline point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Cells along x, y and z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Whether the grid is dense (false: hashed, after exceeding the dense-cell limit).
    pub fn is_dense(&self) -> bool {
        self.dense
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filtering::reference;
    use proptest::prelude::*;

    /// Query points on and around the class grid's cell borders: for every cell coordinate
    /// near a baseline point, the border value itself and its `f32` neighbours, mixed with
    /// cell centres, so that points fall on both sides of every border.
    fn border_queries(grid: &VoxelGrid, baseline: &[[f32; 3]], step: usize) -> Vec<[f32; 3]> {
        let class = &grid.class;
        let cell = 1.0 / class.inv_cell;
        let mut out = Vec::new();
        for (i, b) in baseline.iter().enumerate().step_by(step.max(1)) {
            let t = [0, 1, 2].map(|a| ((b[a] as f64 - class.origin[a]) * class.inv_cell).floor());
            // Cells up to 3 away: drop, border and keep cells alike.
            for k in 0..343usize {
                let d = [k % 7, (k / 7) % 7, k / 49].map(|d| d as f64 - 3.0);
                let mut q = [0f32; 3];
                for a in 0..3 {
                    let edge = class.origin[a] + (t[a] + d[a]) * cell;
                    q[a] = match (i + k + a) % 4 {
                        0 => edge as f32,
                        1 => (edge as f32).next_up(),
                        2 => (edge as f32).next_down(),
                        _ => (edge + 0.5 * cell) as f32,
                    };
                }
                out.push(q);
            }
        }
        out
    }

    fn clustered_baseline(seed: u64, count: usize, spread: f32) -> Vec<[f32; 3]> {
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..count)
            .map(|_| {
                [
                    next() * spread,
                    next() * spread,
                    next() * spread * 0.5 + 1.0,
                ]
            })
            .collect()
    }

    #[test]
    fn class_cells_are_proofs_against_the_brute_force() {
        // Drop cells must answer "static" and keep cells "dynamic" for every point in them;
        // check both on cell borders (where rounding would bite) and inside.
        for (seed, radius) in [(1u64, 0.02f32), (7, 0.05), (11, 0.013)] {
            let baseline = clustered_baseline(seed, 400, 0.3);
            let mut grid = VoxelGrid::new(radius).unwrap();
            grid.build(&baseline, radius, usize::MAX).unwrap();
            assert!(grid.class.enabled());
            let r2 = radius * radius;
            let (mut drops, mut keeps, mut borders) = (0, 0, 0);
            for q in border_queries(&grid, &baseline, 2) {
                let oracle = reference::is_static(&baseline, r2, q);
                match grid.class.class_of(q) {
                    DROP => {
                        drops += 1;
                        assert!(oracle, "drop cell, but {q:?} is dynamic");
                    }
                    KEEP => {
                        keeps += 1;
                        assert!(!oracle, "keep cell, but {q:?} is static");
                    }
                    _ => borders += 1,
                }
                assert_eq!(grid.is_static(q), oracle, "{q:?}");
            }
            assert!(
                drops > 100 && keeps > 100 && borders > 100,
                "{drops} {keeps} {borders}"
            );
        }
    }

    #[test]
    fn class_grid_off_when_hashed_or_too_large() {
        let baseline = clustered_baseline(3, 200, 0.5);
        let mut grid = VoxelGrid::new(0.02).unwrap();
        grid.build(&baseline, 0.02, 10).unwrap();
        assert!(!grid.is_dense() && !grid.class.enabled());
        // A dense CSR grid, but the class grid (over 5 x the cells, finer) exceeds 4 x.
        grid.build(&baseline, 0.02, usize::MAX).unwrap();
        let cells = grid.dims().iter().product::<usize>();
        let queries = border_queries(&grid, &baseline, 3);
        grid.build(&baseline, 0.02, cells).unwrap();
        assert!(grid.is_dense() && !grid.class.enabled());
        for &q in &queries {
            assert_eq!(
                grid.is_static(q),
                reference::is_static(&baseline, 0.0004, q),
                "{q:?}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn cell_border_queries_match_the_oracle(
            seed in any::<u64>(),
            radius in 0.004f32..0.2,
            spread in 0.05f32..2.0,
            offset in prop::sample::select(vec![0.0f32, -3.3, 250.0]),
        ) {
            let baseline: Vec<[f32; 3]> = clustered_baseline(seed, 150, spread)
                .into_iter()
                .map(|p| [p[0] + offset, p[1] - offset, p[2]])
                .collect();
            let mut grid = VoxelGrid::new(radius).unwrap();
            grid.build(&baseline, radius, usize::MAX).unwrap();
            let r2 = radius * radius;
            for q in border_queries(&grid, &baseline, 5) {
                let oracle = reference::is_static(&baseline, r2, q);
                let class = grid.class.class_of(q);
                prop_assert!(class != DROP || oracle, "drop cell, dynamic point {:?}", q);
                prop_assert!(class != KEEP || !oracle, "keep cell, static point {:?}", q);
                prop_assert_eq!(grid.is_static(q), oracle, "{:?}", q);
            }
        }
    }

    fn cloud(points: &[[f32; 3]]) -> PointCloud {
        let mut c = PointCloud::default();
        for (i, &p) in points.iter().enumerate() {
            c.push(p, i as u32);
        }
        c
    }

    #[test]
    fn empty_baseline_keeps_everything() {
        let mut grid = VoxelGrid::new(0.02).unwrap();
        grid.build(&[], 0.02, DEFAULT_MAX_DENSE_CELLS).unwrap();
        assert!(grid.is_empty());
        let input = cloud(&[[0.0; 3], [1.0, 2.0, 3.0]]);
        let mut out = PointCloud::default();
        assert_eq!(grid.filter(&input, &mut out).unwrap(), 2);
        assert_eq!(out, input);
        // Only non-finite baseline points: empty too.
        grid.build(&[[f32::NAN, 0.0, 0.0]], 0.02, 100).unwrap();
        assert_eq!(grid.count_dynamic(&input), 2);
    }

    #[test]
    fn far_and_non_finite_queries_are_dynamic() {
        let mut grid = VoxelGrid::new(0.05).unwrap();
        let baseline = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];
        grid.build(&baseline, 0.05, DEFAULT_MAX_DENSE_CELLS)
            .unwrap();
        for p in [
            [100.0, 0.0, 0.0],
            [-1e30, 0.0, 0.0],
            [f32::NAN, 0.0, 0.0],
            [0.0, f32::INFINITY, 0.0],
            [0.0, 0.0, 0.051],
        ] {
            assert!(!grid.is_static(p), "{p:?}");
        }
        assert!(grid.is_static([0.0, 0.0, 0.049]));
        assert!(grid.is_static([1.0, 1.03, 1.03]));
    }

    #[test]
    fn hashed_grid_answers_like_the_dense_one() {
        let baseline: Vec<[f32; 3]> = (0..500)
            .map(|i| {
                let t = i as f32 * 0.013;
                [t.sin() * 2.0, t.cos() * 1.5, (t * 0.7).sin()]
            })
            .collect();
        let mut dense = VoxelGrid::new(0.03).unwrap();
        dense.build(&baseline, 0.03, usize::MAX).unwrap();
        let mut sparse = VoxelGrid::new(0.03).unwrap();
        sparse.build(&baseline, 0.03, 10).unwrap();
        assert!(dense.is_dense() && !sparse.is_dense());
        for i in 0..4000 {
            let t = i as f32 * 0.0017;
            let p = [t.sin() * 2.01, t.cos() * 1.49, (t * 0.7).sin() + 0.01];
            let oracle = reference::is_static(&baseline, 0.03 * 0.03, p);
            assert_eq!(dense.is_static(p), oracle, "{p:?}");
            assert_eq!(sparse.is_static(p), oracle, "{p:?}");
        }
    }

    #[test]
    fn absurdly_spread_baseline_is_an_error() {
        let mut grid = VoxelGrid::new(0.02).unwrap();
        let err = grid
            .build(&[[0.0; 3], [1e6, 0.0, 0.0]], 0.02, usize::MAX)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("along x") && err.contains("larger radius"),
            "{err}"
        );
        assert!(grid.is_empty());
        assert!(VoxelGrid::new(-1.0).is_err());
    }

    #[test]
    fn rebuilding_reuses_memory() {
        let a: Vec<[f32; 3]> = (0..1000).map(|i| [i as f32 * 0.001, 0.0, 0.0]).collect();
        let b: Vec<[f32; 3]> = (0..1000).map(|i| [0.0, i as f32 * 0.001, 0.0]).collect();
        let mut grid = VoxelGrid::new(0.02).unwrap();
        grid.build(&a, 0.02, usize::MAX).unwrap();
        let before = grid.points.as_ptr();
        grid.build(&b, 0.02, usize::MAX).unwrap();
        assert_eq!(before, grid.points.as_ptr());
        assert!(grid.is_static([0.0, 0.5, 0.0]) && !grid.is_static([0.5, 0.0, 0.05]));
    }
}
