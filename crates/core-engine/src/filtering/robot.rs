//! Filter 1: the robot's own points.
//!
//! A depth camera sees the robot; those points are not obstacles. The filter drops every point
//! inside the robot's padded geometry at its current joint state. Two modes:
//!
//! - [`RobotFilterMode::Obb`], the report's method: a point inside any link's padded oriented
//!   bounding box is the robot's.
//! - [`RobotFilterMode::Exact`]: a point within the padding of a link's collision shapes
//!   (convex hulls, primitives) is the robot's, so the arm's silhouette, not its boxes, is
//!   removed. The padded OBB stays as the fast pass before the exact test.
//!
//! Padding may grow with range, as depth noise does: `padding(p) = padding + padding_per_m2 *
//! |p - camera|^2`. Attached objects (a part in the gripper) are part of the robot.
//!
//! Cost follows the points near the robot: one box test against the whole robot's padded
//! bounds rejects the rest, then per-link bounds before any OBB or shape test.
//!
//! At constant padding (`padding_per_m2 == 0`, the default) the padded link bounds and boxes
//! are computed once per update, and the cells of the candidate grid are classified as points
//! reach them: a cell whose corners all pass one link's bounds, box and shape with a margin
//! (the sets are convex, so the whole cell does) is the robot's, and its points need no
//! test. Other cells' points are tested link by link, the last link hit first. The answers
//! are the per-point path's, point for point (tested).
//!
//! The exact test is "distance to the shape <= padding". For primitives the distance is
//! parry's `distance_to_point`; before it, each primitive has the analytic `f32` distance of
//! [`crate::bounds::point::PointBound`] (ball, box, cylinder, capsule), and where that test clears the padded surface by more
//! than [`BAND`] (its own and parry's rounding are orders of magnitude smaller) it answers, so
//! only points in that thin band go to parry. Convex hulls (the meshes of real robots) are
//! answered by their distance grid (one lookup; [`crate::bounds::HullBounds`], built once
//! with the shape), and where the grid cannot tell, by the hull's exact distance to its
//! boundary triangles ([`crate::bounds::HullPlanes::distance`]), not by parry's GJK (see
//! [`crate::bounds`] for why). Triangle meshes keep parry's answer.

use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};

use crate::bounds::HullBounds;
use crate::bounds::point::PointBound;
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::math::parry_seam::array_to_parry;
use crate::robot::{CollisionShape, Obb, RobotModel};
use crate::sensing::PointCloud;

const SQRT_3: f32 = 1.732_050_8;

/// How points are matched against the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobotFilterMode {
    /// Padded oriented bounding boxes per link (the report's method).
    Obb,
    /// Padded collision shapes, after the OBB pass.
    #[default]
    Exact,
}

/// Parameters of the robot filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotFilterParams {
    /// Padding around the robot's geometry, metres (default 0.03).
    pub padding: f64,
    /// Extra padding per square metre of range from the camera (default 0: constant).
    pub padding_per_m2: f64,
    /// OBBs or exact shapes.
    pub mode: RobotFilterMode,
}

impl Default for RobotFilterParams {
    fn default() -> Self {
        Self {
            padding: 0.03,
            padding_per_m2: 0.0,
            mode: RobotFilterMode::Exact,
        }
    }
}

/// An object held by the robot, moving with a link.
#[derive(Debug, Clone)]
pub struct AttachedObject {
    /// The link it is fixed to.
    pub link: usize,
    /// Its shape, posed in that link's frame.
    pub shape: CollisionShape,
    /// Its bounding box in the link frame, fitted once when attached (fitting is far too
    /// slow to repeat at every joint update).
    pub obb: Option<Obb>,
}

/// One box in the world, ready for the point test.
#[derive(Debug, Clone, Copy)]
struct WorldBox {
    centre: [f32; 3],
    /// Rows are the box axes in the world.
    axes: [[f32; 3]; 3],
    half: [f32; 3],
}

impl WorldBox {
    fn new(obb: &Obb) -> Self {
        let r = obb.pose.rotation.to_rotation_matrix();
        let m = r.matrix();
        let c = obb.pose.translation.vector;
        let axis = |k: usize| [m[(0, k)] as f32, m[(1, k)] as f32, m[(2, k)] as f32];
        Self {
            centre: [c.x as f32, c.y as f32, c.z as f32],
            axes: [axis(0), axis(1), axis(2)],
            half: [
                obb.half_extents.x as f32,
                obb.half_extents.y as f32,
                obb.half_extents.z as f32,
            ],
        }
    }

    fn corners(&self) -> impl Iterator<Item = [f32; 3]> + '_ {
        (0..8).map(move |i| {
            let mut c = self.centre;
            for (k, axis) in self.axes.iter().enumerate() {
                let s = if i & (1 << k) == 0 {
                    -self.half[k]
                } else {
                    self.half[k]
                };
                for (j, cj) in c.iter_mut().enumerate() {
                    *cj += s * axis[j];
                }
            }
            c
        })
    }

    /// This box with `pad` added to its half extents (as [`contains`](Self::contains) adds
    /// it), for the constant-padding path.
    fn padded(&self, pad: f32) -> Self {
        Self {
            half: self.half.map(|h| h + pad),
            ..*self
        }
    }

    /// [`contains`](Self::contains) of a box from [`padded`](Self::padded): the same
    /// comparisons without the addition.
    #[inline]
    fn contains_padded(&self, p: &[f32; 3]) -> bool {
        let d = [
            p[0] - self.centre[0],
            p[1] - self.centre[1],
            p[2] - self.centre[2],
        ];
        self.axes
            .iter()
            .zip(&self.half)
            .all(|(a, h)| (a[0] * d[0] + a[1] * d[1] + a[2] * d[2]).abs() <= *h)
    }

    #[inline]
    fn contains(&self, p: &[f32; 3], pad: f32) -> bool {
        let d = [
            p[0] - self.centre[0],
            p[1] - self.centre[1],
            p[2] - self.centre[2],
        ];
        self.axes
            .iter()
            .zip(&self.half)
            .all(|(a, h)| (a[0] * d[0] + a[1] * d[1] + a[2] * d[2]).abs() <= h + pad)
    }
}

/// Points closer than this to a padded surface (metres, plus [`BAND_PER_M`] per metre of the
/// shape's distance from the world origin) are left to parry's exact query.
const BAND: f32 = 1e-4;
/// Growth of [`BAND`] with the size of the coordinates (their `f32` rounding grows too).
const BAND_PER_M: f32 = 1e-6;

/// The test of a shape, by kind.
#[derive(Debug, Clone)]
enum FastShape {
    /// A box, cylinder, capsule or ball: the exact `f32` distance of [`PointBound`], placed.
    Primitive(PointBound),
    /// A convex hull: its planes, exact distance and distance grid.
    Hull { bounds: Arc<HullBounds> },
    /// No analytic test (triangle meshes): parry only.
    Exact,
}

