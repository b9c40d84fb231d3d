//! `[road]`: the road class, its form, the vehicle speed, the road model, and a measured
//! profile's file (read by [`RoadCfg::load_file`], the one place a road touches the disk).

use crate::error::{Check, ScenarioError};
use qc_stages::road::{RoadClass, RoadForm, RoadModel};
use qc_stages::road_profile::{ProfileTable, TableError};
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The largest road file read, bytes (16 MiB: 400,000 lines of two numbers and then some).
pub const ROAD_FILE_MAX_BYTES: u64 = 16 << 20;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadCfg {
    pub class: RoadClass,
    /// The random road's generator: "iso8608" (the standard's PSD) or "thesis" (eq 6.7-6.13).
    pub form: RoadForm,
    /// Vehicle speed V, m/s.
    pub speed: f64,
    /// alpha, rad/m (the thesis form's filter).
    pub alpha: f64,
    pub model: RoadModel,
    /// `model = "profile"`: the CSV file (relative paths resolve against the scenario file's
    /// folder; the resolved scenario holds the absolute path).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<PathBuf>,
    /// The profile read from `file` (not part of the TOML).
    #[serde(skip)]
    pub profile: LoadedProfile,
}

impl Default for RoadCfg {
    fn default() -> Self {
        RoadCfg {
            class: RoadClass::B,
            form: RoadForm::Iso8608,
            speed: 20.0,
            alpha: 0.1101,
            model: RoadModel::Shaped,
            file: None,
            profile: LoadedProfile::default(),
        }
    }
}

/// A measured profile once read (shared by every stage built from the scenario, never copied).
#[derive(Debug, Clone, Default)]
pub struct LoadedProfile(pub Option<Arc<ProfileTable>>);

impl PartialEq for LoadedProfile {
    /// Two scenarios are equal when their keys are: the table follows from `road.file`.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// `[road]`: speed and alpha > 0 (the class, form and model are checked by their types); a
/// `file` exactly when the model is "profile".
/// ISO 8608's band of spatial frequencies, cycles/m: the roads it classifies.
pub const ISO8608_N_BAND: (f64, f64) = (0.011, 2.83);

/// The bounds of the speed, m/s. Below 0.5 Hz / 2.83 cycles/m = 0.177 m/s not even the road's
/// shortest waves (ISO 8608's highest spatial frequency) reach Wk's band (0.5 Hz up): the car
/// stands still as far as comfort goes, and a "Not uncomfortable" would say nothing. Above
/// 100 m/s (360 km/h) no road vehicle drives an ISO 8608 road.
pub const SPEED_BOUNDS: (f64, f64) = (0.177, 100.0);

/// The bounds of the shaped road's alpha, rad/m: its spectrum's corner alpha / (2 pi) lies in
/// ISO 8608's band of spatial frequencies, 0.011 to 2.83 cycles/m.
pub const ALPHA_BOUNDS: (f64, f64) = (0.069, 17.8);

pub(crate) fn validate_road(r: &RoadCfg, chk: Check) -> Result<(), ScenarioError> {
    chk.within(&[
        (
            "road.speed",
            r.speed,
            SPEED_BOUNDS.0,
            SPEED_BOUNDS.1,
            "m/s: slower, no wave of an ISO 8608 road reaches Wk's band from 0.5 Hz; faster, no road vehicle",
        ),
        (
            "road.alpha",
            r.alpha,
            ALPHA_BOUNDS.0,
            ALPHA_BOUNDS.1,
            "rad/m: the road spectrum's corner within ISO 8608's 0.011..2.83 cycles/m",
        ),
    ])?;
    match (r.model, &r.file) {
        (RoadModel::Profile, None) => chk.bad(
            "road.file",
            "road.model = \"profile\" needs road.file (a CSV of distance_m,height_m or time_s,height_m)".into(),
        ),
        (RoadModel::Profile, Some(_)) | (_, None) => Ok(()),
        (_, Some(_)) => chk.bad(
            "road.file",
            "is only read with road.model = \"profile\"".into(),
        ),
    }
}

impl RoadCfg {
    /// Reads `road.file` when the model is "profile": a relative path resolves against `dir` (the
    /// scenario file's folder) and is replaced by the absolute path; the table must cover the
    /// run's longest length (`max_ticks` at 1 ms) at `road.speed`. Errors name the road file (and
    /// its line).
    pub fn load_file(&mut self, dir: &Path, max_ticks: u64) -> Result<(), ScenarioError> {
        let Some(file) = self.file.clone() else {
            return Ok(());
        };
        if self.model != RoadModel::Profile {
            return Ok(());
        }
        let path = if file.is_absolute() {
            file
        } else {
            dir.join(file)
        };
        let path = std::path::absolute(&path).unwrap_or(path);
        let origin = path.display().to_string();
        let text = read_capped(&path).map_err(|e| ScenarioError {
            origin: origin.clone(),
            key: String::new(),
            msg: e.to_string(),
        })?;
        let table = parse_profile_csv(&text, self.speed, &origin)?;
        let need = self.speed * max_ticks as f64 * 1e-3;
        if table.length() < need {
            return Err(ScenarioError {
                origin,
                key: String::new(),
                msg: format!(
                    "the profile covers {:.3} m, the run needs {need:.3} m ({} s at road.speed = {} m/s)",
                    table.length(),
                    max_ticks as f64 * 1e-3,
                    self.speed
                ),
            });
        }
        self.file = Some(path);
        self.profile = LoadedProfile(Some(Arc::new(table)));
        Ok(())
    }
}

/// Why a file a scenario names (its road file; the scenario file itself, in qc-analysis) cannot
/// be read.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// It cannot be opened or read.
    #[error("cannot read the {what}: {source}")]
    Read {
        what: &'static str,
        source: std::io::Error,
    },
    /// A FIFO, a device, a folder, a socket.
    #[error("the {what} is {kind}, not a regular file")]
    NotRegular {
        what: &'static str,
        kind: &'static str,
    },
    #[error("the road file is larger than {} MiB", ROAD_FILE_MAX_BYTES >> 20)]
    RoadTooLarge,
    #[error("the road file is not UTF-8 text")]
    RoadNotUtf8,
}

