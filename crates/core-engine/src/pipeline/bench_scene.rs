//! The synthetic bin-picking cell that benchmarks (criterion and `reflex bench`) and tests
//! measure the pipeline on: the project's arm on a table beside an open bin, a Kinect v2-like
//! camera, and one 0.3 m box intruding next to the arm. Rendered by the virtual camera
//! ([`crate::sensing::virtual_camera`]), so depth and labels are exact.

use nalgebra::Vector3;
use parry3d::math::Vec3;
use parry3d::shape::{Cuboid, SharedShape};

use crate::error::Result;
use crate::math::{Pose, look_at, pose_from_xyz_rpy};
use crate::robot::{LoadOptions, RobotModel};
use crate::sensing::virtual_camera::{
    DepthFrame, DepthRenderer, DynamicId, NoiseModel, RayCastCamera, RenderScene,
};
use crate::sensing::{CameraModel, DepthKind, FovAxis};

/// Label of the intruding box in rendered label images.
pub const INTRUDER_LABEL: u16 = 100;
/// First label of the robot's shapes (one label per shape, counting up).
pub const ROBOT_LABEL: u16 = 200;

/// The arm's joint state in the scene (reaching towards the bin).
pub const ARM_JOINTS: [f64; 6] = [-0.5, 0.6, 0.3, 0.0, 0.6, 0.0];
/// The UR5's joint state in the scene (reaching towards the bin, tool down).
pub const UR5_JOINTS: [f64; 6] = [-0.79, -1.0, 1.5, -2.07, -std::f64::consts::FRAC_PI_2, 0.0];
/// The Panda's joint state in the scene (reaching towards the bin; fingers half open).
pub const PANDA_JOINTS: [f64; 8] = [-0.79, 0.3, 0.0, -2.3, 0.0, 2.6, 0.785, 0.02];

/// A robot to measure: a name for tables, its model and its joint state in the scene.
#[derive(Debug, Clone)]
pub struct BenchRobot {
    /// Short name (`arm`, `ur5`, `panda`, or the URDF's robot name).
    pub name: String,
    /// The model (meshes as convex hulls, their triangles for the camera).
    pub model: RobotModel,
    /// Its joint state in the scene.
    pub joints: Vec<f64>,
}

impl BenchRobot {
    /// The robots that ship: the project's arm, the UR5 and the Panda (real meshes), read
    /// from `assets`, the repository's `assets/robots` folder.
    pub fn shipped(assets: &std::path::Path) -> Result<Vec<BenchRobot>> {
        let options = LoadOptions {
            package_roots: crate::robot::PackageRoots::new([assets.to_path_buf()]),
            ..Default::default()
        };
        let erd = assets.join("example-robot-data/robots");
        let load = |relative: &str| RobotModel::from_urdf_file(&erd.join(relative), &options);
        Ok(vec![
            BenchRobot {
                name: "arm".into(),
                model: BinPickingScene::arm()?,
                joints: ARM_JOINTS.to_vec(),
            },
            BenchRobot {
                name: "ur5".into(),
                model: load("ur_description/urdf/ur5_robot.urdf")?,
                joints: UR5_JOINTS.to_vec(),
            },
            BenchRobot {
                name: "panda".into(),
                model: load("panda_description/urdf/panda.urdf")?,
                joints: PANDA_JOINTS.to_vec(),
            },
        ])
    }

    /// The repository's `assets/robots`, found from the crate's source folder at build time
    /// (benchmarks and the CLI run inside the repository).
    pub fn assets_dir() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots")
    }
}

/// The scene, its camera and the robot.
pub struct BinPickingScene {
    /// The robot (the project's arm for [`BinPickingScene::new`]), base at the world origin.
    pub model: RobotModel,
    /// The camera.
    pub camera: RayCastCamera,
    /// Everything the camera sees.
    pub scene: RenderScene,
    intruder: DynamicId,
}

fn cuboid(x: f32, y: f32, z: f32) -> SharedShape {
    SharedShape::new(Cuboid::new(Vec3::new(x / 2.0, y / 2.0, z / 2.0)))
}

impl BinPickingScene {
    /// Builds the cell with a camera of `width x height` pixels (70 degrees diagonal, radial
    /// depth, no noise). `model` is the project's arm (assets/robots/reflex_arm6.urdf, see
    /// [`BinPickingScene::arm`]).
    pub fn new(model: RobotModel, width: u32, height: u32) -> Result<Self> {
        Self::with_robot(model, &ARM_JOINTS, width, height)
    }

