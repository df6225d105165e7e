//! The 3D view on wgpu, drawn inside egui's render pass through an `egui_wgpu` paint
//! callback: one pipeline for lit meshes (opaque, and translucent for the `S_p` shell and the
//! ghost robot), one for points and one for lines (both screen-space quads), all depth-tested
//! against the depth buffer eframe gives the pass.
//!
//! Buffers: the meshes of every body are built and uploaded once; each frame rewrites only
//! the globals, the body instances (one matrix and colour per body and layer) and the lines,
//! and the points only when a new frame was classified, all into buffers made once at their
//! largest size (no per-frame GPU allocation).

use std::ops::Range;
use std::sync::Arc;

use eframe::egui_wgpu;

use crate::scene::Rgba;
use crate::scene::mesh::MeshVertex;

/// Depth format of the pass (eframe's `depth_buffer: 32`).
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Most line segments drawn in a frame.
pub const MAX_SEGMENTS: usize = 8192;

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Globals {
    pub view_proj: [[f32; 4]; 4],
    pub eye: [f32; 4],
    pub light: [f32; 4],
    /// Width, height (pixels), point size (pixels), 1 for an sRGB target.
    pub viewport: [f32; 4],
}

/// One drawn body in one layer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct BodyInstance {
    pub model: [f32; 16],
    pub colour: [f32; 4],
    /// x: growth along the offset direction (m); w: 1 drawn, 0 hidden.
    pub params: [f32; 4],
}

impl BodyInstance {
    /// A hidden instance.
    pub const HIDDEN: BodyInstance = BodyInstance {
        model: [0.0; 16],
        colour: [0.0; 4],
        params: [0.0; 4],
    };
}

/// One point.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct PointInstance {
    pub position: [f32; 3],
    /// sRGBA, 8 bits each.
    pub colour: [u8; 4],
}

/// One line segment.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Segment {
    pub a: [f32; 3],
    pub b: [f32; 3],
    pub colour: [u8; 4],
    /// Width in pixels.
    pub width: f32,
}

/// sRGBA 0..255 as floats 0..1.
pub fn rgba_f32(c: Rgba) -> [f32; 4] {
    c.map(|v| v as f32 / 255.0)
}

/// How a pipeline treats depth and colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pass {
    /// Depth tested and written, colour replaced.
    Opaque,
    /// Depth tested, not written; colour alpha-blended.
    Blend,
    /// Depth tested and written, no colour.
    DepthOnly,
    /// Colour alpha-blended where the depth equals the buffer's (after a `DepthOnly` pass of
    /// the same bodies: their nearest surface only).
    NearestOnly,
}

/// The GPU side of the view, made once per window.
pub struct GpuScene {
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    mesh_opaque: wgpu::RenderPipeline,
    mesh_translucent: wgpu::RenderPipeline,
    /// The shell's depth pre-pass, then its colour where it is the nearest shell surface:
    /// the links' shells overlap (each link grown by `S_p`), and blended one over the other
    /// they would hide the robot inside under as many layers; so the shell is one layer.
    shell_depth: wgpu::RenderPipeline,
    shell_colour: wgpu::RenderPipeline,
    points_pipeline: wgpu::RenderPipeline,
    lines_pipeline: wgpu::RenderPipeline,
    vertices: wgpu::Buffer,
    /// Vertex range of every body (statics then dynamics).
    ranges: Vec<Range<u32>>,
    bodies: wgpu::Buffer,
    body_capacity: usize,
    points: wgpu::Buffer,
    point_capacity: usize,
    segments: wgpu::Buffer,
    srgb: bool,
}

