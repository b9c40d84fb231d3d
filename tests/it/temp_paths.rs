//! The bench's temporary files live in private folders (mode 0700, names nobody can predict,
//! made new by `tempfile`) that are gone after the run, on every path. A stage program in the
//! sensor's place reports the folders it was given (the resolved scenario's, and
//! `$QCB_STAGE_TMP`, where an FMU is unpacked) and fails the run.

use std::path::Path;

use crate::common::{assert_clean, bench, iox_base, run_in_base, serial, tmpdir};

#[test]
fn a_run_without_out_keeps_its_files_in_private_folders_removed_after() {
    let _g = serial();
    let dir = tmpdir("temp-paths");
    let report = dir.join("report");
    let probe = dir.join("probe.sh");
    std::fs::write(
        &probe,
        "#!/bin/sh\n\
         while [ $# -gt 0 ]; do [ \"$1\" = --scenario ] && scn=$2; shift; done\n\
         d=$(dirname \"$scn\")\n\
         echo \"$(stat -c %a \"$d\") $(stat -c %a \"$QCB_STAGE_TMP\") $d $QCB_STAGE_TMP\" > \"$QCB_PROBE\"\n\
         exit 3\n",
    )
    .unwrap();
    let scn = dir.join("probe.toml");
    std::fs::write(
        &scn,
        format!(
            "duration = 1.0\n[controller]\nkind = \"passive\"\n[stages]\nsensor = [\"/bin/sh\", {:?}]\n",
            probe.display().to_string()
        ),
    )
    .unwrap();
    // The bench's own temporary folder, to see what it leaves there.
    let tmp = tempfile::tempdir().unwrap();
    let base = iox_base("tmpp");
    let mut cmd = bench();
    cmd.arg("run")
        .arg(&scn)
        .arg("--no-record")
        .env("TMPDIR", tmp.path())
        .env("QCB_PROBE", &report);
    let r = run_in_base(cmd, &base);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stderr.contains("stage sensor"), "{}", r.stderr);
    let line = std::fs::read_to_string(&report).unwrap();
    let f: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(f.len(), 4, "{line}");
    // Before: the resolved scenario in $TMPDIR/qcbench-<pid>, 0755 (any existing folder used).
    assert_eq!((f[0], f[1]), ("700", "700"), "{line}");
    for p in &f[2..] {
        let p = Path::new(p);
        assert_eq!(p.parent(), Some(tmp.path()), "{line}");
        let name = p.file_name().unwrap().to_string_lossy();
        assert!(
            !name.ends_with(&r.pid.to_string()),
            "a predictable name: {line}"
        );
        assert!(!p.exists(), "{} is left", p.display());
    }
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().flatten().collect();
    assert!(left.is_empty(), "the run left {left:?}");
    assert_clean(&r, &base);
}

/// The tests' own folders. A tag names a new folder at each call: two tests that ran in
/// parallel used the same tag, and each call emptied the folder first, so one test pulled a
/// running bench's iceoryx2 base from under another (CI: "the log holds no complete tick").
/// And the private folders are removed when the test process exits (a run of the suite left
/// about 280 MB in /tmp).
#[test]
fn test_folders_are_new_at_each_call_and_removed_at_exit() {
    const PRINT: &str = "QCB_TEST_PRINT_FOLDERS";
    if std::env::var_os(PRINT).is_some() {
        println!("QCB-FOLDER {}", tmpdir("same").display());
        println!("QCB-FOLDER {}", iox_base("same").display());
        return;
    }
    assert_ne!(tmpdir("same"), tmpdir("same"));
    assert_ne!(iox_base("same"), iox_base("same"));
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "temp_paths::test_folders_are_new_at_each_call_and_removed_at_exit",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(PRINT, "1")
        .env_remove(crate::common::PARENT_ROOT_ENV)
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let folders: Vec<&Path> = stdout
        .lines()
        .filter_map(|l| l.split_once("QCB-FOLDER ").map(|(_, f)| f))
        .map(Path::new)
        .collect();
    assert_eq!(folders.len(), 2, "{stdout}");
    for f in folders {
        let root = f.parent().unwrap();
        assert!(!root.exists(), "{} is left", root.display());
    }
}
