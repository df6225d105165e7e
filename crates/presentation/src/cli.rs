//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

pub use crate::commands::renderer::RendererArg;

/// Reflex: reactive collision avoidance for robot cells.
#[derive(Debug, Parser)]
#[command(name = "reflex", version, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Show a robot model: joints and limits, links, collision shapes, and every link's pose.
    Inspect(InspectArgs),
    /// Run a scenario in the cell simulator: summary, ground truth, optional report folder.
    Run(RunArgs),
    /// Render one depth image of a scenario's camera at a time.
    Render(RenderArgs),
    /// Run depth frames from files through the perception pipeline.
    Process(ProcessArgs),
    /// Measure the pipeline on the synthetic bin-picking cell against the report's O(N x M)
    /// baseline filter.
    Bench(BenchArgs),
    /// Plan a collision-free, timed path for a scenario's robot in the scene at a time.
    Plan(PlanArgs),
    /// The engine as a network node: subscribes to depth frames, joint states, the task and
    /// the lockstep clock of a cell over Zenoh, runs the controller, publishes commands,
    /// events and diagnostics.
    #[cfg(feature = "transport")]
    Serve(ServeArgs),
    /// The simulator as a network node: `--publish` publishes a scenario's virtual cameras and
    /// joint states over Zenoh and follows the commands of `reflex serve`.
    #[cfg(feature = "transport")]
    Sim(SimArgs),
    /// Feeds a recording of `reflex serve --record` to a fresh controller and checks that it
    /// gives the recorded commands, bit for bit.
    #[cfg(feature = "transport")]
    Replay(ReplayArgs),
    /// Sends a new task to a running `reflex serve` and prints its answer (`task_accepted`,
    /// exit 0, or `task_refused` with the reason, exit 2).
    #[cfg(feature = "transport")]
    Task(TaskArgs),
    /// Run randomized variants of scenarios in parallel and print one table of safety and
    /// productivity figures.
    Sweep(SweepArgs),
    /// The interactive 3D viewer: a scenario simulated live, or a `reflex run --out` folder
    /// replayed (re-simulated and checked against its event log).
    #[cfg(feature = "viewer")]
    View(ViewArgs),
}

/// `reflex view SCENARIO|DIR`.
#[cfg(feature = "viewer")]
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// A scenario file (simulated live) or a run folder written by `reflex run --out DIR`
    /// (replayed).
    pub source: PathBuf,
    /// The scenario of a run folder, where `scenarios/NAME.ron` does not find it.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Seed instead of the scenario's (live only).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Duration instead of the scenario's, seconds (live only).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Every camera's image size instead of its own (live only; intrinsics scale with it).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub camera_size: Option<(u32, u32)>,
    /// Run the task blindly, without the reactive controller (live only).
    #[arg(long)]
    pub no_react: bool,
    /// Simulate N steps before the first frame, then start paused.
    #[arg(long, value_name = "N")]
    pub frames: Option<u64>,
    /// Take a screenshot (PNG) after a few frames, write the view's camera beside it as
    /// FILE.json, and exit (for tests).
    #[arg(long, value_name = "FILE.png")]
    pub screenshot: Option<PathBuf>,
    /// Window size in points.
    #[arg(long, value_name = "WxH", value_parser = parse_size, default_value = "1280x800")]
    pub size: (u32, u32),
    /// Start paused.
    #[arg(long)]
    pub paused: bool,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
}

/// How a node joins the network (Zenoh).
#[cfg(feature = "transport")]
#[derive(Debug, Args, Clone)]
pub struct NetArgs {
    /// The cell's name (the `reflex/<cell>/...` key chunk).
    #[arg(long, default_value = "cell")]
    pub cell: String,
    /// The robot's name (`reflex/<cell>/robot/<robot>/...`).
    #[arg(long, default_value = "robot")]
    pub robot: String,
    /// Listen on this endpoint (tcp/HOST:PORT), repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Connect to this peer or router (tcp/HOST:PORT), repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// No multicast scouting (peers only through --listen / --connect).
    #[arg(long)]
    pub no_multicast: bool,
    /// Join as a client of a router (given with --connect) instead of as a peer.
    #[arg(long)]
    pub client: bool,
}

