//! `reflex plan`: a collision-free, timed path for a scenario's robot, in the scene as it is
//! at a chosen time: static shapes as scene shapes, moving obstacles as shapes and/or as the
//! points the scenario's virtual cameras see of them (their label images pick the obstacle
//! pixels, standing in for the perception pipeline), kept `safety.clearance` away.

use std::io::Write;
use std::time::Duration;

use reflex_app::config::PairSource;
use reflex_core::collision::SceneShape;
use reflex_core::planning::{Budget, CheckerConfig, Planner, PlannerConfig};
use reflex_core::sensing::PointCloud;
use reflex_sim::events::LabelKind;
use reflex_sim::{Scenario, SimOptions, Simulation};

use crate::cli::{PlanArgs, PlanObstacles};
use crate::error::CliError;
use crate::report::schema::{self, Document};

/// The scene of a scenario at a time, ready for the planner.
pub struct PlanScene {
    pub sim: Simulation,
    pub scene: Vec<SceneShape>,
    pub obstacle_shapes: Vec<SceneShape>,
    pub points: Vec<[f32; 3]>,
    pub clearance: f64,
}

/// Opens `path` (its robot with the SRDF `srdf` where given, instead of the scenario's),
/// steps to `time` (seconds) and collects the scene.
pub fn scene_at(
    path: &std::path::Path,
    srdf: Option<&std::path::Path>,
    time: f64,
    seed: Option<u64>,
) -> Result<PlanScene, CliError> {
    if !(time.is_finite() && time >= 0.0) {
        return Err(CliError::Input(format!(
            "--time must be a time >= 0 s, got {time}"
        )));
    }
    let options = SimOptions {
        seed,
        ..Default::default()
    };
    let mut loaded = Scenario::load(path)?;
    if let Some(srdf) = srdf {
        // Absolute, so that it is read from where the user is, not the scenario's folder.
        let srdf = std::path::absolute(srdf)
            .map_err(|e| CliError::Input(format!("--srdf {}: {e}", srdf.display())))?;
        if !srdf.is_file() {
            return Err(CliError::Input(format!(
                "--srdf {}: no such file",
                srdf.display()
            )));
        }
        loaded.scenario.robot.srdf = Some(srdf.to_string_lossy().into_owned());
    }
    let mut sim = Simulation::from_scenario(loaded, &options)?;
    let end = sim.world().total_steps() as f64 * sim.scenario().simulation.time_step;
    if time > end + 1e-9 {
        return Err(CliError::Input(format!(
            "--time {time} s is past the scenario's end ({end} s)"
        )));
    }
    while sim.time() + 1e-9 < time && !sim.is_finished() {
        sim.step()?;
    }
    let (scene, obstacle_shapes, points) = collect_scene(&sim)?;
    let clearance = sim.scenario().safety.clearance;
    Ok(PlanScene {
        sim,
        scene,
        obstacle_shapes,
        points,
        clearance,
    })
}

