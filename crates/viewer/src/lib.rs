//! # reflex-viewer: the interactive 3D viewer of Reflex (`reflex view`)
//!
//! Shows a run as it happens or as it was recorded: the static scene, the robot with its real
//! meshes (the collision meshes the cameras see), the obstacles, the camera frusta, the cloud
//! of the newest frames coloured by what the pipeline did with each point (robot filter,
//! static filter, noise cluster, obstacle; or by ground truth), the closest pair the
//! controller measured as a line with its distance, the protective separation distance `S_p`
//! as a shell grown around the robot, the planned path ahead (bold on a detour, with the ghost
//! robot at its end), and panels for the controller's state, speed scale and separation
//! terms, and a timeline to scrub.
//!
//! | module | owns |
//! | --- | --- |
//! | [`session`] | the run: a [`reflex_sim::Simulation`] the viewer steps, every step's record, the classified cloud, the replay of a run folder |
//! | [`scene`] | the orbit camera, the bodies' meshes for drawing, the legend |
//! | [`render`] | the wgpu pipelines and buffers, drawn in egui's pass by a paint callback |
//! | `app` | the eframe application: panels, input, live stepping, the screenshot test mode |
//! | [`error`] | [`ViewerError`], the crate's one error type |
//!
//! **Live** (`reflex view SCENARIO`): the viewer owns the simulation and steps it at the
//! chosen speed (Space pauses, `.` or `N` steps, `+`/`-` change the speed). **Replay**
//! (`reflex view DIR`, a folder of `reflex run --out DIR`): the simulator is deterministic bit
//! for bit, so the viewer re-simulates the scenario the folder names with the run's seed,
//! duration, camera size and controller setting, and compares every event with the recorded
//! `events.jsonl` (frames carry a digest of their depth and labels): the side panel says how
//! many lines match and the first line that differs, if any (also printed on stderr). MCAP
//! recordings (`reflex run --record`) are not read: they hold no more than the re-simulation
//! gives, and Foxglove opens them.
//!
//! Trust: this layer trusts the simulator, the controller and the core (it reads them, never
//! steers them: the classification runs a pipeline of its own on the same frames); it checks
//! what a user gives it (paths, run folders, sizes). It needs a display and a Vulkan driver;
//! without them [`run`] fails with [`ViewerError::Window`] saying what to install.

pub mod error;
pub mod render;
pub mod scene;
pub mod session;

mod app;

use std::path::PathBuf;

pub use app::Layers;
pub use error::{Result, ViewerError};
pub use session::{Session, Source};

use reflex_sim::SimOptions;

/// A screenshot to take (test mode): the PNG's path; the JSON beside it takes the same name.
#[derive(Debug, Clone, PartialEq)]
pub struct ScreenshotRequest {
    pub path: PathBuf,
}

/// How to open the viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewerOptions {
    /// A scenario or a run folder.
    pub source: Source,
    /// The scenario of a run folder, where it is not found by its name.
    pub scenario: Option<PathBuf>,
    /// Simulation options of a live scenario (a run folder brings its own).
    pub sim: SimOptions,
    /// Steps to simulate before the first frame; the viewer then starts paused.
    pub frames: Option<u64>,
    /// Take a screenshot after a few frames and close.
    pub screenshot: Option<ScreenshotRequest>,
    /// Window size in points.
    pub size: (u32, u32),
    /// Start paused.
    pub paused: bool,
    /// Simulated seconds per wall second.
    pub speed: f64,
}

impl ViewerOptions {
    /// Options for `source` with the defaults: the controller on, a 1280 x 800 window,
    /// running at real time.
    pub fn new(source: Source) -> Self {
        Self {
            source,
            scenario: None,
            sim: SimOptions {
                react: true,
                ..Default::default()
            },
            frames: None,
            screenshot: None,
            size: (1280, 800),
            paused: false,
            speed: 1.0,
        }
    }
}

/// Loads the source and its meshes (every error here comes before a window opens), then
/// opens the viewer and runs until its window closes.
pub fn run(options: &ViewerOptions) -> Result<()> {
    if !(options.speed.is_finite() && options.speed > 0.0) {
        return Err(ViewerError::Input(format!(
            "the speed must be a positive number, got {}",
            options.speed
        )));
    }
    let (w, h) = options.size;
    if !(200..=8192).contains(&w) || !(150..=8192).contains(&h) {
        return Err(ViewerError::Input(format!(
            "window size {w}x{h}: give 200x150 to 8192x8192"
        )));
    }
    let session = match &options.source {
        Source::RunFolder(dir) => Session::open_run(dir, options.scenario.as_deref())?,
        source => Session::open(source, &options.sim)?,
    };
    let bodies = meshes(&session)?;
    app::run(session, bodies, options)
}

/// The drawn triangles of every body of the session's render scene (statics, then dynamics).
pub fn meshes(session: &Session) -> Result<Vec<Vec<scene::mesh::MeshVertex>>> {
    let world = session.sim().world();
    let scene = world.render_scene();
    let labels = world.labels();
    scene
        .statics()
        .iter()
        .chain(scene.dynamics())
        .map(|b| {
            scene::mesh::mesh(&b.shape).map_err(|e| {
                let name = labels
                    .iter()
                    .find(|l| l.id == b.label)
                    .map_or("a body", |l| l.name.as_str());
                ViewerError::Input(format!("{}: {name}: {e}", world.origin()))
            })
        })
        .collect()
}
