//! The test mode's screenshot: after a few frames, egui's `ViewportCommand::Screenshot`
//! captures the window; it is written as a PNG with, beside it (same name, `.json`), the 3D
//! view's camera (its rectangle in the image, view and projection matrices), the time and the
//! point counts per class, so that a test can project world points into the image itself.

use std::path::Path;
use std::sync::{Arc, Mutex};

use eframe::egui;

use super::ViewerApp;
use crate::ScreenshotRequest;
use crate::error::ViewerError;
use crate::scene::camera::OrbitCamera;

/// The schema of the JSON beside a screenshot.
pub const SCREENSHOT_SCHEMA: &str = "reflex.view.screenshot";

/// The 3D view when the screenshot was asked for.
#[derive(Debug, Clone)]
struct ViewInfo {
    rect_px: [f32; 4],
    view: [f32; 16],
    projection: [f32; 16],
    eye: [f32; 3],
}

type Slot = Arc<Mutex<Option<Arc<egui::ColorImage>>>>;

/// A screenshot on its way.
pub(super) struct Pending {
    request: ScreenshotRequest,
    warmup: u32,
    requested: bool,
    slot: Slot,
    view: Option<ViewInfo>,
    frames_before: usize,
}

fn flat(m: &nalgebra::Matrix4<f32>) -> [f32; 16] {
    let mut out = [0.0; 16];
    out.copy_from_slice(m.as_slice());
    out
}

impl Pending {
    pub(super) fn new(request: ScreenshotRequest, warmup: u32) -> Self {
        Self {
            request,
            warmup,
            requested: false,
            slot: Arc::default(),
            view: None,
            frames_before: 0,
        }
    }

    /// Notes the 3D view of this frame (the one the screenshot will show, until it is asked).
    pub(super) fn set_view(
        &mut self,
        rect: egui::Rect,
        ppp: f32,
        camera: &OrbitCamera,
        aspect: f32,
    ) {
        if self.requested {
            return;
        }
        let eye = camera.eye();
        self.view = Some(ViewInfo {
            rect_px: [
                rect.left() * ppp,
                rect.top() * ppp,
                rect.right() * ppp,
                rect.bottom() * ppp,
            ],
            view: flat(&camera.view()),
            projection: flat(&camera.projection(aspect)),
            eye: [eye.x, eye.y, eye.z],
        });
    }
}

fn write_png(path: &Path, image: &egui::ColorImage) -> Result<(), ViewerError> {
    let file = std::fs::File::create(path)
        .map_err(|e| ViewerError::Screenshot(format!("cannot create {}: {e}", path.display())))?;
    let [w, h] = image.size;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), w as u32, h as u32);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
    encoder
        .write_header()
        .and_then(|mut wr| wr.write_image_data(&bytes))
        .map_err(|e| ViewerError::Screenshot(format!("cannot write {}: {e}", path.display())))
}

impl ViewerApp {
    /// Moves a pending screenshot on; writes it and closes the window once it has arrived.
    pub(super) fn screenshot_progress(&mut self, ctx: &egui::Context) -> Option<ViewerError> {
        let pending = self.screenshot.as_mut()?;
        if pending.warmup > 0 {
            pending.warmup -= 1;
            return None;
        }
        if !pending.requested {
            pending.requested = true;
            pending.frames_before = self.frame_times.len();
            let slot = Arc::clone(&pending.slot);
            ctx.request_screenshot(move |image| {
                if let Ok(mut s) = slot.lock() {
                    *s = Some(image);
                }
            });
            return None;
        }
        let image = pending.slot.lock().ok()?.take()?;
        let path = pending.request.path.clone();
        let view = pending.view.clone();
        let frames = pending.frames_before;
        self.screenshot = None;
        if let Err(e) = write_png(&path, &image) {
            return Some(e);
        }
        // Frame intervals of the warm-up frames (the first interval includes start-up).
        let times: Vec<f64> = self
            .frame_times
            .iter()
            .take(frames)
            .skip(1)
            .copied()
            .collect();
        let mean_ms =
            (!times.is_empty()).then(|| 1e3 * times.iter().sum::<f64>() / times.len() as f64);
        let record = self.session.history().last();
        let replay = self.session.replay().map(|(folder, check)| {
            serde_json::json!({
                "folder": folder.dir.display().to_string(),
                "recorded_lines": check.recorded(),
                "matched_lines": check.matched(),
                "divergence_line": check.divergence().map(|d| d.line),
            })
        });
        let doc = serde_json::json!({
            "schema": SCREENSHOT_SCHEMA,
            "version": 1,
            "scenario": self.session.name(),
            "t": record.map(|r| r.t),
            "steps": self.session.sim().world().steps(),
            "image": { "width": image.size[0], "height": image.size[1] },
            "pixels_per_point": ctx.pixels_per_point(),
            "view_rect_px": view.as_ref().map(|v| v.rect_px),
            "view": view.as_ref().map(|v| v.view),
            "projection": view.as_ref().map(|v| v.projection),
            "eye": view.as_ref().map(|v| v.eye),
            "matrices": "column-major; clip = projection * view * world; NDC y up, depth 0 to 1",
            "points": {
                "robot": self.counts[0],
                "static": self.counts[1],
                "noise": self.counts[2],
                "obstacle": self.counts[3],
            },
            "frame_interval_ms": { "frames": times.len(), "mean": mean_ms },
            "replay": replay,
        });
        let json = path.with_extension("json");
        let text = serde_json::to_string_pretty(&doc).unwrap_or_default();
        if let Err(e) = std::fs::write(&json, text + "\n") {
            return Some(ViewerError::Screenshot(format!(
                "cannot write {}: {e}",
                json.display()
            )));
        }
        if let Some(ms) = mean_ms {
            eprintln!(
                "reflex view: wrote {} and {} (mean frame interval {ms:.1} ms over {} frames)",
                path.display(),
                json.display(),
                times.len()
            );
        }
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        None
    }
}
