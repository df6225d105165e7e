//! Poses and solid shapes, as every description writes them.

use reflex_core::robot::CollisionShape;
use serde::{Deserialize, Serialize};

use super::text::Source;
use crate::error::{AppError, Result};

fn default_up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_scale() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

/// A pose: `XyzRpy(xyz: (x, y, z), rpy_deg: (r, p, y))` (URDF roll-pitch-yaw, fixed axes),
/// `Matrix([16 numbers, row-major 4x4])` or `LookAt(eye: (..), target: (..), up: (..))` (for
/// cameras: Z towards the target, X down the image).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum PoseSpec {
    /// Translation and URDF roll-pitch-yaw in degrees.
    XyzRpy {
        xyz: [f64; 3],
        #[serde(default)]
        rpy_deg: [f64; 3],
    },
    /// A row-major 4x4 homogeneous matrix, 16 numbers (rotation part must be a rotation).
    Matrix(Vec<f64>),
    /// A camera-style look-at: Z from `eye` towards `target`, X down (opposite `up`).
    LookAt {
        eye: [f64; 3],
        target: [f64; 3],
        #[serde(default = "default_up")]
        up: [f64; 3],
    },
}

impl Default for PoseSpec {
    fn default() -> Self {
        PoseSpec::XyzRpy {
            xyz: [0.0; 3],
            rpy_deg: [0.0; 3],
        }
    }
}

/// A solid shape. Boxes are centred on their pose; cylinders run along their pose's Z axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShapeSpec {
    /// A box of full size `size` (metres).
    Box { size: [f64; 3] },
    /// A sphere.
    Sphere { radius: f64 },
    /// A cylinder of full `length` along Z.
    Cylinder { radius: f64, length: f64 },
    /// A mesh file (STL, OBJ, DAE), scaled per axis. In the static scene it is used as a
    /// triangle mesh, for obstacles and tools as its convex hull.
    Mesh {
        path: String,
        #[serde(default = "default_scale")]
        scale: [f64; 3],
    },
}

/// Checks a shape's sizes (positive, finite).
pub fn check_shape(shape: &ShapeSpec, at: &str, origin: &str) -> Result<()> {
    let bad = |what: &str, v: f64| AppError::Invalid {
        file: origin.to_string(),
        path: at.to_string(),
        message: format!("{what} must be a positive number of metres, got {v}"),
    };
    let pos = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(bad(what, v))
        }
    };
    match shape {
        ShapeSpec::Box { size } => size.iter().try_for_each(|&v| pos("box size", v)),
        ShapeSpec::Sphere { radius } => pos("radius", *radius),
        ShapeSpec::Cylinder { radius, length } => {
            pos("radius", *radius)?;
            pos("length", *length)
        }
        ShapeSpec::Mesh { scale, .. } => scale.iter().try_for_each(|&v| pos("mesh scale", v)),
    }
}

/// Checks that a pose describes a rigid transform.
pub fn check_pose(pose: &PoseSpec, at: &str, origin: &str) -> Result<()> {
    pose_from_spec(pose)
        .map(|_| ())
        .map_err(|message| AppError::Invalid {
            file: origin.to_string(),
            path: at.to_string(),
            message,
        })
}

/// The pose a [`PoseSpec`] describes, or why it describes none.
pub fn pose_from_spec(spec: &PoseSpec) -> std::result::Result<reflex_core::Pose, String> {
    use nalgebra::Vector3;
    use reflex_core::math::{look_at, pose_from_row_major_4x4, pose_from_xyz_rpy};
    let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    match spec {
        PoseSpec::XyzRpy { xyz, rpy_deg } => {
            if !all_finite(xyz) || !all_finite(rpy_deg) {
                return Err("xyz and rpy_deg must be finite numbers".into());
            }
            Ok(pose_from_xyz_rpy(*xyz, rpy_deg.map(f64::to_radians)))
        }
        PoseSpec::Matrix(values) => {
            let m: &[f64; 16] = values.as_slice().try_into().map_err(|_| {
                format!(
                    "a 4x4 matrix takes 16 numbers (row-major), got {}",
                    values.len()
                )
            })?;
            pose_from_row_major_4x4(m).ok_or_else(|| {
                "the matrix is not a rigid transform: the upper 3x3 must be a rotation \
             (orthonormal, determinant +1) and the last row 0 0 0 1 (row-major order)"
                    .to_string()
            })
        }
        PoseSpec::LookAt { eye, target, up } => {
            if !all_finite(eye) || !all_finite(target) || !all_finite(up) {
                return Err("eye, target and up must be finite numbers".into());
            }
            look_at(
                Vector3::from(*eye),
                Vector3::from(*target),
                Vector3::from(*up),
            )
            .ok_or_else(|| {
                "eye and target must differ and up must not be parallel to the viewing direction"
                    .to_string()
            })
        }
    }
}

/// A collision shape from a spec at `pose`. Meshes become convex hulls where `convex`, triangle
/// meshes otherwise; mesh paths resolve against `source`.
pub fn build_shape(
    spec: &ShapeSpec,
    pose: reflex_core::Pose,
    convex: bool,
    source: &Source,
    at: &str,
) -> Result<CollisionShape> {
    let origin = source.origin.as_str();
    Ok(match spec {
        ShapeSpec::Box { size } => CollisionShape::cuboid(pose, *size),
        ShapeSpec::Sphere { radius } => CollisionShape::sphere(pose, *radius),
        ShapeSpec::Cylinder { radius, length } => CollisionShape::cylinder(pose, *radius, *length),
        ShapeSpec::Mesh { path, scale } => {
            let file = source.resolve(path, &format!("{at}.shape.path"))?;
            let mesh = reflex_core::robot::mesh::load_mesh(&file, *scale, at)?;
            let source = file.display().to_string();
            let shape = if convex {
                CollisionShape::convex_hull(pose, &mesh.vertices, source)
                    .map(|hull| hull.with_surface(&mesh.vertices, &mesh.triangles))
            } else {
                CollisionShape::trimesh(pose, mesh.vertices, mesh.triangles, source)
            };
            shape.ok_or_else(|| AppError::Invalid {
                file: origin.to_string(),
                path: format!("{at}.shape"),
                message: format!(
                    "mesh {} encloses no volume (or has no triangles)",
                    file.display()
                ),
            })?
        }
    })
}
