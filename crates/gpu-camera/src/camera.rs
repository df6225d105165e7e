//! The device, its pipeline and the camera that draws a [`RenderScene`] with them.

use std::sync::Arc;

use reflex_core::Pose;
use reflex_core::error::CoreError;
use reflex_core::sensing::virtual_camera::{
    DepthFrame, DepthRenderer, NO_LABEL, NoiseModel, RenderScene, RenderStats, SceneBody,
    apply_noise,
};
use reflex_core::sensing::{CameraModel, DepthKind, FrameConvention};
use wgpu::util::DeviceExt;

use crate::error::{GpuError, Result};
use crate::geometry;

/// Distance from the optical centre under which bodies are clipped, metres.
pub const NEAR: f32 = 1e-3;

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const LABEL_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const Z_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// A device and the depth camera's pipeline, shared by every camera made from it.
pub struct GpuContext {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: String,
    software: bool,
    max_texture: u32,
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter)
            .finish_non_exhaustive()
    }
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct CameraUniform {
    clip: [[f32; 4]; 4],
    radial: u32,
    optical: u32,
    _pad: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct BodyUniform {
    to_camera: [[f32; 4]; 4],
    label: u32,
    _pad: [u32; 3],
}

impl GpuContext {
    /// Opens the first adapter wgpu finds (a discrete or integrated GPU, else a software one
    /// such as lavapipe) and builds the pipeline.
    pub fn new() -> Result<Arc<Self>> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let name = format!("{} ({:?}, {})", info.name, info.backend, info.driver);
        let limits = wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits());
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("reflex depth camera"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device {
            adapter: name.clone(),
            message: e.to_string(),
        })?;
        let shader = device.create_shader_module(wgpu::include_wgsl!("depth.wgsl"));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera and bodies"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::VERTEX,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: true },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("depth camera"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("depth camera"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: 12,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3],
                })],
            },
            // No culling: meshes from files do not all wind their triangles one way.
            primitive: wgpu::PrimitiveState::default(),
            // Reversed depth with an infinite far plane: z = NEAR / forward, nearer is greater.
            depth_stencil: Some(wgpu::DepthStencilState {
                format: Z_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Greater),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(DEPTH_FORMAT.into()), Some(LABEL_FORMAT.into())],
            }),
            multiview_mask: None,
            cache: None,
        });
        Ok(Arc::new(Self {
            device,
            queue,
            adapter: name,
            software: info.device_type == wgpu::DeviceType::Cpu,
            max_texture: limits.max_texture_dimension_2d,
            pipeline,
            layout,
        }))
    }

    /// The adapter's name, backend and driver, for logs.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Whether the adapter is a software rasterizer on the CPU (lavapipe, llvmpipe, SwiftShader):
    /// there the CPU ray caster is faster (see the crate's bench), so automatic choices skip it.
    pub fn is_software(&self) -> bool {
        self.software
    }
}

/// Where a body's triangles sit in the shared index and vertex buffers.
#[derive(Debug, Clone, Copy)]
struct Span {
    first_index: u32,
    index_count: u32,
    base_vertex: i32,
}

/// The depth camera on the GPU (see the crate docs for how it differs from the CPU one).
pub struct GpuCamera {
    context: Arc<GpuContext>,
    model: CameraModel,
    camera_to_world: Pose,
    world_to_camera: Pose,
    noise: NoiseModel,
    depth_target: wgpu::Texture,
    label_target: wgpu::Texture,
    z_buffer: wgpu::Texture,
    depth_readback: wgpu::Buffer,
    label_readback: wgpu::Buffer,
    padded_row: u32,
    camera_buffer: wgpu::Buffer,
    /// Triangles of the bodies seen so far: statics first, then dynamics.
    statics_seen: usize,
    dynamics_seen: usize,
    static_spans: Vec<Span>,
    dynamic_spans: Vec<Span>,
    vertices: Vec<[f32; 3]>,
    indices: Vec<u32>,
    mesh: Option<(wgpu::Buffer, wgpu::Buffer)>,
    body_buffer: Option<(wgpu::Buffer, wgpu::BindGroup, usize)>,
    bodies: Vec<BodyUniform>,
    draws: Vec<(Span, u32)>,
    clean: Vec<f32>,
}

impl std::fmt::Debug for GpuCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuCamera")
            .field("adapter", &self.context.adapter)
            .field("width", &self.model.width())
            .field("height", &self.model.height())
            .finish_non_exhaustive()
    }
}

