//! `reflex process`: the perception pipeline on depth files.

use std::io::Write;

use reflex_core::Pose;
use reflex_core::collision::DisabledPairs;
use reflex_core::filtering::{RobotFilterParams, StaticFilterConfig, StaticMethod};
use reflex_core::pipeline::{FrameReport, Pipeline, PipelineConfig, StageTimes};
use reflex_core::robot::{LoadOptions, PackageRoots, RobotModel};
use serde_json::{Value, json};

use crate::cli::ProcessArgs;
use crate::commands::parse_joint_values;
use crate::error::CliError;
use crate::inputs::camera_file::read_camera_file;
use crate::inputs::depth_file::read_depth_file;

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
    let mut pipeline = Pipeline::new(model, Pose::identity(), config)?;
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
    let mut results = Vec::with_capacity(frames.len());
    for (path, depth) in &frames {
        let mut times = Vec::with_capacity(args.repeat);
        let mut report = pipeline.process(id, depth)?;
        times.push(report.times);
        for _ in 1..args.repeat {
            times.push(pipeline.process(id, depth)?.times);
        }
        report.times = median_times(&times);
        results.push((path.display().to_string(), report));
    }

    let mut out = std::io::stdout().lock();
    if args.json {
        let frames: Vec<Value> = results
            .iter()
            .map(|(p, r)| frame_json(&pipeline, p, r))
            .collect();
        let doc = json!({
            "robot": pipeline.model().name(),
            "srdf": srdf.map(|(path, pairs)| json!({
                "file": path.display().to_string(),
                "disabled_pairs": pairs,
            })),
            "method": method.name(),
            "repeat": args.repeat,
            "frames": frames,
        });
        serde_json::to_writer_pretty(&mut out, &doc).map_err(std::io::Error::from)?;
        writeln!(out)?;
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

fn frame_json(pipeline: &Pipeline, path: &str, r: &FrameReport) -> Value {
    let d = &r.detection;
    let ms = |s: f64| s * 1e3;
    json!({
        "file": path,
        "points_generated": r.points_generated,
        "after_robot_filter": r.after_robot_filter,
        "after_static_filter": r.after_static_filter,
        "obstacle_points": r.obstacle_points,
        "clusters": r.clusters,
        "detection": {
            "state": d.verdict.as_str(),
            "min_distance": if d.min_distance.is_finite() { json!(d.min_distance) } else { Value::Null },
            "link": link_name(pipeline, r),
            "closest_on_link": d.closest.map(|c| [c.on_link.x, c.on_link.y, c.on_link.z]),
            "closest_obstacle": d.closest.map(|c| [c.obstacle.x, c.obstacle.y, c.obstacle.z]),
            "per_link": pipeline.model().links().iter().zip(&d.per_link)
                .filter(|(_, v)| v.is_finite())
                .map(|(l, v)| json!({"link": l.name, "distance": v}))
                .collect::<Vec<_>>(),
        },
        "times_ms": {
            "generate": ms(r.times.generate),
            "robot_filter": ms(r.times.robot_filter),
            "static_filter": ms(r.times.static_filter),
            "clusters": ms(r.times.clusters),
            "detect": ms(r.times.detect),
            "total": ms(r.times.total()),
        },
    })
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
