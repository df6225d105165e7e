//! Mutation fuzzing of every text a user or host hands Reflex: scenario files, controller
//! configurations, camera files, URDF and SRDF. Each parser is fed the shipped files (and
//! the test fixtures) mutated at random: characters replaced, ranges deleted or repeated,
//! tokens and extreme numbers spliced in (NaN, inf, 1e309, -0, huge counts, unbalanced
//! brackets and tags). A parser may refuse an input with an error; it must never panic.
//!
//! `REFLEX_FUZZ_INPUTS` sets the inputs per parser (default 2,000: the CI run; the note
//! reports the long runs); `REFLEX_FUZZ_SEED` the seed (default 1), so a failure replays,
//! and the failing input is printed. The seeded generator is the planner's.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use reflex_app::config::{CameraSpec, ControllerSpec};
use reflex_core::collision::{DisabledPairs, NamedState};
use reflex_core::planning::Rng;
use reflex_core::robot::{LoadOptions, PackageRoots, RobotModel};
use reflex_sim::Scenario;

/// What gets spliced in: numbers at the edges of `f64`, structure that unbalances a
/// document, words of the formats.
const TOKENS: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e309",
    "-1e309",
    "0",
    "-0.0",
    "1e9",
    "-1",
    "4294967296",
    "18446744073709551616",
    "0.0000001",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ",",
    ":",
    "\"",
    "'",
    "Some(",
    "None",
    "true",
    "false",
    "<",
    ">",
    "/>",
    "</link>",
    "<joint",
    "<link name=\"",
    "type=\"revolute\"",
    "&amp;",
    "&#0;",
    "<!--",
    "-->",
    "\u{0}",
    "\u{ffff}",
    "é",
    " ",
    "\n",
    "Fov(",
    "Matrix(",
    "Xyz(",
    "rate_hz: 1e9",
    "width: 0",
    "Box(",
    "Mesh(",
    "package://",
    "../../../../etc/passwd",
    "\"\"",
];

fn mutate(rng: &mut Rng, seed: &str) -> String {
    let mut chars: Vec<char> = seed.chars().collect();
    for _ in 0..1 + rng.below(4) {
        let n = chars.len().max(1);
        let at = rng.below(n);
        match rng.below(6) {
            0 => {
                if at < chars.len() {
                    chars[at] = char::from_u32(32 + rng.below(95) as u32).unwrap_or('x');
                }
            }
            1 => {
                let end = (at + 1 + rng.below(40)).min(chars.len());
                chars.drain(at.min(end)..end);
            }
            2 => {
                let end = (at + 1 + rng.below(80)).min(chars.len());
                let copy: Vec<char> = chars[at.min(end)..end].to_vec();
                let to = rng.below(chars.len() + 1);
                chars.splice(to..to, copy);
            }
            3 | 4 => {
                let token = TOKENS[rng.below(TOKENS.len())];
                let to = at.min(chars.len());
                chars.splice(to..to, token.chars());
            }
            _ => {
                // A number replaced by a token (digits found near `at`).
                if let Some(start) = (at..chars.len()).find(|&i| chars[i].is_ascii_digit()) {
                    let end = (start..chars.len())
                        .find(|&i| !(chars[i].is_ascii_digit() || chars[i] == '.'))
                        .unwrap_or(chars.len());
                    let token = TOKENS[rng.below(10)];
                    chars.splice(start..end, token.chars());
                }
            }
        }
    }
    chars.into_iter().collect()
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Feeds `inputs` mutations of the seeds to `parse`; returns (accepted, refused). A panic
/// fails the test with the input that caused it.
fn fuzz(name: &str, seeds: &[String], mut parse: impl FnMut(&str) -> bool) -> (u64, u64) {
    let inputs = env_or("REFLEX_FUZZ_INPUTS", 2_000);
    let mut rng = Rng::new(env_or("REFLEX_FUZZ_SEED", 1));
    let (mut accepted, mut refused) = (0, 0);
    // The seeds themselves parse.
    for seed in seeds {
        assert!(parse(seed), "{name}: a seed is refused");
    }
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    for _ in 0..inputs {
        let seed = &seeds[rng.below(seeds.len())];
        let input = mutate(&mut rng, seed);
        match catch_unwind(AssertUnwindSafe(|| parse(&input))) {
            Ok(true) => accepted += 1,
            Ok(false) => refused += 1,
            Err(_) => {
                std::panic::set_hook(quiet);
                panic!("{name}: the parser panicked on this input:\n{input}");
            }
        }
    }
    std::panic::set_hook(quiet);
    eprintln!("{name}: {inputs} inputs, {accepted} accepted, {refused} refused, no panic");
    assert!(refused > 0, "{name}: the mutations must break something");
    (accepted, refused)
}

#[test]
fn scenario_files_never_panic() {
    let seeds: Vec<String> = std::fs::read_dir(repo().join("scenarios"))
        .unwrap()
        .map(|e| read(&e.unwrap().path()))
        .collect();
    fuzz("scenario", &seeds, |t| Scenario::parse(t, "fuzz").is_ok());
}

#[test]
fn controller_and_camera_files_never_panic() {
    // A controller configuration and a camera: from a shipped scenario's own parts.
    let scenario = Scenario::parse(&read(&repo().join("scenarios/bin_picking.ron")), "seed")
        .expect("the shipped scenario parses");
    let spec = scenario.controller_spec(1);
    let controller = ron::ser::to_string_pretty(&spec, Default::default()).unwrap();
    assert!(
        ControllerSpec::parse(&controller, "seed").is_ok(),
        "{controller}"
    );
    fuzz("controller", &[controller], |t| {
        ControllerSpec::parse(t, "fuzz").is_ok()
    });
    let cameras: Vec<String> = spec
        .cameras
        .iter()
        .map(|c| ron::ser::to_string_pretty(c, Default::default()).unwrap())
        .collect();
    fuzz("camera", &cameras, |t| CameraSpec::parse(t, "fuzz").is_ok());
}

#[test]
fn urdf_and_srdf_never_panic() {
    // URDFs of primitives (meshes would make each input a file load): the project's arm
    // and the test robots.
    let mut seeds = vec![read(&repo().join("assets/robots/reflex_arm6.urdf"))];
    for f in std::fs::read_dir(repo().join("tests/fixtures/robots")).unwrap() {
        let path = f.unwrap().path();
        if path.extension().is_some_and(|e| e == "urdf") {
            seeds.push(read(&path));
        }
    }
    let options = LoadOptions::default();
    let base = repo().join("assets/robots");
    fuzz("urdf", &seeds, |t| {
        RobotModel::from_urdf_str(t, Some(&base), &options).is_ok()
    });
    // SRDF against the Panda (its own file and a mutated copy of it).
    let panda = RobotModel::from_urdf_file(
        &repo().join("assets/robots/example-robot-data/robots/panda_description/urdf/panda.urdf"),
        &LoadOptions {
            package_roots: PackageRoots::new([repo().join("assets/robots")]),
            ..Default::default()
        },
    )
    .expect("the shipped Panda loads");
    let srdf = read(
        &repo().join("assets/robots/example-robot-data/robots/panda_description/srdf/panda.srdf"),
    );
    fuzz("srdf", &[srdf], |t| {
        let pairs = DisabledPairs::from_srdf_str(t, "fuzz", &panda).is_ok();
        let states = NamedState::from_srdf_str(t, "fuzz", &panda).is_ok();
        pairs && states
    });
}