impl GpuCamera {
    /// A camera at `camera_to_world` drawing on `context`'s device.
    pub fn new(
        context: Arc<GpuContext>,
        model: CameraModel,
        camera_to_world: Pose,
        noise: NoiseModel,
    ) -> Result<Self> {
        noise
            .validate()
            .map_err(|e| GpuError::Backend(e.to_string()))?;
        let (width, height) = (model.width(), model.height());
        if width > context.max_texture || height > context.max_texture {
            return Err(GpuError::TooLarge {
                width,
                height,
                max: context.max_texture,
            });
        }
        let device = &context.device;
        let target = |format, usage, label| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let copy = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC;
        let padded_row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = |label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: padded_row as u64 * height as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let uniform = camera_uniform(&model);
        let camera_buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("camera"),
            contents: bytemuck::bytes_of(&uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        Ok(Self {
            depth_target: target(DEPTH_FORMAT, copy, "exact depth"),
            label_target: target(LABEL_FORMAT, copy, "labels"),
            z_buffer: target(Z_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT, "z buffer"),
            depth_readback: readback("exact depth readback"),
            label_readback: readback("label readback"),
            padded_row,
            camera_buffer,
            model,
            camera_to_world,
            world_to_camera: camera_to_world.inverse(),
            noise,
            statics_seen: 0,
            dynamics_seen: 0,
            static_spans: Vec::new(),
            dynamic_spans: Vec::new(),
            vertices: Vec::new(),
            indices: Vec::new(),
            mesh: None,
            body_buffer: None,
            bodies: Vec::new(),
            draws: Vec::new(),
            clean: vec![f32::INFINITY; model.pixel_count()],
            context,
        })
    }

    /// The exact depth along every pixel's ray of the last frame, before noise and range
    /// (`+inf` where nothing is hit), as [`RayCastCamera::exact_depth`](reflex_core::sensing::RayCastCamera::exact_depth).
    pub fn exact_depth(&self) -> &[f32] {
        &self.clean
    }

    /// The adapter this camera draws on.
    pub fn adapter(&self) -> &str {
        &self.context.adapter
    }

    /// Adds the triangles of bodies not seen before (scenes only grow).
    fn sync_geometry(&mut self, scene: &RenderScene) -> Result<()> {
        let (statics, dynamics) = (scene.statics(), scene.dynamics());
        if statics.len() == self.statics_seen && dynamics.len() == self.dynamics_seen {
            return Ok(());
        }
        let mut add = |body: &SceneBody, spans: &mut Vec<Span>| -> Result<()> {
            let t = geometry::triangles(&body.shape).map_err(|message| GpuError::Shape {
                label: body.label,
                message,
            })?;
            spans.push(Span {
                first_index: self.indices.len() as u32,
                index_count: t.indices.len() as u32,
                base_vertex: self.vertices.len() as i32,
            });
            self.vertices.extend_from_slice(&t.vertices);
            self.indices.extend_from_slice(&t.indices);
            Ok(())
        };
        for body in &statics[self.statics_seen..] {
            add(body, &mut self.static_spans)?;
        }
        for body in &dynamics[self.dynamics_seen..] {
            add(body, &mut self.dynamic_spans)?;
        }
        self.statics_seen = statics.len();
        self.dynamics_seen = dynamics.len();
        let device = &self.context.device;
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("scene vertices"),
            contents: bytemuck::cast_slice(&self.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("scene indices"),
            contents: bytemuck::cast_slice(&self.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        self.mesh = Some((vertices, indices));
        Ok(())
    }

    /// The body transforms and labels of this frame, and the draws.
    fn place_bodies(&mut self, scene: &RenderScene) {
        self.bodies.clear();
        self.draws.clear();
        let visible = scene
            .statics()
            .iter()
            .zip(&self.static_spans)
            .chain(scene.dynamics().iter().zip(&self.dynamic_spans))
            .filter(|(b, _)| b.visible);
        for (body, span) in visible {
            let m = (self.world_to_camera * body.pose).to_homogeneous();
            let to_camera = std::array::from_fn(|c| std::array::from_fn(|r| m[(r, c)] as f32));
            self.draws.push((*span, self.bodies.len() as u32));
            self.bodies.push(BodyUniform {
                to_camera,
                label: body.label as u32,
                _pad: [0; 3],
            });
        }
        let needed = self.bodies.len().max(1);
        if self.body_buffer.as_ref().is_none_or(|b| b.2 < needed) {
            let device = &self.context.device;
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("bodies"),
                size: (needed * std::mem::size_of::<BodyUniform>()) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("camera and bodies"),
                layout: &self.context.layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: self.camera_buffer.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: buffer.as_entire_binding(),
                    },
                ],
            });
            self.body_buffer = Some((buffer, group, needed));
        }
    }

    fn draw(&mut self) -> Result<()> {
        let context = Arc::clone(&self.context);
        let (device, queue) = (&context.device, &context.queue);
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let (body_buffer, group, _) = self.body_buffer.as_ref().expect("placed");
        if !self.bodies.is_empty() {
            queue.write_buffer(body_buffer, 0, bytemuck::cast_slice(&self.bodies));
        }
        let depth_view = self.depth_target.create_view(&Default::default());
        let label_view = self.label_target.create_view(&Default::default());
        let z_view = self.z_buffer.create_view(&Default::default());
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let clear = |c: f64| wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color {
                    r: c,
                    g: 0.0,
                    b: 0.0,
                    a: 0.0,
                }),
                store: wgpu::StoreOp::Store,
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("depth camera"),
                color_attachments: &[
                    // Negative depth: nothing was drawn there.
                    Some(wgpu::RenderPassColorAttachment {
                        view: &depth_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: clear(-1.0),
                    }),
                    Some(wgpu::RenderPassColorAttachment {
                        view: &label_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: clear(NO_LABEL as f64),
                    }),
                ],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &z_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if let Some((vertices, indices)) = &self.mesh {
                pass.set_pipeline(&context.pipeline);
                pass.set_bind_group(0, group, &[]);
                pass.set_vertex_buffer(0, vertices.slice(..));
                pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                for (span, body) in &self.draws {
                    let range = span.first_index..span.first_index + span.index_count;
                    pass.draw_indexed(range, span.base_vertex, *body..*body + 1);
                }
            }
        }
        let (width, height) = (self.model.width(), self.model.height());
        for (texture, buffer) in [
            (&self.depth_target, &self.depth_readback),
            (&self.label_target, &self.label_readback),
        ] {
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(self.padded_row),
                        rows_per_image: Some(height),
                    },
                },
                wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
            );
        }
        queue.submit([encoder.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Backend(e.to_string()));
        }
        Ok(())
    }

    /// Maps the readback buffers and copies them into `clean` and `labels`.
    fn read_back(&mut self, labels: &mut [u16]) -> Result<()> {
        let device = &self.context.device;
        let (tx, rx) = std::sync::mpsc::channel();
        for (k, buffer) in [&self.depth_readback, &self.label_readback]
            .into_iter()
            .enumerate()
        {
            let tx = tx.clone();
            buffer.map_async(wgpu::MapMode::Read, .., move |r| {
                let _ = tx.send((k, r));
            });
        }
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Backend(e.to_string()))?;
        for _ in 0..2 {
            let (_, r) = rx
                .recv()
                .map_err(|e| GpuError::Backend(format!("readback never finished: {e}")))?;
            r.map_err(|e| GpuError::Backend(format!("readback: {e}")))?;
        }
        let width = self.model.width() as usize;
        let row = self.padded_row as usize;
        {
            let depth = self
                .depth_readback
                .slice(..)
                .get_mapped_range()
                .map_err(|e| GpuError::Backend(e.to_string()))?;
            let label = self
                .label_readback
                .slice(..)
                .get_mapped_range()
                .map_err(|e| GpuError::Backend(e.to_string()))?;
            for (v, (clean, labels)) in self
                .clean
                .chunks_exact_mut(width)
                .zip(labels.chunks_exact_mut(width))
                .enumerate()
            {
                let d: &[f32] = bytemuck::cast_slice(&depth[v * row..v * row + width * 4]);
                let l: &[u32] = bytemuck::cast_slice(&label[v * row..v * row + width * 4]);
                for u in 0..width {
                    clean[u] = if d[u] >= 0.0 { d[u] } else { f32::INFINITY };
                    labels[u] = l[u] as u16;
                }
            }
        }
        self.depth_readback.unmap();
        self.label_readback.unmap();
        Ok(())
    }
}

