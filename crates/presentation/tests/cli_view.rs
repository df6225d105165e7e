//! `reflex view`: bad inputs fail before any window opens (plain tests), and the viewer in a
//! real window (ignored: needs Xvfb and a Vulkan driver, Debian's `xvfb` and
//! `mesa-vulkan-drivers`; `.ci/run` runs it with `--ignored`): for every shipped scenario and
//! for a recorded run folder it runs some steps, takes a screenshot and checks it: not blank,
//! the robot's colour where the robot's bodies project through the view's own camera (written
//! beside the screenshot), and the obstacle points' colour where the cameras see an obstacle.

#![cfg(feature = "viewer")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use nalgebra::{Matrix4, Point3};
use reflex_sim::events::LabelKind;
use reflex_sim::{SimOptions, Simulation};
use reflex_tests::robot_fixtures::temp_dir;
use reflex_tests::workspace_root;
use serde_json::Value;

/// The cameras' size for these runs: small, so that the simulation is quick.
const CAMERA_SIZE: (u32, u32) = (160, 132);
const CAMERA_SIZE_ARG: &str = "160x132";

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

#[test]
fn bad_inputs_are_refused_before_a_window_opens() {
    let out = reflex(&["view", "scenarios/no_such.ron"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no such file or folder"), "{err}");

    let dir = temp_dir("view-not-a-run");
    let out = reflex(&["view", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not a run folder"), "{err}");

    let bad = dir.join("broken.ron");
    std::fs::write(&bad, "(name: \"broken\", robot: ").unwrap();
    let out = reflex(&["view", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken.ron"));

    let out = reflex(&["view", "scenarios/quiet_cell.ron", "--screenshot", "x.jpg"]);
    assert_eq!(out.status.code(), Some(2));
    let out = reflex(&["view", dir.to_str().unwrap(), "--seed", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--seed"));
    std::fs::remove_dir_all(&dir).ok();
}

/// An X server of our own on a free display, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    /// Starts Xvfb on a display it picks itself (`-displayfd`: no race with other tests).
    fn start() -> Xvfb {
        use std::io::BufRead;
        let child = Command::new("Xvfb")
            .args([
                "-displayfd",
                "1",
                "-screen",
                "0",
                "1600x1200x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn();
        let mut child = match child {
            Ok(c) => c,
            Err(e) => panic!(
                "cannot start Xvfb ({e}): install it (Debian: apt-get install xvfb) to run the viewer's window tests"
            ),
        };
        let stdout = child.stdout.take().expect("piped");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut line = String::new();
            let _ = std::io::BufReader::new(stdout).read_line(&mut line);
            let _ = tx.send(line);
        });
        match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(line) if line.trim().parse::<u32>().is_ok() => Xvfb {
                child,
                display: format!(":{}", line.trim()),
            },
            other => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("Xvfb did not report its display within 20 s ({other:?})");
            }
        }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A decoded screenshot and the JSON the viewer wrote beside it.
struct Shot {
    width: usize,
    height: usize,
    rgba: Vec<u8>,
    meta: Value,
}

impl Shot {
    fn read(png_path: &Path) -> Shot {
        let file = std::fs::File::open(png_path).expect("the screenshot exists");
        let decoder = png::Decoder::new(std::io::BufReader::new(file));
        let mut reader = decoder.read_info().expect("a PNG");
        let mut buf = vec![0; reader.output_buffer_size().expect("a size")];
        let info = reader.next_frame(&mut buf).expect("a PNG frame");
        assert_eq!(info.color_type, png::ColorType::Rgba);
        buf.truncate(info.buffer_size());
        let meta: Value = serde_json::from_str(
            &std::fs::read_to_string(png_path.with_extension("json")).expect("the JSON beside it"),
        )
        .expect("JSON");
        Shot {
            width: info.width as usize,
            height: info.height as usize,
            rgba: buf,
            meta,
        }
    }

    fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 4 * (y * self.width + x);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2]]
    }

    /// The 3D view's rectangle in pixels.
    fn view_rect(&self) -> [f64; 4] {
        let r = self.meta["view_rect_px"].as_array().expect("view_rect_px");
        let v: Vec<f64> = r.iter().map(|x| x.as_f64().unwrap()).collect();
        [v[0], v[1], v[2], v[3]]
    }

    fn matrix(&self, name: &str) -> Matrix4<f64> {
        let v: Vec<f64> = self.meta[name]
            .as_array()
            .unwrap_or_else(|| panic!("{name}"))
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        Matrix4::from_column_slice(&v)
    }

    /// The pixel a world point projects to through the view's camera (`None`: behind it or
    /// outside the view).
    fn project(&self, p: &Point3<f64>) -> Option<(usize, usize)> {
        let m = self.matrix("projection") * self.matrix("view");
        let c = m * p.to_homogeneous();
        if c.w <= 0.0 {
            return None;
        }
        let (x, y) = (c.x / c.w, c.y / c.w);
        if x.abs() > 1.0 || y.abs() > 1.0 {
            return None;
        }
        let [x0, y0, x1, y1] = self.view_rect();
        let px = x0 + (x + 1.0) * 0.5 * (x1 - x0);
        let py = y0 + (1.0 - y) * 0.5 * (y1 - y0);
        Some((px as usize, py as usize))
    }

    /// Pixels of the 3D view that satisfy `f`.
    fn count_in_view(&self, f: impl Fn([u8; 3]) -> bool) -> usize {
        let [x0, y0, x1, y1] = self.view_rect();
        let mut n = 0;
        for y in (y0 as usize)..(y1 as usize).min(self.height) {
            for x in (x0 as usize)..(x1 as usize).min(self.width) {
                if f(self.pixel(x, y)) {
                    n += 1;
                }
            }
        }
        n
    }

    fn any_near(&self, (x, y): (usize, usize), r: usize, f: impl Fn([u8; 3]) -> bool) -> bool {
        let (xa, xb) = (x.saturating_sub(r), (x + r).min(self.width - 1));
        let (ya, yb) = (y.saturating_sub(r), (y + r).min(self.height - 1));
        (ya..=yb).any(|y| (xa..=xb).any(|x| f(self.pixel(x, y))))
    }
}

/// The robot's lit orange (any shade, also seen through the rim of the cyan `S_p` shell), or
/// the yellow of points the robot filter dropped: red above green above blue, well apart.
/// Nothing else in the legend is so (greys, blue and magenta points, purple obstacles, cyan,
/// green, the red of obstacle points has no green).
fn robot_coloured([r, g, b]: [u8; 3]) -> bool {
    let (r, g, b) = (r as f32, g as f32, b as f32);
    r > 80.0 && g > 0.3 * r && r > g + 8.0 && g > b + 8.0 && r > b + 50.0
}

/// The obstacle points' red.
fn obstacle_coloured([r, g, b]: [u8; 3]) -> bool {
    r > 225 && g < 40 && b < 40
}

fn background([r, g, b]: [u8; 3]) -> bool {
    r.abs_diff(28) < 4 && g.abs_diff(30) < 4 && b.abs_diff(36) < 4
}

/// What the test expects at step `steps` of `scenario`, from its own simulation (the same
/// options as the viewer's): robot bodies' centres, and whether a camera sees an obstacle.
struct Expected {
    steps: u64,
    robot_centres: Vec<(Point3<f64>, f64)>,
    obstacle_pixels: usize,
}

/// Steps `scenario` until a camera's newest frame shows an obstacle (at least 200 pixels,
/// ground truth), or `fallback` steps when none is ever seen in `limit` steps.
fn expected(scenario: &Path, fallback: u64, limit: u64) -> Expected {
    let options = SimOptions {
        react: true,
        camera_size: Some(CAMERA_SIZE),
        ..Default::default()
    };
    let seen = |sim: &Simulation| -> usize {
        let w = sim.world();
        let ids: Vec<u16> = w
            .labels()
            .iter()
            .filter(|l| l.kind == LabelKind::Obstacle)
            .map(|l| l.id)
            .collect();
        (0..w.camera_count())
            .filter_map(|i| w.camera_frame(i))
            .map(|(f, _)| f.labels.iter().filter(|l| ids.contains(l)).count())
            .max()
            .unwrap_or(0)
    };
    let mut sim = Simulation::open_with(scenario, &options).unwrap();
    let mut steps = None;
    while sim.world().steps() < limit && !sim.is_finished() {
        sim.step().unwrap();
        if seen(&sim) >= 200 {
            steps = Some(sim.world().steps());
            break;
        }
    }
    let steps = match steps {
        Some(s) => s,
        None => {
            sim = Simulation::open_with(scenario, &options).unwrap();
            for _ in 0..fallback {
                sim.step().unwrap();
            }
            fallback
        }
    };
    let w = sim.world();
    let robot: Vec<u16> = w
        .labels()
        .iter()
        .filter(|l| l.kind == LabelKind::Robot)
        .map(|l| l.id)
        .collect();
    let robot_centres = w
        .render_scene()
        .dynamics()
        .iter()
        .filter(|b| b.visible && robot.contains(&b.label))
        .map(|b| (Point3::from(b.world_center()), b.bounding_radius()))
        .collect();
    Expected {
        steps,
        robot_centres,
        obstacle_pixels: seen(&sim),
    }
}

fn view(display: &str, args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_reflex"))
        .arg("view")
        .args(args)
        .args(["--size", "1100x760"])
        .current_dir(workspace_root())
        .env("DISPLAY", display)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("reflex runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "reflex view {args:?} failed ({:?}): {err}\n(the viewer needs a Vulkan driver: Debian's mesa-vulkan-drivers and libvulkan1 give lavapipe)",
        out.status.code()
    );
    out
}

/// Checks one screenshot against what the simulation says is in view.
fn check(name: &str, shot: &Shot, want: &Expected) {
    let [x0, y0, x1, y1] = shot.view_rect();
    let area = ((x1 - x0) * (y1 - y0)) as usize;
    assert!(area > 100_000, "{name}: the 3D view is {area} pixels");
    // Not blank: most of the view is not the background, in many colours.
    let drawn = shot.count_in_view(|p| !background(p));
    assert!(
        drawn * 10 > area,
        "{name}: only {drawn} of {area} pixels drawn"
    );
    // The robot where its bodies project.
    let mut inside = 0;
    let mut hits = 0;
    let mut misses = Vec::new();
    for (c, r) in &want.robot_centres {
        if *r < 0.03 {
            continue; // too small to be sure of a pixel
        }
        let Some(px) = shot.project(c) else { continue };
        inside += 1;
        if shot.any_near(px, 3, robot_coloured) {
            hits += 1;
        } else {
            misses.push((px, shot.pixel(px.0, px.1)));
        }
    }
    assert!(
        inside >= 2,
        "{name}: only {inside} robot bodies project into the view"
    );
    // Two thirds: a thin link's centre seen edge-on can sit under the shell's rim.
    assert!(
        hits * 3 >= inside * 2,
        "{name}: robot colour at {hits} of {inside} robot bodies' centres; missed: {misses:?}"
    );
    // The robot's colour is where the robot is, not everywhere.
    let robot_pixels = shot.count_in_view(robot_coloured);
    assert!(
        robot_pixels * 3 < area,
        "{name}: {robot_pixels} robot pixels of {area}"
    );
    let obstacle_points = shot.meta["points"]["obstacle"].as_u64().unwrap();
    let red = shot.count_in_view(obstacle_coloured);
    if want.obstacle_pixels >= 200 {
        assert!(
            obstacle_points > 20,
            "{name}: the cameras see {} obstacle pixels but the viewer classed {obstacle_points} points as obstacle",
            want.obstacle_pixels
        );
        assert!(red >= 10, "{name}: {red} obstacle-coloured pixels");
    }
    eprintln!(
        "{name}: step {}, {drawn} drawn pixels, robot at {hits} of {inside} centres, {red} obstacle-coloured pixels ({obstacle_points} obstacle points), frame interval {}",
        want.steps, shot.meta["frame_interval_ms"]["mean"]
    );
}

fn shots_dir() -> PathBuf {
    let dir = std::env::var_os("REFLEX_VIEW_SHOTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| temp_dir("view-shots"));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
#[ignore = "needs Xvfb and a Vulkan driver (Debian: xvfb, mesa-vulkan-drivers); .ci/run runs it with --ignored"]
fn every_shipped_scenario_in_a_real_window() {
    let x = Xvfb::start();
    let dir = shots_dir();
    let root = workspace_root();
    let mut scenarios: Vec<PathBuf> = std::fs::read_dir(root.join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|e| e.to_str()) == Some("ron"))
        .collect();
    scenarios.sort();
    assert!(scenarios.len() >= 8);
    for path in &scenarios {
        let name = path.file_stem().unwrap().to_str().unwrap();
        let want = expected(path, 120, 1500);
        let png = dir.join(format!("{name}.png"));
        let steps = want.steps.to_string();
        view(
            &x.display,
            &[
                path.to_str().unwrap(),
                "--camera-size",
                CAMERA_SIZE_ARG,
                "--frames",
                &steps,
                "--screenshot",
                png.to_str().unwrap(),
            ],
        );
        let shot = Shot::read(&png);
        assert_eq!(shot.meta["steps"].as_u64(), Some(want.steps), "{name}");
        check(name, &shot, &want);
    }
}

#[test]
#[ignore = "needs Xvfb and a Vulkan driver (Debian: xvfb, mesa-vulkan-drivers); .ci/run runs it with --ignored"]
fn a_recorded_run_in_a_real_window() {
    let x = Xvfb::start();
    let dir = shots_dir();
    let run = temp_dir("view-run");
    std::fs::remove_dir_all(&run).ok();
    let scenario = workspace_root().join("scenarios/bin_picking.ron");
    let out = reflex(&[
        "run",
        scenario.to_str().unwrap(),
        "--camera-size",
        CAMERA_SIZE_ARG,
        "--duration",
        "8",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let want = expected(&scenario, 300, 800);
    let png = dir.join("recorded_run.png");
    let steps = want.steps.to_string();
    view(
        &x.display,
        &[
            run.to_str().unwrap(),
            "--frames",
            &steps,
            "--screenshot",
            png.to_str().unwrap(),
        ],
    );
    let shot = Shot::read(&png);
    let replay = &shot.meta["replay"];
    assert!(
        replay["divergence_line"].is_null(),
        "the replay differs: {replay}"
    );
    assert!(replay["matched_lines"].as_u64().unwrap() > 10, "{replay}");
    check("recorded run", &shot, &want);
    std::fs::remove_dir_all(&run).ok();
}
