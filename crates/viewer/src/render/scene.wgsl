// The 3D view: lit meshes (opaque and translucent: the S_p shell, the ghost robot), points
// and lines as screen-space quads. Colours arrive as sRGB; `viewport.w` says whether the
// target encodes sRGB itself (then they are linearized here so the screen shows them as given).

struct Globals {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light: vec4<f32>,
    // width, height (pixels), point size (pixels), 1 when the target is an sRGB format
    viewport: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

fn to_target(c: vec3<f32>) -> vec3<f32> {
    if g.viewport.w > 0.5 {
        let lo = c / 12.92;
        let hi = pow((c + vec3(0.055)) / 1.055, vec3(2.4));
        return select(hi, lo, c <= vec3(0.04045));
    }
    return c;
}

struct MeshIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) offset: vec3<f32>,
    @location(3) m0: vec4<f32>,
    @location(4) m1: vec4<f32>,
    @location(5) m2: vec4<f32>,
    @location(6) m3: vec4<f32>,
    @location(7) colour: vec4<f32>,
    // x: how far to grow along the offset direction (metres), w: 1 drawn, 0 hidden
    @location(8) params: vec4<f32>,
};

struct MeshOut {
    // Invariant: the shell's colour pass tests its depth for equality with its pre-pass.
    @builtin(position) @invariant clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) world: vec3<f32>,
    @location(2) colour: vec4<f32>,
    @location(3) rim: f32,
};

@vertex
fn vs_mesh(v: MeshIn) -> MeshOut {
    var out: MeshOut;
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    let local = v.position + v.offset * v.params.x;
    let world = (m * vec4(local, 1.0)).xyz;
    out.world = world;
    out.normal = (m * vec4(v.normal, 0.0)).xyz;
    out.colour = v.colour;
    out.rim = v.params.y;
    if v.params.w < 0.5 {
        out.clip = vec4(2.0, 2.0, 2.0, 1.0); // outside the clip volume: not drawn
    } else {
        out.clip = g.view_proj * vec4(world, 1.0);
    }
    return out;
}

@fragment
fn fs_mesh(in: MeshOut) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    let to_eye = normalize(g.eye.xyz - in.world);
    // Two-sided: meshes from files do not all wind their triangles the same way.
    if dot(n, to_eye) < 0.0 {
        n = -n;
    }
    let l = normalize(g.light.xyz);
    let diffuse = max(dot(n, l), 0.0);
    let head = max(dot(n, to_eye), 0.0);
    let shade = 0.40 + 0.35 * diffuse + 0.25 * head;
    var alpha = in.colour.a;
    if in.rim > 0.5 {
        // Translucent layers (S_p shell, ghost) vanish where they face the eye and show at
        // their rims, so that what is inside stays visible.
        let edge = 1.0 - head;
        alpha = alpha * edge * edge * edge * edge;
        return vec4(to_target(in.colour.rgb), alpha);
    }
    return vec4(to_target(in.colour.rgb * shade), alpha);
}

// Six corners of a quad, two triangles.
fn corner(i: u32) -> vec2<f32> {
    var c = array<vec2<f32>, 6>(
        vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(1.0, 1.0),
        vec2(-1.0, -1.0), vec2(1.0, 1.0), vec2(-1.0, 1.0),
    );
    return c[i];
}

struct FlatOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) colour: vec4<f32>,
};

struct PointIn {
    @location(0) position: vec3<f32>,
    @location(1) colour: vec4<f32>,
};

@vertex
fn vs_point(@builtin(vertex_index) vi: u32, p: PointIn) -> FlatOut {
    var out: FlatOut;
    // Drawn a little towards the eye, so that a point on a body's surface is not hidden by it
    // (the depth noise is a few millimetres).
    let to_eye = g.eye.xyz - p.position;
    let d = length(to_eye);
    let pulled = p.position + to_eye / max(d, 1e-6) * min(0.01 + 0.005 * d, 0.5 * d);
    var clip = g.view_proj * vec4(pulled, 1.0);
    let px = corner(vi) * 0.5 * g.viewport.z;
    clip = vec4(clip.xy + px * 2.0 / g.viewport.xy * clip.w, clip.zw);
    out.clip = clip;
    out.colour = vec4(to_target(p.colour.rgb), p.colour.a);
    return out;
}

struct LineIn {
    @location(0) a: vec3<f32>,
    @location(1) b: vec3<f32>,
    @location(2) colour: vec4<f32>,
    // x: width in pixels
    @location(3) params: vec4<f32>,
};

@vertex
fn vs_line(@builtin(vertex_index) vi: u32, l: LineIn) -> FlatOut {
    var out: FlatOut;
    let ca = g.view_proj * vec4(l.a, 1.0);
    let cb = g.view_proj * vec4(l.b, 1.0);
    let c = corner(vi);
    // The end this corner belongs to, and the screen direction of the segment.
    var here = ca;
    if c.x > 0.0 {
        here = cb;
    }
    let wa = max(ca.w, 1e-4);
    let wb = max(cb.w, 1e-4);
    let sa = ca.xy / wa * g.viewport.xy;
    let sb = cb.xy / wb * g.viewport.xy;
    var dir = sb - sa;
    if length(dir) < 1e-6 {
        dir = vec2(1.0, 0.0);
    }
    let n = normalize(vec2(-dir.y, dir.x));
    let off = n * c.y * 0.5 * l.params.x;
    out.clip = vec4(here.xy + off * 2.0 / g.viewport.xy * here.w, here.zw);
    out.colour = vec4(to_target(l.colour.rgb), l.colour.a);
    return out;
}

@fragment
fn fs_flat(in: FlatOut) -> @location(0) vec4<f32> {
    return in.colour;
}
