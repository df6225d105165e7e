//! Builds the C and C++ tests of `bindings/c` against the libraries cargo just built (static
//! and shared) with the Debian toolchain, and runs them. `make -C bindings/c valgrind` (in
//! `.ci/run`) runs the same programs under valgrind.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The folder holding libreflex.{a,so}: the profile folder this test binary was built into.
/// `cargo test` builds only the rlib of this crate for its tests, so the C libraries are
/// built here (an incremental `cargo build` of this one package, same profile and folder).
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
            profile_dir
        })
        .clone()
}

#[test]
fn c_and_cpp_tests_pass_against_static_and_shared_libraries() {
    let lib = lib_dir();
    assert!(
        lib.join("libreflex.a").is_file() && lib.join("libreflex.so").is_file(),
        "cargo did not build libreflex.a and libreflex.so in {}",
        lib.display()
    );
    let build = std::env::temp_dir().join(format!("reflex-c-tests-{}", std::process::id()));
    let out = Command::new("make")
        .arg("-C")
        .arg(root().join("bindings/c"))
        .arg("test")
        .arg("SKIP_CARGO=1")
        .arg(format!("LIBDIR={}", lib.display()))
        .arg(format!("BUILD={}", build.display()))
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("make runs (install gcc, g++ and make)");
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
    std::fs::remove_dir_all(build).ok();
}

#[test]
fn committed_header_declares_every_exported_function() {
    // The byte-for-byte check against a fresh cbindgen run is in .ci/run (it needs the
    // cbindgen binary); here: every `extern "C"` function of the crate is in the header.
    let header = std::fs::read_to_string(root().join("bindings/c/include/reflex.h")).unwrap();
    let src_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut exported = 0;
    for entry in std::fs::read_dir(&src_dir).unwrap() {
        let text = std::fs::read_to_string(entry.unwrap().path()).unwrap();
        for line in text.lines() {
            if let Some(rest) = line.trim().split("extern \"C\" fn ").nth(1) {
                let name = rest.split('(').next().unwrap();
                assert!(
                    header.contains(&format!("{name}(")),
                    "{name} is missing from reflex.h: regenerate it"
                );
                exported += 1;
            }
        }
    }
    assert!(exported >= 15, "found only {exported} exported functions");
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
    let build = std::env::temp_dir().join(format!("reflex-csharp-{}", std::process::id()));
    let out = Command::new("make")
        .arg("-C")
        .arg(root().join("bindings/csharp"))
        .arg("test")
        .arg("compare")
        .arg(format!("LIBDIR={}", lib_dir().display()))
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
