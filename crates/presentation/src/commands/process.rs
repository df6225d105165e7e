//! `reflex process`: the perception pipeline on depth files.

use std::io::Write;

use reflex_core::Pose;
use reflex_core::collision::DisabledPairs;
use reflex_core::filtering::{RobotFilterParams, StaticFilterConfig, StaticMethod};
use reflex_core::math::rotation_row_major;
use reflex_core::pipeline::{FrameReport, Pipeline, PipelineConfig, StageTimes};
use reflex_core::robot::{LoadOptions, PackageRoots, RobotModel};
use serde::Serialize;

use crate::cli::ProcessArgs;
use crate::commands::parse_joint_values;
use crate::error::CliError;
use crate::inputs::camera_file::read_camera_file;
use crate::inputs::depth_file::read_depth_file;
use crate::report::schema::{self, Document};
use crate::report::stage_clouds;

pub fn run(args: &ProcessArgs) -> Result<(), CliError> {
    let method: StaticMethod = args.method.parse()?;
    if args.repeat == 0 {
        return Err(CliError::Input("--repeat must be at least 1".into()));
    }
    let camera = read_camera_file(&args.camera)?;
    let options = LoadOptions {
        package_roots: PackageRoots::with_environment(args.package_paths.iter().cloned()),
        ..Default::default()
    };
    let model = RobotModel::from_urdf_file(&args.robot, &options)?;
    let q = model.positions_from_named(&parse_joint_values(&args.joints)?)?;
    // Checked here so that a wrong SRDF fails before any frame; the pipeline itself makes no
    // self-collision check.
    let srdf = match &args.srdf {
        Some(path) => Some((path, DisabledPairs::from_srdf_file(path, &model)?.len())),
        None => None,
    };
    let config = PipelineConfig {
        robot_filter: RobotFilterParams {
            padding: args.padding,
            ..Default::default()
        },
        static_method: method,
        static_filter: StaticFilterConfig {
            radius: args.static_radius as f32,
            ..Default::default()
        },
        detection: reflex_core::collision::DetectionParams {
            clearance: args.clearance,
            horizon: args.clearance.max(1.0),
        },
        ..Default::default()
    };
    let base = match &args.base {
        Some(text) => parse_base(text)?,
        None => Pose::identity(),
    };
    let mut pipeline = Pipeline::new(model, base, config)?;
    pipeline.set_joint_positions(&q)?;
    let id = pipeline.add_camera(camera.model, camera.camera_to_world)?;

    let (w, h) = (camera.model.width(), camera.model.height());
    let baselines = args
        .baseline
        .iter()
        .map(|p| read_depth_file(p, w, h))
        .collect::<Result<Vec<_>, _>>()?;
    let refs: Vec<&[f32]> = baselines.iter().map(Vec::as_slice).collect();
    pipeline.capture_baseline(id, &refs)?;

    // Read every frame first: a bad file fails before any output.
    let frames = args
        .frame
        .iter()
        .map(|p| read_depth_file(p, w, h).map(|d| (p, d)))
        .collect::<Result<Vec<_>, _>>()?;
    if frames.is_empty() {
        eprintln!(
            "warning: no --frame given: the baseline was read and checked, no frame was processed"
        );
    }
    // A frame without one usable pixel is read fine and gives no point, which would read
    // as "nothing there": a blind camera, not an empty cell (the controller calls it a
    // fault).
    for (path, depth) in &frames {
        if !depth.iter().any(|d| d.is_finite() && *d > 0.0) {
            eprintln!(
                "warning: {}: no valid depth in any of its {} pixels (all NaN, infinite, zero or negative): it gives no point, which does not mean the cell is empty",
                path.display(),
                depth.len()
            );
        }
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| {
            CliError::Output(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", dir.display()),
            ))
        })?;
    }
    let labels = Vec::new();
    let mut results = Vec::with_capacity(frames.len());
    for (k, (path, depth)) in frames.iter().enumerate() {
        let mut times = Vec::with_capacity(args.repeat);
        let mut report = pipeline.process(id, depth)?;
        if let Some(dir) = &args.out {
            let stem = format!(
                "frame{k:03}_{}",
                path.file_stem().and_then(|s| s.to_str()).unwrap_or("depth")
            );
            stage_clouds::write_stages(
                &pipeline,
                &report,
                pipeline.projector(id)?,
                depth,
                &stage_clouds::Labels::none(&labels),
                &dir.join(&stem),
            )?;
        }
        times.push(report.times);
        for _ in 1..args.repeat {
            times.push(pipeline.process(id, depth)?.times);
        }
        report.times = median_times(&times);
        results.push((path.display().to_string(), report));
    }

    let mut out = std::io::stdout().lock();
    if args.json {
        let t = base.translation.vector;
        let doc = ProcessJson {
            robot: pipeline.model().name().to_string(),
            base: PoseJson {
                translation: [t.x, t.y, t.z],
                rotation: rotation_row_major(&base),
            },
            srdf: srdf.map(|(path, pairs)| SrdfJson {
                file: path.display().to_string(),
                disabled_pairs: pairs,
            }),
            method: method.name(),
            repeat: args.repeat,
            frames: results
                .iter()
                .map(|(p, r)| frame_json(&pipeline, p, r))
                .collect(),
        };
        Document::new(schema::PROCESS, &doc).write_pretty(&mut out)?;
    } else {
        if let Some((path, pairs)) = srdf {
            writeln!(
                out,
                "SRDF {}: {pairs} disabled self-collision pairs (not used by the pipeline)",
                path.display()
            )?;
        }
        writeln!(
            out,
            "static filter: {}, {} frame(s), times are medians of {} run(s)",
            method.name(),
            results.len(),
            args.repeat
        )?;
        for (path, r) in &results {
            print_frame(&mut out, &pipeline, path, r)?;
        }
    }
    Ok(())
}

