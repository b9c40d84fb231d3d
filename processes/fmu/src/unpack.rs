//! The FMU's archive unpacked into a private folder of its own, within limits: a bounded number
//! of entries and of bytes (counted as written), every entry inside the folder, no symbolic
//! link. Also the binaries it holds, for an error that names them.

use crate::error::{ArchiveError, Problem};
use qc_runtime::stage::ENV_STAGE_TMP;
use std::path::{Path, PathBuf};

/// The most bytes an FMU may unpack to: an FMU that claims more (or writes more than it
/// claims) is refused before it fills the disk.
pub const MAX_UNPACKED_BYTES: u64 = 256 << 20;
/// The most entries (files and folders) an FMU's archive may hold.
pub const MAX_ENTRIES: usize = 10_000;

/// A new private folder (mode 0700, a name nobody can predict, never one that exists) for the
/// FMU, in `$QCB_STAGE_TMP` when the bench gives one, else in the system's temporary folder;
/// removed when the stage ends.
pub(crate) fn unpack_folder() -> Result<tempfile::TempDir, Problem> {
    let base = std::env::var_os(ENV_STAGE_TMP).map_or_else(std::env::temp_dir, PathBuf::from);
    unpack_folder_in(&base)
}

fn unpack_folder_in(base: &Path) -> Result<tempfile::TempDir, Problem> {
    tempfile::Builder::new()
        .prefix("qcb-fmu-")
        // Owner only, whatever the umask (tempfile's own default follows the umask).
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700))
        .tempdir_in(base)
        .map_err(|error| Problem::PrivateFolder {
            base: base.to_path_buf(),
            error,
        })
}

/// How much an FMU may unpack to.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    bytes: u64,
    entries: usize,
}

pub(crate) const LIMITS: Limits = Limits {
    bytes: MAX_UNPACKED_BYTES,
    entries: MAX_ENTRIES,
};

/// Unzips the FMU into `dir` (at most `lim`: entries, and bytes counted as written; every
/// entry's path inside `dir`, no symbolic link); returns its model description text.
pub(crate) fn unpack(path: &Path, dir: &Path, lim: Limits) -> Result<String, ArchiveError> {
    let f = std::fs::File::open(path).map_err(ArchiveError::Open)?;
    let mut zip = zip::ZipArchive::new(f).map_err(ArchiveError::NotZip)?;
    if zip.index_for_name("modelDescription.xml").is_none() {
        return Err(ArchiveError::NoModelDescription);
    }
    if zip.len() > lim.entries {
        return Err(ArchiveError::TooManyEntries {
            entries: zip.len(),
            max: lim.entries,
        });
    }
    let mut left = lim.bytes;
    for i in 0..zip.len() {
        let entry_error = |error| ArchiveError::Entry { index: i, error };
        let mut entry = zip.by_index(i).map_err(entry_error)?;
        let name = entry.name().map_err(entry_error)?.into_owned();
        let Some(rel) = entry.enclosed_name() else {
            return Err(ArchiveError::Outside(name));
        };
        let to = dir.join(rel);
        if entry.is_symlink() {
            return Err(ArchiveError::Symlink(name));
        }
        let mkdir = |d: &Path| {
            std::fs::create_dir_all(d).map_err(|error| ArchiveError::Create {
                path: d.to_path_buf(),
                error,
            })
        };
        if entry.is_dir() {
            mkdir(&to)?;
            continue;
        }
        if entry.size() > left {
            return Err(too_big(lim));
        }
        if let Some(parent) = to.parent() {
            mkdir(parent)?;
        }
        let mut out = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&to)
            .map_err(|error| ArchiveError::Create {
                path: to.clone(),
                error,
            })?;
        // The declared size can lie: count what is written, one byte past the budget at most.
        let wrote = std::io::copy(&mut std::io::Read::take(&mut entry, left + 1), &mut out)
            .map_err(|error| ArchiveError::Write {
                name: name.clone(),
                error,
            })?;
        if wrote > left {
            return Err(too_big(lim));
        }
        left -= wrote;
    }
    std::fs::read_to_string(dir.join("modelDescription.xml"))
        .map_err(ArchiveError::ReadModelDescription)
}

