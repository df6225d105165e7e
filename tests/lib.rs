//! Helpers shared by the end-to-end tests of the workspace.
//!
//! Tests that read the real robot models and reference values in `../shared` are marked
//! `#[ignore = "needs ../shared ..."]`, so `cargo test --workspace` passes on a clone without
//! them and says so; `.ci/run` runs them with `--ignored`.

use std::path::PathBuf;

pub mod robot_fixtures;

/// The reason string used by every test that needs `../shared`.
pub const NEEDS_SHARED: &str =
    "needs ../shared (real robot models); .ci/run runs it with --ignored";

/// The workspace root (the folder of the root `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Runs a workspace binary (`env!("CARGO_BIN_EXE_...")` of the calling test crate) from the
/// workspace root with `args` and `envs` and waits for it: the CLI tests' one way to call
/// `reflex`. ROS's package variables are removed, so `package://` lookups never depend on
/// the machine the tests run on.
pub fn run_in_workspace(bin: &str, args: &[&str], envs: &[(&str, &str)]) -> std::process::Output {
    std::process::Command::new(bin)
        .args(args)
        .current_dir(workspace_root())
        .env_remove("ROS_PACKAGE_PATH")
        .env_remove("AMENT_PREFIX_PATH")
        .envs(envs.iter().copied())
        .output()
        .unwrap_or_else(|e| panic!("{bin} does not run: {e}"))
}

/// `../shared` beside the checkout, or `REFLEX_SHARED_DIR`. Panics with a clear message when
/// it is missing: a test that asked for it must not pass silently without it.
pub fn shared_dir() -> PathBuf {
    let dir = std::env::var_os("REFLEX_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("../shared"));
    assert!(
        dir.join("robots").is_dir() && dir.join("reference").is_dir(),
        "this test needs the shared robot models: {} has no robots/ and reference/ \
         (set REFLEX_SHARED_DIR to the folder that has them)",
        dir.display()
    );
    dir
}

/// The package root for `package://example-robot-data/...` URIs.
pub fn shared_robots() -> PathBuf {
    shared_dir().join("robots")
}

/// A shared URDF path, relative to `robots/`.
pub fn shared_urdf(relative: &str) -> PathBuf {
    shared_robots().join(relative)
}

/// One case of a reference file: joint values by name, and every link's pose.
pub struct ReferenceCase {
    pub joints: Vec<(String, f64)>,
    /// Link name, translation, row-major rotation.
    pub links: Vec<(String, [f64; 3], [f64; 9])>,
}

/// Reads `reference/NAME` (Pinocchio forward kinematics): the URDF path (relative to
/// `robots/`) and its cases.
pub fn read_reference(name: &str) -> (String, Vec<ReferenceCase>) {
    let path = shared_dir().join("reference").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("reference is JSON");
    let urdf = json["urdf"].as_str().expect("urdf field").to_string();
    let numbers = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .expect("array")
            .iter()
            .map(|x| x.as_f64().expect("number"))
            .collect()
    };
    let cases = json["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .map(|case| ReferenceCase {
            joints: case["joints"]
                .as_object()
                .expect("joints object")
                .iter()
                .map(|(k, v)| (k.clone(), v.as_f64().expect("joint value")))
                .collect(),
            links: case["links"]
                .as_object()
                .expect("links object")
                .iter()
                .map(|(name, pose)| {
                    let t = numbers(&pose["translation"]);
                    let r = numbers(&pose["rotation"]);
                    (
                        name.clone(),
                        [t[0], t[1], t[2]],
                        r.try_into().expect("9 numbers"),
                    )
                })
                .collect(),
        })
        .collect();
    (urdf, cases)
}
