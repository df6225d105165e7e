//! The viewer's model of a run: a [`Simulation`] it owns and steps (live, or rebuilt from a
//! run folder for a replay), the history of every step (poses, controller state, separation,
//! the closest pair, the planned path) for the timeline, and the classified cloud of the
//! newest frames. Nothing here draws; [`crate::render`] and [`crate::app`] read it.

pub mod classify;
pub mod replay;

use std::path::Path;

use nalgebra::{Isometry3, Matrix4, Point3};
use reflex_app::control::State;
use reflex_app::host::SafetySample;
use reflex_core::Pose;
use reflex_core::math::parry_seam::{from_parry_point, to_parry_pose};
use reflex_sim::events::LabelKind;
use reflex_sim::{SimOptions, Simulation};

use crate::error::{Result, ViewerError};
use classify::{Classifier, CloudPoint};
use replay::{ReplayCheck, RunFolder};

/// How far ahead along the path the planned path is drawn, seconds of path time.
const PATH_AHEAD: f64 = 4.0;
/// Samples along it.
const PATH_SAMPLES: usize = 100;

/// What the viewer opens.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A scenario file, simulated live.
    Scenario(std::path::PathBuf),
    /// A `reflex run --out` folder, re-simulated and checked against its event log.
    RunFolder(std::path::PathBuf),
}

impl Source {
    /// A scenario file or a run folder, by what is at `path`.
    pub fn from_path(path: &Path) -> Result<Self> {
        if path.is_dir() {
            Ok(Source::RunFolder(path.to_path_buf()))
        } else if path.is_file() {
            Ok(Source::Scenario(path.to_path_buf()))
        } else {
            Err(ViewerError::Input(format!(
                "{}: no such file or folder (give a scenario file such as scenarios/bin_picking.ron, or a folder written by `reflex run --out DIR`)",
                path.display()
            )))
        }
    }
}

/// The nearest obstacle point the controller measured and the robot point nearest to it.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosestPair {
    pub robot: [f32; 3],
    pub obstacle: [f32; 3],
    /// The controller's measured separation, metres.
    pub distance: f64,
    /// The robot body it names.
    pub link: String,
}

/// One step of the run as the viewer draws it.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Time after the step, seconds.
    pub t: f64,
    /// World matrix (column-major) of every dynamic body of the render scene, `None` where
    /// the body is absent.
    pub bodies: Vec<Option<[f32; 16]>>,
    /// The controller's state after the step (`None` without a controller).
    pub state: Option<State>,
    /// Speed scale.
    pub speed_scale: f64,
    /// The safety log's entry of the step (separation terms, speeds).
    pub safety: Option<SafetySample>,
    /// The closest pair the controller measured.
    pub closest: Option<ClosestPair>,
    /// The tool's path ahead (planned detour or the task), world points.
    pub path: Vec<[f32; 3]>,
    /// Whether the robot is on a planned detour.
    pub on_detour: bool,
    /// The robot's bodies at the end of the drawn path, as (body, world matrix), on a detour.
    pub ghost: Vec<(usize, [f32; 16])>,
    /// The true separation (ground truth), metres.
    pub true_separation: Option<f64>,
}

/// What a dynamic body of the render scene is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyInfo {
    pub kind: Option<LabelKind>,
    /// The robot link it rides on (robot bodies and the tool).
    pub link: Option<usize>,
}

/// A run the viewer steps and remembers.
pub struct Session {
    sim: Simulation,
    classifier: Classifier,
    /// Per camera, its newest frame's classified points.
    clouds: Vec<Vec<CloudPoint>>,
    cloud_revision: u64,
    history: Vec<StepRecord>,
    bodies: Vec<BodyInfo>,
    body_names: Vec<String>,
    /// The tip the path follows: a robot body index.
    tip: Option<usize>,
    replay: Option<(RunFolder, ReplayCheck)>,
    fk: Vec<Pose>,
    q: Vec<f64>,
    name: String,
}

impl Session {
    /// Opens `source`; `options` apply to a scenario (a run folder brings its own).
    pub fn open(source: &Source, options: &SimOptions) -> Result<Self> {
        match source {
            Source::Scenario(path) => {
                let sim = Simulation::open_with(path, options)?;
                Self::new(sim, None)
            }
            Source::RunFolder(dir) => Self::open_run(dir, None),
        }
    }