#[cfg(feature = "transport")]
#[derive(Debug, Args)]
pub struct TaskArgs {
    /// The task: a RON file holding a task as a configuration's `task: (...)` takes it, or a
    /// controller configuration or scenario (its task).
    pub task: PathBuf,
    #[command(flatten)]
    pub net: NetArgs,
    /// Give up when the engine has not answered within this many seconds.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub timeout: f64,
    /// Print the answer as the event's JSON line.
    #[arg(long)]
    pub json: bool,
}

/// When `reflex serve` ticks.
#[cfg(feature = "transport")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ClockArg {
    /// On the robot's joint states, one tick per control period (a real cell).
    Joints,
    /// On the lockstep clock's tick messages (`reflex sim --publish`): deterministic.
    Ticks,
}

#[cfg(feature = "transport")]
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Controller configuration (RON), or a scenario file (its cell, task and safety).
    pub config: PathBuf,
    #[command(flatten)]
    pub net: NetArgs,
    /// Camera image size instead of the configuration's (must match the publishers').
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// The planner's seed instead of the configuration's.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    #[arg(long, value_enum, default_value_t = ClockArg::Joints)]
    pub clock: ClockArg,
    /// Record every input with its timestamps, and the commands, into an MCAP file.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Exit when no input came for this many seconds (after the first).
    #[arg(long, value_name = "S")]
    pub exit_idle: Option<f64>,
    /// Exit after this many seconds in all.
    #[arg(long, value_name = "S")]
    pub max_run: Option<f64>,
    /// With --clock joints: tick on the wall clock after this many seconds without a tick.
    #[arg(long, value_name = "S", default_value_t = 0.1)]
    pub input_timeout: f64,
    /// Let replanning stop on a wall-clock limit too (a replay may then differ).
    #[arg(long)]
    pub planning_wall_clock: bool,
}

/// Pixels on the wire.
#[cfg(feature = "transport")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DepthFormatArg {
    /// 32-bit floats, metres (exact).
    F32,
    /// 16-bit millimetres.
    Mm,
}

/// A simulator process's part of the cell.
#[cfg(feature = "transport")]
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SimRole {
    All,
    Robot,
    Cameras,
}

#[cfg(feature = "transport")]
#[derive(Debug, Args)]
pub struct SimArgs {
    pub scenario: PathBuf,
    /// Publish the cameras and joints, follow the engine's commands (the only mode so far).
    #[arg(long)]
    pub publish: bool,
    #[command(flatten)]
    pub net: NetArgs,
    /// Camera image size instead of the scenario's (reflex serve needs the same --size).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    #[arg(long, value_enum, default_value_t = DepthFormatArg::F32)]
    pub format: DepthFormatArg,
    /// LZ4-compress the pixels.
    #[arg(long)]
    pub compress: bool,
    /// Write the event log (the simulator's and the engine's events, as reflex run's).
    #[arg(long, value_name = "FILE.jsonl")]
    pub events: Option<PathBuf>,
    /// What this process does: all (cameras and robot), robot (joints, clock, commands,
    /// events), cameras (frames of the cameras in --cameras, following the robot's joints).
    #[arg(long, value_enum, default_value_t = SimRole::All)]
    pub role: SimRole,
    /// With --role cameras: only these cameras (comma-separated names; default all).
    #[arg(long, value_name = "NAME,...")]
    pub cameras: Option<String>,
    /// Give up when the engine does not answer a step (or appear) within this many seconds.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub timeout: f64,
    #[arg(long)]
    pub json: bool,
}

