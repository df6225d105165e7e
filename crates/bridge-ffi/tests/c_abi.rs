//! Builds the C and C++ tests of `bindings/c` with the Debian toolchain against the static and
//! shared libraries of this crate and runs them. They link a library built with the `testing`
//! feature (test-only symbols such as `reflex_engine_debug_panic`, declared in
//! `bindings/c/tests/test_hooks.h`), which the Makefile keeps in its own folder; the production
//! library in the profile folder stays without them. `make -C bindings/c valgrind` (in
//! `.ci/run`) runs the same programs under valgrind.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// The tests that build or load libreflex take turns: the C tests' make rebuilds the library
/// in the profile folder (testing variant, then production again) while another test would
/// link or load it.
static MAKE: Mutex<()> = Mutex::new(());

/// The test-only functions: compiled with the `testing` feature alone, declared in
/// `bindings/c/tests/test_hooks.h`, never in `reflex.h` or the production library.
const TEST_ONLY: &[&str] = &[
    "reflex_controller_debug_panic",
    "reflex_engine_debug_panic",
    "reflex_sim_debug_panic",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The folder holding libreflex.{a,so}: the profile folder this test binary was built into.
/// `cargo test` builds only the rlib of this crate for its tests, so the C libraries are
/// built here (an incremental `cargo build` of this one package, same profile and folder).
/// Programs linked against it need libreflex.so by its SONAME, libreflex.so.MAJOR
/// (crates/bridge-ffi/build.rs): the link is made beside it, as `make -C bindings/c lib` does.
fn lib_dir() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let exe = std::env::current_exe().unwrap();
            let profile_dir = exe.parent().and_then(Path::parent).unwrap().to_path_buf();
            let target_dir = profile_dir.parent().unwrap();
            let release = profile_dir.file_name().is_some_and(|n| n == "release");
            let mut cargo = Command::new(env!("CARGO"));
            cargo
                .args(["build", "-p", "reflex-ffi", "--lib"])
                .arg("--manifest-path")
                .arg(root().join("Cargo.toml"))
                .arg("--target-dir")
                .arg(target_dir);
            if release {
                cargo.arg("--release");
            }
            let out = cargo.output().expect("cargo runs");
            assert!(
                out.status.success(),
                "building libreflex failed:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let soname =
                profile_dir.join(concat!("libreflex.so.", env!("CARGO_PKG_VERSION_MAJOR")));
            match std::os::unix::fs::symlink("libreflex.so", &soname) {
                Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => {
                    panic!("cannot link {}: {e}", soname.display())
                }
                _ => {}
            }
            profile_dir
        })
        .clone()
}

#[test]
fn c_and_cpp_tests_pass_against_static_and_shared_libraries() {
    let _turn = MAKE.lock().unwrap_or_else(|e| e.into_inner());
    let lib = lib_dir();
    assert!(
        lib.join("libreflex.a").is_file() && lib.join("libreflex.so").is_file(),
        "cargo did not build libreflex.a and libreflex.so in {}",
        lib.display()
    );
    let build = std::env::temp_dir().join(format!("reflex-c-tests-{}", std::process::id()));
    let out = bindings_c_make("test", &build);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "C tests failed:\n{stdout}\n{stderr}");
    for program in [
        "test_engine: all checks passed",
        "test_threads: 4 engines in parallel agree",
        "test_controller: all checks passed",
        "test_cpp: all checks passed",
    ] {
        assert_eq!(
            stdout.matches(program).count(),
            if program.starts_with("test_cpp") {
                1
            } else {
                2
            },
            "{program}:\n{stdout}"
        );
    }
    for name in TEST_ONLY {
        for (file, present) in [
            (build.join("lib/libreflex.so"), true),
            (build.join("lib/libreflex.a"), true),
            (lib.join("libreflex.so"), false),
            (lib.join("libreflex.a"), false),
        ] {
            assert_eq!(
                contains(&std::fs::read(&file).unwrap(), name.as_bytes()),
                present,
                "{name} in {}",
                file.display()
            );
        }
    }
    std::fs::remove_dir_all(build).ok();
}

/// `make -C bindings/c TARGET` with BUILD as its output folder: the Makefile builds the
/// testing library itself (same cargo, target folder and profile as this test), copies it to
/// BUILD/lib and rebuilds the production one in the profile folder.
fn bindings_c_make(target: &str, build: &Path) -> std::process::Output {
    let lib = lib_dir();
    let profile = lib.file_name().unwrap().to_str().unwrap();
    Command::new("make")
        .arg("-C")
        .arg(root().join("bindings/c"))
        .arg(target)
        .arg(format!("PROFILE={profile}"))
        .arg(format!("LIBDIR={}", lib.display()))
        .arg(format!("BUILD={}", build.display()))
        .arg(format!("CARGO={}", env!("CARGO")))
        .env("CARGO_TARGET_DIR", lib.parent().unwrap())
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("make runs (install gcc, g++ and make)")
}

fn contains(haystack: &[u8], needle: &[u8]) -> bool {
    haystack.windows(needle.len()).any(|w| w == needle)
}

