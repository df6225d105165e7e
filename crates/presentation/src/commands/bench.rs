//! `reflex bench`: the perception pipeline on the synthetic bin-picking cell, stage by stage,
//! for each robot (the project's arm and the real UR5 and Panda meshes, or `--robot URDF`),
//! against the report's O(N x M) static filter measured in the same run.

use std::io::Write;
use std::time::Instant;

use reflex_core::Pose;
use reflex_core::filtering::{StaticFilter, StaticFilterConfig, StaticMethod};
use reflex_core::pipeline::bench_scene::{BenchRobot, BinPickingScene};
use reflex_core::pipeline::{Pipeline, PipelineConfig, StageTimes};
use reflex_core::robot::{LoadOptions, PackageRoots, RobotModel};
use reflex_core::sensing::PointCloud;
use reflex_core::sensing::virtual_camera::DepthFrame;
use serde::Serialize;

use crate::cli::BenchArgs;
use crate::commands::process::median_times;
use crate::error::CliError;
use crate::report::schema::{self, Document};

/// One measured row: a robot, a resolution and a static method.
struct Row {
    robot: String,
    width: u32,
    height: u32,
    method: StaticMethod,
    points: usize,
    obstacle_points: usize,
    times: StageTimes,
}

/// The report's brute-force static filter, timed on a subsample of the same frame.
struct Reference {
    width: u32,
    height: u32,
    sample_points: usize,
    full_points: usize,
    baseline_points: usize,
    sample_seconds: f64,
    /// Extrapolated to the full cloud (the cost is linear in the number of query points).
    full_seconds: f64,
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    if args.planning && args.latency {
        return Err(CliError::Input(
            "--planning and --latency are two benchmarks: give one".into(),
        ));
    }
    if args.planning {
        return crate::commands::bench_planning::run(args);
    }
    if args.latency {
        return crate::commands::bench_latency::run(args);
    }
    #[cfg(feature = "transport")]
    if args.transport {
        let seconds = args.seconds.unwrap_or(5.0);
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(CliError::Input(format!(
                "--seconds must be a positive number, got {seconds}"
            )));
        }
        return crate::commands::bench_transport::run(seconds, args.json);
    }
    if args.frames == 0 {
        return Err(CliError::Input("--frames must be at least 1".into()));
    }
    let resolutions: &[(u32, u32)] = if args.quick {
        &[(512, 424)]
    } else {
        &[(512, 424), (1280, 720)]
    };
    let robots = robots(args)?;
    let mut rows = Vec::new();
    let mut references = Vec::new();
    for (r, robot) in robots.iter().enumerate() {
        for &(width, height) in resolutions {
            let mut cell =
                BinPickingScene::with_robot(robot.model.clone(), &robot.joints, width, height)?;
            let mut empty = DepthFrame::new(cell.camera.projector().model());
            cell.render(&mut empty)?;
            cell.set_intruder(true);
            let mut frame = DepthFrame::new(cell.camera.projector().model());
            cell.render(&mut frame)?;
            for method in [
                StaticMethod::Pixel,
                StaticMethod::Voxel,
                StaticMethod::KdTree,
            ] {
                let config = PipelineConfig {
                    static_method: method,
                    ..Default::default()
                };
                let mut pipeline = Pipeline::new(cell.model.clone(), Pose::identity(), config)?;
                pipeline.set_joint_positions(&robot.joints)?;
                let id =
                    pipeline.add_camera(*cell.camera.projector().model(), cell.camera_pose())?;
                pipeline.capture_baseline(id, &[&empty.depth])?;
                let first = pipeline.process(id, &frame.depth)?; // warm-up, buffers grow
                let mut times = Vec::with_capacity(args.frames);
                for _ in 0..args.frames {
                    times.push(pipeline.process(id, &frame.depth)?.times);
                }
                rows.push(Row {
                    robot: robot.name.clone(),
                    width,
                    height,
                    method,
                    points: first.points_generated,
                    obstacle_points: first.obstacle_points,
                    times: median_times(&times),
                });
                // The static filter's baseline does not depend on the robot: once.
                if method == StaticMethod::Voxel && r == 0 {
                    references.push(reference(&pipeline, width, height)?);
                }
            }
        }
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        let doc = to_json(&rows, &references, args.frames);
        Document::new(schema::BENCH, &doc).write_pretty(&mut out)?;
    } else {
        print_table(&mut out, &rows, &references, args.frames)?;
    }
    Ok(())
}

