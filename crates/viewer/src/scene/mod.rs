//! What the 3D view shows and how: the orbit camera, the meshes of the render scene's bodies
//! and the one legend of colours.

pub mod camera;
pub mod mesh;

use crate::session::classify::PointClass;

/// An sRGB colour with alpha, as the screen shows it (0 to 255).
pub type Rgba = [u8; 4];

/// The legend: every colour the 3D view uses, in one place.
pub mod legend {
    use super::Rgba;

    /// Robot links (lit).
    pub const ROBOT: Rgba = [235, 125, 20, 255];
    /// The static scene (lit).
    pub const STATIC_BODY: Rgba = [165, 168, 175, 255];
    /// Moving obstacles' bodies (lit).
    pub const OBSTACLE_BODY: Rgba = [120, 90, 190, 255];
    /// Points the robot filter dropped.
    pub const ROBOT_POINTS: Rgba = [255, 225, 0, 255];
    /// Points the static filter dropped.
    pub const STATIC_POINTS: Rgba = [70, 130, 230, 255];
    /// Points the noise-cluster filter dropped.
    pub const NOISE_POINTS: Rgba = [255, 0, 255, 255];
    /// Obstacle points: what the detector measures.
    pub const OBSTACLE_POINTS: Rgba = [255, 0, 0, 255];
    /// The protective separation distance `S_p` as a shell around the robot (translucent).
    pub const SHELL: Rgba = [0, 200, 255, 90];
    /// The closest pair (robot point to obstacle point).
    pub const CLOSEST: Rgba = [0, 255, 0, 255];
    /// The planned path ahead, and the ghost robot at its end on a detour.
    pub const PATH: Rgba = [140, 255, 200, 255];
    /// The ghost robot (translucent).
    pub const GHOST: Rgba = [140, 255, 200, 110];
    /// Camera frusta.
    pub const FRUSTUM: Rgba = [230, 230, 230, 255];
    /// The 3D view's background.
    pub const BACKGROUND: Rgba = [28, 30, 36, 255];
}

/// The colour of a point class.
pub fn class_colour(class: PointClass) -> Rgba {
    match class {
        PointClass::Robot => legend::ROBOT_POINTS,
        PointClass::Static => legend::STATIC_POINTS,
        PointClass::Noise => legend::NOISE_POINTS,
        PointClass::Obstacle => legend::OBSTACLE_POINTS,
    }
}

/// The name of a point class, for the legend.
pub fn class_name(class: PointClass) -> &'static str {
    match class {
        PointClass::Robot => "robot (robot filter)",
        PointClass::Static => "static (static filter)",
        PointClass::Noise => "noise cluster",
        PointClass::Obstacle => "obstacle",
    }
}
