//! `reflex render`: one depth image of a scenario at a time.

use std::path::Path;

use reflex_sim::{SimOptions, Simulation};

use crate::cli::RenderArgs;
use crate::commands::depth_image;
use crate::error::CliError;

pub fn run(args: &RenderArgs) -> Result<(), CliError> {
    if !(args.time.is_finite() && args.time >= 0.0) {
        return Err(CliError::Input(format!(
            "--time must be a number of seconds >= 0, got {}",
            args.time
        )));
    }
    if args.out.extension().and_then(|e| e.to_str()) != Some("png") {
        return Err(CliError::Input(format!(
            "--out {}: give a file name ending in .png",
            args.out.display()
        )));
    }
    if let Some(file) = &args.camera_file {
        crate::inputs::camera_file::check_extension(file)?;
    }
    let options = SimOptions {
        seed: args.seed,
        duration: Some(args.time.max(1e-6)),
        capture: false,
        renderer: crate::commands::renderer::choose(args.renderer)?,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&args.scenario, &options)?;
    let index = match &args.camera {
        Some(name) => sim.world().camera_index(name).ok_or_else(|| {
            CliError::Input(format!(
                "--camera {name}: the scenario's cameras are: {}",
                sim.world().camera_names().join(", ")
            ))
        })?,
        None if sim.world().camera_names().is_empty() => {
            return Err(CliError::Input(format!(
                "{} has no camera to render",
                args.scenario.display()
            )));
        }
        None => 0,
    };
    while sim.time() + 1e-9 < args.time && !sim.is_finished() {
        sim.step()?;
    }
    let frame = sim.world_mut().capture_now(index)?.clone();
    let range = depth_image::write_colour_png(&frame, &args.out)?;
    let mut written = vec![args.out.display().to_string()];
    if args.raw {
        let raw = args.out.with_extension("f32");
        depth_image::write_f32(&frame, &raw)?;
        let mm = with_suffix(&args.out, ".mm.png");
        depth_image::write_mm_png(&frame, &mm)?;
        written.push(raw.display().to_string());
        written.push(mm.display().to_string());
    }
    if let Some(file) = &args.camera_file {
        crate::inputs::camera_file::write_camera_file(&sim.scenario().cameras[index], file)?;
        written.push(file.display().to_string());
    }
    let name = sim.world().camera_names()[index].to_string();
    let valid = frame.valid_count();
    println!(
        "camera {name} at t = {:.3} s: {} x {}, {valid} valid pixels{}",
        sim.time(),
        frame.width,
        frame.height,
        range.map_or(String::new(), |(lo, hi)| format!(
            ", depth {lo:.3} to {hi:.3} m"
        ))
    );
    for w in written {
        println!("wrote {w}");
    }
    let model = sim.world().robot();
    let joints: Vec<String> = model
        .independent_joints()
        .zip(sim.world().joint_positions())
        .map(|(j, q)| format!("{}={q}", j.name))
        .collect();
    let base = sim.world().robot_base();
    let t = base.translation.vector;
    let r = reflex_core::math::rotation_row_major(base);
    println!(
        "the robot then (for reflex process): --joints {} --base {},{},{},{},{},{},{},{},{},{},{},{},0,0,0,1",
        joints.join(","),
        r[0],
        r[1],
        r[2],
        t.x,
        r[3],
        r[4],
        r[5],
        t.y,
        r[6],
        r[7],
        r[8],
        t.z
    );
    Ok(())
}

/// `dir/name.png` -> `dir/name.mm.png`.
fn with_suffix(path: &Path, suffix: &str) -> std::path::PathBuf {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("depth");
    path.with_file_name(format!("{stem}{suffix}"))
}
