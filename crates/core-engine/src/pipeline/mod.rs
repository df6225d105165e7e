//! The perception pipeline, frame by frame: generate, filter the robot, filter the static
//! environment, drop noise clusters, detect.
//!
//! [`Pipeline`] owns the robot model, its joint state, the cameras (each with its ray table
//! and its static baseline) and every reused buffer, so a frame allocates nothing once the
//! buffers have grown. Hosts (the simulator, the C ABI, the CLI) feed it joint states and
//! depth frames; it answers with a [`FrameReport`].
//!
//! Baselines are captured with the robot masked out: robot pixels of a baseline frame (at the
//! joint state of that moment) count as "not seen", so the space the robot occupied then is
//! not declared static. That also leaves out the static surfaces within the robot filter's
//! padding of the robot at that pose (the table around a low arm): once the arm moves away
//! they would be seen, and taken for an obstacle beside it. Views at other poses fill those
//! gaps ([`Pipeline::add_baseline_view`]): each view is the per-pixel median of its frames,
//! and a pixel's baseline is the median over the views that saw it.

use std::time::Instant;

pub mod bench_scene;

#[cfg(test)]
mod tests;

use crate::collision::{ClusterFilter, ClusterParams, Detection, DetectionParams, PointDetector};
use crate::error::{CoreError, Result};
use crate::filtering::pixel::median_depth;
use crate::filtering::{
    DepthNoiseModel, RobotFilter, RobotFilterParams, StaticFilter, StaticFilterConfig, StaticMethod,
};
use crate::math::Pose;
use crate::robot::RobotModel;
use crate::sensing::{CameraModel, DepthProjector, PointCloud};

/// Every parameter of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineConfig {
    /// Filter 1.
    pub robot_filter: RobotFilterParams,
    /// Filter 2: method.
    pub static_method: StaticMethod,
    /// Filter 2: parameters (radius, noise model, ...).
    pub static_filter: StaticFilterConfig,
    /// Noise clusters.
    pub clusters: ClusterParams,
    /// Detection.
    pub detection: DetectionParams,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            robot_filter: RobotFilterParams::default(),
            static_method: StaticMethod::Voxel,
            static_filter: StaticFilterConfig::default(),
            clusters: ClusterParams::default(),
            detection: DetectionParams::default(),
        }
    }
}

/// Seconds spent in each stage of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    pub generate: f64,
    pub robot_filter: f64,
    pub static_filter: f64,
    pub clusters: f64,
    pub detect: f64,
}

impl StageTimes {
    /// All stages together.
    pub fn total(&self) -> f64 {
        self.generate + self.robot_filter + self.static_filter + self.clusters + self.detect
    }
}

/// What one frame gave.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameReport {
    /// Points back-projected from valid pixels.
    pub points_generated: usize,
    /// Points left after the robot filter.
    pub after_robot_filter: usize,
    /// Points left after the static filter.
    pub after_static_filter: usize,
    /// Whether the static filter ran first (the per-pixel method runs on the depth image
    /// before back-projection); the two counts above then come in that order.
    pub static_first: bool,
    /// Points left after dropping noise clusters: the obstacle points.
    pub obstacle_points: usize,
    /// Obstacle clusters.
    pub clusters: usize,
    /// The detection result.
    pub detection: Detection,
    /// Time per stage.
    pub times: StageTimes,
}

struct CameraSlot {
    projector: DepthProjector,
    static_filter: StaticFilter,
    has_baseline: bool,
    /// Masked baseline frames (robot pixels NaN), by view: the frames of one robot pose
    /// each.
    baseline_views: Vec<Vec<Vec<f32>>>,
    /// Each view's per-pixel median, once there are several views (computed once per view).
    view_medians: Vec<Vec<f32>>,
}

/// The perception pipeline (see the module docs).
pub struct Pipeline {
    model: RobotModel,
    config: PipelineConfig,
    base: Pose,
    joints: Vec<f64>,
    poses: Vec<Pose>,
    /// Whether the robot filter and the detector hold the robot at `joints` (a repeated
    /// joint vector then changes nothing).
    poses_current: bool,
    cameras: Vec<CameraSlot>,
    robot_filter: RobotFilter,
    clusters: ClusterFilter,
    detector: PointDetector,
    // Reused buffers, one per stage.
    generated: PointCloud,
    after_robot: PointCloud,
    after_static: PointCloud,
    obstacles: PointCloud,
    dynamic_pixels: Vec<u32>,
}

