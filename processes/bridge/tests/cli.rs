//! The qc-bridge command line: what it refuses before it touches the network. (The bridge's
//! end-to-end tests, with the bench, are in the root package's tests/it/remote.rs; this suite also
//! makes `cargo test --workspace` build the qc-bridge executable they run.)

use std::process::Command;

fn qc_bridge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_qc-bridge"))
}

#[test]
fn the_plant_cannot_be_remote_and_says_which_stages_can() {
    let out = qc_bridge()
        .args([
            "stage",
            "plant",
            "--connect",
            "tls/127.0.0.1:1",
            "--certs",
            "none",
        ])
        .args(["--run-id", "1-abc", "--scenario", "none.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the plant cannot be remote") && err.contains("the controller"),
        "{err}"
    );
}

#[test]
fn an_unknown_stage_is_a_usage_error() {
    let out = qc_bridge()
        .args([
            "stage",
            "damper",
            "--connect",
            "tls/127.0.0.1:1",
            "--certs",
            "none",
        ])
        .args(["--run-id", "1-abc", "--scenario", "none.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("unknown stage \"damper\""), "{err}");
}

#[test]
fn bad_values_of_the_emulated_delay_and_the_poll_exit_2_naming_the_option() {
    for (args, says) in [
        (
            &["--emulate-delay-us", "50", "--emulate-jitter-us", "60"][..],
            "--emulate-jitter-us 60",
        ),
        (&["--emulate-delay-us", "0"][..], "--emulate-delay-us 0"),
        (&["--emulate-delay-us", "1000000"][..], "--emulate-delay-us"),
        (&["--emulate-delay-us", "fifty"][..], "--emulate-delay-us"),
        (&["--emulate-jitter-us", "10"][..], "--emulate-delay-us"),
        (&["--seed", "3"][..], "--emulate-delay-us"),
        (&["--poll-us", "1001"][..], "--poll-us"),
        (&["--poll-us", "1.5"][..], "--poll-us"),
    ] {
        let out = qc_bridge()
            .args(["host", "--stage", "controller", "--certs", "none"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn bad_ping_values_exit_2() {
    for args in [
        &["--count", "0"][..],
        &["--period-us", "-1"][..],
        &["--role", "plant"][..],
    ] {
        let out = qc_bridge()
            .args(["ping", "--connect", "tls/127.0.0.1:1", "--certs", "none"])
            .args(["--out", "/nonexistent/x"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    }
}
