//! The folder of a run's files: the `--out` folder the user named, a default one under `runs/`,
//! or a private temporary one (0700, an unpredictable name) removed when the run's report drops.

use qc_scenario::Scenario;
use std::path::{Path, PathBuf};

/// Where a run's files go. The resolved scenario the stages read and the log live here.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// Present for a temporary folder: removing it is this guard's drop.
    temporary: Option<tempfile::TempDir>,
}

impl RunDir {
    /// The folder `path`, created with its parents if missing; kept after the run.
    pub fn kept(path: &Path) -> Result<RunDir, String> {
        std::fs::create_dir_all(path)
            .map_err(|e| format!("{}: cannot create: {e}", path.display()))?;
        Ok(RunDir {
            path: path.to_path_buf(),
            temporary: None,
        })
    }

    /// A new private temporary folder whose name starts with `prefix`, removed on drop.
    pub fn temporary(prefix: &str) -> Result<RunDir, String> {
        let t = crate::private_tmp::dir(prefix)?;
        Ok(RunDir {
            path: t.path().to_path_buf(),
            temporary: Some(t),
        })
    }

    /// `out` when given (kept), else a temporary folder.
    pub fn out_or_temporary(out: Option<&Path>, prefix: &str) -> Result<RunDir, String> {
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
    pub fn write(&self, name: &str, text: &str) -> Result<PathBuf, String> {
        let p = self.path.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: cannot write: {e}", p.display()))?;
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
}
