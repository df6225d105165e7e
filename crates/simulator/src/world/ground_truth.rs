//! Ground truth: parry3d distance queries between every robot shape (links and tool, at the
//! joints last set) and each obstacle present; the true minimum distance per obstacle and
//! contacts (distance 0: touching or penetrating). Recorded for scoring, never fed to a
//! controller.

use nalgebra::Translation3;
use reflex_core::Pose;
use reflex_core::math::parry_seam::to_parry_pose;

use super::{Motion, World};

/// Values of a body's one joint at which [`World::contact_has_no_escape`] tries it (5
/// degrees apart over a full turn).
pub(crate) const ESCAPE_SAMPLES: usize = 73;
use crate::error::{Result, SimError};
use crate::events::Event;

impl World {
    /// Ends the step: measures the ground truth (contact events) and, at the last step,
    /// records the end of the run.
    pub fn end_step(&mut self) -> Result<()> {
        let t = self.time();
        self.ground_truth(t)?;
        if self.is_finished() {
            self.pending.push(Event::Finished {
                t,
                steps: self.step,
                contacts: self.contacts,
            });
        }
        Ok(())
    }

    fn ground_truth(&mut self, t: f64) -> Result<()> {
        for o in &mut self.obstacles {
            if !o.present {
                continue;
            }
            // A physics obstacle also counts as touching when the physics step found it in
            // contact with a robot body.
            let physics_contact = match (&o.motion, &self.physics) {
                (Motion::Physics(k), Some(p)) => p.touches_robot(*k),
                _ => false,
            };
            let obstacle_pose = to_parry_pose(&o.pose);
            let mut best = (f64::INFINITY, 0usize);
            for (k, (b, pose)) in self.robot_bodies.iter().zip(&self.robot_parry).enumerate() {
                let d = parry3d::query::distance(pose, &*b.shape, &obstacle_pose, &*o.shape)
                    .map_err(|_| {
                        SimError::GroundTruth(format!(
                            "parry cannot measure the distance between '{}' and obstacle '{}' \
                             (two triangle meshes?); give the obstacle a primitive or convex shape",
                            b.label_name, o.name
                        ))
                    })?
                    .distance as f64;
                if d < best.0 {
                    best = (d, k);
                }
            }
            if !best.0.is_finite() {
                continue; // a robot without shapes
            }
            let (d, k) = best;
            let link = &self.robot_bodies[k].label_name;
            o.distance = Some(d);
            o.nearest_body = Some(k);
            if o.summary.min_distance.is_none_or(|m| d < m) {
                o.summary.min_distance = Some(d);
                o.summary.min_distance_time = Some(t);
                o.summary.min_distance_link = Some(link.clone());
            }
            let contact = d <= 0.0 || physics_contact;
            if contact {
                o.summary.contact_steps += 1;
            }
            if contact && !o.in_contact {
                o.summary.contacts += 1;
                self.contacts += 1;
                if o.summary.first_contact.is_none() {
                    o.summary.first_contact = Some(t);
                    o.summary.first_contact_link = Some(link.clone());
                }
                self.pending.push(Event::ContactBegan {
                    t,
                    obstacle: o.name.clone(),
                    link: link.clone(),
                });
            } else if !contact && o.in_contact {
                self.pending.push(Event::ContactEnded {
                    t,
                    obstacle: o.name.clone(),
                    distance: d,
                });
            }
            o.in_contact = contact;
        }
        Ok(())
    }

    /// The smallest true distance between the robot along `preview` (seconds ahead of now,
    /// joints) and every obstacle where its flow puts it at that time, metres; `None` without
    /// obstacles in the cell.
    pub fn preview_true_distance(&self, preview: &[(f64, Vec<f64>)]) -> Result<Option<f64>> {
        let t = self.time();
        let mut poses = vec![Pose::identity(); self.model.links().len()];
        let mut best: Option<f64> = None;
        for (ahead, q) in preview {
            self.model
                .forward_kinematics_from(&self.base, q, &mut poses)?;
            for o in self.obstacles.iter().filter(|o| o.present) {
                let at = t + ahead;
                let pose = to_parry_pose(&match &o.motion {
                    Motion::Flow(flow) => Translation3::from(flow.position(at - o.start)) * o.local,
                    // A body of the physics world: on at its velocity now.
                    Motion::Physics(_) => Translation3::from(o.velocity * *ahead) * o.pose,
                });
                for b in &self.robot_bodies {
                    let body = to_parry_pose(&(poses[b.link] * b.local));
                    // A pair parry cannot measure was refused by the ground truth already.
                    if let Ok(d) = parry3d::query::distance(&body, &*b.shape, &pose, &*o.shape) {
                        let d = d.distance as f64;
                        best = Some(best.map_or(d, |m| m.min(d)));
                    }
                }
            }
        }
        Ok(best)
    }

