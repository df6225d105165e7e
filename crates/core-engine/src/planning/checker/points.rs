//! The robot against the obstacle points: the points grid, one read per link's bounding
//! sphere, then its fine spheres; the exact distance for validation.

use crate::error::Result;
use crate::math::parry_seam::array_to_parry;
use crate::planning::fast_fk::FK_SLACK;

use super::Checker;
use super::scene::LINK_LANES;
use crate::planning::obstacles::{ObstacleGrid, ObstacleGroup};

impl Checker {
    /// The start tolerance in use: metres subtracted from every point's inflation (0 unless
    /// the planner is leaving a stop inside the clearance; see [`Planner::plan`](crate::planning::Planner::plan)).
    pub fn point_relief(&self) -> f32 {
        self.point_relief
    }

    /// Sets the start tolerance (clamped to >= 0; non-finite values count as 0).
    pub fn set_point_relief(&mut self, relief: f32) {
        self.point_relief = if relief.is_finite() {
            relief.max(0.0)
        } else {
            0.0
        };
        self.refresh_static_points();
    }

    /// Whether a link that never moves is within the points' inflation (less the relief).
    pub(super) fn refresh_static_points(&mut self) {
        let relief = self.point_relief;
        self.fixed.static_point_contact = self
            .fixed
            .static_spheres
            .iter()
            .any(|&(i, c)| self.grid.hits(&c, self.fine.sphere_radius[i] - relief));
    }

    /// Replaces the obstacle points (building the grid).
    pub fn set_obstacles(&mut self, groups: &[ObstacleGroup<'_>]) -> Result<()> {
        let reach = self.spheres.max_radius() + self.pad as f64 + FK_SLACK as f64;
        self.grid = ObstacleGrid::build(groups, self.config.grid_cell, reach)?;
        self.refresh_static_points();
        Ok(())
    }

    pub(super) fn points_clear(&mut self) -> bool {
        if self.grid.is_empty() {
            return true;
        }
        let relief = self.point_relief;
        // Links that never move were found clear when the points came; the moving ones'
        // bounding spheres go against the points' box first, eight at a time.
        for block in 0..self.at.bound_lanes.len() {
            let mut bits = self.grid.near_bounds(&self.at.bound_lanes[block], relief);
            while bits != 0 {
                let l = self.fine.lane_link[block * LINK_LANES + bits.trailing_zeros() as usize];
                bits &= bits - 1;
                if !self.link_points_clear(l, relief) {
                    return false;
                }
            }
        }
        true
    }

    /// Whether moving link `l`'s padded spheres are clear of the points (less `relief`):
    /// its bounding sphere's grid read, then its fine spheres.
    #[inline]
    fn link_points_clear(&mut self, l: usize, relief: f32) -> bool {
        let Some((c, r)) = self.bounding_world(l) else {
            return true;
        };
        if !self.grid.may_hit(&c, r - relief) {
            return true;
        }
        self.ensure_link(l);
        !self.fine.link_range[l].clone().any(|i| {
            self.grid
                .hits(&self.world(i), self.fine.sphere_radius[i] - relief)
        })
    }

    /// The deepest intrusion of a padded sphere into a point's inflation at `q`, metres (0
    /// when none): with the inflation reduced by this much (plus a hair), the points test
    /// passes at `q`.
    pub fn point_penetration(&mut self, q: &[f64]) -> f32 {
        self.point_intrusion(q).0
    }

    /// At `q`: the deepest intrusion of a padded sphere into a point's inflation (as
    /// [`Checker::point_penetration`]), and the sum over the spheres of the square of each
    /// one's deepest intrusion, metres squared (a measure that every intruding sphere moves,
    /// which the escape descends where the deepest one alone is stuck). Zeros for a
    /// wrong-length `q`.
    pub fn point_intrusion(&mut self, q: &[f64]) -> (f32, f32) {
        if !self.update(q) {
            return (0.0, 0.0);
        }
        self.ensure_all_links();
        let (mut worst, mut squares) = (0.0f32, 0.0f32);
        for i in 0..self.at.wx.len() {
            let c = self.world(i);
            let r = self.fine.sphere_radius[i];
            let mut deepest = 0.0f32;
            self.grid.for_each_within(&c, r, |k| {
                let (p, w) = self.grid.point(k);
                let d =
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
                deepest = deepest.max(r + w - d);
                true
            });
            worst = worst.max(deepest);
            squares += deepest * deepest;
        }
        (worst, squares)
    }

    /// (link, point index in the grid) of the first point within its inflation (less the
    /// start tolerance; `raw`: touching, the inflation ignored) of a shape. Candidates come
    /// from the link's fine spheres (they cover the shapes, so a point within `w` of a shape
    /// is within `r + w` of some sphere); only those get the exact parry distance, so a path
    /// that passed the planning check costs little more than grid reads.
    pub(super) fn first_exact_point_contact(&mut self, raw: bool) -> Option<(usize, usize)> {
        if self.grid.is_empty() {
            return None;
        }
        let relief = if raw { 0.0 } else { self.point_relief };
        for l in 0..self.fine.link_range.len() {
            let Some((c, r)) = self.bounding_world(l) else {
                continue;
            };
            if !self.grid.may_hit(&c, r - relief) {
                continue;
            }
            self.ensure_link(l);
            let mut found = None;
            for i in self.fine.link_range[l].clone() {
                let c = self.world(i);
                let r = self.fine.exact_radius[i] - relief;
                if !self.grid.may_hit(&c, r) {
                    continue;
                }
                self.ensure_poses();
                let shapes = &self.model.links()[l].shapes;
                let pose_l = &self.at.poses[l];
                self.grid.for_each_within(&c, r, |k| {
                    let (p, w) = self.grid.point(k);
                    let limit = if raw { 0.0 } else { w - relief };
                    let p = array_to_parry(p);
                    for shape in shapes {
                        let pose = shape.parry_pose(pose_l);
                        if shape.shape.distance_to_point(&pose, p, true) <= limit {
                            found = Some((l, k));
                            return false;
                        }
                    }
                    true
                });
                if found.is_some() {
                    return found;
                }
            }
        }
        None
    }
}
