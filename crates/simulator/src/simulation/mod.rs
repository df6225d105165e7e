//! The cell simulator: a fixed-step clock over a [`World`], moving the robot either blindly
//! along its task or as the reactive [`Controller`] commands.
//!
//! Each [`Simulation::step`] does, in this order: advance time by one step (`t = k * dt`,
//! never accumulated) and move every obstacle along its flow; place the robot (the
//! controller's setpoint from the last tick, or the task's trajectory at `t`); capture every
//! camera whose next frame is due; with the controller, push the joints and the delivered
//! frames and tick it; then measure the ground truth and score the controller's step. The
//! simulator drives the controller exactly as a host does through the C ABI, so a host that
//! takes the same frames from `reflex_sim_*` gets the same commands and events. The order
//! and every random number are fixed, so a scenario and seed always give the same event log
//! and summary, bit for bit.

mod own_pixels;
mod scoring;

pub use own_pixels::OwnPixels;

use std::path::Path;

use reflex_app::config::Robot;
use reflex_app::trajectory::Trajectory;
use reflex_app::{Controller, ControllerOptions};

use crate::error::Result;
use crate::events::{Event, Summary};
use crate::scenario::{LoadedScenario, Scenario};
use crate::world::{CameraRenderer, World, WorldOptions};
use reflex_app::host::WaypointArrival;

use scoring::Scoring;
pub use scoring::TimelineRow;

/// Overrides of a scenario's settings for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Seed instead of the scenario's.
    pub seed: Option<u64>,
    /// Duration instead of the scenario's, seconds.
    pub duration: Option<f64>,
    /// Whether cameras capture at their rates (off: only [`World::capture_now`]).
    pub capture: bool,
    /// Image size instead of each camera's (intrinsics scale with it), for quick runs.
    pub camera_size: Option<(u32, u32)>,
    /// Upper bound on every camera's rate, Hz, for quick runs.
    pub max_camera_rate_hz: Option<f64>,
    /// Run the reactive controller: each captured frame goes into a [`Controller`], and the
    /// robot follows its setpoints (off: the robot runs its task blindly). Needs `capture`.
    pub react: bool,
    /// A deliberately wrong controller setting, for tests of the safety audit only
    /// ([`reflex_app::control::ReactorConfig::retreat_ignores_ssm`]).
    pub retreat_ignores_ssm: bool,
    /// What draws the cameras' frames (the CPU ray caster unless a host gives another).
    pub renderer: CameraRenderer,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: None,
            duration: None,
            capture: true,
            camera_size: None,
            max_camera_rate_hz: None,
            react: false,
            retreat_ignores_ssm: false,
            renderer: CameraRenderer::RayCast,
        }
    }
}

impl SimOptions {
    /// The world's part of these options.
    pub fn world(&self) -> WorldOptions {
        WorldOptions {
            seed: self.seed,
            duration: self.duration,
            capture: self.capture,
            camera_size: self.camera_size,
            max_camera_rate_hz: self.max_camera_rate_hz,
            renderer: self.renderer.clone(),
        }
    }

