//! The four stage processes: how each is started (`stage_command`, [`spawn_stages`]), their
//! liveness (a child that exited, a child that is stopped), the signals the bench sends them,
//! and their reaping: `Children` terminates (SIGTERM + SIGCONT, SIGKILL after 300 ms) and reaps
//! every child still running when it is dropped, whatever path led there.

use super::{MpError, MpOptions};
use qc_runtime::names::RunNames;
use qc_runtime::rt;
use qc_runtime::stage::ENV_PARENT_PID;
use qc_runtime::stage::ENV_STAGE_TMP;
use qc_scenario::Scenario;
use qc_stages::StageName;
use std::os::fd::AsFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long the children get to end after SIGTERM before SIGKILL.
const TERM_GRACE: Duration = Duration::from_millis(300);

pub(super) struct Stage {
    pub role: StageName,
    child: Option<Child>,
    pub status: Option<ExitStatus>,
}

impl Stage {
    fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(|c| c.id())
    }
}

/// What happened to a child, as a phrase ("exited with status 1", "was killed by SIGKILL").
pub(super) fn describe(status: &ExitStatus) -> String {
    if let Some(sig) = status.signal() {
        format!("was killed by {}", rt::signal_name(sig))
    } else {
        match status.code() {
            Some(0) => "exited".to_string(),
            Some(c) => format!("exited with status {c}"),
            None => "ended".to_string(),
        }
    }
}

/// The state letter of /proc/PID/stat ('T' stopped, 't' traced, 'Z' zombie, ...).
fn proc_state(pid: u32) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    stat.rsplit_once(')')?.1.trim_start().chars().next()
}

/// The stage processes of a run, in ring order, and their private scratch folder
/// (`$QCB_STAGE_TMP` of each stage: an FMU is unpacked there). The folder is removed when this
/// drops, after [`Drop`] has reaped every stage, so a stage that was killed leaves nothing.
pub(super) struct Children {
    pub stages: Vec<Stage>,
    _scratch: tempfile::TempDir,
}

impl Children {
    /// The first child that has exited (reaped now), if any.
    pub fn first_exited(&mut self) -> Option<(StageName, ExitStatus)> {
        for s in &mut self.stages {
            if s.status.is_none() {
                if let Some(c) = s.child.as_mut() {
                    if let Ok(Some(st)) = c.try_wait() {
                        s.status = Some(st);
                        return Some((s.role, st));
                    }
                }
            }
        }
        None
    }

    pub fn stopped(&self) -> Option<StageName> {
        self.stages
            .iter()
            .find(|s| {
                s.status.is_none()
                    && s.pid()
                        .and_then(proc_state)
                        .is_some_and(|c| c == 'T' || c == 't')
            })
            .map(|s| s.role)
    }

