//! `reflex run --record FILE.mcap`: the run as an MCAP file that Foxglove opens without
//! configuration. Messages are JSON (`json` message encoding) under `jsonschema` schemas named
//! after Foxglove's well-known types, so its 3D, Image and Plot panels understand them. Written
//! with the `mcap` crate (uncompressed chunks, message indexes and a summary). Log times are
//! the simulation's (nanoseconds from 0); same scenario and seed give the same file, byte for
//! byte.
//!
//! Topics (docs/outputs.md): `/tf` (foxglove.FrameTransforms: world -> each robot link and
//! each camera, every step), `/scene/robot` (foxglove.SceneUpdate: each link's bounding box,
//! every step), `/scene/obstacles` (foxglove.SceneUpdate: the controller's tracked obstacles,
//! every step), `/control` (reflex.ControlState: state, speed scale, separations, every step),
//! and per camera, every [`CLOUD_PERIOD`] of simulated time: `/CAMERA/points/STAGE`
//! (foxglove.PointCloud for raw, after_robot_filter, after_static_filter, obstacles, with
//! each point's ground-truth label) and `/CAMERA/depth` (foxglove.RawImage, 16UC1 mm).

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

use reflex_core::Pose;
use reflex_sim::Simulation;
use serde::Serialize;
use serde_json::json;

use super::stage_pipeline::StagePipeline;
use crate::error::CliError;

/// Point clouds and depth images are recorded once per this much simulated time and camera
/// (the first frame at or after each multiple), seconds: a full-resolution frame per capture
/// would make the file hundreds of megabytes.
pub const CLOUD_PERIOD: f64 = 1.0;

/// The stage topics' last names, in pipeline order.
pub const STAGES: [&str; 4] = [
    "raw",
    "after_robot_filter",
    "after_static_filter",
    "obstacles",
];

fn mcap_error(path: &Path) -> impl Fn(mcap::McapError) -> CliError + '_ {
    move |e| CliError::Output(std::io::Error::other(format!("{}: {e}", path.display())))
}

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u32,
    nsec: u32,
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn stamp(t: f64) -> Time {
    let ns = nanos(t);
    Time {
        sec: (ns / 1_000_000_000) as u32,
        nsec: (ns % 1_000_000_000) as u32,
    }
}

#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Serialize)]
struct PoseJson {
    position: Vector3,
    orientation: Quaternion,
}