impl Pipeline {
    /// A pipeline for `model` mounted at `base` (world frame), joints at home
    /// ([`RobotModel::home_positions`]: zero clamped into the limits).
    pub fn new(model: RobotModel, base: Pose, config: PipelineConfig) -> Result<Self> {
        // Build every stage once to check the parameters before anything else happens.
        StaticFilter::new(config.static_method, config.static_filter)?;
        let mut this = Self {
            joints: model.home_positions(),
            poses: model.pose_buffer(),
            poses_current: false,
            robot_filter: RobotFilter::new(config.robot_filter)?,
            clusters: ClusterFilter::new(config.clusters)?,
            detector: PointDetector::new(config.detection)?,
            model,
            config,
            base,
            cameras: Vec::new(),
            generated: PointCloud::default(),
            after_robot: PointCloud::default(),
            after_static: PointCloud::default(),
            obstacles: PointCloud::default(),
            dynamic_pixels: Vec::new(),
        };
        let home = this.joints.clone();
        this.set_joint_positions(&home)?;
        Ok(this)
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The robot's base pose in the world.
    pub fn base(&self) -> &Pose {
        &self.base
    }

    /// The parameters.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The current joint vector.
    pub fn joint_positions(&self) -> &[f64] {
        &self.joints
    }

    /// World poses of every link at the current joint state.
    pub fn link_poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Sets the joint state (checked: length, finite, limits) and places the robot.
    pub fn set_joint_positions(&mut self, q: &[f64]) -> Result<()> {
        // A controller sets the joints at every joint state (hundreds a second) and again
        // per frame: a robot at rest gives the same vector, bit for bit, and the same poses.
        if self.poses_current
            && self.joints.len() == q.len()
            && self
                .joints
                .iter()
                .zip(q)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            return Ok(());
        }
        self.poses_current = false;
        self.model.check_positions(q)?;
        self.model
            .forward_kinematics_from(&self.base, q, &mut self.poses)?;
        self.joints.clear();
        self.joints.extend_from_slice(q);
        self.robot_filter.update(&self.model, &self.poses)?;
        self.detector.update(&self.model, &self.poses)?;
        self.poses_current = true;
        Ok(())
    }

    /// The robot filter (to attach held objects; call [`Pipeline::set_joint_positions`] after).
    pub fn robot_filter_mut(&mut self) -> &mut RobotFilter {
        // Whatever changes here is placed by the next `set_joint_positions`, same joints or not.
        self.poses_current = false;
        &mut self.robot_filter
    }

    /// Adds a camera at `camera_to_world`; returns its id (0, 1, ...).
    pub fn add_camera(&mut self, model: CameraModel, camera_to_world: Pose) -> Result<usize> {
        self.cameras.push(CameraSlot {
            projector: DepthProjector::new(model, camera_to_world),
            static_filter: StaticFilter::new(self.config.static_method, self.config.static_filter)?,
            has_baseline: false,
            baseline_views: Vec::new(),
            view_medians: Vec::new(),
        });
        Ok(self.cameras.len() - 1)
    }

    /// Number of cameras.
    pub fn camera_count(&self) -> usize {
        self.cameras.len()
    }

    /// The projector (model and pose) of a camera.
    pub fn projector(&self, camera: usize) -> Result<&DepthProjector> {
        Ok(&self.slot(camera)?.projector)
    }

    fn slot(&self, camera: usize) -> Result<&CameraSlot> {
        self.cameras
            .get(camera)
            .ok_or_else(|| unknown_camera(camera, self.cameras.len()))
    }

    /// One camera's static filter configuration (its tolerances may differ from
    /// [`PipelineConfig::static_filter`], see [`Pipeline::set_static_tolerance`]).
    pub fn static_config(&self, camera: usize) -> Result<&StaticFilterConfig> {
        Ok(self.slot(camera)?.static_filter.config())
    }

    /// Sets one camera's static filter tolerances: the pixel method's depth tolerance and the
    /// 3D methods' radius (a camera noisier than a Kinect v2 needs wider ones, or its noise
    /// passes the filter as obstacle points); a baseline already captured is rebuilt from its
    /// frames.
    pub fn set_static_tolerance(
        &mut self,
        camera: usize,
        noise: DepthNoiseModel,
        radius: f32,
    ) -> Result<()> {
        noise.validate()?;
        if !(radius.is_finite() && radius > 0.0) {
            return Err(CoreError::Parameter {
                name: "static filter radius",
                value: radius as f64,
                message: "must be a positive number of metres".into(),
            });
        }
        let count = self.cameras.len();
        let config = StaticFilterConfig {
            noise,
            radius,
            ..self.config.static_filter
        };
        let method = self.config.static_method;
        let slot = self
            .cameras
            .get_mut(camera)
            .ok_or_else(|| unknown_camera(camera, count))?;
        slot.static_filter = StaticFilter::new(method, config)?;
        restore_baseline(slot)
    }

