//! Connected components of a point cloud on a voxel grid: noise rejection and obstacles.
//!
//! Points are binned into cubic voxels; voxels that touch (26-neighbourhood) form one
//! cluster. Clusters with fewer than `min_points` points are noise (a flying pixel, a speck of
//! dust) and are dropped, so an isolated point can never stop the robot. The default
//! (5 cm voxels, 20 points) keeps a 5 cm object at 2 m from a Kinect v2: at 2 m a pixel spans
//! 2 / 474.7 = 4.2 mm, so a 5 cm face covers about 12 x 12 = 140 pixels.
//!
//! Hash-binned (O(N): a flat open-addressing table of the occupied voxels, union-find over
//! them), deterministic (clusters numbered by their first point), and allocation-free once
//! the internal buffers have grown.

use nalgebra::Point3;

use crate::error::{CoreError, Result};
use crate::sensing::PointCloud;

/// Parameters of clustering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClusterParams {
    /// Edge of a voxel, metres (default 0.05).
    pub voxel_size: f64,
    /// Clusters with fewer points are noise (default 20).
    pub min_points: usize,
}

impl Default for ClusterParams {
    fn default() -> Self {
        Self {
            voxel_size: 0.05,
            min_points: 20,
        }
    }
}

/// One obstacle candidate: a connected set of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cluster {
    /// Number of points.
    pub points: usize,
    /// Mean of the points.
    pub centroid: Point3<f64>,
    /// Smallest coordinates.
    pub min: [f32; 3],
    /// Largest coordinates.
    pub max: [f32; 3],
}

/// Voxel connected components with reusable buffers.
#[derive(Debug, Clone, Default)]
pub struct ClusterFilter {
    params: ClusterParams,
    /// Open-addressing table from voxel key to cell (`EMPTY` key = free slot); its length is
    /// a power of two, at most half full.
    slots: Vec<(u64, u32)>,
    /// Per cell (numbered in order of first point): its key, its slot in `slots` (so the
    /// next call frees exactly the used slots), its point count.
    cells: Vec<u64>,
    cell_slot: Vec<u32>,
    cell_points: Vec<u32>,
    /// Union-find over cells; after the unions, each cell's root.
    parent: Vec<u32>,
    /// Points per root cell; then the kept cluster's index per root (u32::MAX = noise).
    count: Vec<u32>,
    cluster_of_root: Vec<u32>,
    /// Runs of consecutive points in one cell: (cell, first point). Neighbouring pixels
    /// mostly share a voxel, so a run averages about ten points and the per-point work is
    /// the voxel key alone.
    runs: Vec<(u32, u32)>,
    clusters: Vec<Cluster>,
    sums: Vec<[f64; 3]>,
}

const BIAS: i64 = 1 << 20;
const MASK: i64 = (1 << 21) - 1;
/// No key has bit 63 set (three 21-bit fields).
const EMPTY: u64 = u64::MAX;

fn key(ix: i64, iy: i64, iz: i64) -> u64 {
    (((ix + BIAS) & MASK) as u64) << 42
        | (((iy + BIAS) & MASK) as u64) << 21
        | ((iz + BIAS) & MASK) as u64
}

/// Voxel index of coordinate `c`: `floor(c * inv)` clamped to `+-limit` (an integer, below
/// 2^51), NaN to 0; equal to `(c * inv).floor().clamp(-limit, limit) as i64` for every
/// input, which the tests check. Written out because `f64::floor` is a libm call on
/// baseline x86-64 and `as i64` saturates (both several times the cost of this): adding
/// 1.5 * 2^52 rounds to an integer that the low bits then hold, and one compare turns the
/// rounding into a floor.
#[inline]
fn cell_index(c: f32, inv: f64, limit: f64) -> i64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0; // 1.5 * 2^52
    let x = c as f64 * inv;
    // NaN to 0, then the clamp as two selects (`f64::clamp` keeps NaN and checks its bounds).
    let x = if x.is_nan() { 0.0 } else { x };
    let x = if x < -limit { -limit } else { x };
    let x = if x > limit { limit } else { x };
    let y = x + MAGIC;
    let rounded = (y.to_bits() as i64) - (MAGIC.to_bits() as i64);
    rounded - ((y - MAGIC) > x) as i64
}

