//! Real-time and process helpers: CLOCK_MONOTONIC, absolute sleeps, CPU pinning, SCHED_FIFO,
//! timer slack, mlockall, parent-death signal, and async-signal-safe termination flags.
//!
//! Everything here is best effort where the system may refuse (FIFO, mlockall): the caller gets
//! a `Result` and decides whether to warn and go on with normal scheduling.

use std::sync::atomic::{AtomicU32, Ordering};

mod error;
pub use error::RtError;

/// CLOCK_MONOTONIC now, in nanoseconds. No allocation, no lock (vDSO).
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The CPU time of this process (every thread), in seconds; NaN when the clock cannot be read
/// (so that a figure made from it shows it, rather than a plausible 0).
pub fn process_cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given; the clock id is a constant.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    if rc != 0 {
        return f64::NAN;
    }
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `t_ns` (clock_nanosleep, TIMER_ABSTIME).
/// Returns early (false) when a signal interrupted the sleep, so that the caller can look at its
/// flags; true when the time was reached.
#[inline]
pub fn sleep_until_ns(t_ns: u64) -> bool {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as _,
    };
    // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
    let rc = unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
    match rc {
        0 => true,
        libc::EINTR => false,
        _ => {
            // EINVAL etc.: cannot sleep; spin to the deadline instead.
            while now_ns() < t_ns {
                std::hint::spin_loop();
            }
            true
        }
    }
}

/// Sleeps until `t_ns - spin_ns`, then spins on the clock until `t_ns` (sleep-then-spin finish;
/// `spin_ns == 0` is a plain absolute sleep). Returns false when a signal cut the sleep short.
#[inline]
pub fn wait_until_ns(t_ns: u64, spin_ns: u64) -> bool {
    if spin_ns == 0 {
        return sleep_until_ns(t_ns);
    }
    let wake = t_ns.saturating_sub(spin_ns);
    if now_ns() < wake && !sleep_until_ns(wake) {
        return false;
    }
    while now_ns() < t_ns {
        std::hint::spin_loop();
    }
    true
}

/// Pins the calling thread (and so a single-threaded process) to one CPU.
pub fn pin_to_cpu(cpu: usize) -> Result<(), RtError> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(RtError::CpuOutOfRange(cpu));
    }
    // SAFETY: cpu_set_t is plain data; CPU_SET is given an index in range.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(RtError::os(
                std::io::Error::last_os_error(),
                format!("sched_setaffinity(cpu {cpu})"),
            ));
        }
    }
    Ok(())
}

/// Pins the calling thread to a set of CPUs (e.g. a helper thread kept off the ring's cores).
pub fn pin_to_cpus(cpus: &[usize]) -> Result<(), RtError> {
    if cpus.is_empty() {
        return Err(RtError::NoCpu);
    }
    // SAFETY: cpu_set_t is plain data; CPU_SET is given indices in range (checked).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &cpu in cpus {
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(RtError::CpuOutOfRange(cpu));
            }
            libc::CPU_SET(cpu, &mut set);
        }
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(RtError::os(
                std::io::Error::last_os_error(),
                format!("sched_setaffinity(cpus {cpus:?})"),
            ));
        }
    }
    Ok(())
}

