//! The scenario error, and the checks that the validation functions of the sections share.

/// A scenario error: where (file, key) and what. Shown as "origin: key: msg", or "origin: msg"
/// when there is no key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{origin}: {key}{sep}{msg}", sep = if .key.is_empty() { "" } else { ": " })]
pub struct ScenarioError {
    pub origin: String,
    /// Dotted key path ("road.class"), or "" for a syntax error (then `msg` has the line).
    pub key: String,
    pub msg: String,
}

/// The checks of values that the types do not make, for one origin (file). Every check returns
/// the first failing key's error.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Check<'a> {
    pub origin: &'a str,
}

impl Check<'_> {
    /// The error at `key`.
    pub fn bad<T>(&self, key: &str, msg: String) -> Result<T, ScenarioError> {
        Err(ScenarioError {
            origin: self.origin.to_string(),
            key: key.to_string(),
            msg,
        })
    }

    /// Every value finite and > 0.
    pub fn positive(&self, values: &[(&str, f64)]) -> Result<(), ScenarioError> {
        for &(k, v) in values {
            if !(v.is_finite() && v > 0.0) {
                return self.bad(k, format!("must be a finite number > 0 (got {v})"));
            }
        }
        Ok(())
    }

    /// Every value finite and >= 0.
    pub fn non_negative(&self, values: &[(&str, f64)]) -> Result<(), ScenarioError> {
        for &(k, v) in values {
            if !(v.is_finite() && v >= 0.0) {
                return self.bad(k, format!("must be a finite number >= 0 (got {v})"));
            }
        }
        Ok(())
    }

    /// Every value finite and within its physical bounds `[lo, hi]` (docs/scenarios.md says
    /// why each bound is where it is: `why` is that reason, in a few words).
    pub fn within(&self, values: &[(&str, f64, f64, f64, &str)]) -> Result<(), ScenarioError> {
        for &(k, v, lo, hi, why) in values {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return self.bad(
                    k,
                    format!("must be within [{lo:e}, {hi:e}] ({why}; got {v:e})"),
                );
            }
        }
        Ok(())
    }

    /// Every value finite.
    pub fn finite(&self, values: &[(&str, f64)]) -> Result<(), ScenarioError> {
        for &(k, v) in values {
            if !v.is_finite() {
                return self.bad(k, format!("must be a finite number (got {v})"));
            }
        }
        Ok(())
    }

    /// Every element of the array `key` finite (the error names `key[i]`).
    pub fn finite_elements(&self, key: &str, values: &[f64]) -> Result<(), ScenarioError> {
        for (i, v) in values.iter().enumerate() {
            if !v.is_finite() {
                return self.bad(
                    &format!("{key}[{i}]"),
                    format!("must be a finite number (got {v})"),
                );
            }
        }
        Ok(())
    }

    /// A time in seconds that is a whole number of milliseconds (ticks), at most 1e6 s.
    pub fn whole_ms(&self, key: &str, v: f64) -> Result<(), ScenarioError> {
        let ticks = v * 1000.0;
        if (ticks - ticks.round()).abs() > 1e-6 {
            return self.bad(
                key,
                format!("must be a whole number of milliseconds (got {v} s)"),
            );
        }
        if ticks > 1e9 {
            return self.bad(key, format!("is too long (got {v} s; at most 1e6 s)"));
        }
        Ok(())
    }
}
