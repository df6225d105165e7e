//! Replay of a recorded run folder (`reflex run --out DIR`).
//!
//! The simulator is deterministic bit for bit, so a faithful replay re-simulates: the folder's
//! `summary.json` names the scenario, seed, duration, camera sizes and whether the controller
//! ran; the scenario file is found by that name (`scenarios/NAME.ron` under the current folder
//! or a folder above the run folder, or `--scenario FILE`); the simulation is rebuilt with the
//! same options, and every event it produces is compared, line for line, with the recorded
//! `events.jsonl` (which carries a digest of every camera frame). The first line that differs
//! is reported in the viewer and on stderr: from there on the picture is not the recording's.

use std::path::{Path, PathBuf};

use reflex_sim::{Event, Scenario, SimOptions};
use serde_json::Value;

use crate::error::{Result, ViewerError};

/// A run folder, read and matched to its scenario.
#[derive(Debug, Clone)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// The scenario file the run came from.
    pub scenario: PathBuf,
    /// The run's options (seed, duration, camera size, controller on or off).
    pub options: SimOptions,
    /// The recorded event log, one JSON line per entry.
    pub events: Vec<String>,
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| ViewerError::Read {
        path: path.to_path_buf(),
        source,
    })
}

fn field<'a>(v: &'a Value, name: &str, file: &Path) -> Result<&'a Value> {
    v.get(name).ok_or_else(|| {
        ViewerError::Input(format!(
            "{}: no field '{name}': not a summary of `reflex run --out` (reflex.run.summary)",
            file.display()
        ))
    })
}

impl RunFolder {
    /// Reads `dir`'s `summary.json` and `events.jsonl` and finds its scenario (`scenario`
    /// overrides the search).
    pub fn open(dir: &Path, scenario: Option<&Path>) -> Result<Self> {
        if !dir.is_dir() {
            return Err(ViewerError::Input(format!(
                "{}: no such folder (give a scenario file or a folder written by `reflex run --out DIR`)",
                dir.display()
            )));
        }
        let summary_path = dir.join("summary.json");
        let events_path = dir.join("events.jsonl");
        if !summary_path.is_file() || !events_path.is_file() {
            return Err(ViewerError::Input(format!(
                "{}: not a run folder: it has no summary.json and events.jsonl (write one with `reflex run SCENARIO --out DIR`)",
                dir.display()
            )));
        }
        let summary: Value = serde_json::from_str(&read(&summary_path)?).map_err(|e| {
            ViewerError::Input(format!("{}: not JSON: {e}", summary_path.display()))
        })?;
        if summary.get("schema").and_then(Value::as_str) != Some("reflex.run.summary") {
            return Err(ViewerError::Input(format!(
                "{}: not a reflex.run.summary document (its `schema` field)",
                summary_path.display()
            )));
        }
        let name = field(&summary, "scenario", &summary_path)?
            .as_str()
            .ok_or_else(|| {
                ViewerError::Input(format!(
                    "{}: `scenario` is not a string",
                    summary_path.display()
                ))
            })?
            .to_string();
        let seed = field(&summary, "seed", &summary_path)?
            .as_u64()
            .ok_or_else(|| {
                ViewerError::Input(format!(
                    "{}: `seed` is not an integer",
                    summary_path.display()
                ))
            })?;
        let react = summary.get("control").is_some_and(|c| !c.is_null());
        let events: Vec<String> = read(&events_path)?
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(str::to_string)
            .collect();
        let started: Value = events
            .first()
            .and_then(|l| serde_json::from_str(l).ok())
            .filter(|v: &Value| v.get("event").and_then(Value::as_str) == Some("started"))
            .ok_or_else(|| {
                ViewerError::Input(format!(
                    "{}: its first line is not the `started` event of a reflex.events log",
                    events_path.display()
                ))
            })?;
        let duration = started.get("duration").and_then(Value::as_f64);

        let scenario = match scenario {
            Some(p) => p.to_path_buf(),
            None => find_scenario(&name, dir)?,
        };
        let loaded = Scenario::load(&scenario)?;
        if loaded.scenario.name != name {
            return Err(ViewerError::Input(format!(
                "{}: this run is of scenario '{name}' but {} is '{}': pass the run's scenario with --scenario FILE",
                dir.display(),
                scenario.display(),
                loaded.scenario.name
            )));
        }
        // `--camera-size` resizes every camera: the recorded size of the first one that differs
        // from the scenario's is the one to ask for.
        let mut camera_size = None;
        if let Some(cams) = summary.get("cameras").and_then(Value::as_array) {
            for (spec, cam) in loaded.scenario.cameras.iter().zip(cams) {
                let (Some(w), Some(h)) = (
                    cam.get("width").and_then(Value::as_u64),
                    cam.get("height").and_then(Value::as_u64),
                ) else {
                    continue;
                };
                let model = spec.model(None)?;
                if (model.width() as u64, model.height() as u64) != (w, h) {
                    camera_size = Some((w as u32, h as u32));
                    break;
                }
            }
        }
        let duration = duration.filter(|d| {
            let own = loaded.scenario.simulation.duration;
            (d - own).abs() > 0.5 * loaded.scenario.simulation.time_step
        });
        Ok(Self {
            dir: dir.to_path_buf(),
            scenario,
            options: SimOptions {
                seed: Some(seed),
                duration,
                react,
                camera_size,
                ..Default::default()
            },
            events,
        })
    }
}

