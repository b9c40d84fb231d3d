//! The crates' dependency rule (docs/architecture.md, "Crates"), checked over `cargo metadata`:
//! the workspace's members are listed in Cargo.toml by layer, lowest first, and a crate depends
//! only on members listed before it (so a lower layer never depends on a higher one, and the
//! process side, listed first, never on the bench side); each heavy or outward-facing library
//! is known to one crate only.

use crate::common::{cargo, json_of};
use std::collections::BTreeMap;
use std::path::Path;

/// The members in the order of the root Cargo.toml (their paths).
fn members_in_order() -> Vec<String> {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml")).unwrap();
    let doc: toml::Table = toml::from_str(&text).unwrap();
    doc["workspace"]["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap().to_string())
        .collect()
}

/// Every workspace package: its name, its manifest folder (relative to the root), and the names
/// of its normal and build dependencies.
fn packages() -> Vec<(String, String, Vec<String>)> {
    let mut cmd = cargo();
    cmd.args([
        "metadata",
        "--format-version",
        "1",
        "--no-deps",
        "--offline",
    ]);
    let meta = json_of(cmd);
    let root = meta["workspace_root"].as_str().unwrap().to_string();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = p["manifest_path"].as_str().unwrap();
            let dir = Path::new(manifest)
                .parent()
                .unwrap()
                .strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .into_owned();
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].as_str() != Some("dev"))
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (p["name"].as_str().unwrap().to_string(), dir, deps)
        })
        .collect()
}

#[test]
fn a_crate_depends_only_on_crates_of_lower_layers() {
    let order = members_in_order();
    let pkgs = packages();
    let rank: BTreeMap<&str, usize> = pkgs
        .iter()
        .filter_map(|(name, dir, _)| {
            let i = order.iter().position(|m| m == dir)?;
            Some((name.as_str(), i))
        })
        .collect();
    assert_eq!(
        rank.len(),
        order.len(),
        "every listed member is a package: {rank:?}"
    );
    let mut broken = Vec::new();
    for (name, _, deps) in &pkgs {
        let Some(&mine) = rank.get(name.as_str()) else {
            continue; // the root package: the executables and these tests, above everything
        };
        for d in deps {
            if let Some(&theirs) = rank.get(d.as_str()) {
                if theirs >= mine {
                    broken.push(format!(
                        "{name} (layer {mine}) depends on {d} (layer {theirs})"
                    ));
                }
            }
        }
    }
    assert!(broken.is_empty(), "{broken:#?}");
}

#[test]
fn each_heavy_or_outward_library_is_known_to_one_crate() {
    // (library, the one workspace crate that may depend on it).
    let owners = [
        ("plotters", "qc-report"),
        ("tungstenite", "qc-live"),
        ("argmin", "qc-suites"),
        ("parquet", "qc-suites"),
        ("indicatif", "qc-cli"),
        ("libloading", "qc-fmu"),
        ("roxmltree", "qc-fmu"),
        ("zenoh", "qc-bridge"),
        ("mcap", "qc-log"),
        ("hdrhistogram", "qc-analysis"),
        ("pyo3", "qcbench-native"),
        ("numpy", "qcbench-native"),
    ];
    let pkgs = packages();
    let mut broken = Vec::new();
    for (lib, owner) in owners {
        for (name, _, deps) in &pkgs {
            if deps.iter().any(|d| d == lib) && name != owner {
                broken.push(format!("{name} depends on {lib}, which only {owner} may"));
            }
        }
    }
    // clap: the command line's (qc-cli) and the stage processes' own (qc-runtime, qc-bridge).
    for (name, dir, deps) in &pkgs {
        let bench_side = dir.starts_with("bench/");
        if bench_side && name != "qc-cli" && deps.iter().any(|d| d == "clap") {
            broken.push(format!(
                "{name} depends on clap: on the bench side only qc-cli may"
            ));
        }
    }
    assert!(broken.is_empty(), "{broken:#?}");
}
