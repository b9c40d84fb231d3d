//! The command-line reference of docs/cli.md: every visible verb's `--help`, rendered from the
//! clap definition (the text that `--help` of each verb prints), between the page's
//! `<!-- cli-help:begin -->` and `<!-- cli-help:end -->` markers. `tests/it/docs/cli_help.rs`
//! checks that the page holds exactly this block, and rewrites it with `QCB_BLESS=1`.

use super::Cli;
use clap::CommandFactory;

/// The name of the page's generated block (`<!-- cli-help:begin -->` ... `:end -->`).
pub const BLOCK: &str = "cli-help";

/// The visible verbs, in the order `bench --help` lists them.
pub fn verbs() -> Vec<String> {
    visible_verbs(&Cli::command())
}

/// The long help of one verb, as `bench VERB --help` prints it (plain text, no styles).
pub fn verb_help(verb: &str) -> Option<String> {
    help_of(Cli::command(), verb)
}

/// The generated block of the bench's command line (see [`markdown_of`]).
pub fn markdown() -> String {
    markdown_of(Cli::command())
}

fn visible_verbs(cmd: &clap::Command) -> Vec<String> {
    cmd.get_subcommands()
        .filter(|c| !c.is_hide_set())
        .map(|c| c.get_name().to_string())
        .collect()
}

/// What `bench VERB --help` prints: clap's own answer to that command line (it picks the long or
/// the compact form as the binary does).
fn help_of(mut cmd: clap::Command, verb: &str) -> Option<String> {
    cmd.find_subcommand(verb)?;
    let err = cmd
        .try_get_matches_from_mut(["bench", verb, "--help"])
        .err()?;
    (err.kind() == clap::error::ErrorKind::DisplayHelp).then(|| err.render().to_string())
}

/// `text` without the spaces clap leaves at the ends of its lines (an editor would strip them
/// from the page), and without its trailing blank lines.
pub fn without_trailing_spaces(text: &str) -> String {
    let lines: Vec<&str> = text.lines().map(str::trim_end).collect();
    lines.join("\n").trim_end().to_string()
}

/// The generated block of a command line `cmd`: one `### bench VERB` heading and a `text` fence
/// of its help per visible verb, markers included.
pub fn markdown_of(cmd: clap::Command) -> String {
    let mut out = format!(
        "<!-- {BLOCK}:begin -->\n<!-- generated from the command-line definition by \
         `QCB_BLESS=1 cargo test --profile ci --test it -- docs::cli_help`; do not edit by hand -->\n"
    );
    for verb in visible_verbs(&cmd) {
        let help = help_of(cmd.clone(), &verb).expect("a listed verb has a help");
        out.push_str(&format!(
            "\n### bench {verb}\n\n```text\n{}\n```\n",
            without_trailing_spaces(&help)
        ));
    }
    out.push_str(&format!("<!-- {BLOCK}:end -->"));
    out
}