impl GpuScene {
    /// Pipelines for `target` and the meshes of `bodies` (one vertex list per body).
    /// `body_instances` is how many body instances a frame may draw, `max_points` the
    /// largest cloud.
    pub fn new(
        device: &wgpu::Device,
        target: wgpu::TextureFormat,
        bodies: &[Vec<MeshVertex>],
        body_instances: usize,
        max_points: usize,
    ) -> Self {
        use wgpu::util::DeviceExt;
        let shader = device.create_shader_module(wgpu::include_wgsl!("scene.wgsl"));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("view globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("view globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("view globals"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("view"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let mesh_buffers = [
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<MeshVertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x3],
            }),
            Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<BodyInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &wgpu::vertex_attr_array![3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4, 7 => Float32x4, 8 => Float32x4],
            }),
        ];
        let point_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<PointInstance>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4],
        })];
        let line_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Segment>() as u64,
            step_mode: wgpu::VertexStepMode::Instance,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4, 3 => Float32],
        })];
        let pipeline = |label: &str,
                        vs: &str,
                        fs: &str,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        pass: Pass| {
            let translucent = pass != Pass::Opaque;
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&pipeline_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers,
                },
                // No culling of opaque meshes: meshes from files do not all wind their
                // triangles one way. The translucent layers show their front faces only.
                primitive: wgpu::PrimitiveState {
                    cull_mode: translucent.then_some(wgpu::Face::Back),
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(matches!(pass, Pass::Opaque | Pass::DepthOnly)),
                    depth_compare: Some(if pass == Pass::NearestOnly {
                        wgpu::CompareFunction::Equal
                    } else {
                        wgpu::CompareFunction::Less
                    }),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: target,
                        blend: Some(if translucent {
                            wgpu::BlendState::ALPHA_BLENDING
                        } else {
                            wgpu::BlendState::REPLACE
                        }),
                        write_mask: if pass == Pass::DepthOnly {
                            wgpu::ColorWrites::empty()
                        } else {
                            wgpu::ColorWrites::ALL
                        },
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_opaque = pipeline("meshes", "vs_mesh", "fs_mesh", &mesh_buffers, Pass::Opaque);
        let mesh_translucent = pipeline("ghost", "vs_mesh", "fs_mesh", &mesh_buffers, Pass::Blend);
        let shell_depth = pipeline(
            "shell depth",
            "vs_mesh",
            "fs_mesh",
            &mesh_buffers,
            Pass::DepthOnly,
        );
        let shell_colour = pipeline(
            "shell",
            "vs_mesh",
            "fs_mesh",
            &mesh_buffers,
            Pass::NearestOnly,
        );
        let points_pipeline = pipeline(
            "points",
            "vs_point",
            "fs_flat",
            &point_buffers,
            Pass::Opaque,
        );
        let lines_pipeline = pipeline("lines", "vs_line", "fs_flat", &line_buffers, Pass::Opaque);

        let mut all = Vec::new();
        let mut ranges = Vec::with_capacity(bodies.len());
        for b in bodies {
            let start = all.len() as u32;
            all.extend_from_slice(b);
            ranges.push(start..all.len() as u32);
        }
        if all.is_empty() {
            all.push(MeshVertex {
                position: [0.0; 3],
                normal: [0.0, 0.0, 1.0],
                offset: [0.0; 3],
            });
        }
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("body meshes"),
            contents: bytemuck::cast_slice(&all),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let buffer = |label: &str, size: usize| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(64) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let body_capacity = body_instances.max(1);
        let point_capacity = max_points.max(1);
        Self {
            globals,
            bind_group,
            mesh_opaque,
            mesh_translucent,
            shell_depth,
            shell_colour,
            points_pipeline,
            lines_pipeline,
            vertices,
            ranges,
            bodies: buffer(
                "body instances",
                body_capacity * std::mem::size_of::<BodyInstance>(),
            ),
            body_capacity,
            points: buffer(
                "points",
                point_capacity * std::mem::size_of::<PointInstance>(),
            ),
            point_capacity,
            segments: buffer("segments", MAX_SEGMENTS * std::mem::size_of::<Segment>()),
            srgb: target.is_srgb(),
        }
    }

    /// Whether the target encodes sRGB (the shader then linearizes colours).
    pub fn srgb(&self) -> bool {
        self.srgb
    }

    /// Points the cloud buffer holds at most.
    pub fn point_capacity(&self) -> usize {
        self.point_capacity
    }

    /// Uploads the globals and this frame's body instances (at most the capacity) and
    /// segments (at most [`MAX_SEGMENTS`]).
    pub fn upload_frame(
        &self,
        queue: &wgpu::Queue,
        globals: &Globals,
        bodies: &[BodyInstance],
        segments: &[Segment],
    ) {
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(globals));
        let n = bodies.len().min(self.body_capacity);
        if n > 0 {
            queue.write_buffer(&self.bodies, 0, bytemuck::cast_slice(&bodies[..n]));
        }
        let s = segments.len().min(MAX_SEGMENTS);
        if s > 0 {
            queue.write_buffer(&self.segments, 0, bytemuck::cast_slice(&segments[..s]));
        }
    }

    /// Uploads the cloud (at most the capacity).
    pub fn upload_points(&self, queue: &wgpu::Queue, points: &[PointInstance]) {
        let n = points.len().min(self.point_capacity);
        if n > 0 {
            queue.write_buffer(&self.points, 0, bytemuck::cast_slice(&points[..n]));
        }
    }
}

