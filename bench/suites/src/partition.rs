//! Partitioned sweeps (`bench regress` and `bench study`): `--partition K/N` runs a
//! deterministic share of a run's jobs (the (case, seed) pairs, in the run's order) and writes a
//! part file; `--merge PARTS...` checks the parts against each other and against the run the
//! merging process would make, and puts the results back in the run's order, so that the
//! reports written from them are the very bytes of the unpartitioned run.
//!
//! The share is round robin: job j (0-based) belongs to part K of N when j mod N = K - 1, so the
//! seeds of one case, which cost alike, spread over the parts. Any batch engine that can run N
//! copies of one command with an index (a CI matrix, a Slurm array, xargs) feeds it; see
//! `deploy/`.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The part file's format tag (changes when the layout does).
pub const PART_FORMAT: &str = "qcbench-part/2";

/// The bench version a part file records: parts of different versions do not merge.
pub const BENCH_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Why a `--partition` does not parse, a part does not encode, or a set of parts does not merge.
/// All but [`PartitionError::Encode`] are the input's fault (the flag or the files given).
#[derive(Debug, thiserror::Error)]
pub enum PartitionError {
    /// `--partition` is not K/N with 1 <= K <= N.
    #[error("`{text}`: expected K/N with 1 <= K <= N (e.g. 2/8)")]
    Spec { text: String },
    /// A part's results cannot be written as JSON.
    #[error("cannot encode the part: {0}")]
    Encode(serde_json::Error),
    /// `--merge` without files.
    #[error("--merge: no part files given")]
    NoParts,
    /// A part file cannot be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A file that is not a part file at all.
    #[error("{}: not a part file (`bench {command} --partition K/N` writes them): {source}", path.display())]
    NotAPart {
        path: PathBuf,
        command: String,
        source: serde_json::Error,
    },
    /// A part file of another layout.
    #[error("{}: part format `{format}`, this bench reads `{PART_FORMAT}`", path.display())]
    Format { path: PathBuf, format: String },
    /// A part of the other command (`regress`, `study`).
    #[error("{}: a part of `bench {of}`, not of `bench {command}`", path.display())]
    Command {
        path: PathBuf,
        of: String,
        command: String,
    },
    /// A part file whose header reads but whose results do not.
    #[error("{}: a broken part file: {source}", path.display())]
    Broken {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// A part written by another version of the bench.
    #[error("{}: written by bench {version}, this is bench {BENCH_VERSION}: run every part and the merge with one bench", path.display())]
    Version { path: PathBuf, version: String },
    /// A part of another run (other scenarios, `--set` or `--seeds`).
    #[error("{}: a part of another run ({jobs} jobs, fingerprint {fingerprint}; this merge's run has {want_jobs} jobs, fingerprint {want_fingerprint}): run every part and the merge with the same scenario paths, --set and --seeds", path.display())]
    OtherRun {
        path: PathBuf,
        jobs: usize,
        fingerprint: String,
        want_jobs: usize,
        want_fingerprint: String,
    },
    /// A part of another N than the first part's.
    #[error("{}: part {k}/{n} does not go with {first}, part {first_k}/{first_n}", path.display())]
    OtherN {
        path: PathBuf,
        k: usize,
        n: usize,
        first: String,
        first_k: usize,
        first_n: usize,
    },
    /// Two files of the same part.
    #[error("{} and {} are both part {k}/{n}", path.display(), other.display())]
    Twice {
        path: PathBuf,
        other: PathBuf,
        k: usize,
        n: usize,
    },
    /// A part whose jobs are not its share (an edited or truncated file).
    #[error("{}: part {k}/{n} holds jobs {held} but its share is {share} (an edited or truncated file)", path.display())]
    Share {
        path: PathBuf,
        k: usize,
        n: usize,
        held: String,
        share: String,
    },
    /// Parts missing from the set.
    #[error("--merge: part(s) {missing} missing ({given} of {n} given)")]
    Missing {
        missing: String,
        given: usize,
        n: usize,
    },
}

impl PartitionError {
    /// Whether the input (the flag or the part files given) is at fault, rather than the writing.
    pub fn is_input(&self) -> bool {
        !matches!(self, PartitionError::Encode(_))
    }
}

/// One share of a run: part `k` of `n` (1 <= k <= n).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Partition {
    pub k: usize,
    pub n: usize,
}

impl std::str::FromStr for Partition {
    type Err = PartitionError;
    fn from_str(s: &str) -> Result<Self, PartitionError> {
        let bad = || PartitionError::Spec { text: s.into() };
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Partition { k, n })
    }
}

