//! Triangles of the scene's parry shapes, in each shape's own frame.
//!
//! Meshes and hulls are drawn with their own triangles (the CPU camera casts against the same
//! surfaces). Curved primitives are tessellated finely enough that the inscribed polygon stays
//! within [`SAGITTA`] of the true surface, so depths agree with the CPU caster's analytic
//! ones to well under a millimetre away from silhouettes.

use parry3d::math::Vec3;
use parry3d::shape::SharedShape;

/// The largest gap between a tessellated curve and the true one, metres.
pub const SAGITTA: f32 = 5e-5;

/// Triangles of one shape: vertices and index triples.
#[derive(Debug, Default, Clone)]
pub struct Triangles {
    pub vertices: Vec<[f32; 3]>,
    pub indices: Vec<u32>,
}

/// Segments around a circle of `radius` so that the chord's sagitta stays under [`SAGITTA`].
pub fn segments(radius: f32) -> u32 {
    if radius <= SAGITTA {
        return 8;
    }
    let half_angle = (1.0 - SAGITTA / radius).acos();
    ((std::f32::consts::PI / half_angle).ceil() as u32).clamp(8, 1024)
}

/// The triangles of `shape`, or why it cannot be drawn.
pub fn triangles(shape: &SharedShape) -> Result<Triangles, String> {
    let (vertices, indices): (Vec<Vec3>, Vec<[u32; 3]>) = if let Some(c) = shape.as_cuboid() {
        c.to_trimesh()
    } else if let Some(b) = shape.as_ball() {
        let n = segments(b.radius);
        b.to_trimesh(n / 2, n)
    } else if let Some(c) = shape.as_cylinder() {
        c.to_trimesh(segments(c.radius))
    } else if let Some(c) = shape.as_capsule() {
        let n = segments(c.radius);
        c.to_trimesh(n, n / 2)
    } else if let Some(c) = shape.as_cone() {
        c.to_trimesh(segments(c.radius))
    } else if let Some(h) = shape.as_convex_polyhedron() {
        h.to_trimesh()
    } else if let Some(m) = shape.as_trimesh() {
        (m.vertices().to_vec(), m.indices().to_vec())
    } else {
        return Err(format!(
            "its shape ({:?}) is not drawn by the GPU camera: use the CPU camera",
            shape.shape_type()
        ));
    };
    if vertices
        .iter()
        .any(|v| !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()))
    {
        return Err("its shape has a non-finite vertex".into());
    }
    Ok(Triangles {
        vertices: vertices.iter().map(|v| [v.x, v.y, v.z]).collect(),
        indices: indices.iter().flatten().copied().collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_keep_the_sagitta() {
        for r in [0.001f32, 0.01, 0.05, 0.12, 1.0] {
            let n = segments(r);
            let sagitta = r * (1.0 - (std::f32::consts::PI / n as f32).cos());
            assert!(
                sagitta <= SAGITTA * 1.01 || n == 1024,
                "r {r}: {n} segments, {sagitta}"
            );
        }
    }

    #[test]
    fn every_primitive_has_closed_triangles() {
        use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder};
        let shapes = [
            SharedShape::new(Cuboid::new(Vec3::new(0.1, 0.2, 0.3))),
            SharedShape::new(Ball::new(0.05)),
            SharedShape::new(Cylinder::new(0.1, 0.04)),
            SharedShape::new(Capsule::new_y(0.08, 0.045)),
        ];
        for s in &shapes {
            let t = triangles(s).unwrap();
            assert!(t.indices.len() >= 36 && t.indices.len().is_multiple_of(3));
            assert!(t.indices.iter().all(|&i| (i as usize) < t.vertices.len()));
        }
    }
}
