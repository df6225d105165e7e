//! The eframe application: panels (controller state, speed scale, separation terms, legend,
//! layers, replay check), the timeline to scrub, the 3D view with its orbit camera and the
//! keyboard shortcuts, the live stepping and the test mode (`--frames N --screenshot FILE`).

mod frame;
mod panels;
mod screenshot;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use eframe::egui;
use eframe::egui_wgpu;
use nalgebra::Point3;

use crate::error::{Result, ViewerError};
use crate::render::{
    BodyInstance, DrawList, Globals, GpuScene, PointInstance, Segment, ViewCallback,
};
use crate::scene::camera::OrbitCamera;
use crate::scene::legend;
use crate::session::Session;
use crate::{ScreenshotRequest, ViewerOptions};
pub use frame::Layers;

/// Frames drawn before a requested screenshot, so that the window has settled and the frame
/// time is measured over a few frames.
const WARMUP_FRAMES: u32 = 10;
/// Wall time a UI frame may spend stepping the simulation, seconds.
const STEP_BUDGET: f64 = 0.05;

/// Opens the window and runs until it closes (or the screenshot is written).
pub fn run(
    mut session: Session,
    bodies: Vec<Vec<crate::scene::mesh::MeshVertex>>,
    options: &ViewerOptions,
) -> Result<()> {
    for _ in 0..options.frames.unwrap_or(0) {
        if !session.step()? {
            break;
        }
    }
    let (w, h) = options.size;
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([w as f32, h as f32])
            .with_title(format!("reflex view: {}", session.name())),
        depth_buffer: 32,
        multisampling: 1,
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    let failure: Arc<Mutex<Option<ViewerError>>> = Arc::default();
    let fail = Arc::clone(&failure);
    let paused = options.paused || options.screenshot.is_some() || options.frames.is_some();
    let screenshot = options.screenshot.clone();
    let speed = options.speed;
    let title = format!("reflex view: {}", session.name());
    let mut session = Some(session);
    let mut bodies = Some(bodies);
    eframe::run_native(
        &title,
        native,
        Box::new(move |cc| {
            let rs = cc.wgpu_render_state.as_ref().ok_or_else(|| {
                "eframe started without its wgpu renderer".to_string()
            })?;
            let session = session.take().ok_or("the viewer was started twice")?;
            let bodies = bodies.take().ok_or("the viewer was started twice")?;
            Ok(Box::new(ViewerApp::new(
                rs, session, &bodies, paused, speed, screenshot, fail,
            )))
        }),
    )
    .map_err(|e| {
        ViewerError::Window(format!(
            "{e} (a display is needed: DISPLAY for X11, e.g. under `xvfb-run`; and a Vulkan driver, e.g. Debian's mesa-vulkan-drivers for lavapipe)"
        ))
    })?;
    match failure.lock().map(|mut f| f.take()) {
        Ok(Some(e)) => Err(e),
        _ => Ok(()),
    }
}

/// The application state.
pub(crate) struct ViewerApp {
    session: Session,
    gpu: Arc<GpuScene>,
    queue: wgpu::Queue,
    camera: OrbitCamera,
    /// Index into the session's history of the step shown; `None`: the newest (live).
    shown: Option<usize>,
    paused: bool,
    /// Simulated seconds per wall second.
    speed: f64,
    /// Simulated time owed to the clock, seconds.
    owed: f64,
    last_frame: Option<Instant>,
    layers: Layers,
    point_size: f32,
    uploaded_revision: Option<(u64, Layers)>,
    point_count: u32,
    counts: [usize; 4],
    bodies_scratch: Vec<BodyInstance>,
    points_scratch: Vec<PointInstance>,
    segments_scratch: Vec<Segment>,
    statics: u32,
    screenshot: Option<screenshot::Pending>,
    frame_times: Vec<f64>,
    failure: Arc<Mutex<Option<ViewerError>>>,
    error: Option<String>,
}

