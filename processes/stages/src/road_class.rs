//! The ISO 8608 road classes (a leaf: the shaped road and the profile generator both use it).

use serde::{Deserialize, Serialize};

/// ISO 8608 road classes; Gd(Omega0) is the geometric mean of each class, 1e-6 m^3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RoadClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl RoadClass {
    /// Gd(Omega0), m^3.
    pub fn gd0(self) -> f64 {
        let i = self as i32; // A = 0
        1e-6 * 4f64.powi(i)
    }
}