/// The median of each stage's time over several runs.
pub fn median_times(times: &[StageTimes]) -> StageTimes {
    let median = |f: fn(&StageTimes) -> f64| {
        let mut v: Vec<f64> = times.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return 0.0;
        }
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    };
    StageTimes {
        generate: median(|t| t.generate),
        robot_filter: median(|t| t.robot_filter),
        static_filter: median(|t| t.static_filter),
        clusters: median(|t| t.clusters),
        detect: median(|t| t.detect),
    }
}

fn link_name(pipeline: &Pipeline, r: &FrameReport) -> Option<String> {
    r.detection
        .closest
        .map(|c| pipeline.model().links()[c.link].name.clone())
}

/// `reflex process --json` (schema `reflex.process`).
#[derive(Serialize)]
struct ProcessJson {
    robot: String,
    /// The robot's base pose in the world: translation (m) and row-major rotation.
    base: PoseJson,
    srdf: Option<SrdfJson>,
    method: &'static str,
    repeat: usize,
    frames: Vec<FrameJson>,
}

#[derive(Serialize)]
struct PoseJson {
    translation: [f64; 3],
    rotation: [f64; 9],
}

#[derive(Serialize)]
struct SrdfJson {
    file: String,
    disabled_pairs: usize,
}

#[derive(Serialize)]
struct FrameJson {
    file: String,
    points_generated: usize,
    after_robot_filter: usize,
    after_static_filter: usize,
    obstacle_points: usize,
    clusters: usize,
    detection: DetectionJson,
    times_ms: TimesJson,
}

#[derive(Serialize)]
struct DetectionJson {
    state: &'static str,
    /// `null` when no obstacle point lies within the horizon.
    min_distance: Option<f64>,
    link: Option<String>,
    closest_on_link: Option<[f64; 3]>,
    closest_obstacle: Option<[f64; 3]>,
    per_link: Vec<LinkDistanceJson>,
}

#[derive(Serialize)]
struct LinkDistanceJson {
    link: String,
    distance: f64,
}

#[derive(Serialize)]
struct TimesJson {
    generate: f64,
    robot_filter: f64,
    static_filter: f64,
    clusters: f64,
    detect: f64,
    total: f64,
}

fn frame_json(pipeline: &Pipeline, path: &str, r: &FrameReport) -> FrameJson {
    let d = &r.detection;
    let ms = |s: f64| s * 1e3;
    FrameJson {
        file: path.to_string(),
        points_generated: r.points_generated,
        after_robot_filter: r.after_robot_filter,
        after_static_filter: r.after_static_filter,
        obstacle_points: r.obstacle_points,
        clusters: r.clusters,
        detection: DetectionJson {
            state: d.verdict.as_str(),
            min_distance: d.min_distance.is_finite().then_some(d.min_distance),
            link: link_name(pipeline, r),
            closest_on_link: d.closest.map(|c| [c.on_link.x, c.on_link.y, c.on_link.z]),
            closest_obstacle: d
                .closest
                .map(|c| [c.obstacle.x, c.obstacle.y, c.obstacle.z]),
            per_link: pipeline
                .model()
                .links()
                .iter()
                .zip(&d.per_link)
                .filter(|(_, v)| v.is_finite())
                .map(|(l, v)| LinkDistanceJson {
                    link: l.name.clone(),
                    distance: *v,
                })
                .collect(),
        },
        times_ms: TimesJson {
            generate: ms(r.times.generate),
            robot_filter: ms(r.times.robot_filter),
            static_filter: ms(r.times.static_filter),
            clusters: ms(r.times.clusters),
            detect: ms(r.times.detect),
            total: ms(r.times.total()),
        },
    }
}

