//! Shared-memory hygiene: quiet iceoryx2 logging, removal of the stale resources of dead nodes
//! of our own runs, and the end-of-run cleanup that leaves no file of the run behind.
//!
//! Only files of the run's own prefix (`qcb_<id>_`, see [`crate::names`]) in /dev/shm and the
//! run's own root directory are ever touched; nothing is deleted by a broad pattern.

use crate::names::{validate_run_id, RunNames};
use crate::RuntimeError;
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use std::fs;
use std::io::Write;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// Where POSIX shared memory lives.
pub const SHM_DIR: &str = "/dev/shm";

/// Sets the iceoryx2 log level to Error (or `$IOX2_LOG_LEVEL`), so that the "No config file was
/// loaded" warning and other start-up noise is gone. The config itself is always given in code.
pub fn quiet_iceoryx2_logging() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Creates the run's root directory (owner and group may read; nobody else may write) and the
/// owner file that tells other benches that the run is alive.
pub fn prepare_run_root(names: &RunNames) -> Result<(), RuntimeError> {
    fs::DirBuilder::new()
        .recursive(true)
        .mode(0o750)
        .create(&names.root)
        .map_err(|e| {
            RuntimeError::Files(format!(
                "cannot create the iceoryx2 root {}: {e}",
                names.root.display()
            ))
        })?;
    let owner = owner_file(names);
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&owner)
        .map_err(|e| RuntimeError::Files(format!("cannot create {}: {e}", owner.display())))?;
    let pid = std::process::id();
    writeln!(f, "{pid} {}", process_start_time(pid).unwrap_or(0))
        .map_err(|e| RuntimeError::Files(format!("{}: {e}", owner.display())))?;
    Ok(())
}

fn owner_file(names: &RunNames) -> PathBuf {
    names.root.join(format!("{}owner", names.prefix))
}

/// Start time of a process (field 22 of /proc/PID/stat), to tell a live owner from a reused pid.
fn process_start_time(pid: u32) -> Option<u64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = stat.rsplit_once(')')?.1;
    after.split_whitespace().nth(19)?.parse().ok()
}

/// True when the run's owner file names a live process.
fn owner_alive(names: &RunNames) -> Option<bool> {
    let text = fs::read_to_string(owner_file(names)).ok()?;
    let mut it = text.split_whitespace();
    let pid: u32 = it.next()?.parse().ok()?;
    let start: u64 = it.next()?.parse().ok()?;
    Some(process_start_time(pid) == Some(start))
}

/// What a dead-node cleanup did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCensus {
    pub alive: usize,
    pub dead_removed: usize,
    pub dead_failed: usize,
    pub other: usize,
}

/// Lists the nodes of the run (its prefix and root only) and removes the stale resources of the
/// dead ones (`NodeState::Dead` -> `try_remove_stale_resources`).
pub fn remove_dead_nodes(cfg: &Config) -> NodeCensus {
    let mut census = NodeCensus::default();
    let _ = Node::<ipc::Service>::list(cfg, |state| {
        match state {
            NodeState::Alive(_) => census.alive += 1,
            NodeState::Dead(view) => match view.try_remove_stale_resources() {
                Ok(()) => census.dead_removed += 1,
                Err(_) => census.dead_failed += 1,
            },
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => census.other += 1,
        }
        CallbackProgression::Continue
    });
    census
}

/// Files of the run left in /dev/shm (by its prefix) and under its root, sorted.
pub fn leftover_files(names: &RunNames) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = fs::read_dir(SHM_DIR) {
        for e in rd.flatten() {
            if e.file_name()
                .to_str()
                .is_some_and(|n| n.starts_with(&names.prefix))
            {
                out.push(e.path());
            }
        }
    }
    if names.root.exists() {
        walk(&names.root, &mut out);
        out.push(names.root.clone());
    }
    out.sort();
    out
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    if let Ok(rd) = fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                walk(&p, out);
            }
            out.push(p);
        }
    }
}

/// Makes the run's iceoryx2 global management segment owner-only. iceoryx2 0.10 creates this one
/// file (`/dev/shm/<prefix>..._node.<version>.global_mgmt`, the node-id counter) with global
/// access (0666); every other file it creates is owner-only. All our processes run as the same
/// user, so 0600 takes nothing away from them. Call right after the first node of the run.
pub fn restrict_global_mgmt(names: &RunNames) -> Result<usize, RuntimeError> {
    let mut n = 0;
    for p in shm_files(names) {
        if p.to_str().is_some_and(|s| s.ends_with(".global_mgmt")) {
            fs::set_permissions(&p, fs::Permissions::from_mode(0o600))
                .map_err(|e| RuntimeError::Files(format!("chmod {}: {e}", p.display())))?;
            n += 1;
        }
    }
    Ok(n)
}

