//! What the virtual camera sees: labelled parry shapes, static or moving.

use nalgebra::Vector3;
use parry3d::shape::SharedShape;

use crate::bounds::HullPlanes;
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::math::parry_seam::from_parry_vec;

/// The label of pixels that see nothing.
pub const NO_LABEL: u16 = 0;

/// One shape in a [`RenderScene`], with the label its pixels get.
#[derive(Clone)]
pub struct SceneBody {
    /// Label written into the label image where this body is the nearest hit (never 0).
    pub label: u16,
    /// The shape (parry3d, in its own frame).
    pub shape: SharedShape,
    /// Pose of the shape in the world.
    pub pose: Pose,
    /// Whether the body is in the scene (absent bodies are neither drawn nor cast).
    pub visible: bool,
    /// Bounding sphere in the shape's frame: centre and radius (the cheap precheck).
    pub(crate) local_center: Vector3<f64>,
    pub(crate) radius: f64,
    /// Face planes where the shape is a convex hull (parry's hull ray cast is inexact).
    pub(crate) hull: Option<std::sync::Arc<HullPlanes>>,
}

impl std::fmt::Debug for SceneBody {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SceneBody")
            .field("label", &self.label)
            .field("pose", &self.pose)
            .field("visible", &self.visible)
            .field("radius", &self.radius)
            .finish_non_exhaustive()
    }
}

impl SceneBody {
    fn new(label: u16, shape: SharedShape, pose: Pose) -> Result<Self> {
        if label == NO_LABEL {
            return Err(CoreError::Parameter {
                name: "scene body label",
                value: 0.0,
                message: "label 0 means 'nothing': give bodies labels from 1".into(),
            });
        }
        let sphere = shape.compute_local_bounding_sphere();
        let radius = sphere.radius as f64;
        if !radius.is_finite() {
            return Err(CoreError::Parameter {
                name: "scene body bounding radius",
                value: radius,
                message: format!("the shape of label {label} has no finite bounds"),
            });
        }
        Ok(Self {
            label,
            pose,
            visible: true,
            // Rounding of the f32 shape: grow the sphere a little so it always encloses it.
            local_center: from_parry_vec(sphere.center),
            radius: radius * (1.0 + 1e-5) + 1e-5,
            hull: shape
                .as_convex_polyhedron()
                .map(|h| std::sync::Arc::new(HullPlanes::of(h))),
            shape,
        })
    }

    /// Centre of the bounding sphere in the world.
    pub fn world_center(&self) -> Vector3<f64> {
        (self.pose * nalgebra::Point3::from(self.local_center)).coords
    }

    /// Radius of the bounding sphere, metres.
    pub fn bounding_radius(&self) -> f64 {
        self.radius
    }
}

/// Handle of a moving body in a [`RenderScene`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct DynamicId(pub usize);

/// The scene of the virtual cameras: static bodies (rendered once per camera and cached) and
/// dynamic bodies (the robot's links, obstacles) whose poses change between frames.
///
/// Adding a static body bumps [`RenderScene::static_revision`], which makes every camera render
/// its static image again at its next frame.
#[derive(Debug, Clone, Default)]
pub struct RenderScene {
    statics: Vec<SceneBody>,
    dynamics: Vec<SceneBody>,
    static_revision: u64,
}

impl RenderScene {
    /// An empty scene.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a body that never moves.
    pub fn add_static(&mut self, label: u16, shape: SharedShape, pose: Pose) -> Result<()> {
        self.statics.push(SceneBody::new(label, shape, pose)?);
        self.static_revision += 1;
        Ok(())
    }

    /// Adds a body that moves (set its pose with [`RenderScene::set_pose`]).
    pub fn add_dynamic(&mut self, label: u16, shape: SharedShape, pose: Pose) -> Result<DynamicId> {
        self.dynamics.push(SceneBody::new(label, shape, pose)?);
        Ok(DynamicId(self.dynamics.len() - 1))
    }

    /// Moves a dynamic body. An unknown id is ignored (ids come from this scene).
    pub fn set_pose(&mut self, id: DynamicId, pose: Pose) {
        if let Some(b) = self.dynamics.get_mut(id.0) {
            b.pose = pose;
        }
    }

    /// Shows or hides a dynamic body.
    pub fn set_visible(&mut self, id: DynamicId, visible: bool) {
        if let Some(b) = self.dynamics.get_mut(id.0) {
            b.visible = visible;
        }
    }

    /// The static bodies.
    pub fn statics(&self) -> &[SceneBody] {
        &self.statics
    }

    /// The dynamic bodies, in the order of their ids.
    pub fn dynamics(&self) -> &[SceneBody] {
        &self.dynamics
    }

    /// Changes whenever the static part of the scene changes.
    pub fn static_revision(&self) -> u64 {
        self.static_revision
    }
}