fn print_frame(
    out: &mut impl Write,
    pipeline: &Pipeline,
    path: &str,
    r: &FrameReport,
) -> std::io::Result<()> {
    let d = &r.detection;
    writeln!(out, "\n{path}")?;
    writeln!(
        out,
        "  points: {} generated, {} after robot filter, {} after static filter, {} obstacle points in {} cluster(s)",
        r.points_generated,
        r.after_robot_filter,
        r.after_static_filter,
        r.obstacle_points,
        r.clusters
    )?;
    match (d.closest, link_name(pipeline, r)) {
        (Some(c), Some(link)) => writeln!(
            out,
            "  {}: {:.4} m from {link} (link point [{:.3} {:.3} {:.3}], obstacle point [{:.3} {:.3} {:.3}])",
            d.verdict.as_str(),
            d.min_distance,
            c.on_link.x,
            c.on_link.y,
            c.on_link.z,
            c.obstacle.x,
            c.obstacle.y,
            c.obstacle.z
        )?,
        _ => writeln!(
            out,
            "  {}: no obstacle point within {} m of the robot",
            d.verdict.as_str(),
            pipeline.config().detection.horizon
        )?,
    }
    let t = r.times;
    writeln!(
        out,
        "  time: generate {:.3} ms, robot filter {:.3} ms, static filter {:.3} ms, clusters {:.3} ms, detect {:.3} ms, total {:.3} ms",
        t.generate * 1e3,
        t.robot_filter * 1e3,
        t.static_filter * 1e3,
        t.clusters * 1e3,
        t.detect * 1e3,
        t.total() * 1e3
    )
}

/// `--base X,Y,Z[,ROLL,PITCH,YAW]` (metres, URDF roll-pitch-yaw in degrees) or 16 numbers (a
/// row-major 4x4 matrix).
pub fn parse_base(text: &str) -> Result<Pose, CliError> {
    let bad = |m: String| CliError::Input(format!("--base {text}: {m}"));
    let values = text
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .map_err(|_| bad(format!("'{}' is not a number", v.trim())))
        })
        .collect::<Result<Vec<f64>, _>>()?;
    if values.iter().any(|v| !v.is_finite()) {
        return Err(bad("every value must be finite".into()));
    }
    match values.len() {
        3 | 6 => {
            let rpy = if values.len() == 6 {
                [values[3], values[4], values[5]].map(f64::to_radians)
            } else {
                [0.0; 3]
            };
            Ok(reflex_core::math::pose_from_xyz_rpy(
                [values[0], values[1], values[2]],
                rpy,
            ))
        }
        16 => {
            let m: [f64; 16] = values.as_slice().try_into().expect("16 values");
            reflex_core::math::pose_from_row_major_4x4(&m).ok_or_else(|| {
                bad("the matrix is not a rigid transform (row-major, rotation in the upper 3x3, last row 0 0 0 1)".into())
            })
        }
        n => Err(bad(format!(
            "{n} numbers; give X,Y,Z (metres), X,Y,Z,ROLL,PITCH,YAW (degrees) or 16 (a row-major 4x4 matrix)"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base_poses_parse_and_bad_ones_are_named() {
        let p = parse_base("1, 2, 3").unwrap();
        assert_eq!(p.translation.vector.as_slice(), &[1.0, 2.0, 3.0]);
        let p = parse_base("0,0,0.5,0,0,90").unwrap();
        let x = p.rotation * nalgebra::Vector3::x();
        assert!((x - nalgebra::Vector3::y()).norm() < 1e-12, "{x}");
        let m = "1,0,0,0.2, 0,1,0,0, 0,0,1,0, 0,0,0,1";
        assert_eq!(parse_base(m).unwrap().translation.vector.x, 0.2);
        for (bad, says) in [
            ("1,2", "2 numbers"),
            ("1,x,3", "'x'"),
            ("1,2,inf", "finite"),
            ("2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1", "rigid"),
        ] {
            let e = parse_base(bad).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
