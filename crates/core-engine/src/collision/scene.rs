//! The robot against static scene shapes and against itself: the checks a planner makes
//! thousands of times per query.

use parry3d::query;
use parry3d::shape::SharedShape;

use crate::math::Pose;
use crate::math::parry_seam::to_parry_pose;
use crate::robot::RobotModel;

use super::srdf::DisabledPairs;

/// A named static obstacle: a table, a bin, a fence.
#[derive(Clone)]
pub struct SceneShape {
    /// Name for reports.
    pub name: String,
    /// Pose of the shape in the world.
    pub pose: Pose,
    /// The shape (parry3d; cylinders along the shape's Y axis, as in parry).
    pub shape: SharedShape,
}

impl std::fmt::Debug for SceneShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneShape")
            .field("name", &self.name)
            .field("pose", &self.pose)
            .finish_non_exhaustive()
    }
}

/// Which link pairs are checked for self-collision, and the queries over them.
#[derive(Debug, Clone)]
pub struct RobotCollider {
    /// Link pairs (a < b, both with shapes) that are checked.
    self_pairs: Vec<(usize, usize)>,
}

/// A pair of shapes in contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contact {
    /// Two links of the robot.
    SelfCollision { link_a: usize, link_b: usize },
    /// A link and a scene shape.
    Scene { link: usize, scene: usize },
}

impl RobotCollider {
    /// Checks every pair of links with shapes except parent-child pairs (they meet at their
    /// joint by construction) and the `disabled` pairs (from the SRDF).
    pub fn new(model: &RobotModel, disabled: &DisabledPairs) -> Self {
        let links = model.links();
        let adjacent = |a: usize, b: usize| {
            let parent_of = |l: usize| links[l].parent_joint.map(|j| model.joints()[j].parent);
            parent_of(a) == Some(b) || parent_of(b) == Some(a)
        };
        let mut self_pairs = Vec::new();
        for a in 0..links.len() {
            for b in a + 1..links.len() {
                if links[a].shapes.is_empty() || links[b].shapes.is_empty() {
                    continue;
                }
                if adjacent(a, b) || disabled.contains(a, b) {
                    continue;
                }
                self_pairs.push((a, b));
            }
        }
        Self { self_pairs }
    }

    /// The link pairs checked for self-collision.
    pub fn self_pairs(&self) -> &[(usize, usize)] {
        &self.self_pairs
    }

    /// The first self-collision found at these link poses, if any.
    pub fn self_collision(&self, model: &RobotModel, poses: &[Pose]) -> Option<Contact> {
        self.self_pairs
            .iter()
            .find(|&&(a, b)| links_touch(model, poses, a, b))
            .map(|&(a, b)| Contact::SelfCollision {
                link_a: a,
                link_b: b,
            })
    }

    /// The first link touching a scene shape (or closer than `margin` metres), if any.
    pub fn scene_collision(
        &self,
        model: &RobotModel,
        poses: &[Pose],
        scene: &[SceneShape],
        margin: f64,
    ) -> Option<Contact> {
        let scene_poses: Vec<_> = scene.iter().map(|s| to_parry_pose(&s.pose)).collect();
        for (link, (l, pose)) in model.links().iter().zip(poses).enumerate() {
            for shape in &l.shapes {
                let p = shape.parry_pose(pose);
                for (index, (s, sp)) in scene.iter().zip(&scene_poses).enumerate() {
                    let hit = if margin > 0.0 {
                        distance(&p, &shape.shape, sp, &s.shape) <= margin
                    } else {
                        intersects(&p, &shape.shape, sp, &s.shape)
                    };
                    if hit {
                        return Some(Contact::Scene { link, scene: index });
                    }
                }
            }
        }
        None
    }

    /// The smallest distance between any link and any scene shape, with the pair
    /// (`INFINITY` and `None` for an empty scene).
    pub fn scene_distance(
        &self,
        model: &RobotModel,
        poses: &[Pose],
        scene: &[SceneShape],
    ) -> (f64, Option<(usize, usize)>) {
        let mut best = (f64::INFINITY, None);
        for (link, (l, pose)) in model.links().iter().zip(poses).enumerate() {
            for shape in &l.shapes {
                let p = shape.parry_pose(pose);
                for (index, s) in scene.iter().enumerate() {
                    let d = distance(&p, &shape.shape, &to_parry_pose(&s.pose), &s.shape);
                    if d < best.0 {
                        best = (d, Some((link, index)));
                    }
                }
            }
        }
        best
    }
}