/// The scene of a running simulation as the planner sees it: static shapes, the visible
/// obstacles' shapes, and the points the cameras' last frames see of the obstacles.
#[allow(clippy::type_complexity)]
pub fn collect_scene(
    sim: &Simulation,
) -> Result<(Vec<SceneShape>, Vec<SceneShape>, Vec<[f32; 3]>), CliError> {
    let labels = sim.world().labels().to_vec();
    let kind_of = |id: u16| {
        labels
            .iter()
            .find(|l| l.id == id)
            .map(|l| (l.kind, l.name.clone()))
    };
    let render = sim.world().render_scene();
    let scene: Vec<SceneShape> = render
        .statics()
        .iter()
        .filter(|b| b.visible)
        .map(|b| SceneShape {
            name: kind_of(b.label)
                .map(|k| k.1)
                .unwrap_or_else(|| "static".into()),
            pose: b.pose,
            shape: b.shape.clone(),
        })
        .collect();
    let obstacle_shapes: Vec<SceneShape> = render
        .dynamics()
        .iter()
        .filter(|b| b.visible && matches!(kind_of(b.label), Some((LabelKind::Obstacle, _))))
        .map(|b| SceneShape {
            name: kind_of(b.label).map(|k| k.1).unwrap_or_default(),
            pose: b.pose,
            shape: b.shape.clone(),
        })
        .collect();
    let mut points = Vec::new();
    let mut cloud = PointCloud::default();
    for i in 0..sim.world().camera_names().len() {
        let (Some((frame, _)), Some(projector)) =
            (sim.world().camera_frame(i), sim.world().camera_projector(i))
        else {
            continue;
        };
        projector.project(&frame.depth, &mut cloud)?;
        for (p, &pixel) in cloud.points.iter().zip(&cloud.pixels) {
            let label = frame.labels.get(pixel as usize).copied().unwrap_or(0);
            if matches!(kind_of(label), Some((LabelKind::Obstacle, _))) {
                points.push(*p);
            }
        }
    }
    Ok((scene, obstacle_shapes, points))
}

/// `q` (comma-separated values), `home`, or a task waypoint's name.
pub fn resolve_joints(sim: &Simulation, text: &str, flag: &str) -> Result<Vec<f64>, CliError> {
    let scenario = sim.scenario();
    let dof = sim.world().robot().dof();
    let waypoint = |w: &reflex_app::config::WaypointSpec| -> Option<Vec<f64>> {
        w.joints.clone().or_else(|| {
            w.joints_deg
                .as_ref()
                .map(|d| d.iter().map(|v| v.to_radians()).collect())
        })
    };
    let q = if text == "home" {
        // The robot's start joints are the scenario's, else its home (zero clamped into the
        // limits), as the simulator resolved them.
        scenario
            .task
            .waypoints
            .first()
            .and_then(waypoint)
            .unwrap_or_else(|| sim.world().start_joints().to_vec())
    } else if let Some(w) = scenario.task.waypoints.iter().find(|w| w.name == text) {
        waypoint(w)
            .ok_or_else(|| CliError::Input(format!("{flag}: waypoint '{text}' has no joints")))?
    } else if text.contains(',') || text.parse::<f64>().is_ok() {
        text.split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| CliError::Input(format!("{flag}: '{}' is not a number", v.trim())))
            })
            .collect::<Result<Vec<_>, _>>()?
    } else {
        let names: Vec<&str> = scenario
            .task
            .waypoints
            .iter()
            .map(|w| w.name.as_str())
            .collect();
        return Err(CliError::Input(format!(
            "{flag}: '{text}' is neither joint values, 'home' nor a task waypoint (waypoints: {})",
            names.join(", ")
        )));
    };
    if q.len() != dof {
        return Err(CliError::Input(format!(
            "{flag}: {} joint values given, the robot has {dof}",
            q.len()
        )));
    }
    Ok(q)
}

