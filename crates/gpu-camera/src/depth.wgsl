// The GPU depth camera: every body's triangles, placed in the camera's frame, rasterized with
// the pinhole of the CPU ray caster. The fragment writes the exact depth of the point it sees
// (radial: distance from the optical centre; planar: Z) and the body's label.

struct Camera {
    // Clip-space rows for (right, down, forward, 1): x, y, z and w.
    clip_x: vec4<f32>,
    clip_y: vec4<f32>,
    clip_z: vec4<f32>,
    clip_w: vec4<f32>,
    // 1 for radial depth, 0 for planar.
    radial: u32,
    // Camera frame convention: 0 = report (X down, Y left, Z forward), 1 = optical.
    optical: u32,
    _pad: vec2<u32>,
};

struct Body {
    // Body frame to camera frame, column-major.
    to_camera: mat4x4<f32>,
    label: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
};

@group(0) @binding(0) var<uniform> camera: Camera;
@group(0) @binding(1) var<storage, read> bodies: array<Body>;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) camera_point: vec3<f32>,
    @location(1) @interpolate(flat) label: u32,
};

@vertex
fn vs_main(@location(0) local: vec3<f32>, @builtin(instance_index) body: u32) -> VertexOut {
    let b = bodies[body];
    let p = (b.to_camera * vec4<f32>(local, 1.0)).xyz;
    // (right, down, forward) of the camera's convention.
    var rdf = vec4<f32>(-p.y, p.x, p.z, 1.0);
    if camera.optical == 1u {
        rdf = vec4<f32>(p.x, p.y, p.z, 1.0);
    }
    var out: VertexOut;
    out.clip = vec4<f32>(
        dot(camera.clip_x, rdf),
        dot(camera.clip_y, rdf),
        dot(camera.clip_z, rdf),
        dot(camera.clip_w, rdf),
    );
    out.camera_point = p;
    out.label = b.label;
    return out;
}

struct FragmentOut {
    @location(0) depth: f32,
    @location(1) label: u32,
};

@fragment
fn fs_main(in: VertexOut) -> FragmentOut {
    var out: FragmentOut;
    if camera.radial == 1u {
        out.depth = length(in.camera_point);
    } else {
        out.depth = in.camera_point.z;
    }
    out.label = in.label;
    return out;
}
