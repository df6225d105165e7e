//! What `reflex` writes for a user to keep: JSON documents with their schema, the run's
//! folder (timeline plot and CSV, depth images, clouds per pipeline stage) and recordings.
//! docs/outputs.md describes every file.

pub mod font;
pub mod mcap;
pub mod out_dir;
pub mod plot;
pub mod progress;
pub mod schema;
pub mod stage_clouds;
pub mod stage_pipeline;
pub mod summary;
pub mod timeline_csv;
