//! The `autorig` command line: parse, run, map the error to an exit code. Each command lives in
//! its own module under `cli/`.

mod cli;

use clap::Parser;

fn main() {
    let result = cli::run(cli::Cli::parse());
    // Diagnostics and tests: the process's own peak resident memory (VmHWM), which a parent's
    // `wait4` cannot give exactly (a child's maximum includes the parent's memory at the fork).
    if let Some(f) = std::env::var_os("AUTORIG_PEAK_MEMORY_FILE") {
        if let Some(b) = autorig::pipeline::peak_memory_bytes() {
            let _ = std::fs::write(f, format!("{b}\n"));
        }
    }
    if let Err(e) = result {
        let code = e
            .downcast_ref::<autorig::Error>()
            .map_or(1, autorig::Error::exit_code);
        eprintln!("error: {e}");
        std::process::exit(code);
    }
}