fn shm_files(names: &RunNames) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = fs::read_dir(SHM_DIR) {
        for e in rd.flatten() {
            if e.file_name()
                .to_str()
                .is_some_and(|n| n.starts_with(&names.prefix))
            {
                out.push(e.path());
            }
        }
    }
    out
}

/// The result of [`finish_run`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Cleanup {
    pub census: NodeCensus,
    /// Files that iceoryx2's own cleanup did not remove and that were removed here (by their
    /// exact path, all of the run's prefix or under its root); empty when all went well.
    pub swept: Vec<PathBuf>,
    /// Files that could not be removed.
    pub left: Vec<PathBuf>,
}

/// Ends a run's life on disk. Call when no process of the run is alive any more (the bench calls
/// it after every child is reaped and its own ports and node are dropped): removes the stale
/// resources of dead nodes, the global management segment, the owner file and the directories;
/// then removes, one exact path at a time, whatever of the run's own is still there (and says so).
pub fn finish_run(names: &RunNames) -> Cleanup {
    let mut out = Cleanup::default();
    if let Ok(cfg) = names.iox_config() {
        out.census = remove_dead_nodes(&cfg);
    }
    if out.census.alive > 0 {
        // Someone still uses the run: leave everything in place.
        out.left = leftover_files(names);
        return out;
    }
    for p in shm_files(names) {
        if p.to_str().is_some_and(|s| s.ends_with(".global_mgmt")) {
            let _ = fs::remove_file(&p);
        }
    }
    let _ = fs::remove_file(owner_file(names));
    for d in ["nodes", "services"] {
        let _ = fs::remove_dir(names.root.join(d));
    }
    let _ = fs::remove_dir(&names.root);
    // Anything else is a leftover: remove it path by path (deepest first), and report it.
    let rest = leftover_files(names);
    for p in rest.iter().rev() {
        let r = if p.is_dir() && !p.is_symlink() {
            fs::remove_dir(p)
        } else {
            fs::remove_file(p)
        };
        match r {
            Ok(()) => out.swept.push(p.clone()),
            Err(_) => out.left.push(p.clone()),
        }
    }
    out
}

/// At start-up: finds other runs under the base directory whose owner is dead (a bench that was
/// killed), removes the stale resources of their dead nodes and their files. A run whose owner is
/// alive, or that has a live node, or whose owner file is missing and that is younger than a
/// minute (it may be starting), is left alone. Returns the ids of the runs cleaned.
pub fn sweep_dead_runs(base: &Path, except: &str) -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(rd) = fs::read_dir(base) else {
        return cleaned;
    };
    for e in rd.flatten() {
        let Some(id) = e.file_name().to_str().map(str::to_string) else {
            continue;
        };
        if id == except
            || validate_run_id(&id).is_err()
            || !e.file_type().map(|t| t.is_dir()).unwrap_or(false)
        {
            continue;
        }
        let Ok(names) = RunNames::with_base(&id, base.to_path_buf()) else {
            continue;
        };
        match owner_alive(&names) {
            Some(true) => continue,
            Some(false) => {}
            None => {
                let young = e
                    .metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| SystemTime::now().duration_since(t).ok())
                    .is_none_or(|age| age < Duration::from_secs(60));
                if young {
                    continue;
                }
            }
        }
        let c = finish_run(&names);
        if c.census.alive == 0 {
            cleaned.push(id);
        }
    }
    cleaned
}

/// The name prefix of the stages' private temporary folder of a multi-process run
/// (`$TMPDIR/qcb-stages-XXXXXX`, made by `tempfile`).
pub const STAGES_DIR_PREFIX: &str = "qcb-stages-";

/// The file in a stages' folder that names the bench owning it: "PID START" (its start time, so
/// that a reused pid is not taken for the owner).
pub const STAGES_DIR_OWNER: &str = ".qcb-owner";

/// Writes the owner file of a stages' folder this process made (see [`sweep_dead_stage_dirs`]).
pub fn write_stages_dir_owner(dir: &Path) -> Result<(), RuntimeError> {
    let path = dir.join(STAGES_DIR_OWNER);
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .map_err(|e| RuntimeError::Files(format!("cannot create {}: {e}", path.display())))?;
    let pid = std::process::id();
    writeln!(f, "{pid} {}", process_start_time(pid).unwrap_or(0))
        .map_err(|e| RuntimeError::Files(format!("{}: {e}", path.display())))
}

