//! Reading scenario files from disk: the only place where a scenario touches the file system.

use qc_scenario::road::FileError;
use qc_scenario::{Scenario, ScenarioError};
use std::path::Path;

/// A scenario as loaded: the parsed value, the text as given, and the resolved TOML.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub scenario: Scenario,
    pub given: String,
    pub resolved: String,
    pub origin: String,
}

/// The largest scenario file the bench reads (the longest shipped one is a few KiB): a file
/// beyond it (`bench run /dev/zero`) is refused after reading one byte more, not read into
/// memory until the machine runs out.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;

/// Why a scenario file's text cannot be had.
#[derive(Debug, thiserror::Error)]
pub enum TextError {
    /// Not a regular file, or it cannot be read.
    #[error(transparent)]
    File(#[from] FileError),
    #[error("the scenario file is larger than {} MiB: not a scenario", MAX_SCENARIO_BYTES >> 20)]
    TooLarge,
    #[error("the scenario file is not UTF-8 text: {0}")]
    NotUtf8(std::string::FromUtf8Error),
}

/// The text of a scenario file, at most [`MAX_SCENARIO_BYTES`] of UTF-8.
pub fn read_text(path: &Path) -> Result<String, TextError> {
    use std::io::Read;
    let file = qc_scenario::road::open_regular(path, "scenario file")?;
    let mut bytes = Vec::new();
    file.take(MAX_SCENARIO_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| FileError::Read {
            what: "scenario file",
            source,
        })?;
    if bytes.len() as u64 > MAX_SCENARIO_BYTES {
        return Err(TextError::TooLarge);
    }
    String::from_utf8(bytes).map_err(TextError::NotUtf8)
}

/// Reads, parses, applies `--set` overrides and validates. Every error is one line that names
/// the file (and the key).
pub fn load(path: &Path, sets: &[String]) -> Result<Loaded, ScenarioError> {
    let origin = path.display().to_string();
    let given = read_text(path).map_err(|e| ScenarioError {
        origin: origin.clone(),
        key: String::new(),
        msg: e.to_string(),
    })?;
    let mut scenario = Scenario::from_toml_with_sets(&given, sets, &origin)?;
    // A measured road's file resolves against the scenario's folder.
    scenario.load_road_file(path.parent().unwrap_or(Path::new("")))?;
    if scenario.name.is_empty() {
        scenario.name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        qc_scenario::check_name(
            &origin,
            "the file's name (the scenario's name)",
            &scenario.name,
        )?;
    }
    let resolved = scenario.to_toml_string();
    Ok(Loaded {
        scenario,
        given,
        resolved,
        origin,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue #25: `bench run /dev/zero` read without a limit (860 MB in 4 s). A file beyond
    /// the cap is an error naming it, after reading one byte more than the cap; a shipped
    /// scenario is read as before.
    #[test]
    fn a_scenario_file_beyond_the_cap_is_refused_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.toml");
        std::fs::write(&big, vec![b'#'; (MAX_SCENARIO_BYTES + 10) as usize]).unwrap();
        let e = load(&big, &[]).unwrap_err();
        assert!(
            e.to_string()
                .contains("the scenario file is larger than 1 MiB"),
            "{e}"
        );
        // Issue 35: a FIFO blocked for ever; anything but a regular file is refused at once.
        let fifo = dir.path().join("fifo.toml");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo on a NUL-terminated path in a private folder.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = load(&fifo, &[]).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("the scenario file is a FIFO, not a regular file"),
            "{e}"
        );
        let e = load(Path::new("/dev/zero"), &[]).unwrap_err();
        assert!(e.to_string().contains("a character device"), "{e}");
        let e = load(dir.path(), &[]).unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
        // The same for a measured road's file.
        let scn = dir.path().join("road.toml");
        std::fs::write(&scn, "[road]\nmodel = \"profile\"\nfile = \"fifo.toml\"\n").unwrap();
        let e = load(&scn, &[]).unwrap_err();
        assert!(e.to_string().contains("the road file is a FIFO"), "{e}");
        let shipped =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/osmc_road_b.toml");
        load(&shipped, &[]).unwrap();
    }
}