/// `scenarios/NAME.ron` under the current folder, or under the run folder or one above it.
fn find_scenario(name: &str, dir: &Path) -> Result<PathBuf> {
    let file = format!("{name}.ron");
    let mut roots = vec![PathBuf::from(".")];
    if let Ok(abs) = dir.canonicalize() {
        roots.extend(abs.ancestors().map(Path::to_path_buf));
    }
    for root in &roots {
        let candidate = root.join("scenarios").join(&file);
        if candidate.is_file() {
            return Ok(candidate);
        }
    }
    Err(ViewerError::Input(format!(
        "{}: the run is of scenario '{name}', but no scenarios/{file} was found in the current folder or above the run folder: pass it with --scenario FILE",
        dir.display()
    )))
}

/// The first line where the re-simulation differs from the recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Divergence {
    /// Line number in events.jsonl (1-based).
    pub line: usize,
    /// What the recording says (`None`: the recording ended).
    pub recorded: Option<String>,
    /// What the re-simulation gave.
    pub simulated: String,
}

/// Compares the re-simulation's events with the recorded log as they come.
#[derive(Debug, Clone)]
pub struct ReplayCheck {
    expected: Vec<String>,
    matched: usize,
    divergence: Option<Divergence>,
}

impl ReplayCheck {
    /// A check against `expected` lines.
    pub fn new(expected: Vec<String>) -> Self {
        Self {
            expected,
            matched: 0,
            divergence: None,
        }
    }

    /// Checks the next events; returns the divergence when this call found it.
    pub fn check(&mut self, events: &[Event]) -> Option<&Divergence> {
        if self.divergence.is_some() {
            return None;
        }
        for e in events {
            let got = e.to_json_line();
            match self.expected.get(self.matched) {
                Some(want) if *want == got => self.matched += 1,
                want => {
                    self.divergence = Some(Divergence {
                        line: self.matched + 1,
                        recorded: want.cloned(),
                        simulated: got,
                    });
                    return self.divergence.as_ref();
                }
            }
        }
        None
    }

    /// Lines matched so far.
    pub fn matched(&self) -> usize {
        self.matched
    }

    /// Lines in the recording.
    pub fn recorded(&self) -> usize {
        self.expected.len()
    }

    /// The first difference, if any.
    pub fn divergence(&self) -> Option<&Divergence> {
        self.divergence.as_ref()
    }
}