/// The file's text, at most [`ROAD_FILE_MAX_BYTES`].
/// Opens `path` for reading if it is a regular file (after links): a FIFO, a device or a
/// folder is refused, `what` naming the file. Opened without blocking (a FIFO with no writer
/// would block a plain open for ever), then checked on the open file itself (no race with a
/// file swapped in between).
pub fn open_regular(path: &Path, what: &'static str) -> Result<std::fs::File, FileError> {
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let unreadable = |source| FileError::Read { what, source };
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(unreadable)?;
    let t = f.metadata().map_err(unreadable)?.file_type();
    let kind = if t.is_file() {
        return Ok(f);
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_dir() {
        "a folder"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    };
    Err(FileError::NotRegular { what, kind })
}

fn read_capped(path: &Path) -> Result<String, FileError> {
    let f = open_regular(path, "road file")?;
    let mut bytes = Vec::new();
    f.take(ROAD_FILE_MAX_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| FileError::Read {
            what: "road file",
            source,
        })?;
    if bytes.len() as u64 > ROAD_FILE_MAX_BYTES {
        return Err(FileError::RoadTooLarge);
    }
    String::from_utf8(bytes).map_err(|_| FileError::RoadNotUtf8)
}

/// The first column of a profile CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Abscissa {
    Distance,
    Time,
}

/// Parses a profile CSV: `#` comment lines and blank lines are skipped; the first other line is
/// the header `distance_m,height_m` or `time_s,height_m` (a time column is turned into distance
/// by `speed`); then one point per line, strictly increasing in the first column, finite. Errors
/// are `origin: line N: ...`.
pub fn parse_profile_csv(
    text: &str,
    speed: f64,
    origin: &str,
) -> Result<ProfileTable, ScenarioError> {
    let err = |line: usize, msg: String| ScenarioError {
        origin: origin.to_string(),
        key: String::new(),
        msg: if line > 0 {
            format!("line {line}: {msg}")
        } else {
            msg
        },
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = lines
        .next()
        .ok_or_else(|| err(0, "the road file has no header line".into()))?;
    let abscissa = parse_header(header).map_err(|e| err(hline, e.to_string()))?;
    let scale = match abscissa {
        Abscissa::Distance => 1.0,
        Abscissa::Time => speed,
    };
    let (mut d, mut z, mut line_of) = (Vec::new(), Vec::new(), Vec::new());
    for (n, l) in lines {
        let cols: Vec<&str> = l.split(',').map(str::trim).collect();
        if cols.len() != 2 {
            return Err(err(n, format!("expected 2 columns, found {}", cols.len())));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| err(n, format!("`{s}` is not a number")))
        };
        d.push(num(cols[0])? * scale);
        z.push(num(cols[1])?);
        line_of.push(n);
    }
    let line = |i: usize| line_of.get(i).copied().unwrap_or(hline);
    ProfileTable::from_points(d, z).map_err(|e| match e {
        TableError::TooFew => err(0, "the road file has fewer than 2 points".into()),
        TableError::NotFinite(i) => err(line(i), "not a finite number (NaN or infinite)".into()),
        TableError::NotIncreasing(i) => err(
            line(i),
            format!(
                "the {} does not increase from the line before (the file must be sorted)",
                match abscissa {
                    Abscissa::Distance => "distance",
                    Abscissa::Time => "time",
                }
            ),
        ),
    })
}