/// Keeps CPUs from halting while a ring is pinned to them: one SCHED_IDLE thread per CPU that
/// spins (`spin_loop`) until the guard is dropped. SCHED_IDLE runs only when nothing else
/// wants the CPU and is preempted at once by any wake-up, so the ring loses nothing, while the
/// vCPU never enters its idle state: on a KVM guest, waking a halted vCPU costs ~35-40 us per
/// hop (see NOTES-iceoryx2.md). The cost: the CPUs show 100 % busy (power, and a busy reading
/// for other programs' monitors); no privilege is needed.
pub struct IdleSpinners {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl IdleSpinners {
    /// Starts one spinner per CPU of `cpus` (duplicates are ignored). A spinner that cannot
    /// be pinned or switched to SCHED_IDLE ends at once (it would compete with the ring); the
    /// error is returned as a warning.
    pub fn start(cpus: &[usize]) -> (IdleSpinners, Vec<String>) {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let mut threads = Vec::new();
        let mut warnings = Vec::new();
        let mut seen = Vec::new();
        for &cpu in cpus {
            if seen.contains(&cpu) {
                continue;
            }
            seen.push(cpu);
            let (tx, rx) = std::sync::mpsc::channel::<Result<(), RtError>>();
            let stop2 = stop.clone();
            let spawned = std::thread::Builder::new()
                .name(format!("qc-idle-{cpu}"))
                .spawn(move || {
                    let ready = pin_to_cpu(cpu).and_then(|_| set_idle_policy());
                    let ok = ready.is_ok();
                    let _ = tx.send(ready);
                    if !ok {
                        return;
                    }
                    while !stop2.load(std::sync::atomic::Ordering::Relaxed) {
                        std::hint::spin_loop();
                    }
                });
            match spawned {
                Ok(h) => {
                    if let Ok(Err(e)) = rx.recv() {
                        warnings.push(format!("idle spinner on cpu {cpu}: {e}"));
                    }
                    threads.push(h);
                }
                Err(e) => warnings.push(format!("idle spinner on cpu {cpu}: {e}")),
            }
        }
        (IdleSpinners { stop, threads }, warnings)
    }
}

impl Drop for IdleSpinners {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for h in self.threads.drain(..) {
            let _ = h.join();
        }
    }
}

/// Switches the calling thread to SCHED_IDLE (never needs a privilege).
pub fn set_idle_policy() -> Result<(), RtError> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: valid sched_param.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) };
    if rc != 0 {
        return Err(RtError::os(
            std::io::Error::last_os_error(),
            "sched_setscheduler(SCHED_IDLE)",
        ));
    }
    Ok(())
}

/// Number of CPUs this process may run on.
pub fn available_cpus() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Default SCHED_FIFO priority of the bench and the stages (below the kernel's threaded IRQs at 50
/// would starve them; 40 leaves them above normal tasks and below IRQ threads).
pub const DEFAULT_FIFO_PRIORITY: i32 = 40;

/// Switches the calling thread to SCHED_FIFO at `prio`. Fails (EPERM) where not permitted.
pub fn set_fifo(prio: i32) -> Result<(), RtError> {
    let param = libc::sched_param {
        sched_priority: prio,
    };
    // SAFETY: valid sched_param.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc != 0 {
        return Err(RtError::os(
            std::io::Error::last_os_error(),
            format!("sched_setscheduler(SCHED_FIFO, {prio})"),
        ));
    }
    Ok(())
}

/// Timer slack of the calling thread (ns); 1 removes the default 50 us slack from every sleep.
pub fn set_timer_slack_ns(ns: u64) -> Result<(), RtError> {
    // SAFETY: prctl with integer arguments.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) };
    if rc != 0 {
        return Err(RtError::os(
            std::io::Error::last_os_error(),
            format!("prctl(PR_SET_TIMERSLACK, {ns})"),
        ));
    }
    Ok(())
}

/// Whether this process's memory is locked by [`lock_memory`] (and not unlocked since).
static MEMORY_LOCKED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Locks current and future pages in RAM (no page faults in the hot loop).
pub fn lock_memory() -> Result<(), RtError> {
    // SAFETY: plain syscall.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc != 0 {
        return Err(RtError::os(std::io::Error::last_os_error(), "mlockall"));
    }
    MEMORY_LOCKED.store(true, Ordering::SeqCst);
    Ok(())
}

/// Undoes [`lock_memory`] (munlockall): the pages may be paged again, and future ones are not
/// locked.
pub fn unlock_memory() {
    // SAFETY: plain syscall.
    unsafe {
        libc::munlockall();
    }
    MEMORY_LOCKED.store(false, Ordering::SeqCst);
}

/// Asks the kernel to send `SIGKILL` to this process when its parent dies, and checks that the
/// parent is still `expected_parent` (the parent may have died before the prctl).
pub fn die_with_parent(expected_parent: Option<u32>) -> Result<(), RtError> {
    // SAFETY: prctl with integer arguments.
    let rc = unsafe {
        libc::prctl(
            libc::PR_SET_PDEATHSIG,
            libc::SIGKILL as libc::c_ulong,
            0,
            0,
            0,
        )
    };
    if rc != 0 {
        return Err(RtError::os(
            std::io::Error::last_os_error(),
            "prctl(PR_SET_PDEATHSIG)",
        ));
    }
    if let Some(p) = expected_parent {
        if !parent_is(p) {
            return Err(RtError::ParentGone(p));
        }
    }
    Ok(())
}