    /// Replaces the camera's baseline with these frames, all taken at the current joint state
    /// with no intruder in view (one view).
    pub fn capture_baseline(&mut self, camera: usize, frames: &[&[f32]]) -> Result<()> {
        let view = self.masked_view(camera, frames)?;
        let slot = &mut self.cameras[camera];
        let views = std::mem::replace(&mut slot.baseline_views, vec![view]);
        let medians = std::mem::take(&mut slot.view_medians);
        rebuild_baseline(slot).inspect_err(|_| {
            slot.baseline_views = views;
            slot.view_medians = medians;
            let _ = restore_baseline(slot);
        })
    }

    /// Adds a view to the camera's baseline: frames taken at the current joint state (another
    /// pose of the robot than the views before), no intruder in view. Pixels the robot masked
    /// in the other views are filled where this one saw them. On error the baseline is kept.
    pub fn add_baseline_view(&mut self, camera: usize, frames: &[&[f32]]) -> Result<()> {
        let view = self.masked_view(camera, frames)?;
        let slot = &mut self.cameras[camera];
        slot.baseline_views.push(view);
        rebuild_baseline(slot).inspect_err(|_| {
            slot.baseline_views.pop();
            let _ = restore_baseline(slot);
        })
    }

    /// The number of views the camera's baseline was built from (0 without a baseline).
    pub fn baseline_views(&self, camera: usize) -> Result<usize> {
        Ok(self.slot(camera)?.baseline_views.len())
    }

    /// `frames` with the robot's pixels at the current joint state masked, checked.
    fn masked_view(&mut self, camera: usize, frames: &[&[f32]]) -> Result<Vec<Vec<f32>>> {
        let count = self.cameras.len();
        let slot = self
            .cameras
            .get(camera)
            .ok_or_else(|| unknown_camera(camera, count))?;
        if frames.is_empty() {
            return Err(CoreError::StaticFilter("no baseline frame given".into()));
        }
        let mut masked = Vec::with_capacity(frames.len());
        for frame in frames {
            masked.push(mask_robot(
                &slot.projector,
                &self.robot_filter,
                frame,
                &mut self.generated,
            )?);
        }
        Ok(masked)
    }

    /// Runs one depth frame (metres, row-major) of a camera through every stage. Returns a
    /// report of its own; [`Pipeline::process_into`] reuses the caller's (no allocation).
    pub fn process(&mut self, camera: usize, depth: &[f32]) -> Result<FrameReport> {
        let mut report = FrameReport::default();
        self.process_into(camera, depth, &mut report)?;
        Ok(report)
    }

    /// Like [`Pipeline::process`], writing into `out`, whose buffers are reused: the hot
    /// path of a host that processes frame after frame allocates nothing.
    pub fn process_into(
        &mut self,
        camera: usize,
        depth: &[f32],
        out: &mut FrameReport,
    ) -> Result<()> {
        let count = self.cameras.len();
        let slot = self
            .cameras
            .get(camera)
            .ok_or_else(|| unknown_camera(camera, count))?;
        if !slot.has_baseline {
            return Err(CoreError::StaticFilter(format!(
                "camera {camera} has no static baseline yet: capture one (with no intruder in view) first"
            )));
        }
        let mut times = StageTimes::default();

        let (points_generated, after_robot, after_static, static_first);
        let pixel_method = slot.static_filter.method() == StaticMethod::Pixel;
        if let Some(background) = slot
            .static_filter
            .pixel_background()
            .filter(|_| pixel_method)
        {
            // The per-pixel method needs no 3D: run it on the depth image first, so only the
            // few dynamic pixels are back-projected and checked against the robot.
            static_first = true;
            let t = Instant::now();
            let (lo, hi) = slot.projector.valid_interval();
            points_generated =
                background.dynamic_pixels(depth, lo, hi, &mut self.dynamic_pixels)?;
            times.static_filter = t.elapsed().as_secs_f64();

            let t = Instant::now();
            slot.projector
                .project_pixels(depth, &self.dynamic_pixels, &mut self.after_robot)?;
            times.generate = t.elapsed().as_secs_f64();
            after_static = self.after_robot.len();

            let t = Instant::now();
            self.robot_filter.filter(
                &self.after_robot,
                slot.projector.origin(),
                &mut self.after_static,
            );
            times.robot_filter = t.elapsed().as_secs_f64();
            after_robot = self.after_static.len();
        } else {
            static_first = false;
            let t = Instant::now();
            points_generated = slot.projector.project(depth, &mut self.generated)?.valid;
            times.generate = t.elapsed().as_secs_f64();

            let t = Instant::now();
            self.robot_filter.filter(
                &self.generated,
                slot.projector.origin(),
                &mut self.after_robot,
            );
            times.robot_filter = t.elapsed().as_secs_f64();
            after_robot = self.after_robot.len();

            let t = Instant::now();
            slot.static_filter
                .filter_frame(depth, &self.after_robot, &mut self.after_static)?;
            times.static_filter = t.elapsed().as_secs_f64();
            after_static = self.after_static.len();
        }

        let t = Instant::now();
        self.clusters
            .filter(&self.after_static, &mut self.obstacles);
        times.clusters = t.elapsed().as_secs_f64();

        let t = Instant::now();
        self.detector
            .detect(&self.model, &self.obstacles.points, &mut out.detection);
        times.detect = t.elapsed().as_secs_f64();

        out.points_generated = points_generated;
        out.after_robot_filter = after_robot;
        out.after_static_filter = after_static;
        out.static_first = static_first;
        out.obstacle_points = self.obstacles.len();
        out.clusters = self.clusters.clusters().len();
        out.times = times;
        Ok(())
    }

