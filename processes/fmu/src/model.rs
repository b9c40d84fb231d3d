//! The parts of an FMU's `modelDescription.xml` (FMI 2.0, section 2.2) that the FMU stage uses:
//! the version, the GUID, the co-simulation interface, and the scalar variables.

use crate::error::ModelError;

/// The type of a scalar variable (its child element).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
            VarType::Enumeration => "Enumeration",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    /// "parameter", "calculatedParameter", "input", "output", "local", "independent"
    /// (default "local").
    pub causality: String,
    pub ty: VarType,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    /// `<CoSimulation modelIdentifier=...>`, when the FMU has that interface.
    pub co_simulation: Option<String>,
    /// Whether it has `<ModelExchange>`.
    pub model_exchange: bool,
    pub variables: Vec<Variable>,
}

impl ModelDescription {
    /// Parses the XML text; errors name what is missing or malformed.
    pub fn parse(xml: &str) -> Result<ModelDescription, ModelError> {
        let doc = roxmltree::Document::parse(xml)?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(ModelError::Root(root.tag_name().name().to_string()));
        }
        let attr = |n: roxmltree::Node, a: &str| n.attribute(a).map(str::to_string);
        let fmi_version = attr(root, "fmiVersion").ok_or(ModelError::NoFmiVersion)?;
        let child = |name: &str| root.children().find(|c| c.has_tag_name(name));
        let co_simulation = match child("CoSimulation") {
            Some(cs) => {
                let id = attr(cs, "modelIdentifier").ok_or(ModelError::NoModelIdentifier)?;
                Some(plain_file_name(&id)?)
            }
            None => None,
        };
        let mut variables: Vec<Variable> = Vec::new();
        let mut seen = std::collections::HashSet::new();
        if let Some(mv) = child("ModelVariables") {
            for sv in mv.children().filter(|c| c.has_tag_name("ScalarVariable")) {
                let name = attr(sv, "name").ok_or(ModelError::NoName)?;
                if !seen.insert(name.clone()) {
                    return Err(ModelError::DuplicateName(name));
                }
                let vr = attr(sv, "valueReference")
                    .ok_or_else(|| ModelError::NoValueReference(name.clone()))?;
                let value_reference =
                    vr.parse::<u32>().map_err(|_| ModelError::ValueReference {
                        name: name.clone(),
                        value: vr.clone(),
                    })?;
                let ty = sv
                    .children()
                    .filter(|c| c.is_element())
                    .find_map(|c| match c.tag_name().name() {
                        "Real" => Some(VarType::Real),
                        "Integer" => Some(VarType::Integer),
                        "Boolean" => Some(VarType::Boolean),
                        "String" => Some(VarType::String),
                        "Enumeration" => Some(VarType::Enumeration),
                        _ => None,
                    })
                    .ok_or_else(|| ModelError::NoType(name.clone()))?;
                variables.push(Variable {
                    causality: attr(sv, "causality").unwrap_or_else(|| "local".into()),
                    name,
                    value_reference,
                    ty,
                });
            }
        }
        Ok(ModelDescription {
            fmi_version,
            model_name: attr(root, "modelName").unwrap_or_default(),
            guid: attr(root, "guid").unwrap_or_default(),
            co_simulation,
            model_exchange: child("ModelExchange").is_some(),
            variables,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }
}

/// `modelIdentifier` as the plain file name it must be (FMI 2.0: the binary's name without its
/// suffix): not empty, not `.`, no `..`, no `/`, no `\`, no NUL. Anything else could name a
/// library outside the archive's `binaries/<platform>/` folder.
fn plain_file_name(id: &str) -> Result<String, ModelError> {
    let bad = id.is_empty() || id == "." || id.contains(['/', '\\', '\0']) || id.contains("..");
    if bad {
        return Err(ModelError::ModelIdentifier(id.to_string()));
    }
    Ok(id.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variables_and_interfaces_are_read() {
        let md = ModelDescription::parse(
            r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{g}">
  <ModelExchange modelIdentifier="m"/>
  <CoSimulation modelIdentifier="m_cs"/>
  <ModelVariables>
    <ScalarVariable name="x4" valueReference="3" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="sat" valueReference="7" causality="output"><Integer/></ScalarVariable>
    <ScalarVariable name="loc" valueReference="8"><Boolean/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#,
        )
        .unwrap();
        assert_eq!(md.fmi_version, "2.0");
        assert_eq!(md.guid, "{g}");
        assert_eq!(md.co_simulation.as_deref(), Some("m_cs"));
        assert!(md.model_exchange);
        assert_eq!(md.variables.len(), 3);
        let x4 = md.variable("x4").unwrap();
        assert_eq!(
            (x4.value_reference, x4.ty, x4.causality.as_str()),
            (3, VarType::Real, "input")
        );
        assert_eq!(md.variable("loc").unwrap().causality, "local");
        assert_eq!(md.variable("sat").unwrap().ty, VarType::Integer);
        let e = ModelDescription::parse("<a/>").unwrap_err().to_string();
        assert!(e.contains("<a>"), "{e}");
        let e = ModelDescription::parse("<fmiModelDescription fmiVersion='2.0'><ModelVariables><ScalarVariable name='v'><Real/></ScalarVariable></ModelVariables></fmiModelDescription>").unwrap_err().to_string();
        assert!(e.contains("v has no valueReference"), "{e}");
    }

    fn with_identifier(id: &str) -> String {
        format!(
            r#"<fmiModelDescription fmiVersion="2.0"><CoSimulation modelIdentifier="{id}"/></fmiModelDescription>"#
        )
    }

    #[test]
    fn a_model_identifier_that_is_not_a_plain_file_name_is_refused() {
        for id in ["../../../x", "/abs/x", "a/b", "..", ".", "", "a\\b", "x..y"] {
            let e = ModelDescription::parse(&with_identifier(id)).map(|m| m.co_simulation);
            assert!(
                matches!(&e, Err(m) if m.to_string().contains("not a plain file name")),
                "{id:?}: {e:?}"
            );
        }
        let md = ModelDescription::parse(&with_identifier("ctrl_v2-1")).unwrap();
        assert_eq!(md.co_simulation.as_deref(), Some("ctrl_v2-1"));
    }

    #[test]
    fn two_variables_of_one_name_are_an_error() {
        let e = ModelDescription::parse(
            r#"<fmiModelDescription fmiVersion="2.0"><ModelVariables>
    <ScalarVariable name="fa" valueReference="1" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="fa" valueReference="2" causality="output"><Real/></ScalarVariable>
  </ModelVariables></fmiModelDescription>"#,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("two variables are named \"fa\""), "{e}");
    }
}
