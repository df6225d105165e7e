//! Progress bars for long commands: drawn on stderr when it is a terminal, absent otherwise
//! (pipes, files and CI logs get no control characters).

use std::io::IsTerminal;

/// A bar of `len` steps with `message` before it, or `None` when stderr is not a terminal.
pub fn bar(len: u64, message: String, unit: &str) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(len);
    let template = format!("{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit}");
    bar.set_style(
        indicatif::ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(message);
    Some(bar)
}