    /// The cell with any robot, placed at joint state `joints` (base at the world origin, on
    /// the table top).
    pub fn with_robot(model: RobotModel, joints: &[f64], width: u32, height: u32) -> Result<Self> {
        let camera_model = CameraModel::from_fov(
            width,
            height,
            70f64.to_radians(),
            FovAxis::Diagonal,
            DepthKind::Radial,
        )?
        .with_range(0.5, 4.5)?;
        let pose = look_at(
            Vector3::new(1.9, 1.1, 1.5),
            Vector3::new(0.25, 0.0, 0.25),
            Vector3::z(),
        )
        .expect("a valid view");
        let camera = RayCastCamera::new(camera_model, pose, NoiseModel::None)?;

        let mut scene = RenderScene::new();
        let at = |x: f64, y: f64, z: f64| pose_from_xyz_rpy([x, y, z], [0.0; 3]);
        // Table top at z = 0, floor below, a wall behind.
        scene.add_static(1, cuboid(1.8, 1.4, 0.05), at(0.2, 0.0, -0.025))?;
        scene.add_static(2, cuboid(6.0, 6.0, 0.02), at(0.0, 0.0, -0.76))?;
        scene.add_static(3, cuboid(0.05, 6.0, 3.0), at(-1.2, 0.0, 0.75))?;
        // An open bin (four walls and a floor) with a few parts.
        let (bx, by) = (0.45, -0.45);
        scene.add_static(4, cuboid(0.4, 0.3, 0.01), at(bx, by, 0.005))?;
        scene.add_static(4, cuboid(0.4, 0.01, 0.15), at(bx, by - 0.15, 0.075))?;
        scene.add_static(4, cuboid(0.4, 0.01, 0.15), at(bx, by + 0.15, 0.075))?;
        scene.add_static(4, cuboid(0.01, 0.3, 0.15), at(bx - 0.2, by, 0.075))?;
        scene.add_static(4, cuboid(0.01, 0.3, 0.15), at(bx + 0.2, by, 0.075))?;
        for (i, (dx, dy)) in [(-0.1, -0.05), (0.05, 0.06), (0.12, -0.07)]
            .into_iter()
            .enumerate()
        {
            scene.add_static(
                5 + i as u16,
                cuboid(0.06, 0.04, 0.03),
                at(bx + dx, by + dy, 0.025),
            )?;
        }
        let intruder =
            scene.add_dynamic(INTRUDER_LABEL, cuboid(0.3, 0.3, 0.3), at(0.6, 0.45, 0.15))?;
        scene.set_visible(intruder, false);

        let mut this = Self {
            model,
            camera,
            scene,
            intruder,
        };
        this.place_robot(joints)?;
        Ok(this)
    }

    /// The project's arm, built into the library so benchmarks run from any folder.
    pub fn arm() -> Result<RobotModel> {
        RobotModel::from_urdf_str(
            include_str!("../../../../assets/robots/reflex_arm6.urdf"),
            None,
            &LoadOptions::default(),
        )
    }

    /// Adds the robot's shapes at joint state `q` (called once by `new`).
    fn place_robot(&mut self, q: &[f64]) -> Result<()> {
        let mut poses = self.model.pose_buffer();
        self.model.forward_kinematics(q, &mut poses)?;
        let mut label = ROBOT_LABEL;
        for (link, pose) in self.model.links().iter().zip(&poses) {
            for shape in &link.shapes {
                self.scene
                    .add_dynamic(label, shape.visible_shape().clone(), pose * shape.pose)?;
                label += 1;
            }
        }
        Ok(())
    }

    /// Shows or hides the intruding box.
    pub fn set_intruder(&mut self, visible: bool) {
        self.scene.set_visible(self.intruder, visible);
    }

    /// Moves the intruding box's centre.
    pub fn move_intruder(&mut self, centre: [f64; 3]) {
        self.scene
            .set_pose(self.intruder, pose_from_xyz_rpy(centre, [0.0; 3]));
    }

    /// Renders a frame.
    pub fn render(&mut self, out: &mut DepthFrame) -> Result<()> {
        self.camera.render(&self.scene, 0, out)?;
        Ok(())
    }

    /// The camera's pose.
    pub fn camera_pose(&self) -> Pose {
        *self.camera.camera_to_world()
    }
}