/// Whether any shape of link `a` touches any shape of link `b` at these link poses: the one
/// exact self-collision test, shared by [`RobotCollider`] and the pair sampling.
pub(crate) fn links_touch(model: &RobotModel, poses: &[Pose], a: usize, b: usize) -> bool {
    let links = model.links();
    links[a].shapes.iter().any(|sa| {
        let pa = sa.parry_pose(&poses[a]);
        links[b].shapes.iter().any(|sb| {
            let pb = sb.parry_pose(&poses[b]);
            intersects(&pa, &sa.shape, &pb, &sb.shape)
        })
    })
}

fn intersects(
    p1: &parry3d::math::Pose,
    s1: &SharedShape,
    p2: &parry3d::math::Pose,
    s2: &SharedShape,
) -> bool {
    // Every pair of the shapes Reflex builds is supported; an unsupported pair (never built
    // here) counts as touching, the safe answer.
    query::intersection_test(p1, s1.as_ref(), p2, s2.as_ref())
        .map(|r| r.intersecting)
        .unwrap_or(true)
}

fn distance(
    p1: &parry3d::math::Pose,
    s1: &SharedShape,
    p2: &parry3d::math::Pose,
    s2: &SharedShape,
) -> f64 {
    query::distance(p1, s1.as_ref(), p2, s2.as_ref())
        .map(|r| r.distance as f64)
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::pose_from_xyz_rpy;
    use crate::robot::LoadOptions;
    use parry3d::shape::Cuboid;

    /// Three links in a chain; c's box swings back over a's box when the elbow turns by pi.
    const FOLDING: &str = r#"<robot name="fold">
        <link name="a"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.4 0.1 0.1"/></geometry></collision></link>
        <link name="b"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.2 0.1 0.1"/></geometry></collision></link>
        <link name="c"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.4 0.1 0.1"/></geometry></collision></link>
        <joint name="j1" type="fixed"><origin xyz="1 0 0"/><parent link="a"/><child link="b"/></joint>
        <joint name="j2" type="revolute"><origin xyz="0 0 0"/><parent link="b"/><child link="c"/>
          <axis xyz="0 0 1"/><limit lower="-3.2" upper="3.2" velocity="1" effort="1"/></joint>
    </robot>"#;

    fn folding() -> RobotModel {
        RobotModel::from_urdf_str(FOLDING, None, &LoadOptions::default()).unwrap()
    }

    #[test]
    fn self_collision_respects_adjacency_and_disabled_pairs() {
        let model = folding();
        let collider = RobotCollider::new(&model, &DisabledPairs::none());
        assert_eq!(collider.self_pairs(), &[(0, 2)], "a-b and b-c are adjacent");
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&[0.0], &mut poses).unwrap();
        assert_eq!(collider.self_collision(&model, &poses), None);
        model
            .forward_kinematics(&[std::f64::consts::PI], &mut poses)
            .unwrap();
        assert_eq!(
            collider.self_collision(&model, &poses),
            Some(Contact::SelfCollision {
                link_a: 0,
                link_b: 2
            })
        );
        let srdf = r#"<robot name="fold"><disable_collisions link1="c" link2="a" reason="Never"/></robot>"#;
        let disabled = DisabledPairs::from_srdf_str(srdf, "test", &model).unwrap();
        let collider = RobotCollider::new(&model, &disabled);
        assert!(collider.self_pairs().is_empty());
        assert_eq!(collider.self_collision(&model, &poses), None);
    }

    #[test]
    fn srdf_with_unknown_links_is_refused_with_the_line() {
        let model = folding();
        let srdf = "<robot name=\"fold\">\n<disable_collisions link1=\"a\" link2=\"zz\"/></robot>";
        let err = DisabledPairs::from_srdf_str(srdf, "x.srdf", &model)
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2") && err.contains("'zz'"), "{err}");
    }

    #[test]
    fn scene_distance_is_the_analytic_gap() {
        let model = folding();
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&[0.0], &mut poses).unwrap();
        // Link c's box spans x in [1.3, 1.7]; a wall 0.25 m beyond it.
        let wall = SceneShape {
            name: "wall".into(),
            pose: pose_from_xyz_rpy([1.7 + 0.25 + 0.05, 0.0, 0.0], [0.0; 3]),
            shape: SharedShape::new(Cuboid::new(parry3d::math::Vec3::new(0.05, 1.0, 1.0))),
        };
        let collider = RobotCollider::new(&model, &DisabledPairs::none());
        let (d, pair) = collider.scene_distance(&model, &poses, std::slice::from_ref(&wall));
        assert!((d - 0.25).abs() < 1e-5, "{d}");
        assert_eq!(pair, Some((2, 0)));
        assert_eq!(
            collider.scene_collision(&model, &poses, std::slice::from_ref(&wall), 0.0),
            None
        );
        assert_eq!(
            collider.scene_collision(&model, &poses, std::slice::from_ref(&wall), 0.3),
            Some(Contact::Scene { link: 2, scene: 0 })
        );
    }
}
