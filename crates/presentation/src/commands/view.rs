//! `reflex view SCENARIO|DIR`: the interactive 3D viewer (`reflex-viewer`); this front only
//! turns the arguments into [`reflex_viewer::ViewerOptions`].

use reflex_viewer::{ScreenshotRequest, Source, ViewerOptions};

use crate::cli::ViewArgs;
use crate::error::CliError;

pub fn run(args: &ViewArgs) -> Result<(), CliError> {
    let source = Source::from_path(&args.source)?;
    if let Source::RunFolder(dir) = &source {
        let live_only = [
            ("--seed", args.seed.is_some()),
            ("--duration", args.duration.is_some()),
            ("--camera-size", args.camera_size.is_some()),
            ("--no-react", args.no_react),
        ];
        if let Some((flag, _)) = live_only.iter().find(|(_, given)| *given) {
            return Err(CliError::Input(format!(
                "{flag} applies to a scenario; {} is a run folder, replayed with the run's own settings",
                dir.display()
            )));
        }
    } else if args.scenario.is_some() {
        return Err(CliError::Input(
            "--scenario names the scenario of a run folder; give the scenario itself instead"
                .into(),
        ));
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration must be a positive number of seconds, got {d}"
        )));
    }
    if let Some(path) = &args.screenshot
        && path.extension().and_then(|e| e.to_str()) != Some("png")
    {
        return Err(CliError::Input(format!(
            "--screenshot {}: give a .png file",
            path.display()
        )));
    }
    let mut options = ViewerOptions::new(source);
    options.scenario = args.scenario.clone();
    options.sim.seed = args.seed;
    options.sim.duration = args.duration;
    options.sim.camera_size = args.camera_size;
    options.sim.react = !args.no_react;
    options.frames = args.frames;
    options.screenshot = args
        .screenshot
        .clone()
        .map(|path| ScreenshotRequest { path });
    options.size = args.size;
    options.paused = args.paused;
    options.speed = args.speed;
    Ok(reflex_viewer::run(&options)?)
}