/// The robots to measure: `--robot` (at `--joints`, else its home), or the shipped ones.
fn robots(args: &BenchArgs) -> Result<Vec<BenchRobot>, CliError> {
    let Some(urdf) = &args.robot else {
        if !args.joints.is_empty() || !args.package_paths.is_empty() {
            return Err(CliError::Input(
                "--joints and --package-path go with --robot URDF".into(),
            ));
        }
        let assets = BenchRobot::assets_dir();
        return BenchRobot::shipped(&assets).map_err(|e| {
            CliError::Input(format!(
                "{e} (reflex bench reads the shipped robots from {}; give --robot URDF to measure another)",
                assets.display()
            ))
        });
    };
    let options = LoadOptions {
        package_roots: PackageRoots::with_environment(args.package_paths.iter().cloned()),
        ..Default::default()
    };
    let model = RobotModel::from_urdf_file(urdf, &options)?;
    let named = crate::commands::parse_joint_values(&args.joints)?;
    let mut joints = model.home_positions();
    for (name, value) in &named {
        let (index, _) = model
            .independent_joints()
            .enumerate()
            .find(|(_, j)| &j.name == name)
            .ok_or_else(|| {
                CliError::Input(format!(
                    "--joints: '{name}' is not a movable joint of robot '{}' (see reflex inspect)",
                    model.name()
                ))
            })?;
        joints[index] = *value;
    }
    model.check_positions(&joints)?;
    Ok(vec![BenchRobot {
        name: model.name().to_string(),
        model,
        joints,
    }])
}

/// Times the brute force on every k-th point after the robot filter, against the full
/// baseline, so that it finishes in about a second.
fn reference(pipeline: &Pipeline, width: u32, height: u32) -> Result<Reference, CliError> {
    let mut filter = StaticFilter::new(StaticMethod::Reference, StaticFilterConfig::default())?;
    let voxel = pipeline.projector(0)?;
    // The same baseline points the voxel method answers against.
    let after_robot = pipeline.stage_clouds()[1];
    let generated = pipeline.stage_clouds()[0];
    filter.capture_baseline_points(&generated.points)?;
    let baseline_points = generated.len();
    let _ = voxel;
    let target =
        (2.0e8 / baseline_points.max(1) as f64).clamp(50.0, after_robot.len() as f64) as usize;
    let step = (after_robot.len() / target.max(1)).max(1);
    let mut sample = PointCloud::default();
    for i in (0..after_robot.len()).step_by(step) {
        sample.push(after_robot.points[i], after_robot.pixels[i]);
    }
    let mut out = PointCloud::default();
    let t = Instant::now();
    filter.filter(&sample, &mut out)?;
    let sample_seconds = t.elapsed().as_secs_f64();
    Ok(Reference {
        width,
        height,
        sample_points: sample.len(),
        full_points: after_robot.len(),
        baseline_points,
        sample_seconds,
        full_seconds: sample_seconds * after_robot.len() as f64 / sample.len().max(1) as f64,
    })
}

pub(crate) fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{cpu}, {cores} core(s) available, pipeline on one thread")
}

fn ms(s: f64) -> f64 {
    s * 1e3
}

