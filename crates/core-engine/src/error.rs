//! The one error type of the core engine.
//!
//! Every message says what went wrong, where (file, element, field, index) and, where there is
//! one, what to do about it. Callers add no context of their own: the message is complete.

use std::path::PathBuf;

/// Everything that can go wrong in `reflex-core`.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    /// A model or mesh file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    /// The URDF text is not a valid robot description.
    #[error("invalid URDF {origin}: {message}")]
    UrdfParse { origin: String, message: String },

    /// The URDF parses but describes something Reflex cannot model.
    #[error("URDF {origin}: {message}")]
    UrdfModel { origin: String, message: String },

    /// An SRDF that does not fit its model: invalid XML, a pair without a link, a link the
    /// model lacks.
    #[error("SRDF {origin}: {message}")]
    Srdf { origin: String, message: String },

    /// A mesh referenced by the model was not found anywhere.
    #[error(
        "mesh '{uri}' of link '{link}' not found; searched: {}. \
         Add the folder that holds the package to the package path (--package-path, \
         ROS_PACKAGE_PATH or AMENT_PREFIX_PATH)",
        searched_list(.searched)
    )]
    MeshNotFound {
        uri: String,
        link: String,
        searched: Vec<PathBuf>,
    },

    /// A mesh file exists but cannot be turned into collision geometry.
    #[error("mesh {path} (link '{link}'): {message}")]
    Mesh {
        path: PathBuf,
        link: String,
        message: String,
    },

    /// A joint name that the model does not have.
    #[error("unknown joint '{name}'; the model's joints are: {known}")]
    UnknownJoint { name: String, known: String },

    /// A joint value that cannot be used (not finite, outside the limits, or inconsistent).
    #[error("joint '{joint}': {message}")]
    JointValue { joint: String, message: String },

    /// A slice of the wrong length (joint vector, depth frame, ...).
    #[error("{what}: expected {expected} values, got {actual}")]
    WrongLength {
        what: &'static str,
        expected: usize,
        actual: usize,
    },

    /// A camera description that cannot describe a real camera.
    #[error("camera: {0}")]
    Camera(String),

    /// A parameter outside its valid range (named, with the value that was given).
    #[error("parameter '{name}' = {value}: {message}")]
    Parameter {
        name: &'static str,
        value: f64,
        message: String,
    },

    /// The static-environment filter cannot do what was asked (a baseline that does not fit
    /// the method, a grid that would not fit in memory, ...).
    #[error("static filter: {0}")]
    StaticFilter(String),

    /// A static-filter method name that does not exist (command line, configuration).
    #[error("unknown static filter method '{given}'; use one of: voxel, kdtree, pixel, reference")]
    UnknownStaticMethod { given: String },

    /// A planning query whose start or goal configuration is itself in collision.
    #[error(
        "planning: the {which} configuration is in collision: {detail}; move it clear, or lower \
         the clearance or the scene margin"
    )]
    ConfigurationInCollision { which: &'static str, detail: String },

    /// The planner found no collision-free path within its budget.
    #[error(
        "planning: no collision-free path found ({reason}) after {iterations} iterations in \
         {elapsed_ms:.1} ms; the goal may be enclosed by obstacles, or give a larger budget"
    )]
    NoPathFound {
        reason: String,
        iterations: usize,
        elapsed_ms: f64,
    },

    /// Inverse kinematics found no joint vector for a pose.
    #[error("inverse kinematics for link '{link}': {message}")]
    InverseKinematics { link: String, message: String },
}

fn searched_list(paths: &[PathBuf]) -> String {
    if paths.is_empty() {
        "nowhere (no package roots given)".to_string()
    } else {
        paths
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Result alias of the core engine.
pub type Result<T> = std::result::Result<T, CoreError>;
