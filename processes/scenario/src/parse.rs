//! Reading and writing the scenario file: TOML text to a table, `--set key.path=value`
//! overrides, the table to a [`Scenario`] (unknown keys are errors, named by their dotted path),
//! and the resolved scenario back to TOML. No file I/O: the caller reads the file and names it
//! in `origin`.

use crate::error::ScenarioError;
use crate::scenario::Scenario;

/// Parses a `--set` value as a TOML value (number, bool, array, quoted string); anything that
/// is not valid TOML is taken as a bare string (`road.class=C`).
pub fn parse_set_value(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// Applies `key.path=value` overrides to a parsed table. The path's tables are created as needed;
/// whether the key exists is decided by the schema when the table is deserialised.
pub fn apply_sets(
    table: &mut toml::Table,
    sets: &[String],
    origin: &str,
) -> Result<(), ScenarioError> {
    for s in sets {
        let err = |msg: String| ScenarioError {
            origin: origin.to_string(),
            key: String::new(),
            msg,
        };
        let Some((path, value)) = s.split_once('=') else {
            return Err(err(format!("--set {s}: expected key.path=value")));
        };
        let parts: Vec<&str> = path.trim().split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(err(format!("--set {s}: empty key in path `{path}`")));
        }
        let mut t = &mut *table;
        for (i, p) in parts.iter().enumerate() {
            if i + 1 == parts.len() {
                t.insert((*p).to_string(), parse_set_value(value.trim()));
            } else {
                let entry = t
                    .entry((*p).to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                match entry {
                    toml::Value::Table(next) => t = next,
                    _ => {
                        return Err(ScenarioError {
                            origin: origin.to_string(),
                            key: parts[..=i].join("."),
                            msg: format!("--set {s}: `{}` is not a table", parts[..=i].join(".")),
                        })
                    }
                }
            }
        }
    }
    Ok(())
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map(|i| before.len() - i)
        .unwrap_or(before.len() + 1);
    (line, col)
}

/// Parses TOML text into a table; a syntax error is one line with its position.
pub fn parse_table(text: &str, origin: &str) -> Result<toml::Table, ScenarioError> {
    toml::from_str::<toml::Table>(text).map_err(|e| {
        let pos = e.span().map(|s| {
            let (l, c) = line_col(text, s.start);
            format!("line {l}, column {c}: ")
        });
        ScenarioError {
            origin: origin.to_string(),
            key: String::new(),
            msg: format!(
                "{}{}",
                pos.unwrap_or_default(),
                e.message().trim().replace('\n', " ")
            ),
        }
    })
}

impl Scenario {
    /// Parses and validates a scenario.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        Self::from_toml_with_sets(text, &[], origin)
    }

    /// Parses, applies `--set` overrides, deserialises (unknown keys are errors) and validates.
    pub fn from_toml_with_sets(
        text: &str,
        sets: &[String],
        origin: &str,
    ) -> Result<Scenario, ScenarioError> {
        let mut table = parse_table(text, origin)?;
        apply_sets(&mut table, sets, origin)?;
        Self::from_table(table, origin)
    }

    pub fn from_table(table: toml::Table, origin: &str) -> Result<Scenario, ScenarioError> {
        let scn: Scenario =
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                let mut key = e.path().to_string();
                if key == "." {
                    key.clear();
                }
                let msg = e.inner().message().trim().replace('\n', " ");
                ScenarioError {
                    origin: origin.to_string(),
                    key,
                    msg,
                }
            })?;
        let mut scn = scn;
        // The limits as given, before each defaults to the other: an error names the key given.
        let chk = crate::error::Check { origin };
        let (lo, hi) = crate::plant::FA_MAX_BOUNDS;
        for (key, v) in [
            ("controller.fa_max", scn.controller.fa_max),
            ("plant.fa_max", scn.plant.fa_max),
        ] {
            if let Some(v) = v {
                chk.within(&[(key, v, lo, hi, "an actuator's force, N")])?;
            }
        }
        scn.resolve_fa_max();
        scn.validate(origin)?;
        Ok(scn)
    }

    /// The actuator's limit belongs to the plant (`plant.fa_max`); a file of an earlier version
    /// gives it as `controller.fa_max`. Each of the two keys defaults to the other, then to
    /// 2100 N, so that the resolved scenario holds both.
    fn resolve_fa_max(&mut self) {
        let (p, c) = (self.plant.fa_max, self.controller.fa_max);
        let d = Some(crate::plant::DEFAULT_FA_MAX);
        self.plant.fa_max = p.or(c).or(d);
        self.controller.fa_max = c.or(p).or(d);
    }

    /// The resolved scenario as TOML (every key, defaults filled in).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise scenario: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::err;
    use qc_stages::road::RoadClass;

    #[test]
    fn an_empty_file_is_the_default_scenario() {
        let s = Scenario::from_toml_str("", "x.toml").unwrap();
        let mut d = Scenario::default();
        d.resolve_fa_max();
        assert_eq!(s, d);
        // The resolved TOML reads back to the same scenario.
        assert_eq!(
            Scenario::from_toml_str(&s.to_toml_string(), "r").unwrap(),
            s
        );
    }

    #[test]
    fn errors_name_the_key() {
        let e = err("[road]\nclas = \"B\"\n", &[]);
        assert_eq!(e.key, "road.clas");
        assert!(e.msg.contains("clas"), "{e}");
        let e = err("[road]\nclass = \"Z\"\n", &[]);
        assert_eq!(e.key, "road.class", "{e}");
        let e = err("[road]\nspeed = \"fast\"\n", &[]);
        assert_eq!(e.key, "road.speed", "{e}");
        let e = err("[road]\nspeed = -20.0\n", &[]);
        assert_eq!(e.key, "road.speed", "{e}");
        let e = err("[plant]\nmu = -100\n", &[]);
        assert_eq!(e.key, "plant.mu", "{e}");
        let e = err("[sensor]\nr1 = nan\n", &[]);
        assert_eq!(e.key, "sensor.r1", "{e}");
        let e = err("[plant]\nds0 = 0.1\n", &[]);
        assert_eq!(e.key, "plant.ds0", "{e}");
        let e = err("duration = 1.0005\n", &[]);
        assert_eq!(e.key, "duration", "{e}");
        let e = err("seed = \n", &[]);
        assert!(e.msg.contains("line 1"), "{e}");
        assert!(!e.to_string().contains('\n'));
    }

    #[test]
    fn set_overrides_by_dotted_path() {
        let s = Scenario::from_toml_with_sets(
            "",
            &["road.class=C".into(), "plant.k2s=0".into(), "seed=7".into()],
            "x",
        )
        .unwrap();
        assert_eq!(s.road.class, RoadClass::C);
        assert_eq!(s.plant.k2s, 0.0);
        assert_eq!(s.seed, 7);
        let s = Scenario::from_toml_with_sets(
            "",
            &["controller.osmc.delta=[1.0, 2.0, 3.0]".into()],
            "x",
        )
        .unwrap();
        assert_eq!(s.controller.osmc.delta, [1.0, 2.0, 3.0]);
        let e = err("", &["road.colour=red"]);
        assert_eq!(e.key, "road.colour");
        assert!(e.msg.contains("colour"));
        let e = err("", &["nokey"]);
        assert!(e.msg.contains("key.path=value"));
    }
}
