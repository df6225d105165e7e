//! The test robots of `tests/fixtures/robots`: URDFs that nobody tuned Reflex for (a 7-axis
//! arm mounted off its URDF root with limits that exclude zero, a linear axis under an arm,
//! a gripper with mimic joints, continuous joints around a link without geometry), and for
//! each a scenario: the robot alone on a floor, one small camera, its task and no obstacle.

use std::path::{Path, PathBuf};

use crate::workspace_root;

/// One test robot and the task its scenario runs.
pub struct TestRobot {
    /// File name in `tests/fixtures/robots`.
    pub file: &'static str,
    /// The URDF's `<robot name>`.
    pub name: &'static str,
    /// Values in its joint vector.
    pub dof: usize,
    /// Task waypoints (radians or metres), each valid, clear of the floor and of the robot
    /// itself, and so are the straight joint-space moves between them.
    pub waypoints: &'static [(&'static str, &'static [f64])],
    /// Where the camera looks (the middle of the robot's work space).
    pub target: [f64; 3],
    /// Simulated seconds the scenario runs: the task (from home through every waypoint)
    /// with a margin.
    pub duration: f64,
}

/// Every test robot.
pub const TEST_ROBOTS: &[TestRobot] = &[
    TestRobot {
        file: "arm7_offset.urdf",
        name: "test_arm7",
        dof: 7,
        waypoints: &[
            ("reach", &[0.9, 1.1, 0.3, -0.9, 0.0, 0.9, 0.0]),
            ("over", &[-0.9, 0.7, -0.4, -1.4, 0.5, -0.6, 1.2]),
            ("rest", &[0.0, 0.2, 0.0, -0.3, 0.0, 0.0, 0.0]),
        ],
        target: [0.2, -0.1, 0.5],
        duration: 6.0,
    },
    TestRobot {
        file: "gantry.urdf",
        name: "test_gantry",
        dof: 5,
        waypoints: &[
            ("left", &[-0.4, 1.0, 0.4, 0.8, 0.5]),
            ("right", &[0.5, -1.2, -0.3, 1.2, -1.0]),
            ("rest", &[0.0, 0.0, 0.0, 0.0, 0.0]),
        ],
        target: [0.0, 0.0, 0.4],
        duration: 6.0,
    },
    TestRobot {
        file: "gripper_mimic.urdf",
        name: "test_gripper",
        dof: 4,
        waypoints: &[
            ("open", &[0.8, 0.6, 0.8, 0.04]),
            ("closed", &[-0.7, 0.5, -0.9, 0.0]),
            ("rest", &[0.0, 0.0, 0.0, 0.02]),
        ],
        target: [0.0, 0.0, 0.45],
        duration: 6.0,
    },
    TestRobot {
        file: "continuous_gap.urdf",
        name: "test_continuous",
        dof: 5,
        waypoints: &[
            // Past half a turn on both continuous joints.
            ("a", &[2.5, 0.6, 1.0, 0.8, 3.5]),
            ("b", &[-2.0, -0.5, -1.2, -1.0, -2.0]),
            ("rest", &[0.0, 0.0, 0.0, 0.0, 0.0]),
        ],
        target: [0.0, 0.0, 0.5],
        duration: 10.0,
    },
];

/// A test robot by file name.
pub fn test_robot(file: &str) -> &'static TestRobot {
    TEST_ROBOTS
        .iter()
        .find(|r| r.file == file)
        .unwrap_or_else(|| panic!("no test robot {file}"))
}

impl TestRobot {
    /// The URDF's path.
    pub fn urdf(&self) -> PathBuf {
        workspace_root()
            .join("tests/fixtures/robots")
            .join(self.file)
    }

    /// The waypoint's joint vector.
    pub fn waypoint(&self, name: &str) -> Vec<f64> {
        self.waypoints
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("{}: no waypoint {name}", self.file))
            .1
            .to_vec()
    }

    /// The scenario, as RON text: the robot at the origin from its home joints (none given),
    /// no SRDF (the pairs are computed), a 1.6 m floor 5 mm below it, a 128 x 106 camera with
    /// Kinect v2 noise at 15 Hz, the task once (no repeat), no obstacle. (A 4 m floor seen at
    /// a grazing angle leaks noise points through the static filter at this resolution, and
    /// the controller stops for them whatever the robot.)
    pub fn scenario_ron(&self) -> String {
        let waypoints: Vec<String> = self
            .waypoints
            .iter()
            .map(|(name, q)| format!("(name: \"{name}\", joints: {q:?})"))
            .collect();
        let [x, y, z] = self.target;
        format!(
            r#"(
    name: "{name}_cell",
    description: "{name} alone in a cell (a robot written for the tests)",
    robot: (urdf: "{urdf}"),
    scene: [
        (name: "floor", shape: Box(size: (1.6, 1.6, 0.02)), pose: XyzRpy(xyz: (0.0, 0.0, -0.015))),
    ],
    cameras: [
        (
            name: "kinect",
            model: Fov(width: 128, height: 106, fov_deg: 70.0, fov_axis: Diagonal),
            depth: Radial,
            pose: LookAt(eye: ({ex:?}, {ey:?}, {ez:?}), target: ({x:?}, {y:?}, {z:?}), up: (0.0, 0.0, 1.0)),
            rate_hz: 15.0,
            noise: KinectV2(),
        ),
    ],
    obstacles: [],
    task: (
        waypoints: [{waypoints}],
        velocity_scale: 1.0,
        acceleration: 3.0,
        dwell: 0.1,
        repeat: false,
    ),
    safety: (clearance: 0.10, robot_padding: 0.02, filter_radius: 0.03),
    simulation: (time_step: 0.01, duration: {duration:?}, seed: 1),
)
"#,
            name = self.name,
            urdf = self.urdf().display(),
            ex = x + 1.4,
            ey = y + 1.0,
            ez = z + 0.9,
            waypoints = waypoints.join(", "),
            duration = self.duration,
        )
    }

    /// Writes the scenario into `dir` and returns its path.
    pub fn write_scenario(&self, dir: &Path) -> PathBuf {
        std::fs::create_dir_all(dir).expect("the scenario folder can be made");
        let path = dir.join(format!("{}.ron", self.name));
        std::fs::write(&path, self.scenario_ron()).expect("the scenario can be written");
        path
    }
}

/// A fresh folder under the system's temp folder for one test.
pub fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reflex-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("the temp folder can be made");
    dir
}
