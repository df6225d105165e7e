//! Reading triangle meshes (STL, OBJ, COLLADA/DAE) into flat vertex and index buffers.
//!
//! mesh-loader applies a DAE's `<unit meter=...>` but ignores its `<up_axis>`; this module reads
//! the up axis itself and rotates the vertices so that every mesh arrives Z-up, as URDF expects.

use std::path::Path;

use crate::error::{CoreError, Result};

/// A triangle mesh in the mesh file's frame (after unit, up-axis and URDF scale), metres.
#[derive(Debug, Clone, Default)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// The up axis a COLLADA document declares (`Y_UP` when it says nothing, per the spec).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpAxis {
    X,
    Y,
    Z,
}

impl UpAxis {
    /// Rotates a vertex from this up-axis convention to Z-up (the COLLADA spec's axis table).
    fn to_z_up(self, [x, y, z]: [f32; 3]) -> [f32; 3] {
        match self {
            UpAxis::Z => [x, y, z],
            // Y up, Z towards the viewer: (x, y, z) -> (x, -z, y).
            UpAxis::Y => [x, -z, y],
            // X up, -Y right: (x, y, z) -> (-y, -z, x).
            UpAxis::X => [-y, -z, x],
        }
    }
}

/// Reads the `<asset><up_axis>` of a COLLADA document.
pub fn collada_up_axis(text: &str) -> std::result::Result<UpAxis, String> {
    let doc = roxmltree::Document::parse(text).map_err(|e| format!("invalid XML: {e}"))?;
    let up = doc
        .root_element()
        .children()
        .find(|n| n.has_tag_name("asset") || n.tag_name().name() == "asset")
        .and_then(|asset| asset.children().find(|n| n.tag_name().name() == "up_axis"))
        .and_then(|n| n.text())
        .map(str::trim);
    match up {
        None | Some("Y_UP") => Ok(UpAxis::Y),
        Some("Z_UP") => Ok(UpAxis::Z),
        Some("X_UP") => Ok(UpAxis::X),
        Some(other) => Err(format!(
            "unknown <up_axis> '{other}' (expected X_UP, Y_UP or Z_UP)"
        )),
    }
}

/// Whether `bytes` is a binary STL (its size is exactly 84 bytes plus 50 per triangle of the
/// count at bytes 80..84) whose 80-byte header nonetheless starts with `solid`, the ASCII
/// keyword, as many exporters write it. An ASCII file's bytes 80..84 are text, which as a
/// count would need a file of gigabytes.
fn binary_stl_with_solid_header(bytes: &[u8]) -> bool {
    let Some(count) = bytes.get(80..84) else {
        return false;
    };
    let count = u32::from_le_bytes([count[0], count[1], count[2], count[3]]) as u64;
    count > 0
        && bytes.len() as u64 == 84 + 50 * count
        && bytes[..80].trim_ascii_start().starts_with(b"solid")
}

