//! Connected components of a point cloud on a voxel grid: noise rejection and obstacles.
//!
//! Points are binned into cubic voxels; voxels that touch (26-neighbourhood) form one
//! cluster. Clusters with fewer than `min_points` points are noise (a flying pixel, a speck of
//! dust) and are dropped, so an isolated point can never stop the robot. The default
//! (5 cm voxels, 20 points) keeps a 5 cm object at 2 m from a Kinect v2: at 2 m a pixel spans
//! 2 / 474.7 = 4.2 mm, so a 5 cm face covers about 12 x 12 = 140 pixels.
//!
//! Sort-based (O(N log N)), deterministic (ties broken by point index), and allocation-free
//! once the internal buffers have grown.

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
    /// (voxel key, point index), sorted.
    entries: Vec<(u64, u32)>,
    /// Unique voxel keys, sorted, and where each voxel's run starts in `entries`.
    cells: Vec<u64>,
    cell_start: Vec<u32>,
    /// Union-find over cells.
    parent: Vec<u32>,
    /// Points per root cell; then the kept cluster's index per root (u32::MAX = noise).
    count: Vec<u32>,
    cluster_of_root: Vec<u32>,
    /// Cell of each point, by point index.
    cell_of_point: Vec<u32>,
    clusters: Vec<Cluster>,
    sums: Vec<[f64; 3]>,
}

const BIAS: i64 = 1 << 20;
const MASK: i64 = (1 << 21) - 1;

fn key(ix: i64, iy: i64, iz: i64) -> u64 {
    (((ix + BIAS) & MASK) as u64) << 42
        | (((iy + BIAS) & MASK) as u64) << 21
        | ((iz + BIAS) & MASK) as u64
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

    /// Keeps the points of clusters with at least `min_points` points (input order kept).
    pub fn filter(&mut self, input: &PointCloud, out: &mut PointCloud) {
        out.clear();
        self.clusters.clear();
        let n = input.len();
        if n == 0 {
            return;
        }
        let inv = 1.0 / self.params.voxel_size;
        let limit = (BIAS - 2) as f64;
        self.entries.clear();
        for (i, p) in input.points.iter().enumerate() {
            let cell = |c: f32| ((c as f64 * inv).floor()).clamp(-limit, limit) as i64;
            self.entries
                .push((key(cell(p[0]), cell(p[1]), cell(p[2])), i as u32));
        }
        self.entries.sort_unstable();

        self.cells.clear();
        self.cell_start.clear();
        self.cell_of_point.clear();
        self.cell_of_point.resize(n, 0);
        for (k, &(key, point)) in self.entries.iter().enumerate() {
            if self.cells.last() != Some(&key) {
                self.cells.push(key);
                self.cell_start.push(k as u32);
            }
            self.cell_of_point[point as usize] = (self.cells.len() - 1) as u32;
        }
        let cells = self.cells.len();
        self.parent.clear();
        self.parent.extend(0..cells as u32);

        // Union with the 13 neighbours that come "after" each cell; the other 13 are covered
        // from their side.
        for c in 0..cells {
            let k = self.cells[c] as i64;
            let (x, y, z) = ((k >> 42) & MASK, (k >> 21) & MASK, k & MASK);
            for (dx, dy, dz) in FORWARD {
                let neighbour = ((x + dx) << 42) | ((y + dy) << 21) | (z + dz);
                if let Ok(other) = self.cells.binary_search(&(neighbour as u64)) {
                    union(&mut self.parent, c as u32, other as u32);
                }
            }
        }

        // Sizes per root.
        self.count.clear();
        self.count.resize(cells, 0);
        for c in 0..cells {
            let root = find(&mut self.parent, c as u32) as usize;
            let end = self.cell_start.get(c + 1).copied().unwrap_or(n as u32);
            self.count[root] += end - self.cell_start[c];
        }

        // Keep points of large clusters, numbering clusters by their first point.
        self.cluster_of_root.clear();
        self.cluster_of_root.resize(cells, u32::MAX);
        self.sums.clear();
        let min_points = self.params.min_points as u32;
        for (i, p) in input.points.iter().enumerate() {
            let root = find(&mut self.parent, self.cell_of_point[i]) as usize;
            if self.count[root] < min_points {
                continue;
            }
            if self.cluster_of_root[root] == u32::MAX {
                self.cluster_of_root[root] = self.clusters.len() as u32;
                self.clusters.push(Cluster {
                    points: 0,
                    centroid: Point3::origin(),
                    min: *p,
                    max: *p,
                });
                self.sums.push([0.0; 3]);
            }
            let index = self.cluster_of_root[root] as usize;
            let cluster = &mut self.clusters[index];
            cluster.points += 1;
            for (k, &c) in p.iter().enumerate() {
                cluster.min[k] = cluster.min[k].min(c);
                cluster.max[k] = cluster.max[k].max(c);
                self.sums[index][k] += c as f64;
            }
            out.push(*p, input.pixels[i]);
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
}