#[test]
fn committed_header_declares_every_exported_function() {
    // The byte-for-byte check against a fresh cbindgen run is in .ci/run (it needs the
    // cbindgen binary); here: every `extern "C"` function of the crate is in the header.
    // Functions behind `#[cfg(feature = "testing")]` belong in the test-only header instead.
    let header = std::fs::read_to_string(root().join("bindings/c/include/reflex.h")).unwrap();
    let hooks = std::fs::read_to_string(root().join("bindings/c/tests/test_hooks.h")).unwrap();
    let src_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (mut exported, mut test_only) = (0, Vec::new());
    for entry in std::fs::read_dir(&src_dir).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        let mut testing = false;
        for line in text.lines().map(str::trim) {
            if let Some(rest) = line.split("extern \"C\" fn ").nth(1) {
                let name = rest.split('(').next().unwrap();
                let call = format!("{name}(");
                if testing {
                    assert!(
                        !header.contains(&call),
                        "{name} is test-only, yet in reflex.h"
                    );
                    assert!(hooks.contains(&call), "{name} is missing from test_hooks.h");
                    test_only.push(name.to_string());
                } else {
                    assert!(
                        header.contains(&call),
                        "{name} is missing from reflex.h: regenerate it"
                    );
                    exported += 1;
                }
            }
            if line == "#[cfg(feature = \"testing\")]" {
                testing = true;
            } else if !(line.starts_with("#[") || line.starts_with("///")) {
                testing = false;
            }
        }
    }
    assert!(exported >= 15, "found only {exported} exported functions");
    test_only.sort();
    assert_eq!(test_only, TEST_ONLY, "test-only functions");
}

/// The simulator's own log of a scenario run with the controller (what `reflex run` writes).
fn simulator_log(scenario: &Path, size: (u32, u32)) -> (Vec<u8>, u64) {
    let options = reflex_sim::SimOptions {
        camera_size: Some(size),
        react: true,
        ..Default::default()
    };
    let mut sim = reflex_sim::Simulation::open_with(scenario, &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let mut log = Vec::new();
    reflex_sim::events::write_jsonl(&sim.drain_events(), &mut log).unwrap();
    (log, summary.contacts)
}

#[test]
fn the_c_host_loop_logs_what_the_simulator_logs_with_no_contact() {
    let _turn = MAKE.lock().unwrap_or_else(|e| e.into_inner());
    let lib = lib_dir();
    let build = std::env::temp_dir().join(format!("reflex-c-host-{}", std::process::id()));
    std::fs::create_dir_all(&build).unwrap();
    let exe = build.join("host_loop");
    let cc = Command::new("cc")
        .args([
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-Wpedantic",
            "-Werror",
            "-O1",
        ])
        .arg(format!("-I{}", root().join("bindings/c/include").display()))
        .arg("-o")
        .arg(&exe)
        .arg(root().join("bindings/c/examples/host_loop.c"))
        .arg(format!("-L{}", lib.display()))
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .args(["-lreflex", "-lm"])
        .output()
        .expect("cc runs (install gcc)");
    assert!(
        cc.status.success(),
        "host_loop.c does not compile:\n{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    for name in ["bin_picking.ron", "two_cameras.ron"] {
        let scenario = root().join("scenarios").join(name);
        let events = build.join(format!("{name}.jsonl"));
        let run = Command::new(&exe)
            .arg(&scenario)
            .arg(&events)
            .args(["--size", "128x106"])
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{name}: host_loop failed ({:?}): {}\n{}",
            run.status.code(),
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
        let host = std::fs::read(&events).unwrap();
        let (sim, contacts) = simulator_log(&scenario, (128, 106));
        assert_eq!(contacts, 0, "{name}: the simulator's run had a contact");
        assert!(
            String::from_utf8_lossy(&host).contains("\"event\":\"state_changed\""),
            "{name}: no state change in the host's log"
        );
        assert!(
            host == sim,
            "{name}: the C host's log differs from the simulator's ({} vs {} bytes)",
            host.len(),
            sim.len()
        );
    }
    std::fs::remove_dir_all(build).ok();
}

#[test]
#[ignore = "needs Debian's mono-mcs and mono-runtime; .ci/run installs them and runs it with --ignored"]
fn csharp_binding_tests_and_host_loop_pass_under_mono() {
    let _turn = MAKE.lock().unwrap_or_else(|e| e.into_inner());
    let build = std::env::temp_dir().join(format!("reflex-csharp-{}", std::process::id()));
    // Tests.cs checks panic catching through Engine.DebugPanic: the binding's tests run
    // against the testing library (bindings/c's testlib), as the C tests do.
    let testing = bindings_c_make("testlib", &build.join("c"));
    assert!(
        testing.status.success(),
        "building the testing library failed:\n{}",
        String::from_utf8_lossy(&testing.stderr)
    );
    let out = Command::new("make")
        .arg("-C")
        .arg(root().join("bindings/csharp"))
        .arg("test")
        .arg("compare")
        .arg(format!("LIBDIR={}", build.join("c/lib").display()))
        .arg(format!("BUILD={}", build.display()))
        .output()
        .expect("make runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "C# host failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("csharp tests: all checks passed"),
        "{stdout}"
    );
    std::fs::remove_dir_all(build).ok();
}