/// Loads a mesh file and applies the URDF `scale`. `link` names the link, for error messages.
pub fn load_mesh(path: &Path, scale: [f64; 3], link: &str) -> Result<TriangleMesh> {
    let bytes = std::fs::read(path).map_err(|source| CoreError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mesh_error = |message: String| CoreError::Mesh {
        path: path.to_path_buf(),
        link: link.to_string(),
        message,
    };
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let up_axis = if extension == "dae" {
        let text = std::str::from_utf8(&bytes)
            .map_err(|_| mesh_error("a DAE file must be UTF-8 text".into()))?;
        collada_up_axis(text).map_err(mesh_error)?
    } else {
        UpAxis::Z
    };
    if !matches!(extension.as_str(), "stl" | "obj" | "dae") {
        return Err(mesh_error(format!(
            "unsupported mesh format '.{extension}' (supported: .stl, .obj, .dae)"
        )));
    }
    let patched;
    let bytes = if extension == "stl" && binary_stl_with_solid_header(&bytes) {
        // mesh-loader takes a header starting with "solid" for ASCII, and fails where the
        // triangle count's bytes read as a line break (Tiago Pro's gripper meshes): the size
        // says binary, so blank the header, which a binary STL does not use.
        patched = [&[0u8; 80][..], &bytes[80..]].concat();
        &patched
    } else {
        &bytes
    };
    let scene = mesh_loader::Loader::default()
        .merge_meshes(true)
        .load_from_slice(bytes, path)
        .map_err(|e| mesh_error(e.to_string()))?;

    let mut mesh = TriangleMesh::default();
    for part in &scene.meshes {
        let base = u32::try_from(mesh.vertices.len())
            .map_err(|_| mesh_error("more than 2^32 vertices".into()))?;
        mesh.vertices.extend(part.vertices.iter().map(|&v| {
            let [x, y, z] = up_axis.to_z_up(v);
            [
                (x as f64 * scale[0]) as f32,
                (y as f64 * scale[1]) as f32,
                (z as f64 * scale[2]) as f32,
            ]
        }));
        mesh.triangles.extend(
            part.faces
                .iter()
                .map(|f| [f[0] + base, f[1] + base, f[2] + base]),
        );
    }
    if mesh.vertices.is_empty() {
        return Err(mesh_error("the file holds no vertices".into()));
    }
    if let Some(bad) = mesh
        .vertices
        .iter()
        .find(|v| v.iter().any(|c| !c.is_finite()))
    {
        return Err(mesh_error(format!("a vertex is not finite: {bad:?}")));
    }
    let count = mesh.vertices.len() as u32;
    if mesh.triangles.iter().flatten().any(|&i| i >= count) {
        return Err(mesh_error(
            "a triangle indexes a vertex that does not exist".into(),
        ));
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dae(up: &str) -> String {
        // A 1 x 2 x 3 axis-aligned box corner set, as a single triangle fan is enough for bounds.
        format!(
            r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimetre" meter="0.01"/><up_axis>{up}</up_axis></asset>
  <library_geometries>
    <geometry id="g" name="g"><mesh>
      <source id="g-pos"><float_array id="g-pos-array" count="9">0 0 0 100 0 0 0 200 0</float_array>
        <technique_common><accessor source="#g-pos-array" count="3" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common></source>
      <vertices id="g-vtx"><input semantic="POSITION" source="#g-pos"/></vertices>
      <triangles count="1"><input semantic="VERTEX" source="#g-vtx" offset="0"/><p>0 1 2</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/></node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>"##
        )
    }

    fn write_temp(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("reflex-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    fn max_abs(mesh: &TriangleMesh) -> [f32; 3] {
        let mut m = [0.0f32; 3];
        for v in &mesh.vertices {
            for k in 0..3 {
                m[k] = m[k].max(v[k].abs());
            }
        }
        m
    }

    #[test]
    fn dae_up_axis_and_unit_are_applied() {
        // The file's Y extent is 2 m (200 cm); Y-up means that extent is "up", so Z here.
        let y_up = load_mesh(&write_temp("y.dae", &dae("Y_UP")), [1.0; 3], "l").unwrap();
        let m = max_abs(&y_up);
        assert!(
            (m[0] - 1.0).abs() < 1e-6 && m[1].abs() < 1e-6 && (m[2] - 2.0).abs() < 1e-6,
            "{m:?}"
        );

        let z_up = load_mesh(&write_temp("z.dae", &dae("Z_UP")), [1.0; 3], "l").unwrap();
        let m = max_abs(&z_up);
        assert!(
            (m[0] - 1.0).abs() < 1e-6 && (m[1] - 2.0).abs() < 1e-6 && m[2].abs() < 1e-6,
            "{m:?}"
        );

        // X up: the file's X extent (1 m) becomes Z, its Y extent (2 m) becomes -X.
        let x_up = load_mesh(&write_temp("x.dae", &dae("X_UP")), [1.0; 3], "l").unwrap();
        let m = max_abs(&x_up);
        assert!(
            (m[0] - 2.0).abs() < 1e-6 && m[1].abs() < 1e-6 && (m[2] - 1.0).abs() < 1e-6,
            "{m:?}"
        );
    }

    /// A binary STL of an octahedron (8 faces, and 2 again: 10 triangles) whose header starts
    /// with "solid", as exporters write it. A count of 10 makes byte 80 a line feed, so an
    /// ASCII reader sees "solid NAME" and then binary garbage.
    fn binary_stl_with_solid_header_bytes() -> Vec<u8> {
        let v = [
            [1.0f32, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let mut faces = Vec::new();
        for &x in &[0usize, 1] {
            for &y in &[2usize, 3] {
                for &z in &[4usize, 5] {
                    faces.push([x, y, z]);
                }
            }
        }
        faces.extend_from_slice(&[faces[0], faces[1]]);
        let mut header = b"solid exported by a CAD tool".to_vec();
        header.resize(80, b' ');
        let mut bytes = header;
        bytes.extend_from_slice(&(faces.len() as u32).to_le_bytes());
        for f in &faces {
            bytes.extend_from_slice(&[0u8; 12]); // normal, unused
            for &i in f {
                for c in v[i] {
                    bytes.extend_from_slice(&c.to_le_bytes());
                }
            }
            bytes.extend_from_slice(&[0u8; 2]);
        }
        bytes
    }

    #[test]
    fn binary_stl_whose_header_starts_with_solid_loads() {
        let bytes = binary_stl_with_solid_header_bytes();
        assert_eq!(bytes[80], b'\n');
        // mesh-loader alone fails on it: the reason for the check above.
        assert!(mesh_loader::stl::from_slice(&bytes).is_err());
        let dir = std::env::temp_dir().join(format!("reflex-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("solid_header.stl");
        std::fs::write(&path, &bytes).unwrap();
        let mesh = load_mesh(&path, [0.5, 1.0, 2.0], "gripper").unwrap();
        assert_eq!(mesh.triangles.len(), 10);
        assert_eq!(max_abs(&mesh), [0.5, 1.0, 2.0]);
        // An ASCII STL still reads as ASCII.
        let ascii = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
                     vertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let mesh = load_mesh(&write_temp("ascii.stl", ascii), [1.0; 3], "l").unwrap();
        assert_eq!(mesh.triangles.len(), 1);
        assert!(!binary_stl_with_solid_header(ascii.as_bytes()));
    }

    #[test]
    fn obj_with_scale_and_bad_files_give_clear_errors() {
        let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n";
        let mesh = load_mesh(&write_temp("t.obj", obj), [2.0, 3.0, 4.0], "l").unwrap();
        assert_eq!(max_abs(&mesh), [2.0, 3.0, 4.0]);
        assert_eq!(mesh.triangles.len(), 4);

        let err = load_mesh(&write_temp("t.ply", "ply"), [1.0; 3], "arm").unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("unsupported mesh format") && text.contains("arm"),
            "{text}"
        );

        let err = load_mesh(&write_temp("bad.dae", "<COLLADA"), [1.0; 3], "arm").unwrap_err();
        assert!(err.to_string().contains("invalid XML"), "{err}");

        let err = load_mesh(Path::new("/nonexistent/x.stl"), [1.0; 3], "arm").unwrap_err();
        assert!(err.to_string().contains("/nonexistent/x.stl"), "{err}");
    }
}
