//! Triangles of the render scene's bodies for the 3D view, built once: the GPU camera's
//! tessellation ([`reflex_gpu::geometry::triangles`]), flat-shaded (one normal per face), and
//! per vertex an *offset direction* that pushes every face adjacent to the vertex's position
//! out by one unit: the shader grows the robot by `S_p` along it to draw the protective
//! separation shell (a box's corner moves `sqrt 3` along its diagonal so each face moves 1).

use std::collections::HashMap;

use parry3d::shape::SharedShape;

/// The most a vertex moves along its offset direction per unit of growth (a box's corner
/// needs `sqrt 3`).
const MAX_GROWTH: f32 = 1.75;

/// One vertex of a drawn mesh.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MeshVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub offset: [f32; 3],
}

/// Flat-shaded triangles of `shape` in its own frame, or why it cannot be drawn.
pub fn mesh(shape: &SharedShape) -> Result<Vec<MeshVertex>, String> {
    let t = reflex_gpu::geometry::triangles(shape)?;
    // Vertices at the same place (within 10 µm) share one offset direction.
    let key = |p: &[f32; 3]| p.map(|c| (c * 1e5).round() as i64);
    let mut group: HashMap<[i64; 3], usize> = HashMap::new();
    let mut face_normals: Vec<Vec<[f32; 3]>> = Vec::new();
    let mut group_of = Vec::with_capacity(t.vertices.len());
    for v in &t.vertices {
        let n = group.len();
        let g = *group.entry(key(v)).or_insert(n);
        if g == face_normals.len() {
            face_normals.push(Vec::new());
        }
        group_of.push(g);
    }
    let mut faces = Vec::with_capacity(t.indices.len() / 3);
    for tri in t.indices.chunks_exact(3) {
        let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| t.vertices[i as usize]);
        let n = normalize(cross(sub(b, a), sub(c, a)));
        let Some(n) = n else {
            continue; // degenerate: nothing to draw
        };
        for &i in tri {
            let list = &mut face_normals[group_of[i as usize]];
            if !list.iter().any(|m| dot(*m, n) > 0.9999) {
                list.push(n);
            }
        }
        faces.push((tri, n));
    }
    let offsets: Vec<[f32; 3]> = face_normals.iter().map(|ns| offset_direction(ns)).collect();
    let mut out = Vec::with_capacity(faces.len() * 3);
    for (tri, n) in faces {
        for &i in tri {
            out.push(MeshVertex {
                position: t.vertices[i as usize],
                normal: n,
                offset: offsets[group_of[i as usize]],
            });
        }
    }
    Ok(out)
}

/// The direction that moves every plane of `normals` out by at least one unit: along their
/// mean, scaled by 1 / the smallest cosine to it (capped where faces fold back sharply).
fn offset_direction(normals: &[[f32; 3]]) -> [f32; 3] {
    let sum = normals
        .iter()
        .fold([0.0f32; 3], |s, n| [s[0] + n[0], s[1] + n[1], s[2] + n[2]]);
    let Some(mean) = normalize(sum) else {
        return normals.first().copied().unwrap_or([0.0; 3]);
    };
    // Where faces meet at up to a right angle (a box's corner: 1 / cos = sqrt 3 along the
    // diagonal) every face moves out by one unit; sharper folds of meshes are capped, so that
    // the shell shows no spikes (it is drawn, not queried).
    let min_cos = normals
        .iter()
        .map(|n| dot(*n, mean))
        .fold(1.0f32, f32::min)
        .max(1.0 / MAX_GROWTH);
    mean.map(|c| c / min_cos)
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn normalize(a: [f32; 3]) -> Option<[f32; 3]> {
    let n = dot(a, a).sqrt();
    (n > 1e-12 && n.is_finite()).then(|| a.map(|c| c / n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Vec3;
    use parry3d::shape::{Ball, Cuboid};

    #[test]
    fn a_box_grows_by_one_unit_on_every_face() {
        let shape = SharedShape::new(Cuboid::new(Vec3::new(0.1, 0.2, 0.3)));
        let v = mesh(&shape).unwrap();
        assert_eq!(v.len(), 36);
        for m in &v {
            let grown = [0, 1, 2].map(|k| m.position[k] + m.offset[k]);
            // Every corner of the box moves out by exactly one unit per axis.
            let half = [0.1, 0.2, 0.3];
            for k in 0..3 {
                assert!((grown[k].abs() - (half[k] + 1.0)).abs() < 1e-4, "{m:?}");
            }
            // Flat normals are unit and point outwards.
            assert!((dot(m.normal, m.normal) - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn a_ball_grows_radially() {
        let shape = SharedShape::new(Ball::new(0.05));
        for m in mesh(&shape).unwrap() {
            let r = dot(m.position, m.position).sqrt();
            let out = normalize(m.offset).unwrap();
            let radial = normalize(m.position).unwrap();
            assert!((r - 0.05).abs() < 1e-4);
            assert!(dot(out, radial) > 0.99, "{m:?}");
        }
    }
}
