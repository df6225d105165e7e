//! The Rust host example (`examples/host_loop.rs`: its own robot, the controller, the
//! simulator's cameras) writes the same event log as the simulator running the controller
//! itself, which is what `reflex run` writes; with no contact.

use std::path::{Path, PathBuf};
use std::process::Command;

use reflex_sim::events::write_jsonl;
use reflex_sim::{SimOptions, Simulation};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `cargo test` builds the package's examples next to its test binaries.
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile = exe.parent().and_then(Path::parent).unwrap();
    profile.join("examples").join(name)
}

fn simulator_log(scenario: &Path, size: (u32, u32)) -> (Vec<u8>, u64) {
    let options = SimOptions {
        camera_size: Some(size),
        react: true,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(scenario, &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let mut log = Vec::new();
    write_jsonl(&sim.drain_events(), &mut log).unwrap();
    (log, summary.contacts)
}

#[test]
fn the_rust_host_loop_logs_what_the_simulator_logs_with_no_contact() {
    let exe = example("host_loop");
    assert!(
        exe.is_file(),
        "{} is missing: cargo test builds examples",
        exe.display()
    );
    for name in ["bin_picking.ron", "two_cameras.ron"] {
        let scenario = root().join("scenarios").join(name);
        let out = std::env::temp_dir().join(format!(
            "reflex-rust-host-{}-{name}.jsonl",
            std::process::id()
        ));
        let run = Command::new(&exe)
            .arg(&scenario)
            .arg(&out)
            .args(["--size", "128x106"])
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "{name}: host_loop failed: {}\n{}",
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
        let host = std::fs::read(&out).unwrap();
        std::fs::remove_file(&out).ok();
        let (sim, contacts) = simulator_log(&scenario, (128, 106));
        assert_eq!(contacts, 0, "{name}: the simulator's run had a contact");
        assert!(
            host.split(|b| *b == b'\n')
                .any(|l| l.starts_with(b"{\"event\":\"state_changed\"")),
            "{name}: the host's log has no state change"
        );
        if host != sim {
            let (h, s) = (
                String::from_utf8_lossy(&host),
                String::from_utf8_lossy(&sim),
            );
            let first = h.lines().zip(s.lines()).position(|(a, b)| a != b);
            panic!(
                "{name}: the logs differ ({} vs {} lines), first at line {first:?}:\nhost: {:?}\nsim:  {:?}",
                h.lines().count(),
                s.lines().count(),
                first.and_then(|k| h.lines().nth(k)),
                first.and_then(|k| s.lines().nth(k)),
            );
        }
    }
}