fn too_big(lim: Limits) -> ArchiveError {
    ArchiveError::TooBig { max: lim.bytes }
}

/// The binaries the archive holds, for an error message ("linux32/m.so, win64/m.dll", or "none").
pub(crate) fn binaries_listing(dir: &Path) -> String {
    let mut found = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir.join("binaries")) {
        for p in rd.flatten() {
            if let Ok(files) = std::fs::read_dir(p.path()) {
                for f in files.flatten() {
                    found.push(format!(
                        "{}/{}",
                        p.file_name().to_string_lossy(),
                        f.file_name().to_string_lossy()
                    ));
                }
            }
        }
    }
    found.sort();
    if found.is_empty() {
        "none".into()
    } else {
        found.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;
    use std::os::unix::fs::PermissionsExt;

    /// A zip at `dir/name` with modelDescription.xml and `files` (name, bytes).
    fn zip_of(dir: &Path, name: &str, files: &[(String, Vec<u8>)]) -> PathBuf {
        let p = dir.join(name);
        let mut z = zip::ZipWriter::new(std::fs::File::create(&p).unwrap());
        let opts = zip::write::SimpleFileOptions::default();
        z.start_file("modelDescription.xml", opts).unwrap();
        z.write_all(b"<fmiModelDescription/>").unwrap();
        for (n, b) in files {
            z.start_file(n.as_str(), opts).unwrap();
            z.write_all(b).unwrap();
        }
        z.finish().unwrap();
        p
    }

    const SMALL: Limits = Limits {
        bytes: 1000,
        entries: 5,
    };

    #[test]
    fn an_fmu_that_unpacks_past_the_size_cap_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let ok = zip_of(t.path(), "ok.fmu", &[("a.bin".into(), vec![0; 900])]);
        let out = unpack_folder_in(t.path()).unwrap();
        assert_eq!(
            unpack(&ok, out.path(), SMALL).unwrap(),
            "<fmiModelDescription/>"
        );
        // 1001 bytes in two files (zeros: a few bytes compressed).
        let big = zip_of(
            t.path(),
            "big.fmu",
            &[
                ("a.bin".into(), vec![0; 600]),
                ("b.bin".into(), vec![0; 379]),
            ],
        );
        let out = unpack_folder_in(t.path()).unwrap();
        let e = unpack(&big, out.path(), SMALL).unwrap_err().to_string();
        assert!(e.contains("more than 1000 bytes"), "{e}");
        assert_eq!(MAX_UNPACKED_BYTES, 256 << 20);
    }

    #[test]
    fn an_fmu_of_too_many_entries_is_refused() {
        let t = tempfile::tempdir().unwrap();
        let files: Vec<_> = (0..5).map(|i| (format!("f{i}"), vec![1u8])).collect();
        let many = zip_of(t.path(), "many.fmu", &files);
        let out = unpack_folder_in(t.path()).unwrap();
        let e = unpack(&many, out.path(), SMALL).unwrap_err().to_string();
        assert!(e.contains("6 entries, more than the 5"), "{e}");
        assert_eq!(MAX_ENTRIES, 10_000);
    }

    #[test]
    fn the_unpack_folder_is_private_new_and_removed() {
        let t = tempfile::tempdir().unwrap();
        // What another user could have planted at the old, predictable name.
        let planted = t.path().join(format!("qcb-fmu-run-{}", std::process::id()));
        std::fs::create_dir(&planted).unwrap();
        let a = unpack_folder_in(t.path()).unwrap();
        let b = unpack_folder_in(t.path()).unwrap();
        assert_ne!(a.path(), b.path());
        assert_ne!(a.path(), planted.as_path());
        let mode = std::fs::metadata(a.path()).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "{mode:o}");
        let gone = a.path().to_path_buf();
        drop(a);
        assert!(!gone.exists());
    }
}
