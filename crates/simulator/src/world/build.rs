//! The world from a scenario: labels (static bodies, robot links and tool, obstacles, in file
//! order), the render scene, the obstacles and their flows, the cameras and the faults.

use nalgebra::Translation3;
use reflex_app::config::{Robot, Source, build_shape, pose_from_spec};
use reflex_core::Pose;
use reflex_core::sensing::{DepthFrame, DepthProjector, RenderScene};

use super::physics::{Physics, PhysicsStart};
use super::renderer::CameraRenderer;
use super::{InjectedFault, Motion, Obstacle, RobotBody, SimCamera, World};
use crate::error::{Result, SimError};
use crate::events::{CameraSummary, Event, LabelInfo, LabelKind, ObstacleSummary};
use crate::flow::Flow;
use crate::scenario::{FlowSpec, LoadedScenario};

/// Overrides of a scenario's settings for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldOptions {
    /// Seed instead of the scenario's.
    pub seed: Option<u64>,
    /// Duration instead of the scenario's, seconds.
    pub duration: Option<f64>,
    /// Whether cameras capture at their rates (off: only [`World::capture_now`]).
    pub capture: bool,
    /// Image size instead of each camera's (intrinsics scale with it), for quick runs.
    pub camera_size: Option<(u32, u32)>,
    /// Upper bound on every camera's rate, Hz, for quick runs.
    pub max_camera_rate_hz: Option<f64>,
    /// What draws the cameras' frames (the CPU ray caster unless a host gives another).
    pub renderer: CameraRenderer,
}

impl Default for WorldOptions {
    fn default() -> Self {
        Self {
            seed: None,
            duration: None,
            capture: true,
            camera_size: None,
            max_camera_rate_hz: None,
            renderer: CameraRenderer::RayCast,
        }
    }
}

