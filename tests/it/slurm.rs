//! The Slurm sweep of deploy/slurm/ on a real Slurm: deploy/slurm/local-cluster.sh brings up a
//! single-node cluster (munged, slurmctld, slurmd from Debian's slurm-wlm and munge, installed
//! when missing), submits deploy/slurm/submit.sh with 3 parts and the merge, and checks that the
//! merged reports are the unpartitioned run's bytes. This test runs it with this build's bench
//! and checks, besides its exit status, that no process of the cluster is left and that its
//! state folder is gone. It needs root (or Slurm and munge installed) and fails, with the
//! script's reason, where it cannot run.

use std::process::Command;

/// The processes whose command line names `needle` (the cluster's daemons name their state
/// folder: `slurmctld -f STATE/slurm.conf`, `munged --socket=STATE/...`).
fn processes_naming(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .filter(|n| n.bytes().all(|b| b.is_ascii_digit()))
        else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) {
            found.push(format!("{pid}: {cmd}"));
        }
    }
    found
}

#[test]
fn the_slurm_sweep_runs_on_a_single_node_slurm_and_merges_to_the_whole_runs_bytes() {
    let o = Command::new("bash")
        .arg("deploy/slurm/local-cluster.sh")
        .env("BENCH", env!("CARGO_BIN_EXE_bench"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let text = out.clone() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "local-cluster.sh failed:\n{text}");
    for needle in [
        "array job ",
        "(3 tasks)",
        "COMPLETED",
        "equal the unpartitioned run's byte for byte",
        "times: cluster up",
        "nothing of the cluster is running",
    ] {
        assert!(out.contains(needle), "no `{needle}` in:\n{text}");
    }
    // The state folder the script named: removed, and no process names it any more.
    let state = out
        .split("state ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .expect("the script names its state folder");
    assert!(state.contains("qcbench-slurm."), "{state}");
    assert!(!std::path::Path::new(state).exists(), "{state} is left");
    let left = processes_naming(state);
    assert!(left.is_empty(), "processes of the cluster left: {left:?}");
}
