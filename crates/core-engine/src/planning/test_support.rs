//! Models and scenes shared by the planning tests.

use std::path::PathBuf;

use crate::robot::{LoadOptions, PackageRoots, RobotModel};

pub(crate) fn arm() -> RobotModel {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/reflex_arm6.urdf");
    RobotModel::from_urdf_file(&path, &LoadOptions::default()).expect("the project's arm loads")
}

/// `../shared` beside the checkout (or `REFLEX_SHARED_DIR`); panics when missing, so an
/// ignored test that asked for it never passes silently.
pub(crate) fn shared_robots() -> PathBuf {
    let dir = std::env::var_os("REFLEX_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let robots = dir.join("robots");
    assert!(
        robots.is_dir(),
        "this test needs the shared robot models in {} (set REFLEX_SHARED_DIR)",
        robots.display()
    );
    robots
}

pub(crate) fn shared_model(relative: &str) -> RobotModel {
    let robots = shared_robots();
    let options = LoadOptions {
        package_roots: PackageRoots::new([robots.clone()]),
        ..Default::default()
    };
    RobotModel::from_urdf_file(&robots.join(relative), &options).expect("shared model loads")
}
