//! Writing the files a verb produces: a whole file, or a marked block of a README
//! (`<!-- NAME:begin -->` ... `<!-- NAME:end -->`) that a verb regenerates.

use std::path::{Path, PathBuf};

/// Why a file of a verb could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// A file the verb was told to update cannot be read: the input is at fault.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file the verb was told to update has no block of that name: the input is at fault.
    #[error("{}: no <!-- {name}:begin --> ... <!-- {name}:end --> block", path.display())]
    NoBlock { path: PathBuf, name: String },
    /// A file or folder could not be written.
    #[error("{}: cannot {what}: {source}", path.display())]
    Write {
        path: PathBuf,
        what: &'static str,
        source: std::io::Error,
    },
}

impl OutputError {
    /// Whether the input (a file the user named) is at fault, rather than the writing.
    pub fn is_input(&self) -> bool {
        !matches!(self, OutputError::Write { .. })
    }
}

fn write_failed(path: &Path, what: &'static str) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.to_path_buf();
    move |source| OutputError::Write { path, what, source }
}

/// Writes a file via a temporary name and a rename, so that a reader never sees half a file.
pub fn write_file(path: &Path, text: &str) -> Result<(), OutputError> {
    let tmp = path.with_extension("tmp~");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(write_failed(path, "write"))
}

/// Writes a file as [`write_file`] does, creating its folder first.
pub fn write_file_and_folder(path: &Path, text: &str) -> Result<(), OutputError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(write_failed(dir, "create"))?;
    }
    write_file(path, text)
}

/// Appends text to a file (created if missing), e.g. GitHub Actions' `$GITHUB_STEP_SUMMARY`.
pub fn append_file(path: &Path, text: &str) -> Result<(), OutputError> {
    use std::io::Write;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(write_failed(path, "append"))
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
pub fn update_readme(path: &Path, name: &str, block: &str) -> Result<(), OutputError> {
    let text = std::fs::read_to_string(path).map_err(|source| OutputError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let new = replace_marked_block(&text, name, block).ok_or_else(|| OutputError::NoBlock {
        path: path.to_path_buf(),
        name: name.to_string(),
    })?;
    write_file(path, &new)
}