/// A shape at the current joint state.
#[derive(Debug, Clone)]
struct ContainmentShape {
    pose: parry3d::math::Pose,
    shape: parry3d::shape::SharedShape,
    /// World to shape frame: `local[k] = axes[k] . (p - origin)`.
    axes: [[f32; 3]; 3],
    origin: [f32; 3],
    fast: FastShape,
    band: f32,
}

impl ContainmentShape {
    fn new(pose: parry3d::math::Pose, source: &CollisionShape) -> Self {
        let shape = source.shape.clone();
        use parry3d::math::Vec3;
        let axis = |v: Vec3| {
            let a = pose.rotation * v;
            [a.x, a.y, a.z]
        };
        let t = pose.translation;
        let fast = if PointBound::is_exact_for(shape.as_ref()) {
            FastShape::Primitive(PointBound::new(shape.as_ref(), &pose))
        } else if let Some(bounds) = &source.hull {
            FastShape::Hull {
                bounds: bounds.clone(),
            }
        } else {
            FastShape::Exact
        };
        let aabb = shape.compute_aabb(&pose);
        let size = aabb.mins.abs().max(aabb.maxs.abs()).element_sum();
        let band = BAND + BAND_PER_M * size;
        Self {
            pose,
            shape,
            axes: [axis(Vec3::X), axis(Vec3::Y), axis(Vec3::Z)],
            origin: [t.x, t.y, t.z],
            fast,
            band,
        }
    }

    /// Whether `p` is within `pad` of the shape: the exact answer, from the analytic test or
    /// the hull's grid where they clear the band.
    #[inline]
    fn within(&self, p: &[f32; 3], pad: f32) -> bool {
        let band = self.band;
        let distance = match &self.fast {
            FastShape::Hull { bounds, .. } => {
                let local = self.local(p);
                return bounds
                    .grid
                    .within(local, pad, band)
                    .unwrap_or_else(|| bounds.planes.distance(local) <= pad);
            }
            FastShape::Exact => return self.exact(p, pad),
            FastShape::Primitive(bound) => bound.distance(p[0], p[1], p[2]),
        };
        if distance <= pad - band {
            true
        } else if distance > pad + band {
            false
        } else {
            self.exact(p, pad)
        }
    }

    /// Whether the analytic test proves `p` within `pad` with `margin` to spare (metres
    /// beyond the band): then so does [`within`](Self::within) for every point whose
    /// distance is at most this one's plus `margin` (well above the `f32` rounding).
    /// Distances to convex shapes and the hull plane bound are convex in `p`, so all corners
    /// of a box passing means the whole box does.
    fn surely_within(&self, p: &[f32; 3], pad: f32, margin: f32) -> bool {
        match &self.fast {
            // The distance to a convex shape is convex, so an upper bound at every corner
            // of a box bounds it inside the box too: the grid's `g + e` is one lookup, where
            // the planes cost one product each.
            FastShape::Hull { bounds, .. } => bounds
                .grid
                .upper_bound(self.local(p))
                .is_some_and(|upper| upper <= pad - self.band - margin),
            FastShape::Exact => false,
            FastShape::Primitive(bound) => {
                bound.distance(p[0], p[1], p[2]) <= pad - self.band - margin
            }
        }
    }

    /// `p` in the shape's own frame.
    #[inline]
    fn local(&self, p: &[f32; 3]) -> [f32; 3] {
        let d = [
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ];
        self.axes.map(|a| a[0] * d[0] + a[1] * d[1] + a[2] * d[2])
    }

    /// Parry's exact padded containment (the rule itself).
    #[inline(never)]
    fn exact(&self, p: &[f32; 3], pad: f32) -> bool {
        self.shape
            .distance_to_point(&self.pose, array_to_parry(*p), true)
            <= pad
    }
}

/// Per link: its unpadded bounds and its boxes and shapes (attached objects included).
#[derive(Debug, Clone)]
struct LinkState {
    aabb: Aabb,
    boxes: std::ops::Range<usize>,
    shapes: std::ops::Range<usize>,
}

/// The robot filter. [`RobotFilter::update`] when the robot moves, [`RobotFilter::filter`]
/// per frame; nothing is allocated per frame once buffers have grown.
#[derive(Debug, Clone)]
pub struct RobotFilter {
    params: RobotFilterParams,
    attached: Vec<AttachedObject>,
    links: Vec<LinkState>,
    boxes: Vec<WorldBox>,
    shapes: Vec<ContainmentShape>,
    robot: Aabb,
    grid: CandidateGrid,
    /// Constant padding (`padding_per_m2 == 0`) with a candidate grid: that padding, and per
    /// link its bounds and boxes already padded, computed once per update rather than per
    /// point (the same `f32` values the per-point path computes).
    fixed: FixedPadding,
}

/// The padded geometry of [`RobotFilter::fixed`].
#[derive(Debug, Clone, Default)]
struct FixedPadding {
    /// `None`: padding not constant, or no grid (the per-point path).
    pad: Option<f32>,
    /// Per link: `aabb.loosened(pad * sqrt(3))` as `[lo, hi]`.
    bounds: Vec<[[f32; 3]; 2]>,
    /// `boxes[i].padded(pad)`, indexed by the links' box ranges.
    boxes: Vec<WorldBox>,
    /// Per grid cell: [`UNKNOWN`], [`INSIDE`] (every point of the cell is the robot's) or
    /// [`NOT_PROVEN`] (test point by point). Filled as points reach the cells (the filter
    /// takes `&self`, hence atomics; racing threads store the same value).
    cells: CellStates,
}

const UNKNOWN: u8 = 0;
const INSIDE: u8 = 1;
const NOT_PROVEN: u8 = 2;

/// See [`FixedPadding::cells`].
#[derive(Debug, Default)]
struct CellStates(Vec<std::sync::atomic::AtomicU8>);

impl Clone for CellStates {
    fn clone(&self) -> Self {
        use std::sync::atomic::{AtomicU8, Ordering};
        Self(
            self.0
                .iter()
                .map(|s| AtomicU8::new(s.load(Ordering::Relaxed)))
                .collect(),
        )
    }
}

/// How far (metres) a cell's corners are moved out for [`CandidateGrid::corners`], and how
/// far inside every test of the robot filter they must be for the whole cell to be called the
/// robot's: both far above the `f32` rounding of coordinates of a few metres (about 1e-6).
const CELL_MARGIN: f32 = 1e-4;

/// Padding is assumed to stay below its value at this range when the candidate grid is built
/// (beyond it, the filter falls back to testing every link's bounds).
const GRID_RANGE: f64 = 6.0;
/// Most cells of the candidate grid.
const GRID_MAX_CELLS: f64 = 65_536.0;