/// True while the parent process is `pid`.
#[inline]
pub fn parent_is(pid: u32) -> bool {
    // SAFETY: getppid never fails.
    unsafe { libc::getppid() as u32 == pid }
}

/// Options for the scheduling of a process; the defaults are what a stage does without flags.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtOptions {
    /// Pin to this CPU.
    pub cpu: Option<usize>,
    /// SCHED_FIFO at this priority (warn and keep normal scheduling where not permitted).
    pub fifo: Option<i32>,
    /// mlockall (default: with FIFO only; a failure is a warning).
    pub mlock: bool,
    /// Timer slack in ns (default 1).
    pub timer_slack_ns: u64,
}

impl Default for RtOptions {
    fn default() -> Self {
        RtOptions {
            cpu: None,
            fifo: None,
            mlock: false,
            timer_slack_ns: 1,
        }
    }
}

/// Applies `opts` to the calling thread. Pinning to a CPU that does not exist is an error; a
/// refused FIFO or mlockall is a warning (returned, for the caller to print), never fatal.
pub fn apply(opts: &RtOptions) -> Result<Vec<String>, RtError> {
    let mut warnings = Vec::new();
    if let Some(cpu) = opts.cpu {
        pin_to_cpu(cpu)?;
    }
    if let Err(e) = set_timer_slack_ns(opts.timer_slack_ns) {
        warnings.push(e.to_string());
    }
    if opts.mlock {
        if let Err(e) = lock_memory() {
            warnings.push(format!("{e}; pages are not locked"));
        }
    }
    if let Some(prio) = opts.fifo {
        if let Err(e) = set_fifo(prio) {
            let why = if e.is_not_permitted() {
                "SCHED_FIFO is not permitted here"
            } else {
                "SCHED_FIFO was refused"
            };
            warnings.push(format!("{e}; {why}, running with normal scheduling"));
        }
    }
    Ok(warnings)
}

/// The scheduling state of the calling thread (affinity, policy, timer slack), to put back after
/// a run that changed it (the bench's scheduler thread may be a test's thread).
pub struct SchedState {
    mask: libc::cpu_set_t,
    policy: libc::c_int,
    param: libc::sched_param,
    slack: libc::c_int,
    /// Whether the memory was locked (by [`lock_memory`]) when the state was saved.
    locked: bool,
}

/// Saves the calling thread's scheduling state.
pub fn save_sched() -> SchedState {
    // SAFETY: plain data out-parameters of the calling thread's own state.
    unsafe {
        let mut mask: libc::cpu_set_t = std::mem::zeroed();
        libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut mask);
        let policy = libc::sched_getscheduler(0);
        let mut param: libc::sched_param = std::mem::zeroed();
        libc::sched_getparam(0, &mut param);
        let slack = libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0);
        SchedState {
            mask,
            policy,
            param,
            slack,
            locked: MEMORY_LOCKED.load(Ordering::SeqCst),
        }
    }
}

/// Puts a saved scheduling state back (best effort), the memory lock included: a run with
/// `--fifo` locks the bench's memory, which its end unlocks (munlockall) unless it was locked
/// before.
pub fn restore_sched(s: &SchedState) {
    if !s.locked && MEMORY_LOCKED.load(Ordering::SeqCst) {
        unlock_memory();
    }
    // SAFETY: values read by save_sched.
    unsafe {
        libc::sched_setscheduler(0, s.policy.max(0), &s.param);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &s.mask);
        if s.slack > 0 {
            libc::prctl(libc::PR_SET_TIMERSLACK, s.slack as libc::c_ulong, 0, 0, 0);
        }
    }
}

/// The CPUs the calling thread may run on.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: plain data out-parameter.
    unsafe {
        let mut mask: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut mask) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &mask))
            .collect()
    }
}

// ---- termination flags -------------------------------------------------------------------

static TERM_SIGNAL: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_term(sig: libc::c_int) {
    TERM_SIGNAL.store(sig as u32, Ordering::Relaxed);
}

