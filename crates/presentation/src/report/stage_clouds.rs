//! Point clouds per pipeline stage as binary PLY files: what the robot filter, the static
//! filter and the noise-cluster filter each kept of a frame, so that the pipeline's work can be
//! seen in any PLY viewer (MeshLab, CloudCompare, Open3D).
//!
//! Each file has `x y z` (float, world frame, metres), `red green blue` (uchar) and `label`
//! (ushort). With ground-truth labels (the simulator's frames) a point is coloured by what it
//! hit (static grey, robot orange, obstacle red) and its label is named in the header
//! comments (`comment label ID NAME KIND`); without (depth files from a real camera) every
//! label is 0 and the points take the stage's colour.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use reflex_core::pipeline::{FrameReport, Pipeline};
use reflex_core::sensing::{DepthProjector, PointCloud};
use reflex_sim::events::{LabelInfo, LabelKind};

use crate::error::CliError;

/// The ground-truth labels of a frame's pixels and what they name.
pub struct Labels<'a> {
    /// One label per pixel (row-major), `None` when the frame has none.
    pub per_pixel: Option<&'a [u16]>,
    /// The label table (label 0, nothing, has no entry).
    pub table: &'a [LabelInfo],
}

impl<'a> Labels<'a> {
    /// No labels (a depth file).
    pub fn none(table: &'a [LabelInfo]) -> Self {
        Self {
            per_pixel: None,
            table,
        }
    }
}

/// The four stages, in pipeline order (file suffix, colour without labels, description).
const STAGES: [(&str, [u8; 3], &str); 4] = [
    ("raw", [160, 160, 160], "every valid pixel back-projected"),
    (
        "after_robot_filter",
        [60, 110, 220],
        "points left after the robot filter",
    ),
    (
        "after_static_filter",
        [40, 170, 80],
        "points left after the robot and static filters",
    ),
    (
        "obstacles",
        [220, 30, 30],
        "points left after dropping noise clusters: the obstacle points",
    ),
];

fn kind_colour(kind: LabelKind) -> [u8; 3] {
    match kind {
        LabelKind::Static => [150, 150, 150],
        LabelKind::Robot => [255, 140, 0],
        LabelKind::Obstacle => [220, 30, 30],
    }
}

fn kind_name(kind: LabelKind) -> &'static str {
    match kind {
        LabelKind::Static => "static",
        LabelKind::Robot => "robot",
        LabelKind::Obstacle => "obstacle",
    }
}

/// Writes `STEM_1_raw.ply`, `STEM_2_after_robot_filter.ply`, `STEM_3_after_static_filter.ply`
/// and `STEM_4_obstacles.ply` for the frame the pipeline processed last (its `report`), whose
/// depth is `depth` seen through `projector`. Returns the paths written.
pub fn write_stages(
    pipeline: &Pipeline,
    report: &FrameReport,
    projector: &DepthProjector,
    depth: &[f32],
    labels: &Labels<'_>,
    stem: &Path,
) -> Result<Vec<PathBuf>, CliError> {
    let mut raw = PointCloud::default();
    projector.project(depth, &mut raw)?;
    let [_, first, second] = pipeline.stage_clouds();
    // With the per-pixel method the static filter runs first: the middle cloud is the dynamic
    // points (after the static filter only), the last one after both filters.
    let (after_robot, after_static, robot_note) = if report.static_first {
        (
            second,
            second,
            " (per-pixel static filter: it runs first, so this cloud is after both filters)",
        )
    } else {
        (first, second, "")
    };
    let clouds = [&raw, after_robot, after_static, pipeline.obstacle_points()];
    let mut written = Vec::with_capacity(4);
    for (k, ((suffix, colour, what), cloud)) in STAGES.iter().zip(clouds).enumerate() {
        let name = format!(
            "{}_{}_{suffix}.ply",
            stem.file_name().and_then(|s| s.to_str()).unwrap_or("frame"),
            k + 1
        );
        let path = stem.with_file_name(name);
        let note = if k == 1 { robot_note } else { "" };
        write_ply(
            cloud,
            labels,
            *colour,
            &format!("{what}{note}"),
            suffix,
            &path,
        )?;
        written.push(path);
    }
    Ok(written)
}

/// Writes one cloud (see the module docs).
pub fn write_ply(
    cloud: &PointCloud,
    labels: &Labels<'_>,
    stage_colour: [u8; 3],
    what: &str,
    stage: &str,
    path: &Path,
) -> Result<(), CliError> {
    let file = std::fs::File::create(path).map_err(|e| {
        CliError::Output(std::io::Error::new(
            e.kind(),
            format!("{}: {e}", path.display()),
        ))
    })?;
    let mut out = BufWriter::new(file);
    writeln!(out, "ply\nformat binary_little_endian 1.0")?;
    writeln!(out, "comment reflex point cloud, world frame, metres")?;
    writeln!(out, "comment stage {stage}: {what}")?;
    match labels.per_pixel {
        Some(_) => {
            writeln!(
                out,
                "comment colours: static grey, robot orange, obstacle red, unlabelled blue"
            )?;
            writeln!(out, "comment label 0 none none")?;
            for l in labels.table {
                writeln!(
                    out,
                    "comment label {} {} {}",
                    l.id,
                    l.name.replace(char::is_whitespace, "_"),
                    kind_name(l.kind)
                )?;
            }
        }
        None => writeln!(out, "comment no ground-truth labels: every label is 0")?,
    }
    writeln!(
        out,
        "element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         property ushort label\nend_header",
        cloud.len()
    )?;
    for (p, &pixel) in cloud.points.iter().zip(&cloud.pixels) {
        let label = labels
            .per_pixel
            .and_then(|l| l.get(pixel as usize).copied())
            .unwrap_or(0);
        let colour = match labels.per_pixel {
            None => stage_colour,
            Some(_) => labels
                .table
                .iter()
                .find(|l| l.id == label)
                .map_or([80, 80, 200], |l| kind_colour(l.kind)),
        };
        for c in p {
            out.write_all(&c.to_le_bytes())?;
        }
        out.write_all(&colour)?;
        out.write_all(&label.to_le_bytes())?;
    }
    out.flush()?;
    Ok(())
}