    /// The controller's part of these options.
    pub fn controller(&self) -> ControllerOptions {
        ControllerOptions {
            camera_size: self.camera_size,
            max_camera_rate_hz: self.max_camera_rate_hz,
            retreat_ignores_ssm: self.retreat_ignores_ssm,
            // A scenario and its seed give the same run on every machine: the planner ends on
            // its check budget, and `S_p` uses the modelled `T_proc`, not the measured one.
            deterministic_planning: true,
            enforce_processing_bound: false,
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Time after the step, seconds.
    pub t: f64,
    /// Indices of the cameras that delivered a frame in this step.
    pub captured: Vec<usize>,
}

/// The controller inside a simulation, with its scoring against the ground truth.
struct ControlRun {
    controller: Controller,
    scoring: Scoring,
}

/// A running scenario: step it, read its frames and ground truth, drain its events.
pub struct Simulation {
    world: World,
    /// The task's trajectory, followed blindly without a controller.
    trajectory: Trajectory,
    arrivals: u64,
    control: Option<Box<ControlRun>>,
    /// The robot's joints this step (reused: a step allocates no joint vector).
    q: Vec<f64>,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("world", &self.world)
            .finish_non_exhaustive()
    }
}

/// Builds the controller a scenario describes, with its baselines from `world`: what `reflex
/// run` and the C ABI's `reflex_controller_from_scenario` both do. Each camera's baseline is
/// three noisy frames of the empty cell, taken as a host that runs the task once through the
/// empty cell would: a view with the robot at its start joints and one at each of
/// [`BASELINE_VIEWS`] poses along the task. The simulator renders the frames with the robot
/// hidden, so the same frames serve every view; what differs per view is what the robot
/// filter masks at that pose.
pub fn scenario_controller(
    loaded: &LoadedScenario,
    robot: Robot,
    world: &mut World,
    options: ControllerOptions,
) -> Result<Controller> {
    let spec = loaded.scenario.controller_spec(world.seed());
    let start = robot.start.clone();
    let mut controller = Controller::with_robot(&spec, &loaded.source, robot, options)?;
    for i in 0..world.camera_count() {
        let frames = world.baseline_frames(i, BASELINE_FRAMES)?;
        let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
        controller.set_baseline(i, &refs, &start)?;
        for q in controller.task_poses(BASELINE_VIEWS) {
            controller.add_baseline_view(i, &refs, &q)?;
        }
    }
    Ok(controller)
}

/// Frames of the empty cell per camera that make its static baseline.
pub const BASELINE_FRAMES: usize = 3;

/// Poses along the task at which the baseline is viewed besides the start (evenly spread
/// over its duration, its start and end included).
pub const BASELINE_VIEWS: usize = 8;

impl Simulation {
    /// Loads a scenario file and sets the simulation up at time 0 with the file's settings.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, &SimOptions::default())
    }

    /// Loads a scenario file with overrides.
    pub fn open_with(path: &Path, options: &SimOptions) -> Result<Self> {
        Self::from_scenario(Scenario::load(path)?, options)
    }

    /// Sets a loaded scenario up at time 0.
    pub fn from_scenario(loaded: LoadedScenario, options: &SimOptions) -> Result<Self> {
        let robot = loaded.scenario.robot.load(&loaded.source)?;
        Self::with_robot(loaded, robot, options)
    }

    /// Sets a loaded scenario up at time 0 around its robot, loaded already (from
    /// `loaded.scenario.robot`: a sweep loads it once for many runs of one cell).
    pub fn with_robot(loaded: LoadedScenario, robot: Robot, options: &SimOptions) -> Result<Self> {
        if options.react && !options.capture {
            return Err(crate::SimError::Request(
                "the reactive controller needs the cameras: do not turn capture off with react"
                    .into(),
            ));
        }
        let mut world = World::new(&loaded, &robot, &options.world())?;
        let trajectory =
            loaded
                .scenario
                .task
                .trajectory(&robot.model, &robot.start, &loaded.source)?;
        let control = if options.react {
            let controller = scenario_controller(&loaded, robot, &mut world, options.controller())?;
            Some(Box::new(ControlRun {
                scoring: Scoring::new(loaded.scenario.safety.clearance),
                controller,
            }))
        } else {
            None
        };
        let q = world.joint_positions().to_vec();
        Ok(Self {
            world,
            trajectory,
            arrivals: 0,
            control,
            q,
        })
    }