fn install(sig: libc::c_int, handler: extern "C" fn(libc::c_int)) -> Result<(), RtError> {
    // SAFETY: the handlers only store to atomics (async-signal-safe). No SA_RESTART: a blocking
    // wait returns EINTR, so the waiting loop looks at the flags at once.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = handler as usize;
        sa.sa_flags = 0;
        libc::sigemptyset(&mut sa.sa_mask);
        if libc::sigaction(sig, &sa, std::ptr::null_mut()) != 0 {
            return Err(RtError::os(
                std::io::Error::last_os_error(),
                format!("sigaction({sig})"),
            ));
        }
    }
    Ok(())
}

/// The signals that end a run cleanly (the tick in flight completes, then the stop): Ctrl-C,
/// `kill`, a closed terminal or SSH session (SIGHUP) and Ctrl-\ (SIGQUIT). Left to their
/// default, the last two killed the bench like SIGKILL: a log with no reason, the run's shared
/// memory and its stages' folder left behind.
pub const TERMINATION_SIGNALS: [libc::c_int; 4] =
    [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT];

/// Installs handlers of [`TERMINATION_SIGNALS`] that only set a flag ([`termination_signal`]).
pub fn install_termination_flags() -> Result<(), RtError> {
    for sig in TERMINATION_SIGNALS {
        install(sig, on_term)?;
    }
    Ok(())
}

/// Clears the termination flag (a new run in the same process).
pub fn reset_termination_flag() {
    TERM_SIGNAL.store(0, Ordering::Relaxed);
}

/// SIGINT/SIGTERM set the termination flag while this guard lives; on drop the previous
/// dispositions come back (so that a bench that goes on after a run can be interrupted again).
pub struct TermFlagsGuard {
    old: [(libc::c_int, libc::sigaction); TERMINATION_SIGNALS.len()],
}

/// Clears the flag and installs the SIGINT/SIGTERM flag handlers until the guard is dropped.
pub fn scoped_termination_flags() -> Result<TermFlagsGuard, RtError> {
    reset_termination_flag();
    // SAFETY: sigaction is plain data.
    let mut old = TERMINATION_SIGNALS.map(|s| (s, unsafe { std::mem::zeroed() }));
    for (sig, slot) in old.iter_mut() {
        // SAFETY: read the current disposition into `slot`.
        if unsafe { libc::sigaction(*sig, std::ptr::null(), slot) } != 0 {
            return Err(RtError::os(
                std::io::Error::last_os_error(),
                format!("sigaction({sig})"),
            ));
        }
    }
    install_termination_flags()?;
    Ok(TermFlagsGuard { old })
}

impl Drop for TermFlagsGuard {
    fn drop(&mut self) {
        for (sig, old) in &self.old {
            // SAFETY: restores a disposition read by sigaction before.
            unsafe { libc::sigaction(*sig, old, std::ptr::null_mut()) };
        }
    }
}

/// The SIGINT/SIGTERM received, if any.
#[inline]
pub fn termination_signal() -> Option<i32> {
    match TERM_SIGNAL.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s as i32),
    }
}

/// Names the calling thread (the process's `comm` for the main thread, as `ps` and `top` show
/// it), so that a stage started as `bench stage plant` is seen as `qc-plant`. At most 15 bytes;
/// a failure is ignored (the name is cosmetic).
pub fn set_thread_name(name: &str) {
    let mut buf = [0u8; 16];
    let n = name.len().min(15);
    buf[..n].copy_from_slice(&name.as_bytes()[..n]);
    // SAFETY: PR_SET_NAME reads a NUL-terminated string of at most 16 bytes from `buf`.
    unsafe {
        libc::prctl(libc::PR_SET_NAME, buf.as_ptr() as libc::c_ulong, 0, 0, 0);
    }
}

