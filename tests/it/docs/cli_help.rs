//! docs/cli.md's reference section is every visible verb's `--help`, exactly: the block between
//! its `<!-- cli-help:begin -->` and `<!-- cli-help:end -->` markers is what
//! `qc_cli::reference::markdown()` renders from the clap definition, and that rendering is
//! what the `bench` binary prints. A flag added, renamed or re-documented without regenerating
//! the page fails here; `QCB_BLESS=1` makes the test rewrite the block instead
//! (`QCB_BLESS=1 cargo test --profile ci --test it -- docs::cli_help`).

use super::root;
use clap::CommandFactory;
use qc_cli::reference;

const PAGE: &str = "docs/cli.md";

fn block(text: &str) -> Option<&str> {
    let begin = format!("<!-- {}:begin -->", reference::BLOCK);
    let end = format!("<!-- {}:end -->", reference::BLOCK);
    let b = text.find(&begin)?;
    let e = text[b..].find(&end)? + b + end.len();
    Some(&text[b..e])
}

/// Whether the page `text` holds exactly the block `generated`; else what differs.
fn check(text: &str, generated: &str) -> Result<(), String> {
    let committed = block(text).ok_or("no cli-help block")?;
    if committed == generated {
        return Ok(());
    }
    let at = committed
        .lines()
        .zip(generated.lines())
        .position(|(a, b)| a != b);
    Err(match at {
        Some(i) => format!(
            "first difference at line {} of the block:\n  page: {:?}\n  code: {:?}",
            i + 1,
            committed.lines().nth(i).unwrap_or(""),
            generated.lines().nth(i).unwrap_or("")
        ),
        None => "one block is a prefix of the other".into(),
    })
}

#[test]
fn the_cli_page_holds_every_verbs_help_as_generated() {
    let path = root().join(PAGE);
    if std::env::var_os("QCB_BLESS").is_some() {
        let block = reference::markdown();
        qc_analysis::output::update_readme(&path, reference::BLOCK, &block).unwrap();
    }
    let text = std::fs::read_to_string(&path).unwrap();
    if let Err(why) = check(&text, &reference::markdown()) {
        panic!(
            "{PAGE} is not the bench's --help ({why}); regenerate it with \
             `QCB_BLESS=1 cargo test --profile ci --test it -- docs::cli_help`"
        );
    }
}

/// A flag added to a verb without regenerating the page is a difference.
#[test]
fn a_flag_added_to_the_code_fails_the_check() {
    let text = std::fs::read_to_string(root().join(PAGE)).unwrap();
    let with_flag = qc_cli::Cli::command().mut_subcommand("run", |c| {
        c.arg(
            clap::Arg::new("brand-new")
                .long("brand-new")
                .action(clap::ArgAction::SetTrue)
                .help("A flag the page does not know."),
        )
    });
    let generated = reference::markdown_of(with_flag);
    assert!(
        generated.contains("--brand-new"),
        "the rendering shows the new flag"
    );
    assert!(
        check(&text, &generated).is_err(),
        "the page without it must fail the check"
    );
}

/// The rendering is the binary's own `--help`: what the page shows is what a user sees.
#[test]
fn the_rendered_help_is_what_the_binary_prints() {
    let verbs = reference::verbs();
    assert!(verbs.len() >= 10, "{verbs:?}");
    assert!(
        !verbs.iter().any(|v| v == "stage" || v == "load-worker"),
        "hidden verbs are left out: {verbs:?}"
    );
    for verb in verbs {
        let out = crate::common::bench()
            .args([&verb, "--help"])
            .output()
            .unwrap();
        assert!(out.status.success(), "bench {verb} --help failed");
        let printed = String::from_utf8(out.stdout).unwrap();
        let rendered = reference::verb_help(&verb).unwrap();
        assert_eq!(
            reference::without_trailing_spaces(&printed),
            reference::without_trailing_spaces(&rendered),
            "bench {verb} --help"
        );
    }
}
