//! `ssd:ParameterBindings`: parameter sets from `.ssv` files or inline, their names
//! (with the binding's prefix) resolved to connectors and their values type-checked.

use roxmltree::Node;

use crate::package::{Package, is_inside};
use crate::ssd::SSD;
use crate::ssv::{self, RawParameter};
use crate::xml::{self, SSD_NS};
use crate::{Component, Connector, ConnectorKind, ParameterValue, SspError};

const SET_TYPE: &str = "application/x-ssp-parameter-set";

/// Whom a binding applies to: a component (names are its connectors) or the system (names
/// are `component.connector` or the system's own connectors).
pub(crate) enum Scope<'a> {
    Component(&'a Component),
    System {
        connectors: &'a [Connector],
        components: &'a [Component],
    },
}

impl Scope<'_> {
    fn describe(&self) -> String {
        match self {
            Self::Component(c) => format!("component `{}`", c.name),
            Self::System { .. } => {
                "the system (expected `component.connector` or a connector of the system)"
                    .to_string()
            }
        }
    }

    /// The component (None: the system) and connector a full parameter name binds.
    fn resolve(&self, name: &str) -> Option<(Option<&str>, &Connector)> {
        match self {
            Self::Component(c) => c.connector(name).map(|k| (Some(c.name.as_str()), k)),
            Self::System {
                connectors,
                components,
            } => components
                .iter()
                .find_map(|c| {
                    let rest = name.strip_prefix(c.name.as_str())?.strip_prefix('.')?;
                    c.connector(rest).map(|k| (Some(c.name.as_str()), k))
                })
                .or_else(|| {
                    connectors
                        .iter()
                        .find(|k| k.name == name)
                        .map(|k| (None, k))
                }),
        }
    }
}

/// The parameter sets of one binding: its `.ssv` file's or its inline one's, with the file
/// they are in.
fn sets_of(package: &Package, binding: Node) -> Result<Vec<(String, Vec<RawParameter>)>, SspError> {
    let type_text = binding.attribute("type").unwrap_or(SET_TYPE);
    if type_text != SET_TYPE {
        return Err(xml::unsupported(
            SSD,
            binding,
            "parameter sources other than SSV parameter sets",
        ));
    }
    if binding.attribute("sourceBase").is_some_and(|b| b != "SSD") {
        return Err(xml::unsupported(SSD, binding, "sourceBase other than SSD"));
    }
    let mut inline = None;
    for child in xml::elements(binding) {
        if xml::ignorable(child) {
            continue;
        }
        if xml::is(child, &SSD_NS, "ParameterValues") && inline.is_none() {
            inline = Some(child);
        } else if xml::is(child, &SSD_NS, "ParameterMapping") {
            return Err(xml::unsupported(SSD, child, "parameter mappings (ssm)"));
        } else {
            return Err(xml::unsupported(
                SSD,
                child,
                "an element a parameter binding does not have",
            ));
        }
    }
    match (binding.attribute("source"), inline) {
        (Some(source), None) => {
            let member = source.strip_prefix("./").unwrap_or(source).to_string();
            if !is_inside(&member) {
                return Err(SspError::BadAttribute {
                    at: xml::at(SSD, binding),
                    attribute: "source",
                    value: source.to_string(),
                    expected: "a relative path inside the package (no scheme, no `..`)",
                });
            }
            if member.contains('#') {
                return Err(xml::unsupported(
                    SSD,
                    binding,
                    "fragment identifiers in parameter sources",
                ));
            }
            let Some(bytes) = package.read(&member) else {
                return Err(SspError::MissingFile {
                    at: xml::at(SSD, binding),
                    what: "parameter set",
                    source_path: member,
                });
            };
            let bytes = bytes?;
            let text = xml::utf8(&member, &bytes)?;
            let doc = xml::parse(&member, text)?;
            let params = ssv::parameters(&member, doc.root_element())?;
            Ok(vec![(member, params)])
        }
        (None, Some(values)) => {
            let mut out = Vec::new();
            for set in xml::elements(values).filter(|c| !xml::ignorable(*c)) {
                out.push((SSD.to_string(), ssv::parameters(SSD, set)?));
            }
            Ok(out)
        }
        (Some(_), Some(values)) => Err(xml::unsupported(
            SSD,
            values,
            "inline values in a binding that has a source too",
        )),
        (None, None) => Err(SspError::MissingAttribute {
            at: xml::at(SSD, binding),
            attribute: "source (or an inline ssd:ParameterValues)",
        }),
    }
}

/// Every binding of `bindings` (an `ssd:ParameterBindings`) resolved in `scope`, appended to
/// `out`; a connector bound twice is refused.
pub(crate) fn bind(
    package: &Package,
    bindings: Node,
    scope: &Scope,
    out: &mut Vec<ParameterValue>,
) -> Result<(), SspError> {
    for binding in xml::elements(bindings) {
        if xml::ignorable(binding) {
            continue;
        }
        if !xml::is(binding, &SSD_NS, "ParameterBinding") {
            return Err(xml::unsupported(
                SSD,
                binding,
                "expected ssd:ParameterBinding",
            ));
        }
        let prefix = binding.attribute("prefix").unwrap_or("");
        for (file, params) in sets_of(package, binding)? {
            for p in params {
                let full = format!("{prefix}{}", p.name);
                let Some((component, target)) = scope.resolve(&full) else {
                    return Err(SspError::UnknownParameter {
                        at: p.at,
                        name: full,
                        scope: scope.describe(),
                    });
                };
                let shown = match component {
                    Some(c) => format!("{c}.{}", target.name),
                    None => target.name.clone(),
                };
                if !matches!(
                    target.kind,
                    ConnectorKind::Parameter
                        | ConnectorKind::StructuralParameter
                        | ConnectorKind::Input
                ) {
                    return Err(SspError::ParameterKind {
                        at: p.at,
                        name: full,
                        target: shown,
                        kind: target.kind.as_str(),
                    });
                }
                if p.value.type_() != target.type_ {
                    return Err(SspError::ParameterType {
                        at: p.at,
                        name: full,
                        target: shown,
                        expected: target.type_,
                        found: p.value.type_(),
                    });
                }
                if let (Some(found), Some(expected)) = (&p.unit, &target.unit)
                    && found != expected
                {
                    return Err(SspError::ParameterUnit {
                        at: p.at,
                        name: full,
                        target: shown,
                        expected: expected.clone(),
                        found: found.clone(),
                    });
                }
                let component = component.map(str::to_string);
                if let Some(first) = out
                    .iter()
                    .find(|v| v.component == component && v.parameter == target.name)
                {
                    return Err(SspError::BoundTwice {
                        at: p.at,
                        target: shown,
                        first_file: first.file.clone(),
                    });
                }
                out.push(ParameterValue {
                    component,
                    parameter: target.name.clone(),
                    value: p.value,
                    file: file.clone(),
                });
            }
        }
    }
    Ok(())
}