/// What one frame draws, as counts into the buffers [`GpuScene::upload_frame`] filled.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawList {
    /// Opaque instances: instance `i` is body `i` (statics, then dynamics).
    pub opaque: Range<u32>,
    /// Translucent instances (ghost, then shell): instance `i` is body
    /// `first_layered + (i - translucent.start) % layered`.
    pub translucent: Range<u32>,
    /// The first body drawn in the translucent layers (the first dynamic body).
    pub first_layered: u32,
    /// Bodies per translucent layer (the dynamic ones).
    pub layered: u32,
    pub points: u32,
    pub segments: u32,
}

/// The paint callback: draws the scene into egui's pass.
pub struct ViewCallback {
    pub scene: Arc<GpuScene>,
    pub draw: DrawList,
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        _resources: &egui_wgpu::CallbackResources,
    ) {
        let s = &self.scene;
        pass.set_bind_group(0, &s.bind_group, &[]);
        pass.set_pipeline(&s.mesh_opaque);
        pass.set_vertex_buffer(0, s.vertices.slice(..));
        pass.set_vertex_buffer(1, s.bodies.slice(..));
        let layer =
            |pass: &mut wgpu::RenderPass<'static>, range: &Range<u32>, first: u32, per: u32| {
                for instance in range.clone() {
                    let body = (first + (instance - range.start) % per.max(1)) as usize;
                    if let Some(r) = s.ranges.get(body)
                        && !r.is_empty()
                    {
                        pass.draw(r.clone(), instance..instance + 1);
                    }
                }
            };
        layer(pass, &self.draw.opaque, 0, u32::MAX);
        if self.draw.points > 0 {
            pass.set_pipeline(&s.points_pipeline);
            pass.set_vertex_buffer(0, s.points.slice(..));
            pass.draw(0..6, 0..self.draw.points);
        }
        if self.draw.segments > 0 {
            pass.set_pipeline(&s.lines_pipeline);
            pass.set_vertex_buffer(0, s.segments.slice(..));
            pass.draw(0..6, 0..self.draw.segments);
        }
        if !self.draw.translucent.is_empty() {
            pass.set_vertex_buffer(0, s.vertices.slice(..));
            pass.set_vertex_buffer(1, s.bodies.slice(..));
            // Ghost first (blended, layer over layer), then the shell (its nearest surface,
            // once): the shell is last, so its depth pre-pass hides nothing drawn after it.
            let t = &self.draw.translucent;
            let split = (t.start + self.draw.layered).min(t.end);
            let (first, per) = (self.draw.first_layered, self.draw.layered);
            pass.set_pipeline(&s.mesh_translucent);
            layer(pass, &(t.start..split), first, per);
            pass.set_pipeline(&s.shell_depth);
            layer(pass, &(split..t.end), first, per);
            pass.set_pipeline(&s.shell_colour);
            layer(pass, &(split..t.end), first, per);
        }
    }
}
