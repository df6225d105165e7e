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