    /// Waits (polling, at start-up and shut-down only) until every child exited or `until`.
    pub fn wait_all(&mut self, until: Instant) -> bool {
        loop {
            let mut all = true;
            for s in &mut self.stages {
                if s.status.is_none() {
                    match s.child.as_mut().map(|c| c.try_wait()) {
                        Some(Ok(Some(st))) => s.status = Some(st),
                        Some(Ok(None)) => all = false,
                        _ => s.status = Some(ExitStatus::from_raw(0)),
                    }
                }
            }
            if all {
                return true;
            }
            if Instant::now() >= until {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn signal_all(&self, sig: libc::c_int) {
        for s in &self.stages {
            if s.status.is_none() {
                if let Some(pid) = s.pid() {
                    // SAFETY: signals a child of ours that has not been reaped (its pid is ours).
                    unsafe { libc::kill(pid as libc::pid_t, sig) };
                }
            }
        }
    }

    /// Ends every child: SIGTERM and SIGCONT (a stopped child wakes up to handle the TERM),
    /// SIGKILL after the grace time; reaps all.
    pub fn terminate_all(&mut self) {
        self.signal_all(libc::SIGTERM);
        self.signal_all(libc::SIGCONT);
        if !self.wait_all(Instant::now() + TERM_GRACE) {
            self.signal_all(libc::SIGKILL);
            self.wait_all(Instant::now() + Duration::from_secs(5));
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        // Never leave a child behind, whatever path led here.
        if self
            .stages
            .iter()
            .any(|s| s.status.is_none() && s.child.is_some())
        {
            self.terminate_all();
        }
    }
}

/// The command that starts stage `role`: the scenario's replacement (a program and its first
/// arguments), or the stage program's built-in stage (`PROGRAM stage ROLE`; an FMU replacement
/// runs there too: the stage reads the FMU from the scenario). The stage options follow. Also
/// returns the program, to name it in errors.
fn stage_command(scn: &Scenario, role: StageName, stage_program: &Path) -> (Command, PathBuf) {
    match scn.stages.get(role).filter(|c| c.fmu().is_none()) {
        Some(over) => {
            let argv = over.argv();
            let mut cmd = Command::new(&argv[0]);
            cmd.args(&argv[1..]);
            (cmd, PathBuf::from(&argv[0]))
        }
        None => {
            let mut cmd = Command::new(stage_program);
            cmd.arg("stage").arg(role.name());
            (cmd, stage_program.to_path_buf())
        }
    }
}

/// Starts the four stages in ring order, each in its own process group (a Ctrl-C at the terminal
/// reaches the bench only, which then ends the run cleanly), pinned round robin to
/// `opts.cpus` after the bench's own CPU. A stage that cannot be started is named; the ones
/// already started are ended when the returned error drops them.
pub(super) fn spawn_stages(
    scn: &Scenario,
    scenario_toml_path: &Path,
    opts: &MpOptions,
    names: &RunNames,
) -> Result<Children, MpError> {
    let scratch = tempfile::Builder::new()
        .prefix(qc_runtime::hygiene::STAGES_DIR_PREFIX)
        // Owner only, whatever the umask (tempfile's own default follows the umask).
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o700))
        .tempdir()
        .map_err(|e| MpError::Setup(format!("cannot create the stages' private folder: {e}")))?;
    // Named as this bench's, so that the next run can sweep it should this one be killed.
    qc_runtime::hygiene::write_stages_dir_owner(scratch.path())
        .map_err(|e| MpError::Setup(e.to_string()))?;
    let mut children = Children {
        stages: Vec::new(),
        _scratch: scratch,
    };
    for (i, role) in StageName::ALL.iter().enumerate() {
        let (mut cmd, exe) = stage_command(scn, *role, &opts.stage_program);
        cmd.arg("--run-id")
            .arg(&names.run_id)
            .arg("--scenario")
            .arg(scenario_toml_path);
        if let Some(c) = opts.cpu_of(i + 1) {
            cmd.arg("--cpu").arg(c.to_string());
        }
        if opts.fifo {
            cmd.arg("--fifo");
        }
        if opts.empty_stages {
            cmd.arg("--empty");
        }
        cmd.env(ENV_PARENT_PID, std::process::id().to_string())
            .env(ENV_STAGE_TMP, children._scratch.path());
        for (k, v) in &opts.stage_env {
            cmd.env(k, v);
        }
        cmd.stdin(Stdio::null());
        // A stage's stdout goes to the bench's stderr: the bench's stdout may carry JSON.
        if let Ok(fd) = std::io::stderr().as_fd().try_clone_to_owned() {
            cmd.stdout(Stdio::from(fd));
        }
        cmd.process_group(0);
        match cmd.spawn() {
            Ok(child) => children.stages.push(Stage {
                role: *role,
                child: Some(child),
                status: None,
            }),
            Err(e) => {
                return Err(MpError::Spawn {
                    stage: *role,
                    exe,
                    msg: e.to_string(),
                });
            }
        }
    }
    Ok(children)
}
