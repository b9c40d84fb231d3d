//! The bench's temporary folders: made by `tempfile`, so each is new (never one that exists),
//! private (mode 0700) and of a name nobody can predict, and removed when its guard drops, on
//! every path. Nothing the bench reads back or hands to a stage lives at a guessable path of
//! the shared temporary folder.

/// A new private folder in the system's temporary folder, its name starting with `prefix`.
pub fn dir(prefix: &str) -> Result<tempfile::TempDir, crate::RunDirError> {
    tempfile::Builder::new()
        .prefix(prefix)
        // Owner only, whatever the umask (tempfile's own default follows the umask).
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700))
        .tempdir()
        .map_err(|e| {
            crate::RunDirError::Io(format!(
                "cannot create a private folder in {}: {e}",
                std::env::temp_dir().display()
            ))
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_private_folder_is_new_0700_unpredictable_and_removed() {
        // What another user could plant at the old name, `qcbench-<pid>`.
        let planted = std::env::temp_dir().join(format!("qcbench-{}", std::process::id()));
        let a = dir("qcbench-").unwrap();
        let b = dir("qcbench-").unwrap();
        assert_ne!(a.path(), planted.as_path());
        assert_ne!(a.path(), b.path());
        let mode = std::fs::metadata(a.path()).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "{mode:o}");
        let p = a.path().to_path_buf();
        drop(a);
        assert!(!p.exists());
    }
}