/// A coarse grid over the robot's bounds: per cell, a bit per link whose padded geometry may
/// reach into it. A point's cell gives its candidate links in O(1); most points near the
/// robot (the table under it, the floor) have none.
#[derive(Debug, Clone, Default)]
struct CandidateGrid {
    min: [f32; 3],
    /// Edge of a cell, and its inverse.
    cell: f32,
    inv_cell: f32,
    dims: [usize; 3],
    fdims: [f32; 3],
    masks: Vec<u32>,
    /// The padding the grid was built for (`None`: no grid, test every link).
    pad: Option<f32>,
}

impl CandidateGrid {
    fn build(&mut self, links: &[LinkState], robot: &Aabb, pad: f32) {
        self.masks.clear();
        self.pad = None;
        if links.is_empty() || links.len() > 32 {
            return;
        }
        let grow = pad * SQRT_3;
        let lo = robot.mins - parry3d::math::Vec3::splat(grow);
        let hi = robot.maxs + parry3d::math::Vec3::splat(grow);
        let size = hi - lo;
        let volume = (size.x * size.y * size.z) as f64;
        let cell = (volume / GRID_MAX_CELLS).cbrt().max(0.02) as f32;
        let dims = [
            (size.x / cell).ceil().max(1.0) as usize,
            (size.y / cell).ceil().max(1.0) as usize,
            (size.z / cell).ceil().max(1.0) as usize,
        ];
        self.min = [lo.x, lo.y, lo.z];
        self.cell = cell;
        self.inv_cell = 1.0 / cell;
        self.dims = dims;
        self.fdims = [dims[0] as f32, dims[1] as f32, dims[2] as f32];
        self.masks.resize(dims[0] * dims[1] * dims[2], 0);
        for (bit, link) in links.iter().enumerate() {
            let reach = link.aabb.loosened(grow);
            let range = |k: usize, a: f32, b: f32| {
                let first = (((a - self.min[k]) * self.inv_cell).floor().max(0.0) as usize)
                    .min(dims[k] - 1);
                let last = (((b - self.min[k]) * self.inv_cell).floor().max(0.0) as usize)
                    .min(dims[k] - 1);
                first..=last
            };
            for z in range(2, reach.mins.z, reach.maxs.z) {
                for y in range(1, reach.mins.y, reach.maxs.y) {
                    for x in range(0, reach.mins.x, reach.maxs.x) {
                        self.masks[(z * dims[1] + y) * dims[0] + x] |= 1 << bit;
                    }
                }
            }
        }
        self.pad = Some(pad);
    }

    /// The candidate links of the cell holding `p` (0 outside the grid).
    #[inline]
    fn candidates(&self, p: &[f32; 3]) -> u32 {
        self.index(p).map_or(0, |i| self.masks[i])
    }

    /// The cell holding `p`, if inside the grid.
    #[inline]
    fn index(&self, p: &[f32; 3]) -> Option<usize> {
        let x = (p[0] - self.min[0]) * self.inv_cell;
        let y = (p[1] - self.min[1]) * self.inv_cell;
        let z = (p[2] - self.min[2]) * self.inv_cell;
        // One combined test (also false for NaN), then plain conversions.
        let [fx, fy, fz] = self.fdims;
        if !(x >= 0.0 && y >= 0.0 && z >= 0.0 && x < fx && y < fy && z < fz) {
            return None;
        }
        // In range (checked above), so `as i32` truncates as `as usize` would, cheaper.
        let (x, y, z) = (x as i32 as usize, y as i32 as usize, z as i32 as usize);
        Some((z * self.dims[1] + y) * self.dims[0] + x)
    }

    /// The corners of cell `index`, grown by [`CELL_MARGIN`] (so that they hold every point
    /// [`index`](Self::index) puts in the cell, whatever its rounding).
    fn corners(&self, index: usize) -> [[f32; 3]; 8] {
        let [dx, dy, _] = self.dims;
        let at = [index % dx, (index / dx) % dy, index / (dx * dy)];
        let cell = self.cell as f64;
        let m = CELL_MARGIN as f64;
        let lo: [f64; 3] = std::array::from_fn(|k| self.min[k] as f64 + at[k] as f64 * cell - m);
        let hi: [f64; 3] = std::array::from_fn(|k| lo[k] + cell + 2.0 * m);
        std::array::from_fn(|i| {
            std::array::from_fn(|k| if i & (1 << k) == 0 { lo[k] } else { hi[k] } as f32)
        })
    }
}