fn print_table(
    out: &mut impl Write,
    rows: &[Row],
    refs: &[Reference],
    frames: usize,
) -> std::io::Result<()> {
    writeln!(
        out,
        "reflex bench: synthetic bin-picking frame (the robot reaching to the bin + one 0.3 m intruding box), median of {frames} frames"
    )?;
    writeln!(out, "machine: {}", machine())?;
    writeln!(out)?;
    writeln!(
        out,
        "| robot | resolution | static method | points | obstacle pts | generate ms | robot filter ms | static filter ms | clusters ms | detect ms | total ms |"
    )?;
    writeln!(
        out,
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    )?;
    for r in rows {
        let t = r.times;
        writeln!(
            out,
            "| {} | {}x{} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            r.robot,
            r.width,
            r.height,
            r.method.name(),
            r.points,
            r.obstacle_points,
            ms(t.generate),
            ms(t.robot_filter),
            ms(t.static_filter),
            ms(t.clusters),
            ms(t.detect),
            ms(t.total())
        )?;
    }
    writeln!(out)?;
    writeln!(
        out,
        "| resolution | reference O(N x M) static filter | measured on | extrapolated to full frame | voxel | kdtree | pixel |"
    )?;
    writeln!(out, "| --- | --- | --- | ---: | ---: | ---: | ---: |")?;
    for r in refs {
        let ratio = |m: StaticMethod| {
            rows.iter()
                .find(|row| {
                    row.robot == rows[0].robot
                        && row.width == r.width
                        && row.height == r.height
                        && row.method == m
                })
                .map(|row| {
                    format!(
                        "{:.0}x faster",
                        r.full_seconds / row.times.static_filter.max(1e-12)
                    )
                })
                .unwrap_or_default()
        };
        writeln!(
            out,
            "| {}x{} | {} query x {} baseline points | {} points: {:.1} ms | {:.0} ms | {} | {} | {} |",
            r.width,
            r.height,
            r.full_points,
            r.baseline_points,
            r.sample_points,
            ms(r.sample_seconds),
            ms(r.full_seconds),
            ratio(StaticMethod::Voxel),
            ratio(StaticMethod::KdTree),
            ratio(StaticMethod::Pixel)
        )?;
    }
    writeln!(
        out,
        "\nThe reference runs on a subsample of the query points (all baseline points) and is extrapolated linearly: its cost is O(N x M)."
    )
}

/// `reflex bench --json` (schema `reflex.bench`).
#[derive(Serialize)]
struct BenchJson {
    machine: String,
    frames: usize,
    rows: Vec<RowJson>,
    reference: Vec<ReferenceJson>,
}

#[derive(Serialize)]
struct RowJson {
    robot: String,
    width: u32,
    height: u32,
    method: &'static str,
    points: usize,
    obstacle_points: usize,
    median_ms: StageMs,
}

#[derive(Serialize)]
struct StageMs {
    generate: f64,
    robot_filter: f64,
    static_filter: f64,
    clusters: f64,
    detect: f64,
    total: f64,
}

#[derive(Serialize)]
struct ReferenceJson {
    width: u32,
    height: u32,
    query_points: usize,
    baseline_points: usize,
    sample_points: usize,
    sample_ms: f64,
    extrapolated_full_ms: f64,
    subsampled: bool,
}

fn to_json(rows: &[Row], refs: &[Reference], frames: usize) -> BenchJson {
    BenchJson {
        machine: machine(),
        frames,
        rows: rows
            .iter()
            .map(|r| RowJson {
                robot: r.robot.clone(),
                width: r.width,
                height: r.height,
                method: r.method.name(),
                points: r.points,
                obstacle_points: r.obstacle_points,
                median_ms: StageMs {
                    generate: ms(r.times.generate),
                    robot_filter: ms(r.times.robot_filter),
                    static_filter: ms(r.times.static_filter),
                    clusters: ms(r.times.clusters),
                    detect: ms(r.times.detect),
                    total: ms(r.times.total()),
                },
            })
            .collect(),
        reference: refs
            .iter()
            .map(|r| ReferenceJson {
                width: r.width,
                height: r.height,
                query_points: r.full_points,
                baseline_points: r.baseline_points,
                sample_points: r.sample_points,
                sample_ms: ms(r.sample_seconds),
                extrapolated_full_ms: ms(r.full_seconds),
                subsampled: r.sample_points < r.full_points,
            })
            .collect(),
    }
}
