//! The `duffsweep` binary: parse the CLI, call the library, map errors to exit codes
//! (2 for bad input, 1 for failures while running).

use clap::Parser;
use duffsweep::app::cli::Cli;
use duffsweep::error::Error;
use std::process::ExitCode;

/// Keeps the Vulkan drivers' Wayland code quiet where there is no window system (a batch job,
/// a container, an ssh shell): with neither `WAYLAND_DISPLAY` nor `WAYLAND_SOCKET` nor a usable
/// `XDG_RUNTIME_DIR`, libwayland prints `error: XDG_RUNTIME_DIR is invalid or not set in the
/// environment.` twice whenever a Vulkan instance looks for adapters (lavapipe's does), though
/// nothing is wrong. There `WAYLAND_DISPLAY` is set to an absolute path that does not exist,
/// which libwayland tries without looking at `XDG_RUNTIME_DIR`, and fails quietly: there was no
/// display to find. First thing in `main`, before any thread starts (it sets a variable of the
/// process).
fn quiet_window_system() {
    let var = |k: &str| std::env::var_os(k);
    let runtime_dir_ok = var("XDG_RUNTIME_DIR").is_some_and(|d| {
        let d = std::path::Path::new(&d);
        d.is_absolute() && d.is_dir()
    });
    if var("WAYLAND_DISPLAY").is_none() && var("WAYLAND_SOCKET").is_none() && !runtime_dir_ok {
        std::env::set_var("WAYLAND_DISPLAY", "/nonexistent/duffsweep-no-window-system");
    }
}

fn main() -> ExitCode {
    quiet_window_system();
    duffsweep::output::exit_on_interrupt();
    let cli = Cli::parse();
    let res = duffsweep::app::run(&cli.command);
    match res {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A closed pipe (`duffsweep sweep | head`) is not an error.
            let broken_pipe = e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
                    || matches!(c.downcast_ref::<Error>(), Some(Error::Io { source, .. }) if source.kind() == std::io::ErrorKind::BrokenPipe)
                    || matches!(c.downcast_ref::<Error>(), Some(Error::Csv(ce)) if matches!(ce.kind(), csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::BrokenPipe))
            });
            if broken_pipe {
                return ExitCode::SUCCESS;
            }
            let usage = e
                .downcast_ref::<Error>()
                .map(|x| x.is_usage())
                .unwrap_or(false);
            let mut msg = format!("error: {e}");
            // A cause already in the message (an I/O error's source) is not repeated.
            for c in e.chain().skip(1) {
                let c = c.to_string();
                if !msg.contains(&c) {
                    msg.push_str(&format!(": {c}"));
                }
            }
            duffsweep::note!("{msg}");
            if usage {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
