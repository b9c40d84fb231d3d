//! Rewrites the command-line reference of docs/cli.md (the block between its
//! `<!-- cli-help:begin -->` and `<!-- cli-help:end -->` markers) from the bench's clap
//! definition: every visible verb's `--help`. Run it after changing a flag; `tests/docs.rs` fails
//! until the page matches.
//!
//! ```sh
//! cargo run --release --example cli_reference -- docs/cli.md
//! ```

use qc_bench::cli::reference;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: cli_reference PAGE.md (the page with the cli-help block: docs/cli.md)");
        return ExitCode::from(2);
    };
    let path = std::path::Path::new(&path);
    match qc_bench::output::update_readme(path, reference::BLOCK, &reference::markdown()) {
        Ok(()) => {
            println!("{}: the cli-help block rewritten", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("cli_reference: error: {}", e.msg);
            ExitCode::from(e.code)
        }
    }
}
