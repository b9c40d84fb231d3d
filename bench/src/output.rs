//! Writing the files a verb produces: a whole file, or a marked block of a README
//! (`<!-- NAME:begin -->` ... `<!-- NAME:end -->`) that a verb regenerates.

use crate::error::CliError;

/// Writes a file via a temporary name and a rename, so that a reader never sees half a file.
pub fn write_file(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    let tmp = path.with_extension("tmp~");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| CliError::run(format!("{}: cannot write: {e}", path.display())))
}

/// Writes a file as [`write_file`] does, creating its folder first.
pub fn write_file_and_folder(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| CliError::run(format!("{}: cannot create: {e}", dir.display())))?;
    }
    write_file(path, text)
}

/// Appends text to a file (created if missing), e.g. GitHub Actions' `$GITHUB_STEP_SUMMARY`.
pub fn append_file(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    use std::io::Write;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| CliError::run(format!("{}: cannot append: {e}", path.display())))
}

/// Replaces the results block of a README.
pub fn replace_readme_block(readme: &str, block: &str) -> Option<String> {
    replace_marked_block(readme, "results", block)
}

/// Replaces `<!-- NAME:begin --> ... <!-- NAME:end -->` (markers included) by `block`.
pub fn replace_marked_block(text: &str, name: &str, block: &str) -> Option<String> {
    let begin = format!("<!-- {name}:begin -->");
    let end = format!("<!-- {name}:end -->");
    let b = text.find(&begin)?;
    let e = text[b..].find(&end)? + b + end.len();
    Some(format!("{}{}{}", &text[..b], block, &text[e..]))
}

/// Replaces the `NAME` block of the README file at `path` by `block` (see
/// [`replace_marked_block`]); a missing file or block is an input error naming the file.
pub fn update_readme(path: &std::path::Path, name: &str, block: &str) -> Result<(), CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::input(format!("{}: cannot read: {e}", path.display())))?;
    let new = replace_marked_block(&text, name, block).ok_or_else(|| {
        CliError::input(format!(
            "{}: no <!-- {name}:begin --> ... <!-- {name}:end --> block",
            path.display()
        ))
    })?;
    write_file(path, &new)
}