    /// The simulated cell.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The simulated cell, to render or query.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        self.world.scenario()
    }

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.world.time()
    }

    /// Whether the duration is reached.
    pub fn is_finished(&self) -> bool {
        self.world.is_finished()
    }

    /// The robot's joints now.
    pub fn joint_positions(&self) -> &[f64] {
        self.world.joint_positions()
    }

    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        self.world.drain_events()
    }

    /// The reactive controller, when the run has one.
    pub fn controller(&self) -> Option<&Controller> {
        self.control.as_ref().map(|c| &c.controller)
    }

    /// The controller's timeline so far (empty without a controller).
    pub fn timeline(&self) -> &[TimelineRow] {
        self.control
            .as_ref()
            .map_or(&[], |c| c.scoring.timeline.as_slice())
    }

    /// The safety log so far: one entry per controller step, with the true separation
    /// (empty without a controller).
    pub fn safety_log(&self) -> &[reflex_app::host::SafetySample] {
        self.control
            .as_ref()
            .map_or(&[], |c| c.scoring.safety.as_slice())
    }

    /// The robot's speed scale (1 without a controller).
    pub fn speed_scale(&self) -> f64 {
        self.control
            .as_ref()
            .map_or(1.0, |c| c.controller.executor().speed_scale())
    }

    /// Advances one step (no-op once finished).
    pub fn step(&mut self) -> Result<StepReport> {
        if self.is_finished() {
            return Ok(StepReport {
                t: self.time(),
                captured: Vec::new(),
            });
        }
        let t = self.world.begin_step()?;
        match &self.control {
            Some(c) => self.q.copy_from_slice(c.controller.setpoint()),
            None => {
                let (arrivals, at) = self.trajectory.sample(t, &mut self.q);
                if arrivals > self.arrivals {
                    self.arrivals = arrivals;
                    if let Some(k) = at {
                        let waypoint = self.trajectory.waypoint_names()[k].clone();
                        self.world
                            .push_event(Event::WaypointReached(WaypointArrival {
                                t,
                                waypoint,
                                index: k,
                                count: arrivals,
                            }));
                    }
                }
            }
        }
        self.world.set_joints(&self.q)?;
        let captured: Vec<usize> = self.world.capture()?.iter().map(|d| d.camera).collect();
        if let Some(c) = &mut self.control {
            c.controller.push_joints(t, &self.q)?;
            for &i in &captured {
                let (stamp, depth) = self.world.delivered_frame(i).expect("delivered");
                c.controller.push_frame(i, t, stamp, depth)?;
            }
            c.controller.tick(t)?;
            for e in c.controller.drain_events() {
                c.scoring.on_event(&e, &c.controller, &self.world)?;
                self.world.push_event(e.into());
            }
        }
        self.world.end_step()?;
        if let Some(c) = &mut self.control {
            c.scoring.score(&c.controller, &self.world);
        }
        Ok(StepReport { t, captured })
    }

    /// Steps until the duration is reached and returns the summary.
    pub fn run_to_end(&mut self) -> Result<Summary> {
        while !self.is_finished() {
            self.step()?;
        }
        Ok(self.summary())
    }

    /// A perception pipeline built as the controller's, at the start (before any step): the
    /// same robot, base, configuration and per-camera static filter tolerances, and the
    /// empty cell's baselines; a default configuration without the controller. Reports and
    /// viewers run a frame through it to show what each stage kept.
    pub fn pipeline_like_controller(&mut self) -> Result<reflex_core::pipeline::Pipeline> {
        use reflex_core::pipeline::{Pipeline, PipelineConfig};
        let config = self
            .controller()
            .map_or_else(PipelineConfig::default, |c| c.reactor().config().pipeline);
        let world = &self.world;
        let mut pipeline = Pipeline::new(world.robot().clone(), *world.robot_base(), config)?;
        pipeline.set_joint_positions(world.start_joints())?;
        for i in 0..world.camera_count() {
            let (Some(model), Some(pose)) = (
                self.world.camera_model(i).copied(),
                self.world.camera_pose(i).copied(),
            ) else {
                continue;
            };
            let id = pipeline.add_camera(model, pose)?;
            if let Some(c) = self.controller() {
                let s = c.reactor().static_config(i)?;
                pipeline.set_static_tolerance(id, s.noise, s.radius)?;
            }
            let frames = self.world.baseline_frames(i, BASELINE_FRAMES)?;
            let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
            pipeline.capture_baseline(id, &refs)?;
        }
        Ok(pipeline)
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        let w = &self.world;
        let waypoints_reached = match &self.control {
            Some(c) => c.controller.stats().waypoints_reached,
            None => self.arrivals,
        };
        Summary {
            scenario: w.scenario.name.clone(),
            seed: w.seed,
            time_step: w.dt,
            steps: w.step,
            simulated_time: w.time(),
            waypoints_reached,
            cameras: w.cameras.iter().map(|c| c.summary.clone()).collect(),
            camera_renderer: w.renderer.clone(),
            obstacles: w.obstacles.iter().map(|o| o.summary.clone()).collect(),
            contacts: w.contacts,
            labels: w.labels.clone(),
            control: self
                .control
                .as_ref()
                .map(|c| c.scoring.summary(&c.controller)),
        }
    }
}
