//! Resolving mesh URIs: `package://NAME/rest`, `file://`, absolute and relative paths.
//!
//! ROS resolves `package://` by asking its tools; Reflex never shells out. A package named
//! `NAME` is the folder `ROOT/NAME` below one of an ordered list of package roots: first those the
//! caller gives, then each entry of `ROS_PACKAGE_PATH`, then `share/` below each entry of
//! `AMENT_PREFIX_PATH`. A root that is itself the package folder (`ROOT` ends in `NAME`) counts
//! too, as in ROS 1's `ROS_PACKAGE_PATH`.

use std::path::{Path, PathBuf};

/// The ordered list of folders searched for `package://` URIs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PackageRoots {
    roots: Vec<PathBuf>,
}

/// Where a URI resolved to, or every place that was tried.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Resolution {
    /// The file exists here.
    Found(PathBuf),
    /// No candidate exists; these were tried, in order.
    NotFound(Vec<PathBuf>),
}

impl PackageRoots {
    /// Exactly these roots, in this order (no environment variables).
    pub fn new<I, P>(roots: I) -> Self
    where
        I: IntoIterator<Item = P>,
        P: Into<PathBuf>,
    {
        Self {
            roots: roots.into_iter().map(Into::into).collect(),
        }
    }

    /// The given roots, then `ROS_PACKAGE_PATH`, then `AMENT_PREFIX_PATH/*/share`.
    pub fn with_environment<I, P>(roots: I) -> Self
    where
        I: IntoIterator<Item = P>,
        P: Into<PathBuf>,
    {
        let mut this = Self::new(roots);
        if let Some(paths) = std::env::var_os("ROS_PACKAGE_PATH") {
            this.roots
                .extend(std::env::split_paths(&paths).filter(|p| !p.as_os_str().is_empty()));
        }
        if let Some(paths) = std::env::var_os("AMENT_PREFIX_PATH") {
            this.roots.extend(
                std::env::split_paths(&paths)
                    .filter(|p| !p.as_os_str().is_empty())
                    .map(|p| p.join("share")),
            );
        }
        this
    }

    /// The roots, in search order.
    pub fn roots(&self) -> &[PathBuf] {
        &self.roots
    }

    /// Resolves a mesh URI as written in a URDF. `base_dir` is the URDF's folder, against which
    /// relative paths resolve (`None` for a URDF read from a string: then the current directory).
    pub fn resolve(&self, uri: &str, base_dir: Option<&Path>) -> Resolution {
        let candidates = self.candidates(uri, base_dir);
        match candidates.iter().find(|p| p.is_file()) {
            Some(found) => Resolution::Found(found.clone()),
            None => Resolution::NotFound(candidates),
        }
    }

    fn candidates(&self, uri: &str, base_dir: Option<&Path>) -> Vec<PathBuf> {
        if let Some(rest) = uri.strip_prefix("package://") {
            let (package, inner) = rest.split_once('/').unwrap_or((rest, ""));
            let mut out = Vec::with_capacity(self.roots.len() * 2);
            for root in &self.roots {
                out.push(root.join(package).join(inner));
                if root.file_name().is_some_and(|n| n == package) {
                    out.push(root.join(inner));
                }
            }
            return out;
        }
        let path = uri.strip_prefix("file://").unwrap_or(uri);
        let path = Path::new(path);
        if path.is_absolute() {
            vec![path.to_path_buf()]
        } else {
            vec![base_dir.unwrap_or(Path::new(".")).join(path)]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_tree() -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "reflex-packages-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(dir.join("second/my_pkg/meshes")).unwrap();
        std::fs::create_dir_all(dir.join("first")).unwrap();
        std::fs::write(dir.join("second/my_pkg/meshes/a.stl"), b"solid").unwrap();
        dir
    }

    #[test]
    fn package_uris_search_roots_in_order_and_report_every_candidate() {
        let dir = temp_tree();
        let roots = PackageRoots::new([dir.join("first"), dir.join("second")]);
        assert_eq!(
            roots.resolve("package://my_pkg/meshes/a.stl", None),
            Resolution::Found(dir.join("second/my_pkg/meshes/a.stl"))
        );
        match roots.resolve("package://my_pkg/meshes/missing.stl", None) {
            Resolution::NotFound(tried) => assert_eq!(
                tried,
                vec![
                    dir.join("first/my_pkg/meshes/missing.stl"),
                    dir.join("second/my_pkg/meshes/missing.stl"),
                ]
            ),
            other => panic!("expected NotFound, got {other:?}"),
        }
        // A root that is the package folder itself.
        let roots = PackageRoots::new([dir.join("second/my_pkg")]);
        assert!(matches!(
            roots.resolve("package://my_pkg/meshes/a.stl", None),
            Resolution::Found(_)
        ));
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn relative_paths_resolve_against_the_urdf_folder() {
        let dir = temp_tree();
        let roots = PackageRoots::default();
        assert_eq!(
            roots.resolve("meshes/a.stl", Some(&dir.join("second/my_pkg"))),
            Resolution::Found(dir.join("second/my_pkg/meshes/a.stl"))
        );
        let absolute = dir.join("second/my_pkg/meshes/a.stl");
        let uri = format!("file://{}", absolute.display());
        assert_eq!(roots.resolve(&uri, None), Resolution::Found(absolute));
        std::fs::remove_dir_all(dir).ok();
    }
}
