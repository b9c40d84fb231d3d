//! The FMU's variables mapped to the controller's fields: which estimate field each input reads,
//! which command field each output gives, the value buffers the hot path fills, and the
//! scenario's `params`. Every variable that cannot be mapped is named, all together.

use crate::error::Problem;
use crate::model::{ModelDescription, VarType};
use qc_scenario::FmuStage;
use qc_stages::{Command, Estimate};
use std::ffi::c_int;

/// Estimate fields the FMU's inputs can read: (name, integer-valued).
const INPUT_FIELDS: [(&str, bool); 9] = [
    ("x1", false),
    ("x2", false),
    ("x3", false),
    ("x4", false),
    ("ds0", false),
    ("p55", false),
    ("window_std", false),
    ("active", true),
    ("stop", true),
];
/// Command fields the FMU's outputs can give: (name, integer-valued).
const OUTPUT_FIELDS: [(&str, bool); 6] = [
    ("fa", false),
    ("fa_raw", false),
    ("u", false),
    ("s", false),
    ("ex_abs", false),
    ("saturated", true),
];

#[inline]
pub(crate) fn est_real(e: &Estimate, i: usize) -> f64 {
    match i {
        0 => e.x1,
        1 => e.x2,
        2 => e.x3,
        3 => e.x4,
        4 => e.ds0,
        5 => e.p55,
        _ => e.window_std,
    }
}

#[inline]
pub(crate) fn est_int(e: &Estimate, i: usize) -> c_int {
    (if i == 7 { e.active } else { e.stop }) as c_int
}

#[inline]
pub(crate) fn cmd_set_real(c: &mut Command, i: usize, v: f64) {
    match i {
        0 => c.fa = v,
        1 => c.fa_raw = v,
        2 => c.u = v,
        3 => c.s = v,
        _ => c.ex_abs = v,
    }
}

/// One side of the exchange for one FMI type: value references, the field each maps to, and the
/// value buffer (preallocated).
#[derive(Default)]
pub(crate) struct Channel<T> {
    pub(crate) vr: Vec<u32>,
    pub(crate) field: Vec<usize>,
    pub(crate) val: Vec<T>,
}

impl<T: Default + Copy> Channel<T> {
    fn push(&mut self, vr: u32, field: usize) {
        self.vr.push(vr);
        self.field.push(field);
        self.val.push(T::default());
    }
}

pub(crate) type Inputs = (Channel<f64>, Channel<c_int>, Channel<c_int>);

/// The FMU's inputs and outputs mapped to the estimate's and the command's fields; every
/// variable that cannot be mapped is named.
pub(crate) fn map_variables(
    md: &ModelDescription,
    cfg: &FmuStage,
) -> Result<(Inputs, Inputs), Problem> {
    let mut errs: Vec<String> = Vec::new();
    for (var, field) in &cfg.map {
        match md.variable(var) {
            None => errs.push(format!(
                "map: `{var}` (-> {field}) is not a variable of the FMU"
            )),
            Some(v) if v.causality != "input" && v.causality != "output" => errs.push(format!(
                "map: `{var}` has causality {}, the map names inputs and outputs only",
                v.causality
            )),
            _ => {}
        }
    }
    let names = |fields: &[(&str, bool)]| fields.iter().map(|f| f.0).collect::<Vec<_>>().join(", ");
    let mut ins: Inputs = Default::default();
    let mut outs: Inputs = Default::default();
    let mut fa = false;
    for v in &md.variables {
        let (side, fields, chans) = match v.causality.as_str() {
            "input" => ("estimate", &INPUT_FIELDS[..], &mut ins),
            "output" => ("command", &OUTPUT_FIELDS[..], &mut outs),
            _ => continue,
        };
        let field = cfg.map.get(&v.name).map_or(v.name.as_str(), String::as_str);
        let Some(i) = fields.iter().position(|f| f.0 == field) else {
            errs.push(if cfg.map.contains_key(&v.name) {
                format!(
                    "`{}` ({}, {}): map names `{field}`, not a field of the {side} ({})",
                    v.name, v.causality, v.ty.as_str(), names(fields)
                )
            } else {
                format!(
                    "`{}` ({}, {}): no field of the {side} has that name ({}); map it with map = {{ {} = \"FIELD\" }}",
                    v.name, v.causality, v.ty.as_str(), names(fields), v.name
                )
            });
            continue;
        };
        let integer = fields[i].1;
        match (integer, v.ty) {
            (false, VarType::Real) => chans.0.push(v.value_reference, i),
            (true, VarType::Integer) => chans.1.push(v.value_reference, i),
            (true, VarType::Boolean) => chans.2.push(v.value_reference, i),
            _ => {
                errs.push(format!(
                    "`{}` ({}): the FMU's type is {}, the {side}'s {field} needs {}",
                    v.name,
                    v.causality,
                    v.ty.as_str(),
                    if integer {
                        "Integer or Boolean"
                    } else {
                        "Real"
                    }
                ));
                continue;
            }
        }
        fa |= side == "command" && field == "fa";
    }
    if !fa && errs.is_empty() {
        errs.push(
            "no FMU output gives the command's fa (an output named fa, or map = { VAR = \"fa\" })"
                .into(),
        );
    }
    if errs.is_empty() {
        Ok((ins, outs))
    } else {
        Err(Problem::Variables(errs))
    }
}

/// The scenario's `params`: each a Real parameter of the FMU.
pub(crate) fn map_params(
    md: &ModelDescription,
    cfg: &FmuStage,
) -> Result<Vec<(u32, f64)>, Problem> {
    let mut errs = Vec::new();
    let mut out = Vec::new();
    for (name, &value) in &cfg.params {
        match md.variable(name) {
            Some(v) if v.causality == "parameter" && v.ty == VarType::Real => {
                out.push((v.value_reference, value))
            }
            Some(v) => errs.push(format!(
                "params: `{name}` is a {} {}, not a Real parameter",
                v.ty.as_str(),
                v.causality
            )),
            None => errs.push(format!("params: `{name}` is not a variable of the FMU")),
        }
    }
    if errs.is_empty() {
        Ok(out)
    } else {
        Err(Problem::Params(errs))
    }
}
