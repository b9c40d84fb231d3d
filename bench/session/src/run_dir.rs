//! The folder of a run's files: the `--out` folder the user named, a default one under `runs/`,
//! or a private temporary one (0700, an unpredictable name) removed when the run's report drops.

use qc_scenario::Scenario;
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

/// The lock file of a run folder in use (`flock`, advisory: it goes with the process that holds
/// it, however that process ends; the file stays, naming the last run that held it).
pub const LOCK_FILE: &str = ".qcbench.lock";

/// Why a run folder cannot be had.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunDirError {
    /// Another run writes into the folder now (it holds the folder's lock).
    #[error(
        "{}: the run folder is in use by another run ({holder}): two runs into one folder would \
         damage each other's log; wait for it to end or give another --out",
        dir.display()
    )]
    InUse { dir: PathBuf, holder: String },
    /// The folder or its lock file cannot be made.
    #[error("{0}")]
    Io(String),
}

impl From<RunDirError> for String {
    fn from(e: RunDirError) -> String {
        e.to_string()
    }
}

/// Where a run's files go. The resolved scenario the stages read and the log live here.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// Present for a temporary folder: removing it is this guard's drop.
    temporary: Option<tempfile::TempDir>,
    /// A kept folder's lock, held while this value lives (and so while the run does).
    _lock: Option<File>,
}

/// Takes the lock of the folder `dir` for this process, or names the run that holds it.
fn lock(dir: &Path) -> Result<File, RunDirError> {
    let path = dir.join(LOCK_FILE);
    let io = |e: std::io::Error| RunDirError::Io(format!("{}: cannot lock: {e}", path.display()));
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o644)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(&path)
        .map_err(io)?;
    if !f.metadata().map_err(io)?.is_file() {
        return Err(RunDirError::Io(format!(
            "{}: is not a regular file",
            path.display()
        )));
    }
    // SAFETY: flock on a descriptor this function owns; no memory is passed.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
            let mut text = String::new();
            let _ = f.read_to_string(&mut text);
            let holder = text.trim();
            return Err(RunDirError::InUse {
                dir: dir.to_path_buf(),
                holder: if holder.is_empty() {
                    "a process that has not named itself yet".into()
                } else {
                    holder.to_string()
                },
            });
        }
        return Err(io(e));
    }
    let me = format!(
        "pid {}, {}",
        std::process::id(),
        std::env::args().collect::<Vec<_>>().join(" ")
    );
    f.set_len(0).map_err(io)?;
    f.rewind().map_err(io)?;
    f.write_all(me.as_bytes()).map_err(io)?;
    Ok(f)
}

impl RunDir {
    /// The folder `path`, created with its parents if missing; kept after the run. The folder
    /// is locked while the value lives: a second run into it, from this process or another, is
    /// refused ([`RunDirError::InUse`], naming the run that holds it).
    pub fn kept(path: &Path) -> Result<RunDir, RunDirError> {
        std::fs::create_dir_all(path)
            .map_err(|e| RunDirError::Io(format!("{}: cannot create: {e}", path.display())))?;
        let lock = lock(path)?;
        Ok(RunDir {
            path: path.to_path_buf(),
            temporary: None,
            _lock: Some(lock),
        })
    }

    /// A new private temporary folder whose name starts with `prefix`, removed on drop.
    pub fn temporary(prefix: &str) -> Result<RunDir, RunDirError> {
        let t = crate::private_tmp::dir(prefix)?;
        Ok(RunDir {
            path: t.path().to_path_buf(),
            temporary: Some(t),
            _lock: None,
        })
    }

    /// `out` when given (kept), else a temporary folder.
    pub fn out_or_temporary(out: Option<&Path>, prefix: &str) -> Result<RunDir, RunDirError> {
        match out {
            Some(d) => RunDir::kept(d),
            None => RunDir::temporary(prefix),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the folder goes when the run is over.
    pub fn is_temporary(&self) -> bool {
        self.temporary.is_some()
    }

    /// Writes `text` to the file `name` of the folder and returns its path.
    pub fn write(&self, name: &str, text: &str) -> Result<PathBuf, RunDirError> {
        let p = self.path.join(name);
        std::fs::write(&p, text)
            .map_err(|e| RunDirError::Io(format!("{}: cannot write: {e}", p.display())))?;
        Ok(p)
    }
}

/// The default folder of a recorded run: `runs/NAME-seedS-YYYYmmdd-HHMMSS` (UTC).
pub fn default_out_dir(scn: &Scenario) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (date, s) = (civil_date(secs / 86_400), secs % 86_400);
    PathBuf::from("runs").join(format!(
        "{}-seed{}-{date}-{:02}{:02}{:02}",
        scn.name,
        scn.seed,
        s / 3600,
        (s / 60) % 60,
        s % 60
    ))
}

/// `YYYYmmdd` of the day `days` after 1970-01-01 (Howard Hinnant's civil-from-days).
fn civil_date(days: u64) -> String {
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}{month:02}{day:02}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_of_known_days() {
        assert_eq!(civil_date(0), "19700101");
        assert_eq!(civil_date(11_016), "20000229");
        assert_eq!(civil_date(11_017), "20000301");
        // 2026-12-17
        assert_eq!(civil_date(20_804), "20261217");
    }

    #[test]
    fn a_temporary_folder_goes_with_its_guard_and_a_kept_one_stays() {
        let t = RunDir::temporary("qcbench-rundir-").unwrap();
        let p = t.path().to_path_buf();
        assert!(t.is_temporary());
        t.write("x.toml", "a = 1").unwrap();
        drop(t);
        assert!(!p.exists());
        let base = RunDir::temporary("qcbench-rundir-").unwrap();
        let kept_path = base.path().join("a/b");
        let kept = RunDir::kept(&kept_path).unwrap();
        assert!(!kept.is_temporary());
        drop(kept);
        assert!(kept_path.is_dir());
    }

    #[test]
    fn a_kept_folder_is_locked_while_its_run_lives() {
        let base = RunDir::temporary("qcbench-rundir-").unwrap();
        let p = base.path().join("out");
        let first = RunDir::kept(&p).unwrap();
        match RunDir::kept(&p) {
            Err(RunDirError::InUse { dir, holder }) => {
                assert_eq!(dir, p);
                assert!(
                    holder.starts_with(&format!("pid {}", std::process::id())),
                    "{holder}"
                );
            }
            other => panic!("a second run into a folder in use: {other:?}"),
        }
        drop(first);
        RunDir::kept(&p).expect("free again once the first run is over");
    }
}