impl World {
    /// Sets a loaded scenario up at time 0 around its robot (loaded from `scenario.robot`),
    /// placed at its start joints.
    pub fn new(loaded: &LoadedScenario, robot: &Robot, options: &WorldOptions) -> Result<Self> {
        let LoadedScenario { scenario, source } = loaded;
        let origin = source.origin.clone();
        if let Some(d) = options.duration
            && !(d.is_finite() && d > 0.0)
        {
            return Err(SimError::Request(format!(
                "duration must be a positive number of seconds, got {d}"
            )));
        }
        if let Some((w, h)) = options.camera_size
            && (w == 0 || h == 0)
        {
            return Err(SimError::Request(format!(
                "camera size must be at least 1 x 1, got {w} x {h}"
            )));
        }
        let model = robot.model.clone();
        let base = robot.base;
        let q = robot.start.clone();

        let mut labels = Vec::new();
        let mut scene = RenderScene::new();
        let needs_physics = scenario.obstacles.iter().any(|o| o.flow.is_physics());
        let mut statics = Vec::new();
        for (i, s) in scenario.scene.iter().enumerate() {
            let at = format!("scene[{i}] '{}'", s.name);
            let pose =
                pose_from_spec(&s.pose).map_err(|m| source.invalid(format!("{at}.pose"), m))?;
            let shape = build_shape(&s.shape, pose, false, source, &at)?;
            let label = next_label(s.name.clone(), LabelKind::Static, &mut labels, source)?;
            scene.add_static(label, shape.visible_shape().clone(), shape.pose)?;
            if needs_physics {
                statics.push((shape.shape.clone(), shape.pose));
            }
        }
        let mut link_poses = model.pose_buffer();
        model.forward_kinematics_from(&base, &q, &mut link_poses)?;
        let mut robot_bodies = Vec::new();
        for (li, link) in model.links().iter().enumerate() {
            if link.shapes.is_empty() {
                continue;
            }
            let name = format!("robot/{}", link.name);
            let label = next_label(name.clone(), LabelKind::Robot, &mut labels, source)?;
            for s in &link.shapes {
                let scene_id =
                    scene.add_dynamic(label, s.visible_shape().clone(), link_poses[li] * s.pose)?;
                robot_bodies.push(RobotBody {
                    link: li,
                    local: s.pose,
                    shape: s.shape.clone(),
                    label_name: name.clone(),
                    scene_id,
                });
            }
        }
        if let Some(tool) = &robot.tool {
            let name = format!("tool/{}", tool.name);
            let label = next_label(name.clone(), LabelKind::Robot, &mut labels, source)?;
            let scene_id = scene.add_dynamic(
                label,
                tool.shape.visible_shape().clone(),
                link_poses[tool.link_index] * tool.shape.pose,
            )?;
            robot_bodies.push(RobotBody {
                link: tool.link_index,
                local: tool.shape.pose,
                shape: tool.shape.shape.clone(),
                label_name: name,
                scene_id,
            });
        }
        let first_obstacle_label = labels.len() as u16 + 1;
        let dt = scenario.simulation.time_step;
        let mut physics = needs_physics.then(|| {
            let robot: Vec<_> = robot_bodies
                .iter()
                .map(|b| (b.shape.clone(), link_poses[b.link] * b.local))
                .collect();
            Physics::new(dt, &statics, &robot)
        });
        let mut obstacles = Vec::new();
        for (i, o) in scenario.obstacles.iter().enumerate() {
            let at = format!("obstacles[{i}] '{}'", o.name);
            let rotation = reflex_core::math::rotation_from_rpy(
                o.rpy_deg[0].to_radians(),
                o.rpy_deg[1].to_radians(),
                o.rpy_deg[2].to_radians(),
            );
            let shape = build_shape(
                &o.shape,
                Pose::from_parts(Translation3::identity(), rotation),
                true,
                source,
                &at,
            )?;
            let label = next_label(o.name.clone(), LabelKind::Obstacle, &mut labels, source)?;
            let scene_id =
                scene.add_dynamic(label, shape.visible_shape().clone(), Pose::identity())?;
            scene.set_visible(scene_id, false);
            let motion = match &o.flow {
                FlowSpec::Speed { waypoints, speed } => {
                    Motion::Flow(Flow::with_speed(waypoints, *speed, o.looped))
                }
                FlowSpec::Timed { points } => Motion::Flow(Flow::with_times(
                    &points.iter().map(|p| (p.t, p.xyz)).collect::<Vec<_>>(),
                    o.looped,
                )),
                FlowSpec::Physics {
                    xyz,
                    velocity,
                    angular_velocity_deg,
                    density,
                    friction,
                    restitution,
                } => {
                    let physics = physics.as_mut().expect("built for physics obstacles");
                    Motion::Physics(physics.add(
                        shape.shape.clone(),
                        shape.pose,
                        PhysicsStart {
                            xyz: *xyz,
                            velocity: *velocity,
                            angular_velocity_deg: *angular_velocity_deg,
                            density: *density,
                            friction: *friction,
                            restitution: *restitution,
                        },
                    ))
                }
            };
            obstacles.push(Obstacle {
                name: o.name.clone(),
                shape: shape.shape,
                local: shape.pose,
                start: o.start_time,
                motion,
                scene_id,
                present: false,
                pose: Pose::identity(),
                velocity: nalgebra::Vector3::zeros(),
                in_contact: false,
                distance: None,
                nearest_body: None,
                first_seen: None,
                summary: ObstacleSummary {
                    name: o.name.clone(),
                    appeared_at: None,
                    min_distance: None,
                    min_distance_time: None,
                    min_distance_link: None,
                    contacts: 0,
                    contact_steps: 0,
                    first_contact: None,
                    first_contact_link: None,
                },
            });
        }

        let mut cameras = Vec::new();
        for (i, c) in scenario.cameras.iter().enumerate() {
            let at = format!("cameras[{i}] '{}'", c.name);
            let (model, configured, rate) =
                c.resolve(options.camera_size, options.max_camera_rate_hz, &at, source)?;
            // A calibration error: the camera truly sits off its configured pose.
            let error = scenario.camera_error(&c.name);
            let pose = match error {
                Some(e) => {
                    configured
                        * reflex_core::math::pose_from_xyz_rpy(
                            e.xyz,
                            e.rpy_deg.map(f64::to_radians),
                        )
                }
                None => configured,
            };
            let transport = error
                .filter(|e| e.latency > 0.0 || e.frame_drop > 0.0)
                .map(|e| super::cameras::Transport {
                    latency: e.latency,
                    frame_drop: e.frame_drop,
                    ..Default::default()
                });
            let renderer = options
                .renderer
                .make(model, pose, c.noise_model())
                .map_err(|e| match options.renderer {
                    // The ray caster refuses only a bad noise model.
                    CameraRenderer::RayCast => source.invalid(format!("{at}.noise"), e),
                    CameraRenderer::Custom(_) => source.invalid(
                        at.clone(),
                        format!(
                            "{} cannot draw this camera: {e}",
                            options.renderer.describe()
                        ),
                    ),
                })?;
            cameras.push(SimCamera {
                model,
                pose,
                projector: DepthProjector::new(model, pose),
                renderer,
                rate,
                next_index: 0,
                frame: DepthFrame::new(&model),
                frame_time: None,
                last_delivered: None,
                transport,
                summary: CameraSummary {
                    name: c.name.clone(),
                    width: model.width(),
                    height: model.height(),
                    rate_hz: rate,
                    frames: 0,
                    frames_with_obstacle: 0,
                    frames_dropped: 0,
                },
            });
        }

        let duration = options.duration.unwrap_or(scenario.simulation.duration);
        let total_steps = ((duration / dt) - 1e-9).ceil().max(1.0) as u64;
        let seed = options.seed.unwrap_or(scenario.simulation.seed);
        let started = Event::Started {
            schema: crate::events::EVENTS_SCHEMA,
            version: crate::events::EVENTS_VERSION,
            t: 0.0,
            scenario: scenario.name.clone(),
            seed,
            time_step: dt,
            duration: total_steps as f64 * dt,
            cameras: scenario.cameras.iter().map(|c| c.name.clone()).collect(),
            obstacles: scenario.obstacles.iter().map(|o| o.name.clone()).collect(),
        };
        let mut faults = Vec::new();
        for f in &scenario.faults {
            let (kind, camera, from, to) = f.parts();
            let camera = scenario
                .cameras
                .iter()
                .position(|c| c.name == camera)
                .ok_or_else(|| source.invalid("faults", format!("no camera '{camera}'")))?;
            faults.push(InjectedFault {
                kind,
                camera,
                from,
                to,
                active: false,
            });
        }
        let robot_parry = Vec::with_capacity(robot_bodies.len());
        let mut world = Self {
            scenario: scenario.clone(),
            origin,
            model,
            disabled_pairs: robot.disabled_pairs.clone(),
            pair_source: robot.pair_source.clone(),
            base,
            start: q.clone(),
            q: q.clone(),
            link_poses,
            robot_bodies,
            robot_parry,
            obstacles,
            first_obstacle_label,
            scene,
            cameras,
            labels,
            step: 0,
            total_steps,
            dt,
            seed,
            capture: options.capture,
            contacts: 0,
            pending: vec![started],
            faults,
            deliveries: Vec::new(),
            physics,
            renderer: options.renderer.describe(),
        };
        world.set_joints(&q)?;
        Ok(world)
    }
}

fn next_label(
    name: String,
    kind: LabelKind,
    labels: &mut Vec<LabelInfo>,
    source: &Source,
) -> Result<u16> {
    let id = labels.len() + 1;
    if id > u16::MAX as usize {
        return Err(source
            .invalid("scene", "more than 65535 bodies: labels are 16-bit")
            .into());
    }
    labels.push(LabelInfo {
        id: id as u16,
        name,
        kind,
    });
    Ok(id as u16)
}
