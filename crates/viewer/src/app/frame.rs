//! Per-frame GPU data from a step of the session: body instances (opaque, ghost, shell),
//! the cloud's points and the line segments (frusta, closest pair, planned path). The
//! buffers are the app's, reused from frame to frame.

use nalgebra::{Point3, Vector3};
use reflex_sim::events::LabelKind;

use crate::render::{BodyInstance, PointInstance, Segment, rgba_f32};
use crate::scene::{Rgba, class_colour, legend};
use crate::session::classify::PointClass;
use crate::session::{Session, StepRecord, matrix};

/// What is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layers {
    pub robot: bool,
    pub statics: bool,
    pub obstacles: bool,
    pub cloud: bool,
    pub shell: bool,
    pub closest: bool,
    pub path: bool,
    pub frusta: bool,
    /// Colour points by what they hit (ground truth) instead of what the pipeline did.
    pub truth_colours: bool,
}

impl Default for Layers {
    fn default() -> Self {
        Self {
            robot: true,
            statics: true,
            obstacles: true,
            cloud: true,
            shell: true,
            closest: true,
            path: true,
            frusta: true,
            truth_colours: false,
        }
    }
}

fn instance(model: [f32; 16], colour: Rgba, grow: f32) -> BodyInstance {
    // Translucent colours are drawn as rims (the shader's `rim` flag).
    let rim = if colour[3] < 255 { 1.0 } else { 0.0 };
    BodyInstance {
        model,
        colour: rgba_f32(colour),
        params: [grow, rim, 0.0, 1.0],
    }
}

/// The body colour of a label kind.
pub fn body_colour(kind: Option<LabelKind>) -> Rgba {
    match kind {
        Some(LabelKind::Robot) => legend::ROBOT,
        Some(LabelKind::Obstacle) => legend::OBSTACLE_BODY,
        _ => legend::STATIC_BODY,
    }
}

/// Fills `out` with every body instance of `record`: statics then dynamics (opaque), then
/// the ghost and the shell layers over the dynamic bodies.
pub fn bodies(
    session: &Session,
    record: &StepRecord,
    layers: &Layers,
    out: &mut Vec<BodyInstance>,
) {
    out.clear();
    let scene = session.sim().world().render_scene();
    for b in scene.statics() {
        out.push(if layers.statics {
            instance(matrix(&b.pose), legend::STATIC_BODY, 0.0)
        } else {
            BodyInstance::HIDDEN
        });
    }
    let info = session.bodies();
    let shown = |kind: Option<LabelKind>| match kind {
        Some(LabelKind::Robot) => layers.robot,
        Some(LabelKind::Obstacle) => layers.obstacles,
        _ => layers.statics,
    };
    for (i, m) in record.bodies.iter().enumerate() {
        let kind = info.get(i).and_then(|b| b.kind);
        out.push(match m {
            Some(m) if shown(kind) => instance(*m, body_colour(kind), 0.0),
            _ => BodyInstance::HIDDEN,
        });
    }
    let first_ghost = out.len();
    out.extend(std::iter::repeat_n(
        BodyInstance::HIDDEN,
        record.bodies.len(),
    ));
    if layers.path {
        for &(i, m) in &record.ghost {
            if let Some(slot) = out.get_mut(first_ghost + i) {
                *slot = instance(m, legend::GHOST, 0.0);
            }
        }
    }
    let s_p = record
        .safety
        .as_ref()
        .and_then(|s| s.separation.as_ref())
        .map(|s| s.s_p as f32)
        .filter(|s| s.is_finite() && *s > 0.0);
    for (i, m) in record.bodies.iter().enumerate() {
        let robot = info.get(i).and_then(|b| b.kind) == Some(LabelKind::Robot);
        out.push(match (m, s_p) {
            (Some(m), Some(s_p)) if robot && layers.shell => instance(*m, legend::SHELL, s_p),
            _ => BodyInstance::HIDDEN,
        });
    }
}

/// Fills `out` with the cloud's points and returns the count per class (pipeline order).
pub fn points(session: &Session, layers: &Layers, out: &mut Vec<PointInstance>) -> [usize; 4] {
    out.clear();
    let mut counts = [0usize; 4];
    for cloud in session.clouds() {
        for p in cloud {
            counts[p.class as usize] += 1;
            if !layers.cloud {
                continue;
            }
            let class = if layers.truth_colours {
                p.truth.unwrap_or(PointClass::Static)
            } else {
                p.class
            };
            out.push(PointInstance {
                position: p.position,
                colour: class_colour(class),
            });
        }
    }
    counts
}

fn seg(a: [f32; 3], b: [f32; 3], colour: Rgba, width: f32) -> Segment {
    Segment {
        a,
        b,
        colour,
        width,
    }
}

fn f32x3(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Fills `out` with the frusta, the closest pair and the planned path of `record`.
pub fn segments(session: &Session, record: &StepRecord, layers: &Layers, out: &mut Vec<Segment>) {
    out.clear();
    let world = session.sim().world();
    if layers.frusta {
        for i in 0..world.camera_count() {
            let (Some(model), Some(pose)) = (world.camera_model(i), world.camera_pose(i)) else {
                continue;
            };
            let (w, h) = (model.width() as f64, model.height() as f64);
            let length = model.range().1.min(1.0);
            let origin = pose * Point3::origin();
            let corners = [
                (0.0, 0.0),
                (w - 1.0, 0.0),
                (w - 1.0, h - 1.0),
                (0.0, h - 1.0),
            ]
            .map(|(u, v)| {
                let ray: Vector3<f64> = model.pixel_ray(u, v);
                let ray = ray / ray.norm().max(1e-12);
                pose * Point3::from(ray * length)
            });
            for k in 0..4 {
                out.push(seg(
                    f32x3(&origin),
                    f32x3(&corners[k]),
                    legend::FRUSTUM,
                    1.5,
                ));
                out.push(seg(
                    f32x3(&corners[k]),
                    f32x3(&corners[(k + 1) % 4]),
                    legend::FRUSTUM,
                    1.5,
                ));
            }
        }
    }
    if layers.path && record.path.len() > 1 {
        let width = if record.on_detour { 3.0 } else { 1.5 };
        for pair in record.path.windows(2) {
            out.push(seg(pair[0], pair[1], legend::PATH, width));
        }
    }
    if layers.closest
        && let Some(c) = &record.closest
    {
        out.push(seg(c.robot, c.obstacle, legend::CLOSEST, 3.0));
    }
}
