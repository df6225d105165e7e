//! The validation check (exact shapes, no padding) and the explanation of a failed check.

use super::Checker;

impl Checker {
    /// The exact check: parry shapes against the points (distance within each point's
    /// inflation, less the start tolerance), the scene and the robot itself, no padding.
    pub fn valid_exact(&mut self, q: &[f64]) -> bool {
        self.exact_free(q, false)
    }

    /// Whether the exact shapes at `q` are free: no point inside or on a shape (inflation
    /// ignored), no scene contact, no self-collision. The start tolerance requires this.
    pub fn valid_exact_raw_points(&mut self, q: &[f64]) -> bool {
        self.exact_free(q, true)
    }

    /// The exact check, with the points' inflation (`raw_points` false) or without it.
    pub(super) fn exact_free(&mut self, q: &[f64], raw_points: bool) -> bool {
        self.checks += 1;
        if !self.update(q) {
            return false;
        }
        self.first_exact_point_contact(raw_points).is_none()
            && self.scene_exact().is_none()
            && self.self_exact().is_none()
    }

    /// Why `q` is invalid (`None` when it is valid), in words for error messages; `padded`:
    /// by the planning check, else by the exact check.
    pub fn explain(&mut self, q: &[f64], padded: bool) -> Option<String> {
        if !self.update(q) {
            return Some("the joint vector has the wrong length".into());
        }
        self.ensure_all_links();
        let point_link = if padded {
            let relief = self.point_relief;
            (0..self.at.wx.len())
                .find(|&i| {
                    self.grid
                        .hits(&self.world(i), self.fine.sphere_radius[i] - relief)
                })
                .map(|i| self.fine.sphere_link[i])
        } else {
            self.first_exact_point_contact(false).map(|(l, _)| l)
        };
        let links = self.model.links().to_vec();
        if let Some(l) = point_link {
            return Some(format!(
                "link '{}' is within the inflation (clearance + predicted motion) of an obstacle point",
                links[l].name
            ));
        }
        let scene = if padded {
            self.scene_spheres()
        } else {
            self.scene_exact()
        };
        if let Some((l, s)) = scene {
            return Some(format!(
                "link '{}' touches scene shape '{}'",
                links[l].name, self.scene[s].shape.name
            ));
        }
        let self_pair = if padded {
            self.self_spheres()
        } else {
            self.self_exact()
        };
        if let Some((a, b)) = self_pair {
            return Some(format!(
                "links '{}' and '{}' collide (self-collision)",
                links[a].name, links[b].name
            ));
        }
        None
    }
}
