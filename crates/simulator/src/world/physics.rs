//! Obstacles with physics: a rapier3d world holding the static scene (fixed bodies), the
//! robot's bodies (kinematic, moved to the joints the world's owner sets) and every
//! [`FlowSpec::Physics`](crate::scenario::FlowSpec::Physics) obstacle as a dynamic rigid
//! body, inserted at its start time. One physics step per simulation step, of the same
//! length. Contacts between an obstacle and the robot are read from the step's narrow phase
//! (a contact point at or below zero distance) and join the distance-based ground truth.
//!
//! The physics world exists only when a scenario has a physics obstacle; rapier runs on one
//! thread, so a run is deterministic on a machine.

use nalgebra::Vector3;
use parry3d::math::{Pose as ParryPose, Vec3};
use parry3d::shape::SharedShape;
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};
use reflex_core::Pose;
use reflex_core::math::parry_seam::{from_parry_pose, from_parry_vec, to_parry_pose};

use crate::scenario::GRAVITY;

/// How a physics obstacle starts (from its [`FlowSpec::Physics`](crate::scenario::FlowSpec)).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PhysicsStart {
    pub xyz: [f64; 3],
    pub velocity: [f64; 3],
    pub angular_velocity_deg: [f64; 3],
    pub density: f64,
    pub friction: f64,
    pub restitution: f64,
}

/// A physics obstacle: its shape, where the shape sits on the body, and once inserted its
/// handles.
struct Body {
    shape: SharedShape,
    /// The shape's pose relative to the body (orientation and shape offset).
    local: Pose,
    start: PhysicsStart,
    handles: Option<(RigidBodyHandle, ColliderHandle)>,
}

/// The physics world of a scenario (see the module docs).
pub(crate) struct Physics {
    world: PhysicsWorld,
    robot: Vec<(RigidBodyHandle, ColliderHandle)>,
    bodies: Vec<Body>,
    /// Whether the robot bodies have been placed once (the first placement teleports).
    robot_placed: bool,
}

impl std::fmt::Debug for Physics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Physics")
            .field("bodies", &self.bodies.len())
            .finish_non_exhaustive()
    }
}

impl Physics {
    /// A physics world stepping `dt` seconds, with the static scene `statics` (shape and world
    /// pose) and one kinematic body per robot shape in `robot` (shape and world pose now).
    pub fn new(dt: f64, statics: &[(SharedShape, Pose)], robot: &[(SharedShape, Pose)]) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vec3::new(GRAVITY[0] as f32, GRAVITY[1] as f32, GRAVITY[2] as f32);
        world.integration_parameters.dt = dt as f32;
        for (shape, pose) in statics {
            world.insert_collider(
                ColliderBuilder::new(shape.clone()).position(to_parry_pose(pose)),
                None,
            );
        }
        let robot = robot
            .iter()
            .map(|(shape, pose)| {
                world.insert(
                    RigidBodyBuilder::kinematic_position_based().pose(to_parry_pose(pose)),
                    ColliderBuilder::new(shape.clone()),
                )
            })
            .collect();
        Self {
            world,
            robot,
            bodies: Vec::new(),
            robot_placed: false,
        }
    }

    /// Registers a physics obstacle (inserted into the world by [`Physics::spawn`]); returns
    /// its index.
    pub fn add(&mut self, shape: SharedShape, local: Pose, start: PhysicsStart) -> usize {
        self.bodies.push(Body {
            shape,
            local,
            start,
            handles: None,
        });
        self.bodies.len() - 1
    }

    /// Moves the robot's kinematic bodies to these world poses (one per robot shape, in the
    /// order given to [`Physics::new`]); the next step sweeps them there, pushing what they
    /// meet.
    pub fn set_robot(&mut self, poses: &[ParryPose]) {
        for ((body, _), pose) in self.robot.iter().zip(poses) {
            let b = &mut self.world.bodies[*body];
            if self.robot_placed {
                b.set_next_kinematic_position(*pose);
            } else {
                b.set_position(*pose, true);
            }
        }
        self.robot_placed = true;
    }

    /// Inserts obstacle `index` at its start (its centre at `xyz`, its velocity and spin).
    pub fn spawn(&mut self, index: usize) {
        let b = &mut self.bodies[index];
        if b.handles.is_some() {
            return;
        }
        let s = &b.start;
        let v = |x: [f64; 3]| Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32);
        let w = s.angular_velocity_deg.map(f64::to_radians);
        let body = RigidBodyBuilder::dynamic()
            .translation(v(s.xyz))
            .linvel(v(s.velocity))
            .angvel(v(w))
            .ccd_enabled(true);
        let collider = ColliderBuilder::new(b.shape.clone())
            .position(to_parry_pose(&b.local))
            .density(s.density as f32)
            .friction(s.friction as f32)
            .restitution(s.restitution as f32);
        b.handles = Some(self.world.insert(body, collider));
    }

    /// One physics step.
    pub fn step(&mut self) {
        self.world.step();
    }

    /// The world pose of obstacle `index`'s body (its centre and orientation; the shape sits
    /// at [`Physics::local`] on it); `None` before it is spawned.
    pub fn body_pose(&self, index: usize) -> Option<Pose> {
        let (body, _) = self.bodies[index].handles?;
        Some(from_parry_pose(self.world.bodies[body].position()))
    }

    /// The shape's pose on obstacle `index`'s body.
    pub fn local(&self, index: usize) -> &Pose {
        &self.bodies[index].local
    }

    /// Obstacle `index`'s velocity (its centre of mass), m/s; zero before it is spawned.
    pub fn velocity(&self, index: usize) -> Vector3<f64> {
        match self.bodies[index].handles {
            Some((body, _)) => from_parry_vec(self.world.bodies[body].linvel()),
            None => Vector3::zeros(),
        }
    }

    /// Whether the last step found obstacle `index` touching a robot body (a contact point at
    /// or below zero distance).
    pub fn touches_robot(&self, index: usize) -> bool {
        let Some((_, collider)) = self.bodies[index].handles else {
            return false;
        };
        self.world.contact_pairs_with(collider).any(|pair| {
            let other = if pair.collider1 == collider {
                pair.collider2
            } else {
                pair.collider1
            };
            self.robot.iter().any(|(_, c)| *c == other)
                && pair
                    .find_deepest_contact()
                    .is_some_and(|(_, contact)| contact.dist <= 0.0)
        })
    }
}
