//! The `facefuse` command line tool.

mod cli;
mod commands;

use std::process::ExitCode;

use clap::Parser as _;
use facefuse::{io, viewer};

use commands::{bench, eval, export, import, inspect, landmarks, synth, train, view};

fn main() -> ExitCode {
    quiet_mesa_runtime_dir();
    io::quiet_decoder_panics();
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    on_interrupt();
    let cli = cli::Cli::parse();
    let result = match cli.command {
        Some(cli::Command::Synth(args)) => synth::run(args),
        Some(cli::Command::Import(args)) => import::run(args),
        Some(cli::Command::Train(args)) => train::run(args),
        Some(cli::Command::Inspect(args)) => inspect::run(args),
        Some(cli::Command::Landmarks(args)) => landmarks::run(&args),
        Some(cli::Command::Export(args)) => export::run(*args),
        Some(cli::Command::Bench(args)) => bench::run(args),
        Some(cli::Command::Eval(args)) => eval::run(&args),
        Some(cli::Command::View(args)) => {
            landmarks::for_viewer(*args).and_then(|o| view::run(&o, viewer::Mode::View))
        }
        Some(cli::Command::Demo(args)) => {
            landmarks::for_viewer(args.view).and_then(|o| view::run(&o, viewer::Mode::Demo))
        }
        // `facefuse` alone: the viewer with its defaults.
        None if viewer::has_display() => {
            view::run(&viewer::ViewOptions::default(), viewer::Mode::View)
        }
        None => {
            eprintln!("{}", viewer::headless_hint());
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", commands::message(&e));
            ExitCode::FAILURE
        }
    }
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on every device
/// creation when the variable is missing (headless machines, CI), which reads like a failure of
/// ours. Point it at a private folder of our own in that case.
fn quiet_mesa_runtime_dir() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("facefuse-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        }
        // SAFETY: called first thing in main, before any thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

/// On SIGINT or SIGTERM (Ctrl-C; a scheduler's or a container's stop), the staging folders and
/// temporary files this run is writing are removed (`io::OnInterrupt`), what was registered is
/// said, after "interrupted: " ("nothing written to DIR" for a staged folder), and the process
/// exits 130 or 143 (128 + the signal, as a shell reports it); a second signal exits at once. A
/// run stopped by SIGKILL leaves its staging folder, which the next run into the same folder
/// removes (`io::StagedDir::new`).
fn on_interrupt() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return; // the default handling stays
    };
    std::thread::spawn(move || {
        let mut stopping = false;
        for signal in signals.forever() {
            if stopping {
                std::process::exit(128 + signal);
            }
            stopping = true;
            std::thread::spawn(move || {
                let said = io::abandon_staging();
                for line in &said {
                    eprintln!("interrupted: {line}");
                }
                if said.is_empty() {
                    eprintln!("interrupted");
                }
                std::process::exit(128 + signal);
            });
        }
    });
}