/// Whether `dir` is a stages' folder that provably belongs to a dead bench: a real folder (not
/// a link) named `qcb-stages-*`, of this user, private (0700), whose owner file (a regular file
/// of this user) names a process that is gone (dead, or its pid reused by a younger process).
/// A folder without an owner file, or of another user, is never taken for one.
fn stages_dir_of_dead_bench(dir: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    let named = dir
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with(STAGES_DIR_PREFIX));
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    let Ok(m) = fs::symlink_metadata(dir) else {
        return false;
    };
    if !(named && m.is_dir() && m.uid() == me && m.mode() & 0o777 == 0o700) {
        return false;
    }
    let owner = dir.join(STAGES_DIR_OWNER);
    let Ok(om) = fs::symlink_metadata(&owner) else {
        return false;
    };
    if !(om.is_file() && om.uid() == me) {
        return false;
    }
    let Ok(text) = fs::read_to_string(&owner) else {
        return false;
    };
    let mut it = text.split_whitespace();
    let (Some(Ok(pid)), Some(Ok(start))) = (
        it.next().map(str::parse::<u32>),
        it.next().map(str::parse::<u64>),
    ) else {
        return false;
    };
    process_start_time(pid) != Some(start)
}

/// At start-up: removes the stages' folders (`$TMPDIR/qcb-stages-*`) that benches which were
/// killed left behind, each one only when [`stages_dir_of_dead_bench`] proves it theirs; one
/// folder at a time, by its exact path, never by a pattern. Returns the folders removed.
pub fn sweep_dead_stage_dirs(tmp: &Path) -> Vec<PathBuf> {
    let mut swept = Vec::new();
    let Ok(rd) = fs::read_dir(tmp) else {
        return swept;
    };
    for e in rd.flatten() {
        let p = e.path();
        if stages_dir_of_dead_bench(&p) && fs::remove_dir_all(&p).is_ok() {
            swept.push(p);
        }
    }
    swept
}

/// Paths among `files` that group or others may write (for the permission check and its test).
pub fn writable_by_others(files: &[PathBuf]) -> Vec<(PathBuf, u32)> {
    let mut out = Vec::new();
    for p in files {
        if let Ok(m) = fs::symlink_metadata(p) {
            let mode = m.permissions().mode();
            if mode & 0o022 != 0 {
                out.push((p.clone(), mode & 0o7777));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stages_dir(base: &Path, name: &str, owner: Option<String>) -> PathBuf {
        let d = base.join(name);
        fs::DirBuilder::new().mode(0o700).create(&d).unwrap();
        fs::write(d.join("unpacked.so"), "x").unwrap();
        if let Some(o) = owner {
            fs::write(d.join(STAGES_DIR_OWNER), o).unwrap();
        }
        d
    }

    /// Only the folders provably of a dead bench go: the sweep of issue 35 (a bench killed by
    /// SIGKILL left its `qcb-stages-*` folder for good).
    #[test]
    fn the_sweep_removes_the_stages_folders_of_dead_benches_only() {
        let base = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead_pid = child.id();
        child.wait().unwrap();
        let me = std::process::id();
        let my_start = process_start_time(me).unwrap();
        let dead = stages_dir(
            base.path(),
            "qcb-stages-dead",
            Some(format!("{dead_pid} 1\n")),
        );
        let reused = stages_dir(
            base.path(),
            "qcb-stages-reused",
            Some(format!("{me} {}\n", my_start + 1)),
        );
        let alive = stages_dir(
            base.path(),
            "qcb-stages-alive",
            Some(format!("{me} {my_start}\n")),
        );
        let unowned = stages_dir(base.path(), "qcb-stages-unowned", None);
        let garbled = stages_dir(base.path(), "qcb-stages-garbled", Some("not a pid".into()));
        let other_name = stages_dir(base.path(), "other-dead", Some(format!("{dead_pid} 1\n")));
        let open = stages_dir(
            base.path(),
            "qcb-stages-open",
            Some(format!("{dead_pid} 1\n")),
        );
        fs::set_permissions(&open, fs::Permissions::from_mode(0o755)).unwrap();
        // A link named like a stages' folder, to a folder of a dead owner: never followed.
        let target = stages_dir(base.path(), "elsewhere", Some(format!("{dead_pid} 1\n")));
        std::os::unix::fs::symlink(&target, base.path().join("qcb-stages-link")).unwrap();
        let mut swept = sweep_dead_stage_dirs(base.path());
        swept.sort();
        assert_eq!(swept, vec![dead.clone(), reused.clone()]);
        assert!(!dead.exists() && !reused.exists());
        for kept in [&alive, &unowned, &garbled, &other_name, &open, &target] {
            assert!(kept.join("unpacked.so").exists(), "{}", kept.display());
        }
        // The owner file a bench writes names it, alive.
        let mine = stages_dir(base.path(), "qcb-stages-mine", None);
        write_stages_dir_owner(&mine).unwrap();
        assert!(sweep_dead_stage_dirs(base.path()).is_empty());
        assert!(mine.exists());
    }
}