impl RobotFilter {
    /// A filter with checked parameters.
    pub fn new(params: RobotFilterParams) -> Result<Self> {
        for (name, value) in [
            ("padding", params.padding),
            ("padding_per_m2", params.padding_per_m2),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(CoreError::Parameter {
                    name: if name == "padding" {
                        "padding"
                    } else {
                        "padding_per_m2"
                    },
                    value,
                    message:
                        "must be a finite number >= 0 (metres, or metres per square metre of range)"
                            .into(),
                });
            }
        }
        Ok(Self {
            params,
            attached: Vec::new(),
            links: Vec::new(),
            boxes: Vec::new(),
            shapes: Vec::new(),
            robot: Aabb::new_invalid(),
            grid: CandidateGrid::default(),
            fixed: FixedPadding::default(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RobotFilterParams {
        &self.params
    }

    /// Sets the constant padding, metres (takes effect at the next update).
    pub fn set_padding(&mut self, padding: f64) -> Result<()> {
        if !(padding.is_finite() && padding >= 0.0) {
            return Err(CoreError::Parameter {
                name: "padding",
                value: padding,
                message: "must be a finite number >= 0 (metres)".into(),
            });
        }
        self.params.padding = padding;
        Ok(())
    }

    /// Attaches an object to link `link` of `model` (takes effect at the next update).
    pub fn attach(&mut self, model: &RobotModel, link: usize, shape: CollisionShape) -> Result<()> {
        if link >= model.links().len() {
            return Err(CoreError::Parameter {
                name: "attached object link",
                value: link as f64,
                message: format!("the robot has {} links", model.links().len()),
            });
        }
        let obb = Obb::enclosing(std::slice::from_ref(&shape));
        self.attached.push(AttachedObject { link, shape, obb });
        Ok(())
    }

    /// Removes every attached object (takes effect at the next update).
    pub fn detach_all(&mut self) {
        self.attached.clear();
    }

    /// The attached objects.
    pub fn attached(&self) -> &[AttachedObject] {
        &self.attached
    }

    /// Places the robot's geometry at its link poses (world frame).
    pub fn update(&mut self, model: &RobotModel, poses: &[Pose]) -> Result<()> {
        model.check_link_poses(poses)?;
        self.links.clear();
        self.boxes.clear();
        self.shapes.clear();
        self.robot = Aabb::new_invalid();
        for (index, (link, pose)) in model.links().iter().zip(poses).enumerate() {
            let attached = self.attached.iter().filter(|a| a.link == index);
            let (boxes_start, shapes_start) = (self.boxes.len(), self.shapes.len());
            let mut aabb = Aabb::new_invalid();
            if let Some(obb) = link.obb {
                self.boxes.push(WorldBox::new(&obb.transformed(pose)));
            }
            for obb in attached.clone().filter_map(|object| object.obb) {
                self.boxes.push(WorldBox::new(&obb.transformed(pose)));
            }
            for shape in link.shapes.iter().chain(attached.map(|a| &a.shape)) {
                let placed = ContainmentShape::new(shape.parry_pose(pose), shape);
                aabb.merge(&placed.shape.compute_aabb(&placed.pose));
                self.shapes.push(placed);
            }
            if self.shapes.len() == shapes_start {
                continue;
            }
            // A box turned against the world axes reaches past its shapes' world AABB.
            for b in &self.boxes[boxes_start..] {
                for corner in b.corners() {
                    aabb.take_point(array_to_parry(corner));
                }
            }
            self.robot.merge(&aabb);
            self.links.push(LinkState {
                aabb,
                boxes: boxes_start..self.boxes.len(),
                shapes: shapes_start..self.shapes.len(),
            });
        }
        let grid_pad = self.params.padding + self.params.padding_per_m2 * GRID_RANGE * GRID_RANGE;
        self.grid.build(&self.links, &self.robot, grid_pad as f32);
        self.fix_padding();
        Ok(())
    }

    /// Fills [`RobotFilter::fixed`] when the padding is constant and the grid covers it (its
    /// buffers are reused across updates).
    fn fix_padding(&mut self) {
        let fixed = &mut self.fixed;
        let pad = self.params.padding as f32;
        fixed.pad = None;
        if self.params.padding_per_m2 != 0.0 || !self.grid.pad.is_some_and(|g| pad <= g) {
            return;
        }
        fixed.pad = Some(pad);
        fixed.bounds.clear();
        fixed.bounds.extend(self.links.iter().map(|link| {
            let b = link.aabb.loosened(pad * SQRT_3);
            [b.mins.into(), b.maxs.into()]
        }));
        fixed.boxes.clear();
        fixed.boxes.extend(self.boxes.iter().map(|b| b.padded(pad)));
        let cells = &mut fixed.cells.0;
        cells.truncate(self.grid.masks.len());
        for s in cells.iter_mut() {
            *s.get_mut() = UNKNOWN;
        }
        cells.resize_with(self.grid.masks.len(), Default::default);
    }

    /// Whether every point of grid cell `index` (candidate links `mask`) is the robot's:
    /// [`INSIDE`] when all the cell's corners pass some link's bounds, one of its boxes and
    /// one of its shapes with [`CELL_MARGIN`] to spare. The sets are convex (bounds, boxes,
    /// shapes; for hulls the plane bound), so the whole cell passes too, and its points get
    /// the answer the point-by-point tests give.
    #[cold]
    #[inline(never)]
    fn classify(&self, pad: f32, index: usize, mut mask: u32) -> u8 {
        let corners = self.grid.corners(index);
        let fixed = &self.fixed;
        let m = CELL_MARGIN;
        while mask != 0 {
            let bit = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let [lo, hi] = &fixed.bounds[bit];
            if !corners
                .iter()
                .all(|c| (0..3).all(|k| c[k] >= lo[k] + m && c[k] <= hi[k] - m))
            {
                continue;
            }
            let link = &self.links[bit];
            if !fixed.boxes[link.boxes.clone()].iter().any(|b| {
                let shrunk = WorldBox {
                    half: b.half.map(|h| h - m),
                    ..*b
                };
                corners.iter().all(|c| shrunk.contains_padded(c))
            }) {
                continue;
            }
            let shapes_pass = match self.params.mode {
                RobotFilterMode::Obb => true,
                RobotFilterMode::Exact => self.shapes[link.shapes.clone()]
                    .iter()
                    .any(|s| corners.iter().all(|c| s.surely_within(c, pad, m))),
            };
            if shapes_pass {
                return INSIDE;
            }
        }
        NOT_PROVEN
    }

    /// [`is_robot_near`](Self::is_robot_near) at constant padding: the candidate links of
    /// the point's grid cell against their precomputed padded bounds and boxes. `hint` is the
    /// link (as a one-bit mask) that held the last robot point: neighbouring pixels mostly
    /// lie on the same link, so it is tried first (the answer is the same in any order).
    #[inline(never)]
    fn is_robot_fixed(&self, pad: f32, p: &[f32; 3], hint: &mut u32) -> bool {
        use std::sync::atomic::Ordering;
        let Some(index) = self.grid.index(p) else {
            return false;
        };
        let mask = self.grid.masks[index];
        if mask == 0 {
            return false;
        }
        let state = &self.fixed.cells.0[index];
        match state.load(Ordering::Relaxed) {
            INSIDE => return true,
            UNKNOWN => {
                let s = self.classify(pad, index, mask);
                state.store(s, Ordering::Relaxed);
                if s == INSIDE {
                    return true;
                }
            }
            _ => {}
        }
        let first = mask & *hint;
        if first != 0 && self.fixed_link_contains(pad, first.trailing_zeros() as usize, p) {
            return true;
        }
        let mut rest = mask & !first;
        while rest != 0 {
            let link = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if self.fixed_link_contains(pad, link, p) {
                *hint = 1 << link;
                return true;
            }
        }
        false
    }

    /// [`link_contains`](Self::link_contains) at the constant padding of `fixed`.
    #[inline]
    fn fixed_link_contains(&self, pad: f32, index: usize, p: &[f32; 3]) -> bool {
        let fixed = &self.fixed;
        let [lo, hi] = &fixed.bounds[index];
        // As parry's `contains_local_point` on the loosened bounds.
        if p[0] < lo[0]
            || p[0] > hi[0]
            || p[1] < lo[1]
            || p[1] > hi[1]
            || p[2] < lo[2]
            || p[2] > hi[2]
        {
            return false;
        }
        let link = &self.links[index];
        if !fixed.boxes[link.boxes.clone()]
            .iter()
            .any(|b| b.contains_padded(p))
        {
            return false;
        }
        match self.params.mode {
            RobotFilterMode::Obb => true,
            RobotFilterMode::Exact => self.shapes[link.shapes.clone()]
                .iter()
                .any(|s| s.within(p, pad)),
        }
    }

    /// The padding that applies at point `p` seen from `camera`.
    #[inline]
    fn padding_at(&self, p: &[f32; 3], camera: &[f32; 3]) -> f32 {
        // Constant padding (the default): the same value without the f64 arithmetic.
        if self.params.padding_per_m2 == 0.0 {
            return self.params.padding as f32;
        }
        let d2 =
            (p[0] - camera[0]).powi(2) + (p[1] - camera[1]).powi(2) + (p[2] - camera[2]).powi(2);
        (self.params.padding + self.params.padding_per_m2 * d2 as f64) as f32
    }

    /// The whole robot's bounds grown by `max_pad * sqrt(3)` as `[lo, hi]`: a point outside
    /// is outside every link's padded bounds (a padded box turned against the world axes
    /// reaches up to sqrt(3) * pad past the unpadded corners along an axis).
    fn reach(&self, max_pad: f32) -> [[f32; 3]; 2] {
        let b = self.robot.loosened(max_pad * SQRT_3);
        [b.mins.into(), b.maxs.into()]
    }

    /// Whether `p` (seen from `camera`) belongs to the robot. The common case, a point away
    /// from the robot, is six comparisons inline; the rest is out of line so the filter loop
    /// stays small.
    #[inline]
    fn is_robot(
        &self,
        p: &[f32; 3],
        camera: &[f32; 3],
        max_pad: f32,
        reach: &[[f32; 3]; 2],
    ) -> bool {
        if !in_reach(p, reach) {
            return false;
        }
        self.is_robot_near(p, camera, max_pad)
    }

    /// [`is_robot`](Self::is_robot) for a point within the robot's padded bounds.
    #[inline(never)]
    fn is_robot_near(&self, p: &[f32; 3], camera: &[f32; 3], max_pad: f32) -> bool {
        if self.grid.pad.is_some_and(|pad| max_pad <= pad) {
            let mut mask = self.grid.candidates(p);
            if mask == 0 {
                return false;
            }
            let pad = self.padding_at(p, camera);
            while mask != 0 {
                let link = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if self.link_contains(&self.links[link], p, pad) {
                    return true;
                }
            }
            return false;
        }
        let pad = self.padding_at(p, camera);
        self.links
            .iter()
            .any(|link| self.link_contains(link, p, pad))
    }

    /// Whether `p` is within `pad` of one link (its bounds, then its boxes, then its shapes).
    #[inline]
    fn link_contains(&self, link: &LinkState, p: &[f32; 3], pad: f32) -> bool {
        let q = array_to_parry(*p);
        if !link.aabb.loosened(pad * SQRT_3).contains_local_point(q) {
            return false;
        }
        if !self.boxes[link.boxes.clone()]
            .iter()
            .any(|b| b.contains(p, pad))
        {
            return false;
        }
        match self.params.mode {
            RobotFilterMode::Obb => true,
            RobotFilterMode::Exact => self.shapes[link.shapes.clone()]
                .iter()
                .any(|s| s.within(p, pad)),
        }
    }

    /// Copies the points of `input` that are not the robot's into `out` (order kept). `camera`
    /// is the optical centre the points were seen from (for range-dependent padding). Returns
    /// the number of points removed.
    pub fn filter(&self, input: &PointCloud, camera: [f32; 3], out: &mut PointCloud) -> usize {
        let max_pad = self.max_padding(&camera);
        let reach = self.reach(max_pad);
        if let Some(pad) = self.fixed.pad {
            let mut hint = 0;
            out.assign_retained(input, |p, _| {
                !(in_reach(p, &reach) && self.is_robot_fixed(pad, p, &mut hint))
            });
        } else {
            out.assign_retained(input, |p, _| !self.is_robot(p, &camera, max_pad, &reach));
        }
        input.len() - out.len()
    }

    /// Calls `on_robot` with the pixel of every point of `input` that is the robot's.
    pub fn for_each_robot_point(
        &self,
        input: &PointCloud,
        camera: [f32; 3],
        mut on_robot: impl FnMut(u32),
    ) {
        let max_pad = self.max_padding(&camera);
        let reach = self.reach(max_pad);
        let mut hint = 0;
        for (p, &pixel) in input.points.iter().zip(&input.pixels) {
            let robot = match self.fixed.pad {
                Some(pad) => in_reach(p, &reach) && self.is_robot_fixed(pad, p, &mut hint),
                None => self.is_robot(p, &camera, max_pad, &reach),
            };
            if robot {
                on_robot(pixel);
            }
        }
    }

    /// The largest padding anywhere on the robot seen from `camera` (its farthest corner).
    fn max_padding(&self, camera: &[f32; 3]) -> f32 {
        if self.params.padding_per_m2 == 0.0 || self.links.is_empty() {
            return self.params.padding as f32;
        }
        let (lo, hi) = (self.robot.mins, self.robot.maxs);
        let far = Vector3::new(
            (camera[0] - lo.x).abs().max((camera[0] - hi.x).abs()),
            (camera[1] - lo.y).abs().max((camera[1] - hi.y).abs()),
            (camera[2] - lo.z).abs().max((camera[2] - hi.z).abs()),
        );
        // The farthest robot point is at most the farthest corner, grown by the padding itself
        // (solve conservatively with one extra iteration).
        let base = self.params.padding as f32;
        let k = self.params.padding_per_m2 as f32;
        let r = far.norm();
        let pad = base + k * r * r;
        base + k * (r + pad) * (r + pad)
    }

    /// The robot's padded geometry bounds (world), for tools and tests.
    pub fn bounds(&self) -> (Point3<f64>, Point3<f64>) {
        let (lo, hi) = (self.robot.mins, self.robot.maxs);
        (
            Point3::new(lo.x as f64, lo.y as f64, lo.z as f64),
            Point3::new(hi.x as f64, hi.y as f64, hi.z as f64),
        )
    }
}

/// Whether `p` is within `reach` (`[lo, hi]`); false for NaN.
#[inline]
fn in_reach(p: &[f32; 3], reach: &[[f32; 3]; 2]) -> bool {
    let [lo, hi] = reach;
    p[0] >= lo[0]
        && p[1] >= lo[1]
        && p[2] >= lo[2]
        && p[0] <= hi[0]
        && p[1] <= hi[1]
        && p[2] <= hi[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::pose_from_xyz_rpy;
    use crate::robot::LoadOptions;
    use proptest::prelude::*;

    fn arm() -> RobotModel {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/robots/reflex_arm6.urdf");
        RobotModel::from_urdf_file(&path, &LoadOptions::default()).unwrap()
    }

    fn cloud(points: &[[f32; 3]]) -> PointCloud {
        let mut c = PointCloud::default();
        for (i, p) in points.iter().enumerate() {
            c.push(*p, i as u32);
        }
        c
    }

    fn random_points(seed: u64, count: usize) -> Vec<[f32; 3]> {
        let mut state = seed | 1;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..count)
            .map(|_| [next() * 2.0 - 1.0, next() * 2.0 - 1.0, next() * 1.4])
            .collect()
    }

    /// The brute-force rules, link by link and shape by shape.
    fn oracle(
        model: &RobotModel,
        poses: &[Pose],
        p: &[f32; 3],
        pad: f64,
        mode: RobotFilterMode,
    ) -> bool {
        let point = Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        model.links().iter().zip(poses).any(|(link, pose)| {
            let Some(obb) = link.obb else { return false };
            let in_box = obb.transformed(pose).padded(pad + 1e-6).contains(&point);
            match mode {
                RobotFilterMode::Obb => in_box,
                RobotFilterMode::Exact => link.shapes.iter().any(|s| {
                    s.shape
                        .distance_to_point(&s.parry_pose(pose), array_to_parry(*p), true)
                        as f64
                        <= pad
                }),
            }
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn both_modes_match_the_brute_force_rules(
            q in proptest::collection::vec(-1.5f64..1.5, 6),
            seed in any::<u64>(),
        ) {
            let model = arm();
            let mut poses = model.pose_buffer();
            model.forward_kinematics(&q, &mut poses).unwrap();
            let points = random_points(seed, 3000);
            for mode in [RobotFilterMode::Obb, RobotFilterMode::Exact] {
                let mut filter = RobotFilter::new(RobotFilterParams { padding: 0.03, padding_per_m2: 0.0, mode }).unwrap();
                filter.update(&model, &poses).unwrap();
                let mut out = PointCloud::default();
                filter.filter(&cloud(&points), [3.0, 0.0, 2.0], &mut out);
                let kept: std::collections::BTreeSet<u32> = out.pixels.iter().copied().collect();
                for (i, p) in points.iter().enumerate() {
                    let robot = oracle(&model, &poses, p, 0.03, mode);
                    // Points within a micrometre of a boundary may fall either way in f32.
                    let robot_tight = oracle(&model, &poses, p, 0.03 - 1e-5, mode);
                    let robot_loose = oracle(&model, &poses, p, 0.03 + 1e-5, mode);
                    if robot_tight == robot_loose {
                        prop_assert_eq!(!kept.contains(&(i as u32)), robot, "{:?} point {} {:?}", mode, i, p);
                    }
                }
            }
        }
    }

    /// Shapes of every kind the analytic tests cover, in the frame `origin`.
    /// The distance from `q` to a hull given as its boundary triangles: 0 where `q` is below
    /// every triangle's plane (f64, oriented away from the centroid), else parry's distance to
    /// the triangle mesh (exact triangle projections, no GJK).
    fn hull_oracle_distance(
        mesh: &parry3d::shape::TriMesh,
        pose: &parry3d::math::Pose,
        q: parry3d::math::Vec3,
    ) -> f64 {
        let local = pose.inverse_transform_point(q);
        let v: Vec<Vector3<f64>> = mesh
            .vertices()
            .iter()
            .map(|p| Vector3::new(p.x as f64, p.y as f64, p.z as f64))
            .collect();
        let centroid = v.iter().sum::<Vector3<f64>>() / v.len() as f64;
        let l = Vector3::new(local.x as f64, local.y as f64, local.z as f64);
        let inside = mesh.indices().iter().all(|t| {
            let [a, b, c] = t.map(|i| v[i as usize]);
            let mut n = (b - a).cross(&(c - a));
            if n.dot(&(a - centroid)) < 0.0 {
                n = -n;
            }
            n.dot(&(l - a)) <= 0.0
        });
        if inside {
            0.0
        } else {
            parry3d::query::PointQuery::distance_to_local_point(mesh, local, false) as f64
        }
    }

    fn test_shapes(origin: Pose, seed: u64) -> Vec<CollisionShape> {
        let hull_points: Vec<[f32; 3]> = random_points(seed, 24)
            .into_iter()
            .map(|p| [p[0] * 0.1, p[1] * 0.07, p[2] * 0.12 - 0.05])
            .collect();
        let mut shapes = vec![
            CollisionShape::sphere(origin, 0.05),
            CollisionShape::cuboid(origin, [0.1, 0.06, 0.2]),
            CollisionShape::cylinder(origin, 0.04, 0.15),
            CollisionShape::capsule(origin, 0.03, 0.12),
        ];
        shapes.extend(CollisionShape::convex_hull(
            origin,
            &hull_points,
            "test".into(),
        ));
        shapes
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        /// The analytic f32 tests (and hull planes) answer exactly as parry's padded
        /// containment, also for points within micrometres of the padded surface.
        #[test]
        fn analytic_shape_tests_agree_with_parry(
            xyz in proptest::collection::vec(-1.0f64..1.0, 3),
            rpy in proptest::collection::vec(-3.1f64..3.1, 3),
            seed in any::<u64>(),
            pad in prop::sample::select(vec![0.0f32, 0.01, 0.03, 0.1]),
        ) {
            let origin = pose_from_xyz_rpy([xyz[0], xyz[1], xyz[2]], [rpy[0], rpy[1], rpy[2]]);
            let link = pose_from_xyz_rpy([0.3, -0.2, 0.5], [0.2, 0.0, 1.0]);
            for shape in test_shapes(origin, seed) {
                let placed = ContainmentShape::new(shape.parry_pose(&link), &shape);
                prop_assert!(!matches!(placed.fast, FastShape::Exact), "{:?}", shape.kind);
                // Primitives: parry's padded containment. Hulls: an independent oracle (the
                // hull as a parry triangle mesh, inside by f64 facet planes), compared away
                // from the padded surface's f32 rounding.
                let surface = placed.shape.as_convex_polyhedron().map(|h| {
                    let (v, i) = parry3d::transformation::convex_hull(h.points());
                    parry3d::shape::TriMesh::new(v, i).unwrap()
                });
                let exact = |p: &[f32; 3]| -> Option<bool> {
                    let q = array_to_parry(*p);
                    match &surface {
                        None => Some(placed.shape.distance_to_point(&placed.pose, q, true) <= pad),
                        Some(mesh) => {
                            let d = hull_oracle_distance(mesh, &placed.pose, q);
                            ((d - pad as f64).abs() > 1e-5).then_some(d <= pad as f64)
                        }
                    }
                };
                // Random points around the shape, then each pushed onto the padded surface
                // along its direction to the shape (and a hair either side).
                let centre = placed.pose.translation;
                for (i, r) in random_points(seed ^ 0x5eed, 400).into_iter().enumerate() {
                    let p = [
                        centre.x + (r[0] * 0.3),
                        centre.y + (r[1] * 0.3),
                        centre.z + (r[2] - 0.7) * 0.3,
                    ];
                    let q = array_to_parry(p);
                    let proj = placed.shape.project_point(&placed.pose, q, true);
                    let dir = (q - proj.point).normalize_or_zero();
                    let mut tests = vec![p];
                    if dir != parry3d::math::Vec3::ZERO {
                        for f in [-1e-6f32, -1e-7, 0.0, 1e-7, 1e-6, 2e-4] {
                            let on = proj.point + dir * (pad + f);
                            tests.push([on.x, on.y, on.z]);
                        }
                    }
                    for t in tests {
                        if let Some(expected) = exact(&t) {
                            prop_assert_eq!(
                                placed.within(&t, pad),
                                expected,
                                "{:?} point {} {:?} pad {}", shape.kind, i, t, pad
                            );
                        }
                    }
                }
            }
        }
    }

    /// The real meshes (UR5, Panda hulls at random joint states): every point the filter
    /// tests near a link (random ones around it and ones pushed to a hair off the padded
    /// surface) gets the oracle's answer, and the filter keeps exactly the points the
    /// brute-force rule keeps.
    #[test]
    #[ignore = "needs ../shared (real robot models); .ci/run runs it with --ignored"]
    fn real_meshes_agree_with_the_oracle() {
        use crate::planning::test_support::shared_model;
        for urdf in [
            "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
            "example-robot-data/robots/panda_description/urdf/panda.urdf",
        ] {
            let model = shared_model(urdf);
            let mut checked = 0usize;
            for (seed, pad) in [(1u64, 0.0f32), (2, 0.02), (3, 0.03), (4, 0.05)] {
                let mut q = model.home_positions();
                let r = random_points(seed, q.len());
                for (j, (qj, joint)) in q.iter_mut().zip(model.independent_joints()).enumerate() {
                    let t = (r[j][0] + 1.0) as f64 * 0.5;
                    let (lo, hi) = (joint.limits.lower.max(-3.0), joint.limits.upper.min(3.0));
                    *qj = lo + t.clamp(0.0, 1.0) * (hi - lo);
                }
                let mut poses = model.pose_buffer();
                model.forward_kinematics(&q, &mut poses).unwrap();
                let mut filter = RobotFilter::new(RobotFilterParams {
                    padding: pad as f64,
                    ..Default::default()
                })
                .unwrap();
                filter.update(&model, &poses).unwrap();
                let points = points_around_shapes(&filter, pad, seed);
                let meshes: Vec<_> = filter
                    .shapes
                    .iter()
                    .map(|s| {
                        s.shape.as_convex_polyhedron().map(|h| {
                            let (v, i) = parry3d::transformation::convex_hull(h.points());
                            parry3d::shape::TriMesh::new(v, i).unwrap()
                        })
                    })
                    .collect();
                let mut expected = Vec::new();
                for p in &points {
                    let q = array_to_parry(*p);
                    let mut verdict = Some(false);
                    for (s, mesh) in filter.shapes.iter().zip(&meshes) {
                        let d = match mesh {
                            Some(m) => hull_oracle_distance(m, &s.pose, q),
                            None => s.shape.distance_to_point(&s.pose, q, true) as f64,
                        };
                        if (d - pad as f64).abs() <= 1e-5 {
                            verdict = None;
                            break;
                        }
                        if d <= pad as f64 {
                            verdict = Some(true);
                            break;
                        }
                    }
                    expected.push(verdict);
                }
                let mut input = PointCloud::default();
                for (i, p) in points.iter().enumerate() {
                    input.push(*p, i as u32);
                }
                let mut out = PointCloud::default();
                filter.filter(&input, [2.0, 1.0, 1.5], &mut out);
                let kept: std::collections::HashSet<u32> = out.pixels.iter().copied().collect();
                for (i, (p, e)) in points.iter().zip(&expected).enumerate() {
                    if let Some(robot) = e {
                        checked += 1;
                        assert_eq!(
                            !kept.contains(&(i as u32)),
                            *robot,
                            "{urdf}: point {p:?} pad {pad}"
                        );
                    }
                }
            }
            assert!(checked > 1000, "{urdf}: only {checked} points decided");
        }
    }

    /// Points around every placed shape of `filter`: random ones near it and ones pushed onto
    /// its surface padded by `pad` (and a hair either side), where cells straddle the boundary.
    fn points_around_shapes(filter: &RobotFilter, pad: f32, seed: u64) -> Vec<[f32; 3]> {
        let mut out = Vec::new();
        for (j, placed) in filter.shapes.iter().enumerate() {
            let centre = placed.pose.translation;
            for r in random_points(seed ^ ((j as u64 + 1) * 0x9e37), 300) {
                let p = [
                    centre.x + r[0] * 0.15,
                    centre.y + r[1] * 0.15,
                    centre.z + (r[2] - 0.7) * 0.15,
                ];
                out.push(p);
                let q = array_to_parry(p);
                let proj = placed.shape.project_point(&placed.pose, q, true);
                let dir = (q - proj.point).normalize_or_zero();
                if dir != parry3d::math::Vec3::ZERO {
                    for f in [-2e-4f32, -1e-6, 0.0, 1e-6, 2e-4, -0.02] {
                        let on = proj.point + dir * (pad + f);
                        out.push([on.x, on.y, on.z]);
                    }
                }
            }
        }
        out
    }

    /// The robot points of `input` as pixels, by `filter` and by `for_each_robot_point`
    /// (which must agree).
    fn robot_pixels(filter: &RobotFilter, input: &PointCloud, camera: [f32; 3]) -> Vec<u32> {
        let mut out = PointCloud::default();
        filter.filter(input, camera, &mut out);
        let kept: std::collections::BTreeSet<u32> = out.pixels.iter().copied().collect();
        let removed: Vec<u32> = input
            .pixels
            .iter()
            .copied()
            .filter(|p| !kept.contains(p))
            .collect();
        let mut each = Vec::new();
        filter.for_each_robot_point(input, camera, |p| each.push(p));
        assert_eq!(each, removed);
        removed
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        /// The constant-padding path (bounds and boxes padded once per update, whole grid cells
        /// proven inside) answers as the per-point path, point for point, in both modes, with
        /// an attached object, at zero and larger paddings; and every point of a cell it
        /// calls inside (corners and edges included) is the robot's by the per-point path.
        #[test]
        fn constant_padding_path_equals_the_per_point_path(
            q in proptest::collection::vec(-1.5f64..1.5, 6),
            seed in any::<u64>(),
            pad in prop::sample::select(vec![0.0f64, 0.01, 0.03, 0.1]),
            exact in any::<bool>(),
        ) {
            let mode = if exact { RobotFilterMode::Exact } else { RobotFilterMode::Obb };
            let model = arm();
            let mut poses = model.pose_buffer();
            model.forward_kinematics(&q, &mut poses).unwrap();
            let mut fast = RobotFilter::new(RobotFilterParams { padding: pad, padding_per_m2: 0.0, mode }).unwrap();
            let tool = model.link_index("tool0").unwrap();
            fast.attach(&model, tool, CollisionShape::cuboid(
                pose_from_xyz_rpy([0.07, 0.0, 0.0], [0.3, 0.0, 0.0]),
                [0.1, 0.06, 0.08],
            )).unwrap();
            fast.update(&model, &poses).unwrap();
            prop_assert_eq!(fast.fixed.pad, Some(pad as f32));
            let mut slow = fast.clone();
            slow.fixed.pad = None;
            let mut points = random_points(seed, 2000);
            points.extend(points_around_shapes(&fast, pad as f32, seed));
            let input = cloud(&points);
            let camera = [2.0, 1.0, 1.5];
            let expected = robot_pixels(&slow, &input, camera);
            prop_assert_eq!(robot_pixels(&fast, &input, camera), expected.clone());
            // Again with the cells already classified, and from a clone.
            prop_assert_eq!(robot_pixels(&fast.clone(), &input, camera), expected);

            let states: Vec<u8> = fast.fixed.cells.0.iter().map(|s| s.load(std::sync::atomic::Ordering::Relaxed)).collect();
            let inside: Vec<usize> = (0..states.len()).filter(|&i| states[i] == INSIDE).collect();
            if pad >= 0.01 {
                prop_assert!(!inside.is_empty());
            }
            let g = &fast.grid;
            let mut probes = Vec::new();
            for (n, &index) in inside.iter().enumerate().take(200) {
                let [dx, dy, _] = g.dims;
                let at = [index % dx, (index / dx) % dy, index / (dx * dy)];
                let lo: [f32; 3] = std::array::from_fn(|k| g.min[k] + at[k] as f32 * g.cell);
                let r = random_points(seed ^ n as u64, 8);
                for (i, r) in r.iter().enumerate() {
                    // A corner (the nearest f32 to it), then random points in the cell.
                    probes.push(std::array::from_fn(|k| lo[k] + if i & (1 << k) == 0 { 0.0 } else { g.cell }));
                    let unit = [(r[0] + 1.0) / 2.0, (r[1] + 1.0) / 2.0, r[2] / 1.4];
                    probes.push(std::array::from_fn(|k| lo[k] + g.cell * unit[k].min(1.0)));
                }
            }
            let probes = cloud(&probes);
            prop_assert_eq!(robot_pixels(&fast, &probes, camera), robot_pixels(&slow, &probes, camera));
            for p in &probes.points {
                if g.index(p).is_some_and(|i| states[i] == INSIDE) {
                    let max_pad = slow.max_padding(&camera);
                    prop_assert!(slow.is_robot(p, &camera, max_pad, &slow.reach(max_pad)), "{:?}", p);
                }
            }
        }
    }

    #[test]
    fn range_dependent_padding_keeps_the_per_point_path() {
        let model = arm();
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&[0.0; 6], &mut poses).unwrap();
        let mut filter = RobotFilter::new(RobotFilterParams {
            padding_per_m2: 0.005,
            ..Default::default()
        })
        .unwrap();
        filter.update(&model, &poses).unwrap();
        assert_eq!(filter.fixed.pad, None);
        // Constant padding takes the fixed path, and leaves it when the padding changes.
        let mut constant = RobotFilter::new(RobotFilterParams::default()).unwrap();
        constant.update(&model, &poses).unwrap();
        assert_eq!(constant.fixed.pad, Some(0.03));
        let near = points_around_shapes(&constant, 0.03, 7);
        let input = cloud(&near);
        // Far from the camera the growing padding removes more than the constant one.
        let camera = [4.0, 0.0, 1.0];
        let growing = robot_pixels(&filter, &input, camera);
        let fixed = robot_pixels(&constant, &input, camera);
        assert!(
            growing.len() > fixed.len(),
            "{} {}",
            growing.len(),
            fixed.len()
        );
        assert!(fixed.iter().all(|p| growing.contains(p)));
    }

    #[test]
    fn exact_mode_removes_the_silhouette_not_the_box() {
        let model = arm();
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&[0.0; 6], &mut poses).unwrap();
        let wrist = poses[model.link_index("link_5").unwrap()];
        // The wrist is a sphere (r 0.05) centred 0.02 m along X; its OBB is a cube. A point in
        // the cube's corner but outside the padded sphere is an obstacle for the exact filter.
        let corner = wrist * Point3::new(0.02 + 0.05, 0.05, 0.05);
        let near_surface = wrist * Point3::new(0.02, 0.0, 0.05 + 0.02);
        let as_f32 = |p: Point3<f64>| [p.x as f32, p.y as f32, p.z as f32];
        let input = cloud(&[as_f32(corner), as_f32(near_surface), [2.0, 2.0, 2.0]]);
        let mut out = PointCloud::default();
        let mut obb = RobotFilter::new(RobotFilterParams {
            mode: RobotFilterMode::Obb,
            ..Default::default()
        })
        .unwrap();
        obb.update(&model, &poses).unwrap();
        assert_eq!(obb.filter(&input, [2.0, 0.0, 2.0], &mut out), 2);
        let mut exact = RobotFilter::new(RobotFilterParams::default()).unwrap();
        exact.update(&model, &poses).unwrap();
        assert_eq!(exact.filter(&input, [2.0, 0.0, 2.0], &mut out), 1);
        assert_eq!(out.pixels, vec![0, 2]);
    }

    #[test]
    fn padding_grows_with_range_and_attached_objects_count() {
        let model = arm();
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&[0.0; 6], &mut poses).unwrap();
        let tool = model.link_index("tool0").unwrap();
        let tip = poses[tool] * Point3::new(0.0, 0.0, 0.0);
        // 6 cm beyond the flange along +X: outside the default padding of link_6's disc.
        let p = poses[tool] * Point3::new(0.06, 0.0, 0.0);
        let input = cloud(&[[p.x as f32, p.y as f32, p.z as f32]]);
        let mut out = PointCloud::default();
        let camera_far = [(tip.x + 3.0) as f32, tip.y as f32, tip.z as f32];
        let mut filter = RobotFilter::new(RobotFilterParams::default()).unwrap();
        filter.update(&model, &poses).unwrap();
        assert_eq!(filter.filter(&input, camera_far, &mut out), 0);
        // 0.005 m per m^2 at about 3 m adds 4.5 cm of padding.
        let mut growing = RobotFilter::new(RobotFilterParams {
            padding_per_m2: 0.005,
            ..Default::default()
        })
        .unwrap();
        growing.update(&model, &poses).unwrap();
        assert_eq!(growing.filter(&input, camera_far, &mut out), 1);
        // A part held at the flange: a 10 cm cube centred 5 cm beyond tool0.
        let part = CollisionShape::cuboid(
            pose_from_xyz_rpy([0.07, 0.0, 0.0], [0.0; 3]),
            [0.1, 0.1, 0.1],
        );
        filter.attach(&model, tool, part).unwrap();
        filter.update(&model, &poses).unwrap();
        assert_eq!(filter.filter(&input, camera_far, &mut out), 1);
        filter.detach_all();
        filter.update(&model, &poses).unwrap();
        assert_eq!(filter.filter(&input, camera_far, &mut out), 0);
        assert!(
            filter
                .attach(&model, 99, CollisionShape::sphere(Pose::identity(), 0.1))
                .is_err()
        );
        assert!(
            RobotFilter::new(RobotFilterParams {
                padding: -1.0,
                ..Default::default()
            })
            .is_err()
        );
    }
}