/// What is wrong with a profile CSV's header.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
enum HeaderError {
    #[error("the header must be `distance_m,height_m` or `time_s,height_m` (got `{0}`)")]
    Columns(String),
    #[error("distance unit `{0}` is not metres (write distance_m)")]
    DistanceUnit(String),
    #[error("time unit `{0}` is not seconds (write time_s)")]
    TimeUnit(String),
    #[error("the first column must be distance_m or time_s (got `{0}`)")]
    First(String),
    #[error("height unit `{0}` is not metres (write height_m)")]
    HeightUnit(String),
    #[error("the second column must be height_m (got `{0}`)")]
    Second(String),
}

/// `distance_m,height_m` or `time_s,height_m`; another unit is named in the error.
fn parse_header(header: &str) -> Result<Abscissa, HeaderError> {
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let [first, second] = cols[..] else {
        return Err(HeaderError::Columns(header.into()));
    };
    let unit = |c: &str, quantity: &str| c.strip_prefix(quantity).map(|u| u.to_string());
    let abscissa = match (unit(first, "distance_"), unit(first, "time_")) {
        (Some(u), _) if u == "m" => Abscissa::Distance,
        (Some(u), _) => return Err(HeaderError::DistanceUnit(u)),
        (_, Some(u)) if u == "s" => Abscissa::Time,
        (_, Some(u)) => return Err(HeaderError::TimeUnit(u)),
        _ => return Err(HeaderError::First(first.into())),
    };
    match unit(second, "height_") {
        Some(u) if u == "m" => Ok(abscissa),
        Some(u) => Err(HeaderError::HeightUnit(u)),
        None => Err(HeaderError::Second(second.into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ProfileTable, String> {
        parse_profile_csv(text, 10.0, "x.csv").map_err(|e| e.to_string())
    }

    #[test]
    fn a_profile_csv_parses_by_distance_or_by_time() {
        let t = parse("# made by hand\ndistance_m,height_m\n0,0.0\n1.0, 0.01\n3,0\n").unwrap();
        assert_eq!(t.length(), 3.0);
        assert!((t.height_at(0.5) - 0.005).abs() < 1e-15);
        let t = parse("time_s,height_m\n0,0\n0.5,0.02\n").unwrap();
        assert_eq!(t.length(), 5.0, "0.5 s at 10 m/s");
    }

    #[test]
    fn bad_profile_files_name_the_file_and_the_line() {
        let cases = [
            ("", "x.csv: the road file has no header line"),
            (
                "distance_mm,height_m\n",
                "x.csv: line 1: distance unit `mm` is not metres",
            ),
            (
                "distance_m,height_in\n",
                "x.csv: line 1: height unit `in` is not metres",
            ),
            (
                "time_ms,height_m\n",
                "x.csv: line 1: time unit `ms` is not seconds",
            ),
            ("x,height_m\n", "x.csv: line 1: the first column must be"),
            (
                "distance_m,height_m\n0,0\n",
                "x.csv: the road file has fewer than 2 points",
            ),
            (
                "distance_m,height_m\n0,0\n2,0\n# c\n1,0\n",
                "x.csv: line 5: the distance does not increase",
            ),
            (
                "distance_m,height_m\n0,0\n1,NaN\n",
                "x.csv: line 3: not a finite number",
            ),
            (
                "distance_m,height_m\n0,0\n1,abc\n",
                "x.csv: line 3: `abc` is not a number",
            ),
            (
                "distance_m,height_m\n0,0\n1,2,3\n",
                "x.csv: line 3: expected 2 columns",
            ),
        ];
        for (text, want) in cases {
            let e = parse(text).unwrap_err();
            assert!(e.starts_with(want), "{text:?}: {e}");
        }
    }
}
