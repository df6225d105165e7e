//! `reflex`: the command-line front end of Reflex.
//!
//! This crate owns presentation only: argument parsing, tables, JSON, progress and (later)
//! reports and the viewer (a thin front over `reflex-viewer`). Every computation it shows comes from `reflex-core` or
//! `reflex-app`, so a host linking the libraries gets the same answers.
//!
//! Exit codes: 0 success, 2 bad input (missing file, bad model, unknown joint, ...), 1 any
//! other failure.

mod cli;
mod commands;
mod error;
mod inputs;
mod report;

use clap::Parser;

fn main() {
    quiet_vulkan_device_select();
    let cli = cli::Cli::parse();
    init_tracing();
    let result = match cli.command {
        cli::Command::Inspect(args) => commands::inspect::run(&args),
        cli::Command::Run(args) => commands::run::run(&args),
        cli::Command::Render(args) => commands::render::run(&args),
        cli::Command::Process(args) => commands::process::run(&args),
        cli::Command::Bench(args) => commands::bench::run(&args),
        cli::Command::Plan(args) => commands::plan::run(&args),
        #[cfg(feature = "transport")]
        cli::Command::Serve(args) => commands::serve::run(&args),
        #[cfg(feature = "transport")]
        cli::Command::Sim(args) => commands::sim::run(&args),
        #[cfg(feature = "transport")]
        cli::Command::Replay(args) => commands::replay::run(&args),
        #[cfg(feature = "transport")]
        cli::Command::Task(args) => commands::task::run(&args),
        cli::Command::Sweep(args) => commands::sweep::run(&args),
        #[cfg(feature = "viewer")]
        cli::Command::View(args) => commands::view::run(&args),
    };
    if let Err(err) = result {
        // A closed pipe (`reflex inspect ... | head`) is the reader's choice, not a failure.
        if let error::CliError::Output(io) = &err
            && io.kind() == std::io::ErrorKind::BrokenPipe
        {
            return;
        }
        eprintln!("error: {err}");
        std::process::exit(err.exit_code());
    }
}

/// Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` prints `error: XDG_RUNTIME_DIR
/// is invalid` on every instance a process creates without a desktop session (`--renderer
/// auto` probes for an adapter on every run), and would break the one-line error contract. It
/// only reorders the adapters, which wgpu ranks itself, so it is switched off through its own
/// documented variable unless the user set that variable.
fn quiet_vulkan_device_select() {
    const VAR: &str = "NODEVICE_SELECT";
    if std::env::var_os(VAR).is_none() {
        // SAFETY: the first statement of `main`, before any other thread exists, so nothing
        // reads the environment concurrently.
        unsafe { std::env::set_var(VAR, "1") };
    }
}

/// Logs go to stderr, filtered by `RUST_LOG` (default: warnings).
fn init_tracing() {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(false)
        .init();
}