    /// Opens a run folder, with its scenario file where it is not found by name.
    pub fn open_run(dir: &Path, scenario: Option<&Path>) -> Result<Self> {
        let folder = RunFolder::open(dir, scenario)?;
        let sim = Simulation::open_with(&folder.scenario, &folder.options)?;
        let check = ReplayCheck::new(folder.events.clone());
        Self::new(sim, Some((folder, check)))
    }

    fn new(mut sim: Simulation, mut replay: Option<(RunFolder, ReplayCheck)>) -> Result<Self> {
        let classifier = Classifier::new(&mut sim)?;
        let world = sim.world();
        let labels = world.labels();
        let scene = world.render_scene();
        let tool_link = world_tool_link(&sim);
        let mut bodies = Vec::new();
        let mut body_names = Vec::new();
        for b in scene.dynamics() {
            let info = labels.iter().find(|l| l.id == b.label);
            let name = info.map_or_else(String::new, |l| l.name.clone());
            let link = if let Some(link) = name.strip_prefix("robot/") {
                world.robot().link_index(link)
            } else if name.starts_with("tool/") {
                tool_link
            } else {
                None
            };
            bodies.push(BodyInfo {
                kind: info.map(|l| l.kind),
                link,
            });
            body_names.push(name);
        }
        let tip = bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| b.link.is_some())
            .max_by_key(|(i, b)| (b.link, body_names[*i].starts_with("tool/")))
            .map(|(i, _)| i);
        let name = sim.scenario().name.clone();
        let fk = world.robot().pose_buffer();
        let q = world.joint_positions().to_vec();
        let clouds = vec![Vec::new(); world.camera_count()];
        // The `started` event is the log's first line.
        let started = sim.drain_events();
        if let Some((_, check)) = &mut replay {
            check.check(&started);
        }
        let mut session = Self {
            sim,
            classifier,
            clouds,
            cloud_revision: 0,
            history: Vec::new(),
            bodies,
            body_names,
            tip,
            replay,
            fk,
            q,
            name,
        };
        let first = session.record()?;
        session.history.push(first);
        Ok(session)
    }

    /// Advances the simulation one step (nothing once it has finished): records the step,
    /// classifies the frames captured in it and checks a replay's events.
    pub fn step(&mut self) -> Result<bool> {
        if self.sim.is_finished() {
            return Ok(false);
        }
        let report = self.sim.step()?;
        for &camera in &report.captured {
            let mut cloud = std::mem::take(&mut self.clouds[camera]);
            self.classifier.classify(&self.sim, camera, &mut cloud)?;
            self.clouds[camera] = cloud;
            self.cloud_revision += 1;
        }
        let events = self.sim.drain_events();
        if let Some((folder, check)) = &mut self.replay
            && let Some(d) = check.check(&events)
        {
            tracing::warn!(
                "replay of {} differs from its events.jsonl at line {}",
                folder.dir.display(),
                d.line
            );
            eprintln!(
                "reflex view: the replay differs from {} at line {}:\n  recorded:  {}\n  simulated: {}",
                folder.dir.join("events.jsonl").display(),
                d.line,
                d.recorded.as_deref().unwrap_or("(the recording ends here)"),
                d.simulated
            );
        }
        let record = self.record()?;
        self.history.push(record);
        Ok(true)
    }

    fn record(&mut self) -> Result<StepRecord> {
        let world = self.sim.world();
        let scene = world.render_scene();
        let bodies: Vec<Option<[f32; 16]>> = scene
            .dynamics()
            .iter()
            .map(|b| b.visible.then(|| matrix(&b.pose)))
            .collect();
        let controller = self.sim.controller();
        let state = controller.map(|c| c.state());
        let safety = self.sim.safety_log().last().cloned();
        let closest = controller.and_then(|c| {
            let r = c.reactor().report();
            let (point, link, distance) = (r.point?, r.link.clone()?, r.min_distance?);
            let p = Point3::new(point[0], point[1], point[2]);
            let robot = self.nearest_on_link(&link, &p)?;
            Some(ClosestPair {
                robot: [robot.x as f32, robot.y as f32, robot.z as f32],
                obstacle: [point[0] as f32, point[1] as f32, point[2] as f32],
                distance,
                link,
            })
        });
        let true_separation = world.true_min_distance();
        let (path, on_detour, ghost) = self.planned_path()?;
        Ok(StepRecord {
            t: self.sim.time(),
            bodies,
            state,
            speed_scale: self.sim.speed_scale(),
            safety,
            closest,
            path,
            on_detour,
            ghost,
            true_separation,
        })
    }

    /// The point of the named robot body's shapes nearest to `p`.
    fn nearest_on_link(&self, link: &str, p: &Point3<f64>) -> Option<Point3<f64>> {
        let scene = self.sim.world().render_scene();
        let wanted = [
            link.to_string(),
            format!("robot/{link}"),
            format!("tool/{link}"),
        ];
        let point = parry3d::math::Vec3::new(p.x as f32, p.y as f32, p.z as f32);
        scene
            .dynamics()
            .iter()
            .enumerate()
            .filter(|(i, _)| wanted.contains(&self.body_names[*i]))
            .map(|(_, b)| {
                let proj = b.shape.project_point(&to_parry_pose(&b.pose), point, false);
                from_parry_point(proj.point)
            })
            .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()))
    }

    /// The tool's path ahead (the executor's preview), and on a detour the robot's bodies at
    /// its end.
    #[allow(clippy::type_complexity)]
    fn planned_path(&mut self) -> Result<(Vec<[f32; 3]>, bool, Vec<(usize, [f32; 16])>)> {
        let (Some(c), Some(tip)) = (self.sim.controller(), self.tip) else {
            return Ok((Vec::new(), false, Vec::new()));
        };
        let world = self.sim.world();
        let model = world.robot();
        let base = *world.robot_base();
        let executor = c.executor();
        let on_detour = executor.on_detour();
        let scene = world.render_scene();
        let now = world.link_poses();
        let tip_link = self.bodies[tip].link.unwrap_or(0);
        // The tip body's pose in its link's frame.
        let tip_local = now[tip_link].inverse() * scene.dynamics()[tip].pose;
        let tip_centre = tip_local * Point3::from(local_centre(&scene.dynamics()[tip]));
        let mut path = Vec::with_capacity(PATH_SAMPLES + 1);
        for k in 0..=PATH_SAMPLES {
            let ahead = PATH_AHEAD * k as f64 / PATH_SAMPLES as f64;
            executor.preview(ahead, &mut self.q);
            model.forward_kinematics_from(&base, &self.q, &mut self.fk)?;
            let p = self.fk[tip_link] * tip_centre;
            path.push([p.x as f32, p.y as f32, p.z as f32]);
        }
        let mut ghost = Vec::new();
        if on_detour {
            // `self.fk` holds the last sample: the robot at the end of the drawn path.
            for (i, b) in scene.dynamics().iter().enumerate() {
                if let Some(link) = self.bodies[i].link {
                    let local = now[link].inverse() * b.pose;
                    ghost.push((i, matrix(&(self.fk[link] * local))));
                }
            }
        }
        Ok((path, on_detour, ghost))
    }

    /// The simulation.
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Every step so far (index 0: the start).
    pub fn history(&self) -> &[StepRecord] {
        &self.history
    }

    /// What each dynamic body of the render scene is.
    pub fn bodies(&self) -> &[BodyInfo] {
        &self.bodies
    }

    /// The newest classified frame of each camera.
    pub fn clouds(&self) -> &[Vec<CloudPoint>] {
        &self.clouds
    }

    /// Bumped whenever a cloud changes.
    pub fn cloud_revision(&self) -> u64 {
        self.cloud_revision
    }

    /// The replay's folder and check, for a run folder.
    pub fn replay(&self) -> Option<&(RunFolder, ReplayCheck)> {
        self.replay.as_ref()
    }

    /// Whether the run has reached its end.
    pub fn is_finished(&self) -> bool {
        self.sim.is_finished()
    }
}

fn world_tool_link(sim: &Simulation) -> Option<usize> {
    let tool = sim.scenario().robot.tool.as_ref()?;
    sim.world().robot().link_index(&tool.link)
}

/// The centre of a body's bounding sphere in its own frame.
fn local_centre(b: &reflex_core::sensing::virtual_camera::SceneBody) -> nalgebra::Vector3<f64> {
    (b.pose.inverse() * Point3::from(b.world_center())).coords
}

/// A pose as a column-major 4 x 4 matrix in `f32`.
pub fn matrix(pose: &Isometry3<f64>) -> [f32; 16] {
    let m: Matrix4<f64> = pose.to_homogeneous();
    let mut out = [0.0f32; 16];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v as f32;
    }
    out
}