impl ViewerApp {
    #[allow(clippy::too_many_arguments)]
    fn new(
        rs: &egui_wgpu::RenderState,
        session: Session,
        bodies: &[Vec<crate::scene::mesh::MeshVertex>],
        paused: bool,
        speed: f64,
        screenshot: Option<ScreenshotRequest>,
        failure: Arc<Mutex<Option<ViewerError>>>,
    ) -> Self {
        let world = session.sim().world();
        let statics = world.render_scene().statics().len();
        let dynamics = world.render_scene().dynamics().len();
        let max_points: usize = (0..world.camera_count())
            .filter_map(|i| world.camera_model(i).map(|m| m.pixel_count()))
            .sum();
        let gpu = Arc::new(GpuScene::new(
            &rs.device,
            rs.target_format,
            bodies,
            statics + 3 * dynamics,
            max_points,
        ));
        let (centre, radius) = home(&session);
        Self {
            camera: OrbitCamera::framing(centre, radius),
            session,
            gpu,
            queue: rs.queue.clone(),
            shown: None,
            paused,
            speed,
            owed: 0.0,
            last_frame: None,
            layers: Layers::default(),
            point_size: 2.0,
            uploaded_revision: None,
            point_count: 0,
            counts: [0; 4],
            bodies_scratch: Vec::new(),
            points_scratch: Vec::new(),
            segments_scratch: Vec::new(),
            statics: statics as u32,
            screenshot: screenshot.map(|r| screenshot::Pending::new(r, WARMUP_FRAMES)),
            frame_times: Vec::new(),
            failure,
            error: None,
        }
    }

    fn fail(&mut self, ctx: &egui::Context, e: ViewerError) {
        if let Ok(mut f) = self.failure.lock() {
            *f = Some(e);
        }
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }

    /// Steps the simulation for the wall time since the last frame (live, not paused).
    fn advance(&mut self, dt_wall: f64) {
        if self.paused || self.session.is_finished() {
            self.owed = 0.0;
            return;
        }
        let dt = self.session.sim().world().time_step();
        self.owed += dt_wall * self.speed;
        let started = Instant::now();
        while self.owed >= dt {
            self.owed -= dt;
            if let Err(e) = self.session.step() {
                self.error = Some(e.to_string());
                self.paused = true;
                return;
            }
            if started.elapsed().as_secs_f64() > STEP_BUDGET {
                // Slower than asked: drop the backlog rather than fall further behind.
                self.owed = 0.0;
                break;
            }
        }
    }

    fn step_once(&mut self) {
        self.shown = None;
        if let Err(e) = self.session.step() {
            self.error = Some(e.to_string());
        }
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        use egui::Key;
        let (space, step, faster, slower, frame_all, left, right, end) = ctx.input(|i| {
            (
                i.key_pressed(Key::Space),
                i.key_pressed(Key::Period) || i.key_pressed(Key::N),
                i.key_pressed(Key::Plus) || i.key_pressed(Key::Equals),
                i.key_pressed(Key::Minus),
                i.key_pressed(Key::F),
                i.key_pressed(Key::ArrowLeft),
                i.key_pressed(Key::ArrowRight),
                i.key_pressed(Key::End),
            )
        });
        if space {
            self.paused = !self.paused;
        }
        if step {
            self.paused = true;
            self.step_once();
        }
        if faster {
            self.speed = (self.speed * 2.0).min(16.0);
        }
        if slower {
            self.speed = (self.speed / 2.0).max(1.0 / 16.0);
        }
        if frame_all {
            let (c, r) = home(&self.session);
            self.camera.frame(c, r);
        }
        let last = self.session.history().len() - 1;
        let at = self.shown.unwrap_or(last);
        if left {
            self.paused = true;
            self.shown = Some(at.saturating_sub(1));
        }
        if right {
            if at < last {
                self.shown = Some(at + 1);
            } else {
                self.paused = true;
                self.step_once();
            }
            if self.shown == Some(self.session.history().len() - 1) {
                self.shown = None;
            }
        }
        if end {
            self.shown = None;
        }
    }

    /// The 3D view in `ui`'s remaining space.
    fn view(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        let delta = response.drag_delta();
        if response.dragged_by(egui::PointerButton::Primary) {
            self.camera.orbit(delta.x, delta.y);
        } else if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
        {
            self.camera.pan(delta.x, delta.y, rect.height());
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(scroll / 50.0);
            }
        }
        let painter = ui.painter_at(rect);
        let [r, g, b, _] = legend::BACKGROUND;
        painter.rect_filled(rect, 0.0, egui::Color32::from_rgb(r, g, b));

