//! Command-line arguments.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Reflex: reactive collision avoidance for robot cells.
#[derive(Debug, Parser)]
#[command(name = "reflex", version, about, propagate_version = true)]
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
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The URDF file.
    pub urdf: PathBuf,
    /// A folder searched for `package://NAME/...` mesh URIs (repeatable; searched before
    /// ROS_PACKAGE_PATH and AMENT_PREFIX_PATH).
    #[arg(long = "package-path", value_name = "DIR")]
    pub package_paths: Vec<PathBuf>,
    /// Joint values, `NAME=VALUE,...` (radians or metres); joints not named are 0.
    #[arg(long, value_name = "NAME=VALUE,...")]
    pub joints: Vec<String>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scenario file (default: scenarios/bin_picking.ron).
    pub scenario: Option<PathBuf>,
    /// Write summary.json, events.jsonl, depth PNGs and PLY clouds into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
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
}