#[inline]
fn slot_of(key: u64, mask: usize) -> usize {
    // Fibonacci hashing: the top bits of the product mix all three fields.
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as usize & mask
}

impl ClusterFilter {
    /// A filter with checked parameters.
    pub fn new(params: ClusterParams) -> Result<Self> {
        if !(params.voxel_size.is_finite() && params.voxel_size > 0.0) {
            return Err(CoreError::Parameter {
                name: "cluster voxel size",
                value: params.voxel_size,
                message: "must be a positive number of metres (default 0.05)".into(),
            });
        }
        Ok(Self {
            params,
            ..Default::default()
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ClusterParams {
        &self.params
    }

    /// The clusters kept by the last call to [`ClusterFilter::filter`], in order of their first
    /// point.
    pub fn clusters(&self) -> &[Cluster] {
        &self.clusters
    }

    /// The cell of `key`, if some point of this call fell into it.
    #[inline]
    fn lookup(&self, key: u64) -> Option<u32> {
        let mask = self.slots.len() - 1;
        let mut s = slot_of(key, mask);
        loop {
            let (k, cell) = self.slots[s];
            if k == key {
                return Some(cell);
            }
            if k == EMPTY {
                return None;
            }
            s = (s + 1) & mask;
        }
    }

    /// The cell of `key`, a new one if it has none yet.
    #[inline]
    fn cell_for(&mut self, key: u64) -> u32 {
        let mask = self.slots.len() - 1;
        let mut s = slot_of(key, mask);
        loop {
            let (k, cell) = self.slots[s];
            if k == key {
                return cell;
            }
            if k == EMPTY {
                break;
            }
            s = (s + 1) & mask;
        }
        let cell = self.cells.len() as u32;
        self.slots[s] = (key, cell);
        self.cells.push(key);
        self.cell_slot.push(s as u32);
        self.cell_points.push(0);
        if 2 * self.cells.len() > self.slots.len() {
            self.grow(2 * self.slots.len());
        }
        cell
    }

    /// Rehashes the cells into a table of `len` slots (a power of two).
    fn grow(&mut self, len: usize) {
        self.slots.clear();
        self.slots.resize(len, (EMPTY, 0));
        let mask = len - 1;
        for (cell, &key) in self.cells.iter().enumerate() {
            let mut s = slot_of(key, mask);
            while self.slots[s].0 != EMPTY {
                s = (s + 1) & mask;
            }
            self.slots[s] = (key, cell as u32);
            self.cell_slot[cell] = s as u32;
        }
    }

    /// Keeps the points of clusters with at least `min_points` points (input order kept).
    pub fn filter(&mut self, input: &PointCloud, out: &mut PointCloud) {
        out.clear();
        self.clusters.clear();
        // Free the slots the last call used (cheaper than clearing the table).
        for &s in &self.cell_slot {
            self.slots[s as usize].0 = EMPTY;
        }
        self.cells.clear();
        self.cell_slot.clear();
        self.cell_points.clear();
        let n = input.len();
        if n == 0 {
            return;
        }
        if self.slots.is_empty() {
            self.grow(1024);
        }
        let inv = 1.0 / self.params.voxel_size;
        let limit = (BIAS - 2) as f64;

        // Bin the points, run by run: the table is touched once per run.
        self.runs.clear();
        let mut last_key = EMPTY;
        for (i, p) in input.points.iter().enumerate() {
            let k = key(
                cell_index(p[0], inv, limit),
                cell_index(p[1], inv, limit),
                cell_index(p[2], inv, limit),
            );
            if k != last_key {
                last_key = k;
                let cell = self.cell_for(k);
                self.runs.push((cell, i as u32));
            }
        }
        for (r, &(cell, start)) in self.runs.iter().enumerate() {
            let end = self.runs.get(r + 1).map_or(n as u32, |next| next.1);
            self.cell_points[cell as usize] += end - start;
        }
        let cells = self.cells.len();
        self.parent.clear();
        self.parent.extend(0..cells as u32);

        // Union with the 13 neighbours that come "after" each cell; the other 13 are covered
        // from their side. Keys are clamped two short of the field's ends, so +-1 never
        // carries into the next field.
        for c in 0..cells {
            let k = self.cells[c] as i64;
            let (x, y, z) = ((k >> 42) & MASK, (k >> 21) & MASK, k & MASK);
            for (dx, dy, dz) in FORWARD {
                let neighbour = ((x + dx) << 42) | ((y + dy) << 21) | (z + dz);
                if let Some(other) = self.lookup(neighbour as u64) {
                    union(&mut self.parent, c as u32, other);
                }
            }
        }

        // Roots (flattened, so the point pass reads them directly) and sizes per root.
        self.count.clear();
        self.count.resize(cells, 0);
        for c in 0..cells {
            let root = find(&mut self.parent, c as u32);
            self.parent[c] = root;
            self.count[root as usize] += self.cell_points[c];
        }

        // Keep points of large clusters, numbering clusters by their first point.
        self.cluster_of_root.clear();
        self.cluster_of_root.resize(cells, u32::MAX);
        self.sums.clear();
        let min_points = self.params.min_points as u32;
        for (r, &(cell, start)) in self.runs.iter().enumerate() {
            let root = self.parent[cell as usize] as usize;
            if self.count[root] < min_points {
                continue;
            }
            let (start, end) = (
                start as usize,
                self.runs.get(r + 1).map_or(n, |next| next.1 as usize),
            );
            let run = &input.points[start..end];
            if self.cluster_of_root[root] == u32::MAX {
                self.cluster_of_root[root] = self.clusters.len() as u32;
                self.clusters.push(Cluster {
                    points: 0,
                    centroid: Point3::origin(),
                    min: run[0],
                    max: run[0],
                });
                self.sums.push([0.0; 3]);
            }
            let index = self.cluster_of_root[root] as usize;
            let cluster = &mut self.clusters[index];
            cluster.points += run.len();
            // Point by point in input order, in locals: the same sums, bit for bit.
            let (mut min, mut max, mut sum) = (cluster.min, cluster.max, self.sums[index]);
            for p in run {
                for k in 0..3 {
                    min[k] = min[k].min(p[k]);
                    max[k] = max[k].max(p[k]);
                    sum[k] += p[k] as f64;
                }
            }
            (cluster.min, cluster.max, self.sums[index]) = (min, max, sum);
            out.points.extend_from_slice(run);
            out.pixels.extend_from_slice(&input.pixels[start..end]);
        }
        for (cluster, sum) in self.clusters.iter_mut().zip(&self.sums) {
            let n = cluster.points as f64;
            cluster.centroid = Point3::new(sum[0] / n, sum[1] / n, sum[2] / n);
        }
    }
}

/// Half of the 26 neighbour offsets: those lexicographically after (0, 0, 0).
const FORWARD: [(i64, i64, i64); 13] = [
    (0, 0, 1),
    (0, 1, -1),
    (0, 1, 0),
    (0, 1, 1),
    (1, -1, -1),
    (1, -1, 0),
    (1, -1, 1),
    (1, 0, -1),
    (1, 0, 0),
    (1, 0, 1),
    (1, 1, -1),
    (1, 1, 0),
    (1, 1, 1),
];

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let grand = parent[parent[x as usize] as usize];
        parent[x as usize] = grand; // path halving
        x = grand;
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // The smaller index becomes the root: deterministic.
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cloud(points: &[[f32; 3]]) -> PointCloud {
        let mut c = PointCloud::default();
        for (i, p) in points.iter().enumerate() {
            c.push(*p, i as u32);
        }
        c
    }

    /// A 5 cm square face at 2 m as a Kinect v2 samples it (4.2 mm between pixels).
    fn small_face(origin: [f32; 3]) -> Vec<[f32; 3]> {
        let step = 2.0 / 474.7;
        let n = (0.05 / step) as usize;
        let mut out = Vec::new();
        for i in 0..n {
            for j in 0..n {
                out.push([
                    origin[0] + i as f32 * step,
                    origin[1] + j as f32 * step,
                    origin[2],
                ]);
            }
        }
        out
    }

    #[test]
    fn a_five_centimetre_object_at_two_metres_survives_and_specks_do_not() {
        let mut points = small_face([0.3, 0.2, 2.0]);
        let face = points.len();
        assert!(face >= 100, "{face} points");
        // Isolated specks, far from each other and from the face.
        for k in 0..15 {
            points.push([-1.0 + k as f32 * 0.3, 1.5, 0.5]);
        }
        let mut filter = ClusterFilter::new(ClusterParams::default()).unwrap();
        let mut out = PointCloud::default();
        filter.filter(&cloud(&points), &mut out);
        assert_eq!(out.len(), face);
        assert_eq!(filter.clusters().len(), 1);
        let c = filter.clusters()[0];
        assert_eq!(c.points, face);
        assert!((c.centroid.z - 2.0).abs() < 1e-6);
        assert_eq!(
            out.pixels,
            (0..face as u32).collect::<Vec<_>>(),
            "input order kept"
        );
    }

    #[test]
    fn touching_voxels_join_and_distant_ones_do_not() {
        // Two lines of 12 points each, 0.2 m apart: two clusters. A diagonal neighbour joins.
        let mut points = Vec::new();
        for i in 0..12 {
            points.push([i as f32 * 0.01, 0.0, 0.0]);
            points.push([i as f32 * 0.01, 0.2, 0.0]);
        }
        let params = ClusterParams {
            voxel_size: 0.05,
            min_points: 10,
        };
        let mut filter = ClusterFilter::new(params).unwrap();
        let mut out = PointCloud::default();
        filter.filter(&cloud(&points), &mut out);
        assert_eq!(filter.clusters().len(), 2);
        // Bridge them with points in diagonal voxels every 0.05 m.
        for k in 1..4 {
            points.push([0.051 * k as f32, 0.051 * k as f32, 0.051 * k as f32 * 0.0]);
        }
        points.push([0.11, 0.2, 0.0]);
        filter.filter(&cloud(&points), &mut out);
        assert_eq!(filter.clusters().len(), 1, "{:?}", filter.clusters());
        assert_eq!(out.len(), points.len());
    }

    #[test]
    fn negative_coordinates_and_empty_input() {
        let points: Vec<[f32; 3]> = (0..30).map(|i| [-0.001 * i as f32, -5.0, -0.02]).collect();
        let mut filter = ClusterFilter::new(ClusterParams::default()).unwrap();
        let mut out = PointCloud::default();
        filter.filter(&cloud(&points), &mut out);
        assert_eq!(out.len(), 30);
        filter.filter(&PointCloud::default(), &mut out);
        assert!(out.is_empty() && filter.clusters().is_empty());
        assert!(
            ClusterFilter::new(ClusterParams {
                voxel_size: 0.0,
                min_points: 1
            })
            .is_err()
        );
    }

    /// The definition, brute force: points whose voxels touch (26-neighbourhood, through
    /// chains) form one cluster; clusters numbered by their first point.
    fn oracle(points: &[[f32; 3]], params: ClusterParams) -> (Vec<u32>, Vec<Cluster>) {
        let inv = 1.0 / params.voxel_size;
        let limit = (BIAS - 2) as f64;
        let cell = |c: f32| ((c as f64 * inv).floor()).clamp(-limit, limit) as i64;
        let cells: Vec<[i64; 3]> = points
            .iter()
            .map(|p| [cell(p[0]), cell(p[1]), cell(p[2])])
            .collect();
        let touch = |a: [i64; 3], b: [i64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() <= 1);
        let n = points.len();
        let mut label = vec![usize::MAX; n];
        let mut members = Vec::new();
        for start in 0..n {
            if label[start] != usize::MAX {
                continue;
            }
            let id = members.len();
            let mut group = vec![start];
            label[start] = id;
            let mut next = 0;
            while next < group.len() {
                let i = group[next];
                next += 1;
                for j in 0..n {
                    if label[j] == usize::MAX && touch(cells[i], cells[j]) {
                        label[j] = id;
                        group.push(j);
                    }
                }
            }
            group.sort_unstable();
            members.push(group);
        }
        let mut kept = Vec::new();
        let mut clusters = Vec::new();
        // Clusters come out in order of their first point: `members` is already in that
        // order (each BFS starts at the smallest unlabelled index).
        for group in members.iter().filter(|g| g.len() >= params.min_points) {
            let mut c = Cluster {
                points: group.len(),
                centroid: Point3::origin(),
                min: points[group[0]],
                max: points[group[0]],
            };
            let mut sum = [0.0f64; 3];
            for &i in group {
                for k in 0..3 {
                    c.min[k] = c.min[k].min(points[i][k]);
                    c.max[k] = c.max[k].max(points[i][k]);
                    sum[k] += points[i][k] as f64;
                }
            }
            let m = group.len() as f64;
            c.centroid = Point3::new(sum[0] / m, sum[1] / m, sum[2] / m);
            clusters.push(c);
            kept.extend(group.iter().map(|&i| i as u32));
        }
        kept.sort_unstable();
        (kept, clusters)
    }

    /// Points on a coarse lattice of voxel borders (exact multiples of the voxel size, and
    /// one ulp either side), in blobs and specks, far values and duplicates.
    fn point_strategy() -> impl Strategy<Value = [f32; 3]> {
        let coordinate = prop_oneof![
            4 => (-8i32..8, -1i32..=1).prop_map(|(k, ulp)| {
                let x = k as f32 * 0.05;
                match ulp {
                    -1 => x.next_down(),
                    1 => x.next_up(),
                    _ => x,
                }
            }),
            4 => -0.4f32..0.4,
            1 => Just(0.0f32),
            1 => Just(-0.0f32),
            1 => prop_oneof![Just(1e9f32), Just(-1e9f32), Just(f32::MAX), Just(f32::MIN)],
        ];
        [coordinate.clone(), coordinate.clone(), coordinate]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        #[test]
        fn labelling_equals_a_brute_force_search(
            points in proptest::collection::vec(point_strategy(), 0..160),
            min_points in 1usize..12,
            voxel in prop_oneof![Just(0.05f64), 0.01f64..0.3],
        ) {
            let params = ClusterParams { voxel_size: voxel, min_points };
            let mut filter = ClusterFilter::new(params).unwrap();
            let mut out = PointCloud::default();
            let input = cloud(&points);
            // Twice, with a different cloud in between: reused buffers change nothing.
            filter.filter(&input, &mut out);
            filter.filter(&cloud(&points[..points.len() / 2]), &mut out);
            filter.filter(&input, &mut out);
            let (kept, clusters) = oracle(&points, params);
            prop_assert_eq!(&out.pixels, &kept);
            let expected: Vec<[f32; 3]> = kept.iter().map(|&i| points[i as usize]).collect();
            prop_assert_eq!(&out.points, &expected);
            prop_assert_eq!(filter.clusters(), &clusters[..]);
        }

        #[test]
        fn cell_index_is_floor_then_clamp(bits in any::<u32>(), voxel in 0.001f64..10.0) {
            let inv = 1.0 / voxel;
            let limit = (BIAS - 2) as f64;
            let c = f32::from_bits(bits);
            let want = ((c as f64 * inv).floor()).clamp(-limit, limit) as i64;
            prop_assert_eq!(cell_index(c, inv, limit), want);
        }
    }

    #[test]
    fn cell_index_at_integers_halves_and_specials() {
        let limit = (BIAS - 2) as f64;
        for x in [
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.999_999_9,
            -1e-30,
            1e-30,
            1e30,
            -1e30,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ] {
            let want = ((x as f64).floor()).clamp(-limit, limit) as i64;
            assert_eq!(cell_index(x, 1.0, limit), want, "{x}");
        }
    }

    #[test]
    fn all_points_in_one_cell_and_a_table_that_grows() {
        let mut filter = ClusterFilter::new(ClusterParams::default()).unwrap();
        let mut out = PointCloud::default();
        let same = vec![[0.01f32, 0.02, 0.03]; 50];
        filter.filter(&cloud(&same), &mut out);
        assert_eq!(out.len(), 50);
        assert_eq!(filter.clusters().len(), 1);
        // Thousands of separate voxels (past the table's first size), then few again.
        let spread: Vec<[f32; 3]> = (0..5000).map(|i| [i as f32 * 0.2, 0.0, 0.0]).collect();
        filter.filter(&cloud(&spread), &mut out);
        assert!(out.is_empty() && filter.clusters().is_empty());
        let (kept, clusters) = oracle(
            &spread[..300],
            ClusterParams {
                voxel_size: 0.05,
                min_points: 1,
            },
        );
        let mut ones = ClusterFilter::new(ClusterParams {
            voxel_size: 0.05,
            min_points: 1,
        })
        .unwrap();
        ones.filter(&cloud(&spread), &mut out);
        ones.filter(&cloud(&spread[..300]), &mut out);
        assert_eq!(out.pixels, kept);
        assert_eq!(ones.clusters(), &clusters[..]);
        filter.filter(&cloud(&same), &mut out);
        assert_eq!(out.len(), 50);
    }
}