fn pose_json(p: &Pose) -> PoseJson {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    PoseJson {
        position: Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

#[derive(Serialize)]
struct FrameTransform {
    timestamp: Time,
    parent_frame_id: String,
    child_frame_id: String,
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(Serialize)]
struct FrameTransforms {
    transforms: Vec<FrameTransform>,
}

#[derive(Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

#[derive(Serialize)]
struct Cube {
    pose: PoseJson,
    size: Vector3,
    color: Color,
}

#[derive(Serialize)]
struct SceneEntity {
    timestamp: Time,
    frame_id: &'static str,
    id: String,
    /// Zero: until replaced by the next update of the same id.
    lifetime: Time,
    frame_locked: bool,
    metadata: Vec<KeyValuePair>,
    cubes: Vec<Cube>,
    /// The primitives Reflex does not draw: Foxglove's schema requires every list.
    arrows: [(); 0],
    spheres: [(); 0],
    cylinders: [(); 0],
    lines: [(); 0],
    triangles: [(); 0],
    texts: [(); 0],
    models: [(); 0],
}

impl SceneEntity {
    /// One box in the world frame, with `kind` as its metadata (for Foxglove's filters).
    fn cube(ts: Time, id: String, kind: &'static str, cube: Cube) -> Self {
        Self {
            timestamp: ts,
            frame_id: "world",
            id,
            lifetime: stamp(0.0),
            frame_locked: false,
            metadata: vec![KeyValuePair {
                key: "kind",
                value: kind,
            }],
            cubes: vec![cube],
            arrows: [],
            spheres: [],
            cylinders: [],
            lines: [],
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

#[derive(Serialize)]
struct KeyValuePair {
    key: &'static str,
    value: &'static str,
}

#[derive(Serialize)]
struct SceneUpdate {
    deletions: Vec<SceneDeletion>,
    entities: Vec<SceneEntity>,
}

#[derive(Serialize)]
struct SceneDeletion {
    timestamp: Time,
    /// 1: delete every entity (the obstacles are sent whole every step).
    #[serde(rename = "type")]
    kind: u8,
    id: String,
}

#[derive(Serialize)]
struct PackedElementField {
    name: &'static str,
    offset: u32,
    #[serde(rename = "type")]
    kind: u8,
}

#[derive(Serialize)]
struct PointCloud {
    timestamp: Time,
    frame_id: &'static str,
    pose: PoseJson,
    point_stride: u32,
    fields: Vec<PackedElementField>,
    data: String,
}

#[derive(Serialize)]
struct RawImage {
    timestamp: Time,
    frame_id: String,
    width: u32,
    height: u32,
    encoding: &'static str,
    step: u32,
    data: String,
}

#[derive(Serialize)]
struct ControlState {
    timestamp: Time,
    state: &'static str,
    speed_scale: f64,
    true_distance: Option<f64>,
    measured_distance: Option<f64>,
    threshold: Option<f64>,
}

/// Standard base64 with padding (RFC 4648), as JSON schemas' `contentEncoding: base64`.
fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (c.get(1).copied().unwrap_or(0) as u32) << 8
            | c.get(2).copied().unwrap_or(0) as u32;
        out.push(A[(n >> 18) as usize & 63] as char);
        out.push(A[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            A[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            A[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

/// The JSON Schema written for each message type. Foxglove's four types carry Foxglove's own
/// published schemas, copied verbatim from `@foxglove/schemas` 2.1.0 (MIT; `foxglove/NOTICE`),
/// so the file describes its messages exactly as Foxglove defines them; `tests/foxglove`
/// validates every message of a recording against them. `reflex.ControlState` is Reflex's.
fn schema(name: &str) -> Vec<u8> {
    let foxglove: Option<&str> = match name {
        "foxglove.FrameTransforms" => Some(include_str!("foxglove/FrameTransforms.json")),
        "foxglove.SceneUpdate" => Some(include_str!("foxglove/SceneUpdate.json")),
        "foxglove.PointCloud" => Some(include_str!("foxglove/PointCloud.json")),
        "foxglove.RawImage" => Some(include_str!("foxglove/RawImage.json")),
        _ => None,
    };
    if let Some(text) = foxglove {
        return text.trim_end().as_bytes().to_vec();
    }
    let time = json!({"type": "object", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
        "required": ["sec", "nsec"]});
    let metres = json!({"type": ["number", "null"], "description": "metres, null when absent"});
    let schema = json!({
        "title": name,
        "description": "Reflex's controller at one step: its state, speed scale and separations",
        "type": "object",
        "properties": {
            "timestamp": time,
            "state": {"type": "string"},
            "speed_scale": {"type": "number", "minimum": 0, "maximum": 1},
            "true_distance": metres,
            "measured_distance": metres,
            "threshold": metres},
        "required": ["timestamp", "state", "speed_scale", "true_distance",
            "measured_distance", "threshold"]});
    serde_json::to_vec(&schema).expect("a JSON value serializes")
}

/// The recording being written.
pub struct Recorder {
    path: std::path::PathBuf,
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    tf: u16,
    robot: u16,
    obstacles: u16,
    control: u16,
    /// Per camera: its name, the stage channels, the depth channel and the next due time.
    cameras: Vec<(String, [u16; 4], u16, f64)>,
    sequence: u32,
}

impl Recorder {
    /// Creates `path` and declares every channel of `sim`'s cameras.
    pub fn create(path: &Path, sim: &Simulation) -> Result<Self, CliError> {
        if path.extension().and_then(|e| e.to_str()) != Some("mcap") {
            return Err(CliError::Input(format!(
                "--record {}: give a file name ending in .mcap",
                path.display()
            )));
        }
        let file = std::fs::File::create(path).map_err(|e| {
            CliError::Output(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        })?;
        let err = mcap_error(path);
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .create(BufWriter::new(file))
            .map_err(&err)?;
        let mut schema_ids = BTreeMap::new();
        let mut channel = |writer: &mut mcap::Writer<_>, topic: &str, name: &str| {
            let id = match schema_ids.get(name) {
                Some(&id) => id,
                None => {
                    let id = writer
                        .add_schema(name, "jsonschema", &schema(name))
                        .map_err(&err)?;
                    schema_ids.insert(name.to_string(), id);
                    id
                }
            };
            writer
                .add_channel(id, topic, "json", &BTreeMap::new())
                .map_err(&err)
        };
        let tf = channel(&mut writer, "/tf", "foxglove.FrameTransforms")?;
        let robot = channel(&mut writer, "/scene/robot", "foxglove.SceneUpdate")?;
        let obstacles = channel(&mut writer, "/scene/obstacles", "foxglove.SceneUpdate")?;
        let control = channel(&mut writer, "/control", "reflex.ControlState")?;
        let mut cameras = Vec::new();
        for name in sim.world().camera_names() {
            let mut stages = [0u16; 4];
            for (k, stage) in STAGES.iter().enumerate() {
                stages[k] = channel(
                    &mut writer,
                    &format!("/{name}/points/{stage}"),
                    "foxglove.PointCloud",
                )?;
            }
            let depth = channel(&mut writer, &format!("/{name}/depth"), "foxglove.RawImage")?;
            cameras.push((name.to_string(), stages, depth, 0.0));
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            tf,
            robot,
            obstacles,
            control,
            cameras,
            sequence: 0,
        })
    }

    fn write<T: Serialize>(&mut self, channel: u16, t: f64, message: &T) -> Result<(), CliError> {
        let data = serde_json::to_vec(message).map_err(std::io::Error::from)?;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        self.writer
            .write_to_known_channel(&header, &data)
            .map_err(mcap_error(&self.path))
    }

    /// Records the step just made (`captured`: the cameras that captured in it).
    pub fn step(
        &mut self,
        sim: &Simulation,
        captured: &[usize],
        stages: &mut StagePipeline,
    ) -> Result<(), CliError> {
        let t = sim.time();
        let ts = stamp(t);
        let world = sim.world();
        let model = world.robot();
        let mut transforms = Vec::new();
        let mut tf = |child: String, p: &Pose| {
            let j = pose_json(p);
            transforms.push(FrameTransform {
                timestamp: ts,
                parent_frame_id: "world".into(),
                child_frame_id: child,
                translation: j.position,
                rotation: j.orientation,
            });
        };
        for (link, pose) in model.links().iter().zip(world.link_poses()) {
            tf(link.name.clone(), pose);
        }
        for (i, name) in world.camera_names().iter().enumerate() {
            if let Some(p) = world.camera_pose(i) {
                tf(format!("camera_{name}"), p);
            }
        }
        self.write(self.tf, t, &FrameTransforms { transforms })?;

        let entities = model
            .links()
            .iter()
            .zip(world.link_poses())
            .filter_map(|(link, pose)| {
                let obb = link.obb?.transformed(pose);
                let h = obb.half_extents;
                Some(SceneEntity::cube(
                    ts,
                    format!("robot/{}", link.name),
                    "robot_link",
                    Cube {
                        pose: pose_json(&obb.pose),
                        size: Vector3 {
                            x: 2.0 * h.x,
                            y: 2.0 * h.y,
                            z: 2.0 * h.z,
                        },
                        color: Color {
                            r: 1.0,
                            g: 0.55,
                            b: 0.0,
                            a: 0.6,
                        },
                    },
                ))
            })
            .collect();
        self.write(
            self.robot,
            t,
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
        )?;

        let tracked = sim
            .controller()
            .map_or(&[][..], |c| c.reactor().obstacles());
        let entities = tracked
            .iter()
            .map(|o| {
                let centre = [0, 1, 2].map(|k| 0.5 * (o.min[k] + o.max[k]));
                SceneEntity::cube(
                    ts,
                    format!("obstacle/{}", o.id),
                    "tracked_obstacle",
                    Cube {
                        pose: pose_json(&Pose::translation(centre[0], centre[1], centre[2])),
                        size: Vector3 {
                            x: o.max[0] - o.min[0],
                            y: o.max[1] - o.min[1],
                            z: o.max[2] - o.min[2],
                        },
                        color: Color {
                            r: 0.86,
                            g: 0.12,
                            b: 0.12,
                            a: 0.5,
                        },
                    },
                )
            })
            .collect();
        self.write(
            self.obstacles,
            t,
            &SceneUpdate {
                deletions: vec![SceneDeletion {
                    timestamp: ts,
                    kind: 1,
                    id: String::new(),
                }],
                entities,
            },
        )?;

        if let Some(row) = sim.timeline().last() {
            self.write(
                self.control,
                t,
                &ControlState {
                    timestamp: ts,
                    state: row.state.as_str(),
                    speed_scale: row.speed_scale,
                    true_distance: row.true_distance,
                    measured_distance: row.measured_distance,
                    threshold: row.threshold,
                },
            )?;
        }

        for &camera in captured {
            let Some(&(_, channels, depth_channel, due)) = self.cameras.get(camera) else {
                continue;
            };
            if t + 1e-9 < due {
                continue;
            }
            self.cameras[camera].3 =
                ((t + 1e-9) / CLOUD_PERIOD).floor() * CLOUD_PERIOD + CLOUD_PERIOD;
            let Some(clouds) = stages.stages(sim, camera)? else {
                continue;
            };
            for (channel, cloud) in channels.iter().zip(&clouds) {
                let mut data = Vec::with_capacity(cloud.len() * 16);
                for (p, label) in cloud {
                    for c in p {
                        data.extend_from_slice(&c.to_le_bytes());
                    }
                    data.extend_from_slice(&label.to_le_bytes());
                    data.extend_from_slice(&[0, 0]);
                }
                let field = |name, offset, kind| PackedElementField { name, offset, kind };
                self.write(
                    *channel,
                    t,
                    &PointCloud {
                        timestamp: ts,
                        frame_id: "world",
                        pose: pose_json(&Pose::identity()),
                        point_stride: 16,
                        // 7: FLOAT32, 3: UINT16 (foxglove.NumericType).
                        fields: vec![
                            field("x", 0, 7),
                            field("y", 4, 7),
                            field("z", 8, 7),
                            field("label", 12, 3),
                        ],
                        data: base64(&data),
                    },
                )?;
            }
            let world = sim.world();
            if let Some((frame, _)) = world.camera_frame(camera) {
                let mut data = Vec::with_capacity(frame.depth.len() * 2);
                for &d in &frame.depth {
                    let mm = if d.is_finite() && d > 0.0 {
                        (d as f64 * 1000.0).round().min(65535.0) as u16
                    } else {
                        0
                    };
                    data.extend_from_slice(&mm.to_le_bytes());
                }
                let image = RawImage {
                    timestamp: ts,
                    frame_id: format!("camera_{}", self.cameras[camera].0),
                    width: frame.width,
                    height: frame.height,
                    encoding: "16UC1",
                    step: frame.width * 2,
                    data: base64(&data),
                };
                self.write(depth_channel, t, &image)?;
            }
        }
        Ok(())
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<(), CliError> {
        self.writer.finish().map_err(mcap_error(&self.path))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_is_rfc_4648() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn stamps_split_seconds_and_nanoseconds() {
        let s = stamp(4.31);
        assert_eq!((s.sec, s.nsec), (4, 310_000_000));
        assert_eq!(nanos(431.0 * 0.01), 4_310_000_000);
    }
}