#[cfg(feature = "transport")]
#[derive(Debug, Args)]
pub struct ReplayArgs {
    pub recording: PathBuf,
    /// The controller configuration instead of the recorded path.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

/// An image size `WxH` (`640x480`).
pub fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{text}' is not WIDTHxHEIGHT (example: 256x212)"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("'{v}' in '{text}' is not a positive whole number of pixels"))
    };
    Ok((parse(w)?, parse(h)?))
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The scenario files (each is perturbed `--runs` times).
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Runs per scenario.
    #[arg(long, default_value_t = 10)]
    pub runs: u64,
    /// Seed of each scenario's first run (run k has seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Runs at once (default: one per core).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// The randomizer's ranges (RON; every field optional; see docs/sweeps.md). Default:
    /// the documented ranges.
    #[arg(long, value_name = "FILE")]
    pub perturbations: Option<PathBuf>,
    /// Image size instead of each camera's, `WxH` (intrinsics scale with it), for quicker
    /// sweeps.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub camera_size: Option<(u32, u32)>,
    /// Simulated time instead of each scenario's, seconds.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Print the table and every run as one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write sweep.json (table and every run), runs.csv (one row per run) and table.txt into
    /// this folder (new or empty).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// With --out: replace an earlier sweep's files in the folder.
    #[arg(long, requires = "out")]
    pub force: bool,
}

/// Which obstacles `reflex plan` avoids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlanObstacles {
    /// The obstacles' exact shapes.
    Shapes,
    /// The points the scenario's cameras see of them.
    Points,
    /// Both.
    Both,
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Start: comma-separated joint values (radians or metres), `home` (the task's first
    /// waypoint, else the start joints, else zero clamped into the joint limits) or a task
    /// waypoint's name.
    #[arg(long, allow_hyphen_values = true)]
    pub from: String,
    /// Goal: joint values, `home` or a task waypoint's name.
    #[arg(long, allow_hyphen_values = true)]
    pub to: String,
    /// Scene time, seconds (the simulation runs to it).
    #[arg(long, default_value_t = 0.0)]
    pub time: f64,
    /// Seed of the planner.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Time budget of the query, milliseconds.
    #[arg(
        long = "budget-ms",
        default_value_t = 1000.0,
        conflicts_with = "budget_checks"
    )]
    pub budget_ms: f64,
    /// Budget of the query in configuration checks instead of time: the same answer on
    /// every machine (for scripts and tests).
    #[arg(long = "budget-checks", value_name = "N")]
    pub budget_checks: Option<u64>,
    /// Obstacles as shapes, as camera points, or both.
    #[arg(long, value_enum, default_value_t = PlanObstacles::Both)]
    pub obstacles: PlanObstacles,
    /// The robot's SRDF, instead of the scenario's `robot.srdf`; its `disable_collisions`
    /// pairs are not checked for self-collision. Neither given: the pairs are computed from
    /// the robot (see `reflex inspect --disabled-pairs`).
    #[arg(long, value_name = "FILE")]
    pub srdf: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// A folder searched for `package://NAME/...` mesh URIs (repeatable; searched before
    /// ROS_PACKAGE_PATH and AMENT_PREFIX_PATH).
    #[arg(long = "package-path", value_name = "DIR")]
    pub package_paths: Vec<PathBuf>,
    /// Joint values, `NAME=VALUE,...` (radians or metres); joints not named take their home
    /// value (zero clamped into the joint's limits).
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub joints: Vec<String>,
    /// The robot's SRDF: its `disable_collisions` pairs are the ones not checked for
    /// self-collision. Without it they are computed from the URDF as MoveIt's setup assistant
    /// does (adjacent links, pairs touching at home, always or never over 10,000 samples).
    #[arg(long, value_name = "FILE")]
    pub srdf: Option<PathBuf>,
    /// Print the disabled self-collision pairs, one per line with its reason (srdf, adjacent,
    /// default, always, never), instead of the tables.
    #[arg(long)]
    pub disabled_pairs: bool,
    /// With --disabled-pairs: `text` (default) or `srdf`, an SRDF document to save and pass
    /// back with --srdf.
    #[arg(long, value_enum, requires = "disabled_pairs", conflicts_with = "json")]
    pub format: Option<PairFormat>,
    /// Print one JSON object instead of tables (with the disabled pairs).
    #[arg(long)]
    pub json: bool,
}

