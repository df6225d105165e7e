//! The `--out` folder of `reflex run`: new or empty, or an earlier run's that `--force`
//! cleans. Never a mix of two runs, and never a folder that holds other things.

use std::path::Path;

use crate::error::CliError;

/// Files whose presence marks a folder as an earlier `reflex run --out`.
const RUN_MARKERS: [&str; 2] = ["summary.json", "events.jsonl"];

/// Makes `dir` ready for a run: creates it, or checks it is empty, or (with `force`) removes
/// an earlier run's files from it. Refuses a folder that holds anything but an earlier run's
/// files (subfolders included), even with `force`.
pub fn prepare(dir: &Path, force: bool) -> Result<(), CliError> {
    let shown = dir.display();
    if !dir.exists() {
        return std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Output(std::io::Error::new(e.kind(), format!("{shown}: {e}"))));
    }
    if !dir.is_dir() {
        return Err(CliError::Input(format!(
            "--out {shown} is a file, not a folder"
        )));
    }
    let read = |e: std::io::Error| CliError::Input(format!("--out {shown}: cannot read: {e}"));
    let mut entries = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(read)? {
        entries.push(entry.map_err(read)?);
    }
    if entries.is_empty() {
        return Ok(());
    }
    let is_run = RUN_MARKERS.iter().any(|m| dir.join(m).is_file());
    if !is_run {
        return Err(CliError::Input(format!(
            "--out {shown} is not empty and holds no earlier run (no summary.json or events.jsonl): \
             give an empty or new folder{}",
            if force {
                "; --force cleans only a folder of an earlier run"
            } else {
                ""
            }
        )));
    }
    if !force {
        return Err(CliError::Input(format!(
            "--out {shown} holds an earlier run: give --force to replace it, or another folder"
        )));
    }
    if let Some(sub) = entries
        .iter()
        .find(|e| e.file_type().map(|t| !t.is_file()).unwrap_or(true))
    {
        return Err(CliError::Input(format!(
            "--out {shown} holds {} that is not a file of a run: not cleaning it; give another folder",
            sub.file_name().to_string_lossy()
        )));
    }
    for e in entries {
        let path = e.path();
        std::fs::remove_file(&path).map_err(|err| {
            CliError::Output(std::io::Error::new(
                err.kind(),
                format!("{}: cannot remove: {err}", path.display()),
            ))
        })?;
    }
    tracing::info!(dir = %shown, "removed the earlier run's files (--force)");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("reflex-out-dir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_new_or_empty_folder_is_taken_an_earlier_run_only_with_force() {
        let dir = scratch("run");
        prepare(&dir, false).unwrap();
        assert!(dir.is_dir());
        prepare(&dir, false).unwrap();
        std::fs::write(dir.join("summary.json"), "{}").unwrap();
        std::fs::write(dir.join("depth_x.png"), "x").unwrap();
        let e = prepare(&dir, false).unwrap_err().to_string();
        assert!(e.contains("earlier run") && e.contains("--force"), "{e}");
        prepare(&dir, true).unwrap();
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_of_other_things_is_never_cleaned() {
        let dir = scratch("other");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        for force in [false, true] {
            let e = prepare(&dir, force).unwrap_err().to_string();
            assert!(e.contains("no earlier run"), "{e}");
        }
        std::fs::write(dir.join("events.jsonl"), "").unwrap();
        std::fs::create_dir(dir.join("sub")).unwrap();
        let e = prepare(&dir, true).unwrap_err().to_string();
        assert!(e.contains("sub") && e.contains("not cleaning"), "{e}");
        assert!(dir.join("notes.txt").is_file());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