pub fn run(args: &PlanArgs) -> Result<(), CliError> {
    if !(args.budget_ms.is_finite() && args.budget_ms > 0.0) {
        return Err(CliError::Input(format!(
            "--budget-ms must be > 0, got {}",
            args.budget_ms
        )));
    }
    if args.budget_checks == Some(0) {
        return Err(CliError::Input(
            "--budget-checks must be at least 1 configuration check".into(),
        ));
    }
    let scene = scene_at(&args.scenario, args.srdf.as_deref(), args.time, None)?;
    let from = resolve_joints(&scene.sim, &args.from, "--from")?;
    let to = resolve_joints(&scene.sim, &args.to, "--to")?;
    let config = PlannerConfig {
        checker: CheckerConfig {
            base: *scene.sim.world().robot_base(),
            ..Default::default()
        },
        seed: args.seed,
        disabled_pairs: scene.sim.world().disabled_pairs().clone(),
        ..Default::default()
    };
    let pair_source = match scene.sim.world().pair_source() {
        PairSource::Srdf(path) => format!("SRDF {}", path.display()),
        PairSource::Computed(_) => "computed".to_string(),
    };
    let disabled_pairs = scene.sim.world().disabled_pairs().len();
    let mut planner = Planner::new(scene.sim.world().robot().clone(), config)?;
    let use_shapes = args.obstacles != PlanObstacles::Points;
    let use_points = args.obstacles != PlanObstacles::Shapes;
    let mut shapes = scene.scene.clone();
    if use_shapes {
        shapes.extend(scene.obstacle_shapes.iter().cloned());
    }
    planner.set_scene(&shapes);
    let points: &[[f32; 3]] = if use_points { &scene.points } else { &[] };
    planner.set_obstacle_points(points, scene.clearance as f32)?;
    let budget = match args.budget_checks {
        Some(n) => Budget::Checks(n),
        None => Budget::Time(Duration::from_secs_f64(args.budget_ms * 1e-3)),
    };
    let path = planner.plan(&from, &to, budget)?;
    let st = &path.stats;
    let mut out = std::io::stdout().lock();
    if args.json {
        let doc = PlanJson {
            scenario: scene.sim.scenario().name.clone(),
            time: crate::report::schema::round_to_step(
                scene.sim.time(),
                scene.sim.scenario().simulation.time_step,
            ),
            seed: args.seed,
            from: from.clone(),
            to: to.clone(),
            scene_shapes: shapes.len(),
            obstacle_points: points.len(),
            clearance: scene.clearance,
            disabled_pairs,
            pair_source: pair_source.clone(),
            waypoints: path.waypoints.clone(),
            length: st.length,
            duration: path.trajectory.duration(),
            planning_time_ms: st.total_time * 1e3,
            planning_checks: st.planning_checks,
            validation_checks: st.validation_checks,
            iterations: st.iterations,
            start_relief: st.start_relief,
        };
        out.write_all(
            Document::new(schema::PLAN, &doc)
                .to_line()
                .map_err(std::io::Error::from)?
                .as_bytes(),
        )?;
    } else {
        writeln!(
            out,
            "{} at t = {:.3} s: {} scene shapes, {} obstacle points (clearance {} m), \
             {disabled_pairs} self-collision pairs disabled ({pair_source})",
            scene.sim.scenario().name,
            scene.sim.time(),
            shapes.len(),
            points.len(),
            scene.clearance
        )?;
        for (i, w) in path.waypoints.iter().enumerate() {
            let v: Vec<String> = w.iter().map(|x| format!("{x:.4}")).collect();
            writeln!(out, "  {i:>3}: {}", v.join(", "))?;
        }
        writeln!(
            out,
            "length {:.3} rad, duration {:.2} s, planning {:.2} ms, {} planning + {} exact checks, {} iterations",
            st.length,
            path.trajectory.duration(),
            st.total_time * 1e3,
            st.planning_checks,
            st.validation_checks,
            st.iterations
        )?;
    }
    Ok(())
}

/// `reflex plan --json` (schema `reflex.plan`, one line).
#[derive(serde::Serialize)]
struct PlanJson {
    scenario: String,
    /// Scene time, seconds.
    time: f64,
    seed: u64,
    from: Vec<f64>,
    to: Vec<f64>,
    scene_shapes: usize,
    obstacle_points: usize,
    clearance: f64,
    disabled_pairs: usize,
    pair_source: String,
    waypoints: Vec<Vec<f64>>,
    /// Joint-space length, radians (or metres for prismatic joints).
    length: f64,
    /// Duration of the timed trajectory, seconds.
    duration: f64,
    planning_time_ms: f64,
    planning_checks: u64,
    validation_checks: u64,
    iterations: usize,
    /// Start tolerance used, metres: how far the start intruded into the points' inflation
    /// (0 for a start outside it).
    start_relief: f64,
}