/// Name of a signal number, for messages.
pub fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGHUP => "SIGHUP".into(),
        libc::SIGQUIT => "SIGQUIT".into(),
        libc::SIGKILL => "SIGKILL".into(),
        libc::SIGSEGV => "SIGSEGV".into(),
        libc::SIGABRT => "SIGABRT".into(),
        libc::SIGSTOP => "SIGSTOP".into(),
        libc::SIGBUS => "SIGBUS".into(),
        libc::SIGPIPE => "SIGPIPE".into(),
        s => format!("signal {s}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_and_sleep() {
        let t0 = now_ns();
        assert!(sleep_until_ns(t0 + 200_000));
        assert!(now_ns() >= t0 + 200_000);
        let t1 = now_ns();
        assert!(wait_until_ns(t1 + 300_000, 100_000));
        assert!(now_ns() >= t1 + 300_000);
        // A deadline in the past returns at once.
        assert!(sleep_until_ns(t0));
    }

    /// The errors name the call and what was asked, as the messages were before they were
    /// typed; a refused privilege is told from other refusals.
    #[test]
    fn errors_name_the_call_and_tell_a_missing_privilege() {
        let big = libc::CPU_SETSIZE as usize;
        assert_eq!(
            pin_to_cpu(big).unwrap_err().to_string(),
            format!("cpu {big}: out of range")
        );
        assert_eq!(pin_to_cpus(&[]).unwrap_err().to_string(), "no CPU given");
        // A priority beyond SCHED_FIFO's range is EINVAL for any user.
        let e = set_fifo(1000).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("sched_setscheduler(SCHED_FIFO, 1000): "),
            "{e}"
        );
        assert!(!e.is_not_permitted(), "{e}");
        let eperm = RtError::Os {
            call: "x".into(),
            source: std::io::Error::from_raw_os_error(libc::EPERM),
        };
        assert!(eperm.is_not_permitted());
    }

    #[test]
    fn timer_slack_can_be_set() {
        set_timer_slack_ns(1).unwrap();
    }

    /// The kB of this process's locked memory (VmLck of /proc/self/status).
    fn locked_kib() -> u64 {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        status
            .lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .unwrap()
    }

    /// Issue #25: the bench's mlockall with `--fifo` outlived the run. The saved scheduling
    /// state, put back at the run's end, unlocks what the run locked.
    #[test]
    fn restoring_the_scheduling_state_undoes_the_memory_lock() {
        let saved = save_sched();
        assert_eq!(locked_kib(), 0);
        lock_memory().unwrap();
        assert!(locked_kib() > 0);
        restore_sched(&saved);
        assert_eq!(locked_kib(), 0);
    }

    /// (policy, cpus allowed) of this process's thread named `name`, from /proc.
    fn thread_named(name: &str) -> Option<(i64, String)> {
        for e in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
            let dir = e.path();
            let comm = std::fs::read_to_string(dir.join("comm")).unwrap_or_default();
            if comm.trim() != name {
                continue;
            }
            let stat = std::fs::read_to_string(dir.join("stat")).ok()?;
            // Fields after the ")" of comm; policy is field 41 of stat (index 38 after it).
            let rest = stat.rsplit_once(')')?.1;
            let policy = rest.split_whitespace().nth(38)?.parse().ok()?;
            let status = std::fs::read_to_string(dir.join("status")).ok()?;
            let cpus = status
                .lines()
                .find(|l| l.starts_with("Cpus_allowed_list:"))?
                .split_once(':')?
                .1
                .trim()
                .to_string();
            return Some((policy, cpus));
        }
        None
    }

    #[test]
    fn idle_spinners_are_sched_idle_pinned_and_stop_on_drop() {
        let cpu = allowed_cpus()[0];
        let name = format!("qc-idle-{cpu}");
        let (sp, warnings) = IdleSpinners::start(&[cpu, cpu]);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(sp.threads.len(), 1, "one spinner per distinct CPU");
        let (policy, cpus) = thread_named(&name).expect("the spinner thread runs");
        assert_eq!(policy, libc::SCHED_IDLE as i64);
        assert_eq!(cpus, cpu.to_string());
        drop(sp);
        // The join returns when the kernel clears the thread's tid, a moment before it takes
        // the task out of /proc/self/task (1 run in 8 still saw it there): allow it a second.
        let until = std::time::Instant::now() + std::time::Duration::from_secs(1);
        while thread_named(&name).is_some() {
            assert!(
                std::time::Instant::now() < until,
                "the spinner outlived its guard"
            );
            std::thread::yield_now();
        }
    }
}
