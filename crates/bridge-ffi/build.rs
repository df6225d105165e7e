//! Link settings of the C libraries: on ELF targets the shared library carries the SONAME
//! `libreflex.so.<major>` (`libreflex.so.0` for 0.x), so that hosts record that name and a
//! distribution can install `libreflex.so.X.Y.Z` with the usual symlinks
//! (`bindings/c/Makefile` install).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let family = std::env::var("CARGO_CFG_TARGET_FAMILY").unwrap_or_default();
    let vendor = std::env::var("CARGO_CFG_TARGET_VENDOR").unwrap_or_default();
    if family.split(',').any(|f| f == "unix") && vendor != "apple" {
        let major = env!("CARGO_PKG_VERSION_MAJOR");
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libreflex.so.{major}");
    }
}