    /// An obstacle's true speed over the last step, m/s (from its flow or its body).
    pub(crate) fn obstacle_speeds(&self) -> impl Iterator<Item = (Option<f64>, f64)> + '_ {
        let (t, dt) = (self.time(), self.dt);
        self.obstacles.iter().map(move |o| {
            let d = if o.present { o.distance } else { None };
            let speed = match &o.motion {
                Motion::Flow(flow) => {
                    (flow.position(t - o.start) - flow.position(t - dt - o.start)).norm() / dt
                }
                Motion::Physics(_) => o.velocity.norm(),
            };
            (d, speed)
        })
    }

    /// The robot body nearest to obstacle `k` at the last ground truth: its label name and
    /// whether no joint moves it (a base link: no motion of the robot takes it away).
    pub(crate) fn nearest_body(&self, k: usize) -> Option<(&str, bool)> {
        let b = &self.robot_bodies[self.obstacles.get(k)?.nearest_body?];
        let fixed = self.moving_joints_above(b.link).next().is_none();
        Some((&b.label_name, fixed))
    }

    /// The joints that move `link`: those between it and the root that are not fixed,
    /// nearest first.
    fn moving_joints_above(&self, link: usize) -> impl Iterator<Item = usize> + '_ {
        let (links, joints) = (self.model.links(), self.model.joints());
        std::iter::successors(links[link].parent_joint, move |&j| {
            links[joints[j].parent].parent_joint
        })
        .filter(move |&j| joints[j].kind != reflex_core::robot::JointKind::Fixed)
    }

    /// Whether obstacle `k` overlaps its nearest robot body at every one of
    /// [`ESCAPE_SAMPLES`] values of the one joint that moves that body, spread over the
    /// joint's range (a turn of at most a full circle), the other joints as they are: then no
    /// motion of the robot takes the body out of the obstacle (a link turning about its own
    /// axis, struck by something that reaches it at every angle). False when no joint or
    /// more than one moves the body, or when that joint mimics another.
    pub(crate) fn contact_has_no_escape(&self, k: usize) -> bool {
        let Some(b) = self
            .obstacles
            .get(k)
            .and_then(|o| o.nearest_body)
            .map(|i| &self.robot_bodies[i])
        else {
            return false;
        };
        let (links, joints) = (self.model.links(), self.model.joints());
        let movers: Vec<usize> = self.moving_joints_above(b.link).collect();
        let [j] = movers[..] else {
            return false;
        };
        let joint = &joints[j];
        let Some(slot) = self
            .model
            .independent_joints()
            .position(|other| other.name == joint.name)
        else {
            return false;
        };
        let (lower, upper) = match joint.kind {
            reflex_core::robot::JointKind::Continuous => {
                (-std::f64::consts::PI, std::f64::consts::PI)
            }
            _ => (joint.limits.lower, joint.limits.upper),
        };
        let upper = if joint.kind == reflex_core::robot::JointKind::Prismatic {
            upper
        } else {
            upper.min(lower + std::f64::consts::TAU)
        };
        if !(lower.is_finite() && upper.is_finite() && lower <= upper) {
            return false;
        }
        let o = &self.obstacles[k];
        let obstacle = to_parry_pose(&o.pose);
        let mut q = self.q.clone();
        let mut poses = vec![Pose::identity(); links.len()];
        (0..ESCAPE_SAMPLES).all(|i| {
            q[slot] = lower + (upper - lower) * i as f64 / (ESCAPE_SAMPLES - 1) as f64;
            if self
                .model
                .forward_kinematics_from(&self.base, &q, &mut poses)
                .is_err()
            {
                return false;
            }
            let body = to_parry_pose(&(poses[b.link] * b.local));
            parry3d::query::intersection_test(&body, &*b.shape, &obstacle, &*o.shape)
                .is_ok_and(|hit| hit.intersecting)
        })
    }

    /// The slowest camera's frame period, seconds.
    pub(crate) fn slowest_frame_period(&self) -> f64 {
        1.0 / self
            .cameras
            .iter()
            .map(|k| k.rate)
            .fold(f64::INFINITY, f64::min)
    }
}