        let history = self.session.history();
        let index = self
            .shown
            .unwrap_or(history.len() - 1)
            .min(history.len() - 1);
        let live = index == history.len() - 1;
        let record = &history[index];
        frame::bodies(
            &self.session,
            record,
            &self.layers,
            &mut self.bodies_scratch,
        );
        frame::segments(
            &self.session,
            record,
            &self.layers,
            &mut self.segments_scratch,
        );
        // The cloud belongs to the newest frames: drawn only there.
        let revision = (self.session.cloud_revision(), self.layers);
        if self.uploaded_revision != Some(revision) {
            self.counts = frame::points(&self.session, &self.layers, &mut self.points_scratch);
            self.gpu.upload_points(&self.queue, &self.points_scratch);
            self.point_count = self.points_scratch.len().min(self.gpu.point_capacity()) as u32;
            self.uploaded_revision = Some(revision);
        }
        let ppp = ui.ctx().pixels_per_point();
        let (w, h) = (rect.width() * ppp, rect.height() * ppp);
        let vp = self.camera.view_projection(w / h.max(1.0));
        let eye = self.camera.eye();
        let globals = Globals {
            view_proj: vp.into(),
            eye: [eye.x, eye.y, eye.z, 1.0],
            light: [0.3, -0.5, 1.0, 0.0],
            viewport: [
                w,
                h,
                self.point_size * ppp,
                if self.gpu.srgb() { 1.0 } else { 0.0 },
            ],
        };
        self.gpu.upload_frame(
            &self.queue,
            &globals,
            &self.bodies_scratch,
            &self.segments_scratch,
        );
        let dynamics = record.bodies.len() as u32;
        let opaque = self.statics + dynamics;
        let draw = DrawList {
            opaque: 0..opaque,
            translucent: opaque..opaque + 2 * dynamics,
            first_layered: self.statics,
            layered: dynamics,
            points: if live { self.point_count } else { 0 },
            segments: self.segments_scratch.len().min(crate::render::MAX_SEGMENTS) as u32,
        };
        painter.add(egui_wgpu::Callback::new_paint_callback(
            rect,
            ViewCallback {
                scene: Arc::clone(&self.gpu),
                draw,
            },
        ));
        // The closest pair's distance, written at its middle.
        if self.layers.closest
            && let Some(c) = &record.closest
        {
            let mid = Point3::new(
                0.5 * (c.robot[0] + c.obstacle[0]),
                0.5 * (c.robot[1] + c.obstacle[1]),
                0.5 * (c.robot[2] + c.obstacle[2]),
            );
            let p = vp * mid.to_homogeneous();
            if p.w > 0.0 {
                let (x, y) = (p.x / p.w, p.y / p.w);
                let at = egui::pos2(
                    rect.left() + (x + 1.0) * 0.5 * rect.width(),
                    rect.top() + (1.0 - y) * 0.5 * rect.height(),
                );
                let [r, g, b, _] = legend::CLOSEST;
                painter.text(
                    at + egui::vec2(6.0, -6.0),
                    egui::Align2::LEFT_BOTTOM,
                    format!("{:.3} m", c.distance),
                    egui::FontId::proportional(14.0),
                    egui::Color32::from_rgb(r, g, b),
                );
            }
        }
        if !live {
            painter.text(
                rect.left_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                "scrubbed back: the cloud is drawn at the newest step only (End: back to it)",
                egui::FontId::proportional(13.0),
                egui::Color32::LIGHT_GRAY,
            );
        }
        if let Some(s) = &mut self.screenshot {
            s.set_view(rect, ppp, &self.camera, w / h.max(1.0));
        }
    }
}

/// The sphere the view frames: the robot's bodies and the static bodies and obstacles of
/// cell size (a floor is left out), at the newest step.
fn home(session: &Session) -> (Point3<f32>, f32) {
    let world = session.sim().world();
    let scene = world.render_scene();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut add = |c: nalgebra::Vector3<f64>, r: f64| {
        for k in 0..3 {
            lo[k] = lo[k].min(c[k] - r);
            hi[k] = hi[k].max(c[k] + r);
        }
    };
    for b in scene.dynamics().iter().filter(|b| b.visible) {
        add(b.world_center(), b.bounding_radius().min(1.5));
    }
    for b in scene.statics().iter().filter(|b| b.bounding_radius() < 1.5) {
        add(b.world_center(), b.bounding_radius());
    }
    if !lo[0].is_finite() {
        return (Point3::new(0.0, 0.0, 0.5), 1.5);
    }
    let c = Point3::new(
        0.5 * (lo[0] + hi[0]) as f32,
        0.5 * (lo[1] + hi[1]) as f32,
        0.5 * (lo[2] + hi[2]) as f32,
    );
    let r =
        0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt();
    (c, (r as f32).clamp(0.3, 6.0) * 0.8)
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let now = Instant::now();
        if let Some(last) = self.last_frame {
            let dt = now.duration_since(last).as_secs_f64();
            self.frame_times.push(dt);
            self.advance(dt.min(0.25));
        }
        self.last_frame = Some(now);
        self.shortcuts(&ctx);
        panels::top(self, ui);
        panels::timeline(self, ui);
        panels::side(self, ui);
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.view(ui));
        if let Some(e) = self.screenshot_progress(&ctx) {
            self.fail(&ctx, e);
        }
        ctx.request_repaint();
    }
}
