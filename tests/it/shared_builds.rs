//! The Python wheel's build reuses the test build. The suite's Python lanes install `./python`
//! with pip, and maturin builds the native reader (`qcbench-native`) in the tests' profile, by
//! itself. Cargo resolves a build's features from the packages it builds, so on its own it would
//! resolve qc-log's dependencies with fewer features than `cargo test --workspace
//! --all-features` did, and compile them, and everything above them, a second time while the
//! tests run. python/native/Cargo.toml asks for the features the test build turns on; this
//! checks, over cargo's unit graph (nothing is built), that every unit the wheel's build shares a
//! package with is one the test build made.

use crate::common::{cargo, json_of};
use serde_json::Value;
use std::collections::hash_map::DefaultHasher;
use std::collections::HashSet;
use std::hash::{Hash, Hasher};

/// `cargo ARGS --unit-graph`: the units a build would compile, with their dependencies.
/// `--unit-graph` is unstable, so these two calls alone run with RUSTC_BOOTSTRAP=1.
fn unit_graph(args: &[&str]) -> Vec<Value> {
    let mut cmd = cargo();
    cmd.args(args)
        .args(["--offline", "-Z", "unstable-options", "--unit-graph"])
        .env("RUSTC_BOOTSTRAP", "1");
    json_of(cmd)["units"].as_array().unwrap().clone()
}

/// Each unit's identity: its package, target, mode, platform and features, and the identities
/// of its dependencies (what decides whether cargo can reuse a unit built by another command).
fn identities(units: &[Value]) -> Vec<u64> {
    fn identity(i: usize, units: &[Value], memo: &mut Vec<Option<u64>>) -> u64 {
        if let Some(id) = memo[i] {
            return id;
        }
        let u = &units[i];
        let mut deps: Vec<u64> = u["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| identity(d["index"].as_u64().unwrap() as usize, units, memo))
            .collect();
        deps.sort_unstable();
        let mut h = DefaultHasher::new();
        for field in ["pkg_id", "mode", "platform", "features"] {
            u[field].to_string().hash(&mut h);
        }
        u["target"]["name"].to_string().hash(&mut h);
        u["target"]["kind"].to_string().hash(&mut h);
        deps.hash(&mut h);
        let id = h.finish();
        memo[i] = Some(id);
        id
    }
    let mut memo = vec![None; units.len()];
    (0..units.len())
        .map(|i| identity(i, units, &mut memo))
        .collect()
}

#[test]
fn the_wheels_build_compiles_nothing_the_test_build_made() {
    let wheel = unit_graph(&["build", "--profile", "ci", "-p", "qcbench-native"]);
    let tests = unit_graph(&[
        "test",
        "--profile",
        "ci",
        "--workspace",
        "--all-features",
        "--no-run",
    ]);
    let made: HashSet<u64> = identities(&tests).into_iter().collect();
    let packages: HashSet<&str> = tests.iter().filter_map(|u| u["pkg_id"].as_str()).collect();
    let again: Vec<String> = wheel
        .iter()
        .zip(identities(&wheel))
        .filter(|(u, id)| {
            packages.contains(u["pkg_id"].as_str().unwrap_or_default()) && !made.contains(id)
        })
        .map(|(u, _)| {
            format!(
                "{} ({}, features {})",
                u["pkg_id"], u["mode"], u["features"]
            )
        })
        .collect();
    assert!(
        again.is_empty(),
        "the wheel's build would compile {} units of the test build a second time (ask for the \
         test build's features in python/native/Cargo.toml): {again:#?}",
        again.len()
    );
}