/// The clip-space rows for (right, down, forward, 1): the CPU camera's pinhole with pixel
/// `(u, v)` at framebuffer coordinates `(u + 0.5, v + 0.5)`, and reversed depth
/// `z = NEAR / forward`.
fn camera_uniform(model: &CameraModel) -> CameraUniform {
    let k = model.intrinsics();
    let (w, h) = (model.width() as f64, model.height() as f64);
    let row = |a: f64, b: f64, c: f64, d: f64| [a as f32, b as f32, c as f32, d as f32];
    CameraUniform {
        clip: [
            row(2.0 * k.fx / w, 0.0, 2.0 * (k.cx + 0.5) / w - 1.0, 0.0),
            row(0.0, -2.0 * k.fy / h, 1.0 - 2.0 * (k.cy + 0.5) / h, 0.0),
            row(0.0, 0.0, 0.0, NEAR as f64),
            row(0.0, 0.0, 1.0, 0.0),
        ],
        radial: (model.depth_kind() == DepthKind::Radial) as u32,
        optical: (model.frame() == FrameConvention::Optical) as u32,
        _pad: [0; 2],
    }
}

impl DepthRenderer for GpuCamera {
    fn model(&self) -> &CameraModel {
        &self.model
    }

    fn camera_to_world(&self) -> &Pose {
        &self.camera_to_world
    }

    fn noise(&self) -> &NoiseModel {
        &self.noise
    }

    fn render(
        &mut self,
        scene: &RenderScene,
        frame_seed: u64,
        out: &mut DepthFrame,
    ) -> reflex_core::Result<RenderStats> {
        let gpu = |e: GpuError| CoreError::Camera(e.to_string());
        self.sync_geometry(scene).map_err(gpu)?;
        self.place_bodies(scene);
        self.draw().map_err(gpu)?;
        let n = self.model.pixel_count();
        out.width = self.model.width();
        out.height = self.model.height();
        out.depth.resize(n, 0.0);
        out.labels.resize(n, NO_LABEL);
        self.read_back(&mut out.labels).map_err(gpu)?;
        apply_noise(
            &self.noise,
            &self.model,
            &self.clean,
            frame_seed,
            &mut out.depth,
        );
        Ok(RenderStats::default())
    }
}
