//! Per-run names: the run id, the iceoryx2 prefix and root path, and the service names.
//!
//! Every run has its own id (`[A-Za-z0-9-]`, 1..=24 characters). From it:
//! - the iceoryx2 file prefix `qcb_<id>_` (every file iceoryx2 creates for the run, in /dev/shm
//!   and under the root, starts with it; `_` is not allowed in an id, so no id's prefix is a
//!   prefix of another's);
//! - the iceoryx2 root path `<base>/<id>/` where `<base>` is `$QCB_IOX_BASE` or
//!   `/tmp/iceoryx2/qcb` (the run's nodes/ and services/ directories and event sockets live
//!   there; the whole directory belongs to the run);
//! - the service names `qcb/<id>/v<WIRE_VERSION>/<topic>` (a stage built against another wire
//!   version does not find the services and the bench's start-up handshake names it).

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use qc_wire::{Topic, WIRE_VERSION};
use std::path::PathBuf;

use crate::RuntimeError;

/// Default parent of the per-run iceoryx2 roots.
pub const DEFAULT_IOX_BASE: &str = "/tmp/iceoryx2/qcb";
/// Environment variable that overrides [`DEFAULT_IOX_BASE`] (inherited by the stages).
pub const ENV_IOX_BASE: &str = "QCB_IOX_BASE";
/// Set by `bench latency` for a bridged stage (qc-bridge's local half): the file it writes its
/// account of every round trip to when it ends, [`BRIDGE_SEGMENT_FIELDS`] little-endian u32 per
/// tick: the tick, the round trip (input sent -> output received, ns), then the host's
/// segments (its sample received -> published into its ring, -> the stage had it, the stage's
/// step, -> the host had the output, the emulated hold, -> handed to Zenoh; ns).
pub const ENV_BRIDGE_SEGMENTS: &str = "QCB_BRIDGE_SEGMENTS";
/// The u32 fields of one tick in the [`ENV_BRIDGE_SEGMENTS`] file.
pub const BRIDGE_SEGMENT_FIELDS: usize = 8;
/// Longest run id: keeps the event socket paths (`<root>/<prefix><up to 39 digits>.event`) under
/// the 108-byte `sun_path` limit with the default base.
pub const MAX_RUN_ID_LEN: usize = 18;

/// The names of one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunNames {
    pub run_id: String,
    /// iceoryx2 file prefix, `qcb_<id>_`.
    pub prefix: String,
    /// iceoryx2 root path of the run, `<base>/<id>` (no trailing slash).
    pub root: PathBuf,
    /// The service-name prefix, `qcb/<id>/v<WIRE_VERSION>`.
    pub service_prefix: String,
}

/// Checks a run id: 1..=18 of `[A-Za-z0-9-]`.
pub fn validate_run_id(id: &str) -> Result<(), RuntimeError> {
    let bad = |why: String| RuntimeError::RunId {
        id: id.to_string(),
        why,
    };
    if id.is_empty() || id.len() > MAX_RUN_ID_LEN {
        return Err(bad(format!("must be 1 to {MAX_RUN_ID_LEN} characters")));
    }
    if !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
        return Err(bad("only letters, digits and '-' are allowed".into()));
    }
    Ok(())
}

/// The base directory of the per-run roots (`$QCB_IOX_BASE` or the default).
pub fn iox_base() -> PathBuf {
    match std::env::var_os(ENV_IOX_BASE) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => PathBuf::from(DEFAULT_IOX_BASE),
    }
}

impl RunNames {
    /// The names of run `id` under the base directory [`iox_base`].
    pub fn new(id: &str) -> Result<RunNames, RuntimeError> {
        Self::with_base(id, iox_base())
    }

    pub fn with_base(id: &str, base: PathBuf) -> Result<RunNames, RuntimeError> {
        validate_run_id(id)?;
        let root = base.join(id);
        let root_s = root
            .to_str()
            .ok_or_else(|| RuntimeError::Names(format!("iceoryx2 root {root:?} is not UTF-8")))?;
        // <root>/qcb_<id>_<u128 port id, up to 39 digits>.event, plus the NUL of sun_path.
        if root_s.len() + 1 + 4 + id.len() + 1 + 39 + 6 > 107 {
            return Err(RuntimeError::Names(format!(
                "iceoryx2 root {root_s:?}: too long for unix socket paths"
            )));
        }
        Ok(RunNames {
            run_id: id.to_string(),
            prefix: format!("qcb_{id}_"),
            root,
            service_prefix: format!("qcb/{id}/v{WIRE_VERSION}"),
        })
    }

    /// A fresh run id for this process: `<pid>-<monotonic ns, base 36>`.
    pub fn fresh_id() -> String {
        let ns = crate::rt::now_ns();
        format!("{}-{}", std::process::id(), base36(ns % 36u64.pow(8)))
    }

    /// The iceoryx2 config of the run: own prefix and root, nothing loaded from files.
    pub fn iox_config(&self) -> Result<Config, RuntimeError> {
        let mut cfg = Config::default();
        cfg.global.prefix = FileName::new(self.prefix.as_bytes()).map_err(|e| {
            RuntimeError::Names(format!("iceoryx2 prefix {:?}: {e:?}", self.prefix))
        })?;
        let mut root = self.root.to_str().unwrap_or_default().to_string();
        root.push('/');
        let path = Path::new(root.as_bytes())
            .map_err(|e| RuntimeError::Names(format!("iceoryx2 root {root:?}: {e:?}")))?;
        cfg.global.set_root_path(&path);
        Ok(cfg)
    }

    /// The iceoryx2 service name of a topic in this run.
    pub fn service_name(&self, topic: Topic) -> Result<ServiceName, RuntimeError> {
        let s = topic.service_name(&self.service_prefix);
        ServiceName::new(&s).map_err(|e| RuntimeError::Names(format!("service name {s:?}: {e:?}")))
    }
}

fn base36(mut v: u64) -> String {
    const DIGITS: &[u8; 36] = b"0123456789abcdefghijklmnopqrstuvwxyz";
    let mut out = Vec::new();
    loop {
        out.push(DIGITS[(v % 36) as usize]);
        v /= 36;
        if v == 0 {
            break;
        }
    }
    out.reverse();
    String::from_utf8(out).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked() {
        assert!(validate_run_id("abc-123").is_ok());
        assert!(validate_run_id("").is_err());
        assert!(validate_run_id("a_b").is_err());
        assert!(validate_run_id("a/b").is_err());
        assert!(validate_run_id(&"x".repeat(MAX_RUN_ID_LEN + 1)).is_err());
        assert!(RunNames::new(&"x".repeat(MAX_RUN_ID_LEN)).is_ok());
        let id = RunNames::fresh_id();
        assert!(validate_run_id(&id).is_ok(), "{id}");
    }

    #[test]
    fn names_derive_from_the_id() {
        let n = RunNames::with_base("t1", PathBuf::from("/tmp/x")).unwrap();
        assert_eq!(n.prefix, "qcb_t1_");
        assert_eq!(n.root, PathBuf::from("/tmp/x/t1"));
        assert_eq!(
            n.service_name(Topic::Plant).unwrap().as_str(),
            format!("qcb/t1/v{WIRE_VERSION}/plant")
        );
        let cfg = n.iox_config().unwrap();
        assert_eq!(cfg.global.prefix.as_bytes(), b"qcb_t1_");
    }
}