/// How `reflex inspect --disabled-pairs` prints the pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PairFormat {
    /// One pair per line with its reason.
    Text,
    /// An SRDF document with one `disable_collisions` element per pair.
    Srdf,
}

#[derive(Debug, Args)]
pub struct ProcessArgs {
    /// Camera description (.ron or .json): size, FOV or fx/fy/cx/cy, depth kind, pose.
    #[arg(long, value_name = "CAMERA")]
    pub camera: PathBuf,
    /// The robot's URDF.
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// A folder searched for `package://NAME/...` mesh URIs (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    pub package_paths: Vec<PathBuf>,
    /// Joint values, `NAME=VALUE,...` (radians or metres); joints not named take their home
    /// value (zero clamped into the joint's limits).
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub joints: Vec<String>,
    /// The robot's SRDF, checked against the URDF and reported (the pipeline makes no
    /// self-collision check, so without it no pairs are computed).
    #[arg(long, value_name = "FILE")]
    pub srdf: Option<PathBuf>,
    /// Depth frame(s) of the empty cell (repeatable: a K-frame baseline). `.f32` (raw metres),
    /// `.npy` (float32 metres or uint16 mm) or 16-bit `.png` (mm).
    #[arg(long, value_name = "DEPTH", required = true)]
    pub baseline: Vec<PathBuf>,
    /// Depth frame(s) to process (repeatable; with none, only the baseline is read).
    #[arg(long, value_name = "DEPTH")]
    pub frame: Vec<PathBuf>,
    /// The robot's base pose in the world: X,Y,Z (metres), X,Y,Z,ROLL,PITCH,YAW (URDF
    /// roll-pitch-yaw, degrees) or 16 numbers (a row-major 4x4 matrix). Default: the origin.
    #[arg(long, value_name = "POSE", allow_hyphen_values = true)]
    pub base: Option<String>,
    /// Write each frame's point clouds per pipeline stage (raw, after the robot filter, after
    /// the static filter, obstacles) as PLY files into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A point within this distance of the baseline is static, metres.
    #[arg(long, default_value_t = 0.02)]
    pub static_radius: f64,
    /// Padding around the robot for the robot filter, metres.
    #[arg(long, default_value_t = 0.03)]
    pub padding: f64,
    /// Below this distance a point is a near miss, metres.
    #[arg(long, default_value_t = 0.10)]
    pub clearance: f64,
    /// Static filter: voxel, kdtree, pixel or reference (the report's O(N x M) rule).
    #[arg(long, default_value = "voxel")]
    pub method: String,
    /// Process each frame N times and report the median stage times.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Print one JSON object with a `frames` array.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print the table as one JSON object instead.
    #[arg(long)]
    pub json: bool,
    /// Frames measured per configuration (the median is reported).
    #[arg(long, default_value_t = 30)]
    pub frames: usize,
    /// Only the Kinect v2 resolution (512 x 424), not 1280 x 720 as well.
    #[arg(long)]
    pub quick: bool,
    /// Measure the planner instead, on a problem set built from the shipped scenarios.
    #[arg(long)]
    pub planning: bool,
    /// Measure the processing time per frame instead (pipeline + control step, p50, p99,
    /// max) over simulated runs of the shipped cells, alone and with the other cores busy:
    /// the figure the latency budget's T_proc (safety.processing_latency) bounds.
    #[arg(long)]
    pub latency: bool,
    /// With --latency: simulated seconds per cell (default 6); with --transport: seconds
    /// per case (default 5).
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Measure this robot instead of the shipped ones (the project's arm, the UR5 and the
    /// Panda, from assets/robots).
    #[arg(long, value_name = "URDF")]
    pub robot: Option<PathBuf>,
    /// With --robot: a folder searched for `package://NAME/...` mesh URIs (repeatable).
    #[arg(long = "package-path", value_name = "DIR")]
    pub package_paths: Vec<PathBuf>,
    /// With --robot: its joint values in the cell, `NAME=VALUE,...` (default: each joint's
    /// home value, zero clamped into its limits).
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub joints: Vec<String>,
    /// Measure the network: four 512 x 424 cameras at 30 Hz and joints at 500 Hz into one
    /// engine over localhost Zenoh (latency, frames lost, CPU, compression).
    #[cfg(feature = "transport")]
    #[arg(long, conflicts_with_all = ["planning", "robot"])]
    pub transport: bool,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file (default: scenarios/bin_picking.ron).
    pub scenario: Option<PathBuf>,
    /// Write summary.json, events.jsonl, safety.csv (the safety log), timeline.png and .csv,
    /// depth PNGs and PLY clouds per pipeline stage into this folder (new or empty; see
    /// docs/outputs.md).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Record the run as an MCAP file (Foxglove's well-known schemas as JSON: transforms,
    /// robot and obstacle boxes, point clouds per pipeline stage, depth images, the
    /// controller's state and separation; see docs/outputs.md).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// With --out: replace an earlier run in the folder (its files are removed first).
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Simulated time instead of the scenario's, seconds.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Seed instead of the scenario's.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// With --out: write each camera's first frame at or after this time, seconds (repeatable;
    /// default: half the duration).
    #[arg(long = "snapshot", value_name = "S")]
    pub snapshots: Vec<f64>,
    /// Print the summary as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Run without the reactive controller: the robot runs its task blindly (the old
    /// behaviour, for comparison).
    #[arg(long)]
    pub no_react: bool,
    /// Run the scenario randomized with this seed, as run SEED of `reflex sweep` (the seed of
    /// the run too, unless --seed is given).
    #[arg(long, value_name = "SEED")]
    pub perturb: Option<u64>,
    /// With --perturb: the randomizer's ranges (RON), as given to `reflex sweep`.
    #[arg(long, value_name = "FILE", requires = "perturb")]
    pub perturbations: Option<PathBuf>,
    /// With --perturb: write the randomized scenario as a scenario file (RON).
    #[arg(long, value_name = "FILE.ron", requires = "perturb")]
    pub write_scenario: Option<PathBuf>,
    /// Image size instead of each camera's, `WxH` (intrinsics scale with it).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub camera_size: Option<(u32, u32)>,
    /// What draws the cameras' frames: `auto` takes the GPU depth camera on a hardware
    /// adapter and the CPU ray caster elsewhere (`RUST_LOG=info` shows the choice; summary.json
    /// names it); `cpu` gives the same frames bit for bit on every machine; `gpu` takes any
    /// Vulkan adapter, software ones included.
    #[arg(long, value_enum, default_value_t = RendererArg::Auto)]
    pub renderer: RendererArg,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The camera to render (default: the scenario's first).
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Simulated time of the image, seconds.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub time: f64,
    /// Seed instead of the scenario's.
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    /// The colour-mapped depth PNG to write.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Also write the depth as FILE.f32 (little-endian metres) and FILE.mm.png (16-bit mm).
    #[arg(long)]
    pub raw: bool,
    /// Also write the camera (model, depth kind, range, pose) as a camera file, `.ron` or
    /// `.json`, that `reflex process --camera` reads: with the `.f32` depth it reproduces the
    /// scenario's frame exactly.
    #[arg(long, value_name = "FILE")]
    pub camera_file: Option<PathBuf>,
    /// What draws the cameras' frames: `auto` takes the GPU depth camera on a hardware
    /// adapter and the CPU ray caster elsewhere (`RUST_LOG=info` shows the choice; summary.json
    /// names it); `cpu` gives the same frames bit for bit on every machine; `gpu` takes any
    /// Vulkan adapter, software ones included.
    #[arg(long, value_enum, default_value_t = RendererArg::Auto)]
    pub renderer: RendererArg,
}
