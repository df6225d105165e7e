//! Files a user hands to the CLI: camera descriptions and depth frames.

pub mod camera_file;
pub mod depth_file;