impl std::fmt::Display for Partition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Partition {
    /// Whether job `j` (0-based, in the run's job order) is this part's.
    pub fn owns(&self, j: usize) -> bool {
        j % self.n == self.k - 1
    }
    /// This part's jobs among `total`.
    pub fn share(&self, total: usize) -> Vec<usize> {
        (0..total).filter(|&j| self.owns(j)).collect()
    }
    /// The part file's default name.
    pub fn file_name(&self, command: &str) -> String {
        format!("{command}.part-{}-of-{}.json", self.k, self.n)
    }
}

/// A stable 64-bit hash (FNV-1a) of a run's description, so that parts of another scenario set
/// or other options are refused. (Stable across builds and platforms, unlike std's hasher; six
/// lines, so no crate.)
pub fn fingerprint(description: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in description.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// What a part file holds: who wrote it, for which run, and its jobs' results.
#[derive(Debug, Serialize, Deserialize)]
pub struct PartFile<T> {
    pub format: String,
    /// `regress` or `study`.
    pub command: String,
    pub bench_version: String,
    /// [`fingerprint`] of the run's description (scenarios resolved, seeds, options).
    pub fingerprint: String,
    /// The whole run's job count.
    pub jobs: usize,
    pub k: usize,
    pub n: usize,
    /// (job index, result), in job order.
    pub results: Vec<(usize, T)>,
}

impl<T: Serialize> PartFile<T> {
    pub fn new(
        command: &str,
        fingerprint: String,
        jobs: usize,
        part: Partition,
        results: Vec<(usize, T)>,
    ) -> Self {
        PartFile {
            format: PART_FORMAT.into(),
            command: command.into(),
            bench_version: BENCH_VERSION.into(),
            fingerprint,
            jobs,
            k: part.k,
            n: part.n,
            results,
        }
    }

    /// The file's text (JSON; floats round-trip exactly with serde_json's `float_roundtrip`).
    pub fn to_text(&self) -> Result<String, PartitionError> {
        serde_json::to_string(self).map_err(PartitionError::Encode)
    }
}

/// Reads the part files, checks them, and returns every job's result in job order. `command`,
/// `fp` and `jobs` describe the run the merging process would make from its own arguments;
/// every part must be of that run, of this bench version, and the parts must be 1..=N of one
/// N, each once, each holding exactly its share.
pub fn merge<T: DeserializeOwned>(
    paths: &[PathBuf],
    command: &str,
    fp: &str,
    jobs: usize,
) -> Result<Vec<T>, PartitionError> {
    if paths.is_empty() {
        return Err(PartitionError::NoParts);
    }
    let mut parts: Vec<(PathBuf, PartFile<T>)> = Vec::new();
    for p in paths {
        let part = read_part::<T>(p, command)?;
        parts.push((p.clone(), part));
    }
    let n = parts[0].1.n;
    let first = parts[0].0.display().to_string();
    let mut seen: Vec<Option<&Path>> = vec![None; n];
    for (p, part) in &parts {
        let path = p.clone();
        if part.bench_version != BENCH_VERSION {
            return Err(PartitionError::Version {
                path,
                version: part.bench_version.clone(),
            });
        }
        if part.fingerprint != fp || part.jobs != jobs {
            return Err(PartitionError::OtherRun {
                path,
                jobs: part.jobs,
                fingerprint: part.fingerprint.clone(),
                want_jobs: jobs,
                want_fingerprint: fp.into(),
            });
        }
        if part.n != n || part.k == 0 || part.k > n {
            return Err(PartitionError::OtherN {
                path,
                k: part.k,
                n: part.n,
                first: first.clone(),
                first_k: parts[0].1.k,
                first_n: n,
            });
        }
        if let Some(other) = seen[part.k - 1] {
            return Err(PartitionError::Twice {
                path,
                other: other.to_path_buf(),
                k: part.k,
                n,
            });
        }
        seen[part.k - 1] = Some(p.as_path());
        let share = Partition { k: part.k, n }.share(jobs);
        let held: Vec<usize> = part.results.iter().map(|(j, _)| *j).collect();
        if held != share {
            return Err(PartitionError::Share {
                path,
                k: part.k,
                n,
                held: list(&held),
                share: list(&share),
            });
        }
    }
    let missing: Vec<String> = (0..n)
        .filter(|&i| seen[i].is_none())
        .map(|i| format!("{}/{n}", i + 1))
        .collect();
    if !missing.is_empty() {
        return Err(PartitionError::Missing {
            missing: missing.join(", "),
            given: parts.len(),
            n,
        });
    }
    let mut out: Vec<Option<T>> = (0..jobs).map(|_| None).collect();
    for (_, part) in parts {
        for (j, r) in part.results {
            out[j] = Some(r);
        }
    }
    // Every slot is filled: the shares of 1..=N cover 0..jobs and each part held its share.
    Ok(out.into_iter().flatten().collect())
}

fn read_part<T: DeserializeOwned>(p: &Path, command: &str) -> Result<PartFile<T>, PartitionError> {
    let text = std::fs::read_to_string(p).map_err(|source| PartitionError::Read {
        path: p.to_path_buf(),
        source,
    })?;
    // The header first, so that a part of the other command or format says so plainly.
    #[derive(Deserialize)]
    struct Header {
        format: String,
        command: String,
    }
    let h: Header = serde_json::from_str(&text).map_err(|source| PartitionError::NotAPart {
        path: p.to_path_buf(),
        command: command.into(),
        source,
    })?;
    if h.format != PART_FORMAT {
        return Err(PartitionError::Format {
            path: p.to_path_buf(),
            format: h.format,
        });
    }
    if h.command != command {
        return Err(PartitionError::Command {
            path: p.to_path_buf(),
            of: h.command,
            command: command.into(),
        });
    }
    serde_json::from_str(&text).map_err(|source| PartitionError::Broken {
        path: p.to_path_buf(),
        source,
    })
}

/// `0, 3, 6` (at most a few, then the count).
fn list(v: &[usize]) -> String {
    if v.len() <= 8 {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    } else {
        format!(
            "{}, ... ({} jobs)",
            v[..6]
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            v.len()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partitions_parse_and_cover_every_job_once() {
        assert_eq!(
            "2/3".parse::<Partition>().unwrap(),
            Partition { k: 2, n: 3 }
        );
        assert_eq!(
            "4/3".parse::<Partition>().unwrap_err().to_string(),
            "`4/3`: expected K/N with 1 <= K <= N (e.g. 2/8)"
        );
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", "1/3/4", ""] {
            assert!(bad.parse::<Partition>().is_err(), "{bad}");
        }
        for n in 1..6 {
            let mut all: Vec<usize> = (1..=n).flat_map(|k| Partition { k, n }.share(17)).collect();
            all.sort();
            assert_eq!(all, (0..17).collect::<Vec<_>>(), "n = {n}");
        }
        // More parts than jobs: the extra parts are empty, not an error.
        assert!(Partition { k: 5, n: 5 }.share(3).is_empty());
    }

    fn write(dir: &Path, name: &str, part: &PartFile<u32>) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, part.to_text().unwrap()).unwrap();
        p
    }

    fn part(k: usize, n: usize, jobs: usize, fp: &str) -> PartFile<u32> {
        let p = Partition { k, n };
        let results = p
            .share(jobs)
            .into_iter()
            .map(|j| (j, j as u32 * 10))
            .collect();
        PartFile::new("regress", fp.into(), jobs, p, results)
    }

    #[test]
    fn merge_orders_the_results_and_refuses_bad_sets_of_parts() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let p1 = write(&dir, "a.json", &part(1, 3, 7, "f"));
        let p2 = write(&dir, "b.json", &part(2, 3, 7, "f"));
        let p3 = write(&dir, "c.json", &part(3, 3, 7, "f"));
        let m: Vec<u32> = merge(&[p3.clone(), p1.clone(), p2.clone()], "regress", "f", 7).unwrap();
        assert_eq!(m, vec![0, 10, 20, 30, 40, 50, 60]);
        let err = |paths: &[PathBuf], fp: &str| {
            merge::<u32>(paths, "regress", fp, 7)
                .unwrap_err()
                .to_string()
        };
        let e = err(&[p1.clone(), p2.clone()], "f");
        assert!(e.contains("3/3 missing"), "{e}");
        let e = err(&[p1.clone(), p2.clone(), p2.clone()], "f");
        assert!(e.contains("both part 2/3"), "{e}");
        let e = err(&[p1.clone(), p2.clone(), p3.clone()], "g");
        assert!(e.contains("another run"), "{e}");
        let other_n = write(&dir, "d.json", &part(3, 4, 7, "f"));
        let e = err(&[p1.clone(), p2.clone(), other_n], "f");
        assert!(e.contains("does not go with"), "{e}");
        let mut old = part(3, 3, 7, "f");
        old.bench_version = "0.0.1".into();
        let old = write(&dir, "e.json", &old);
        let e = err(&[p1.clone(), p2.clone(), old], "f");
        assert!(e.contains("bench 0.0.1"), "{e}");
        let mut cut = part(3, 3, 7, "f");
        cut.results.pop();
        let cut = write(&dir, "f.json", &cut);
        let e = err(&[p1.clone(), p2.clone(), cut], "f");
        assert!(e.contains("its share is"), "{e}");
        let mut study = part(3, 3, 7, "f");
        study.command = "study".into();
        let study = write(&dir, "g.json", &study);
        let e = err(&[p1.clone(), p2.clone(), study], "f");
        assert!(e.contains("not of `bench regress`"), "{e}");
        std::fs::write(dir.join("h.json"), "{}").unwrap();
        let e = err(&[dir.join("h.json")], "f");
        assert!(e.contains("not a part file"), "{e}");
        let e = err(&[dir.join("nope.json")], "f");
        assert!(e.contains("cannot read"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