    /// The obstacle points of the last frame (world frame, with their pixels).
    pub fn obstacle_points(&self) -> &PointCloud {
        &self.obstacles
    }

    /// The obstacle clusters of the last frame.
    pub fn obstacle_clusters(&self) -> &[crate::collision::Cluster] {
        self.clusters.clusters()
    }

    /// The points of each stage of the last frame: generated, after the robot filter, after
    /// the static filter. With the per-pixel method the static filter runs first on the depth
    /// image and only dynamic pixels are back-projected: the first cloud is then not updated,
    /// the second holds the dynamic points and the third the points after both filters.
    pub fn stage_clouds(&self) -> [&PointCloud; 3] {
        [&self.generated, &self.after_robot, &self.after_static]
    }
}

fn unknown_camera(camera: usize, count: usize) -> CoreError {
    CoreError::Parameter {
        name: "camera",
        value: camera as f64,
        message: format!(
            "no such camera; {count} camera(s) added (ids 0 to {})",
            count.max(1) - 1
        ),
    }
}

/// A copy of `frame` with the robot's pixels set to NaN (not seen).
fn mask_robot(
    projector: &DepthProjector,
    robot: &RobotFilter,
    frame: &[f32],
    scratch: &mut PointCloud,
) -> Result<Vec<f32>> {
    projector.project(frame, scratch)?;
    let mut masked = frame.to_vec();
    robot.for_each_robot_point(scratch, projector.origin(), |pixel| {
        masked[pixel as usize] = f32::NAN
    });
    Ok(masked)
}

/// Builds the camera's static filter from its baseline views.
fn rebuild_baseline(slot: &mut CameraSlot) -> Result<()> {
    if let [frames] = slot.baseline_views.as_slice() {
        let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
        slot.static_filter
            .capture_baseline(&refs, &slot.projector)?;
        slot.view_medians.clear();
    } else {
        // Each view's median (its share of valid frames as configured), then the median over
        // the views that hold the pixel: a gap in one view is filled by another.
        let camera = slot.projector.model();
        let min_fraction = slot.static_filter.config().min_fraction;
        let mut samples = Vec::new();
        slot.view_medians.truncate(slot.baseline_views.len());
        while slot.view_medians.len() < slot.baseline_views.len() {
            let frames = &slot.baseline_views[slot.view_medians.len()];
            let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
            let mut median = Vec::new();
            median_depth(&refs, camera, min_fraction, &mut median, &mut samples)?;
            slot.view_medians.push(median);
        }
        let refs: Vec<&[f32]> = slot.view_medians.iter().map(Vec::as_slice).collect();
        let mut combined = Vec::new();
        median_depth(
            &refs,
            camera,
            f32::MIN_POSITIVE,
            &mut combined,
            &mut samples,
        )?;
        slot.static_filter
            .capture_baseline(&[&combined], &slot.projector)?;
    }
    slot.has_baseline = true;
    Ok(())
}

/// After a refused capture: the static filter rebuilt from the views kept (none: no baseline).
fn restore_baseline(slot: &mut CameraSlot) -> Result<()> {
    if slot.baseline_views.is_empty() {
        slot.has_baseline = false;
        Ok(())
    } else {
        rebuild_baseline(slot)
    }
}
