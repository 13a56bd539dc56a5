//! Parameter sets (`ssv:ParameterSet`), from an `.ssv` file or inline in the SSD: names and
//! typed values, before they are resolved against connectors.

use roxmltree::Node;

use crate::xml::{self, SSV_NS};
use crate::{At, ConnectorType, SspError, Value};

/// One `ssv:Parameter`.
pub(crate) struct RawParameter {
    pub name: String,
    pub value: Value,
    pub unit: Option<String>,
    pub at: Box<At>,
}

/// The parameters of the `ssv:ParameterSet` element `set` of `file`.
pub(crate) fn parameters(file: &str, set: Node) -> Result<Vec<RawParameter>, SspError> {
    if !xml::is(set, &SSV_NS, "ParameterSet") {
        return Err(SspError::Root {
            at: xml::at(file, set),
            found: set.tag_name().name().to_string(),
            namespace: set.tag_name().namespace().map(str::to_string),
            expected: "ssv:ParameterSet",
            expected_namespace: SSV_NS[0],
        });
    }
    let mut out = Vec::new();
    for child in xml::elements(set) {
        if xml::ignorable(child) {
            continue;
        }
        if !xml::is(child, &SSV_NS, "Parameters") {
            return Err(xml::unsupported(
                file,
                child,
                "an element a parameter set does not have",
            ));
        }
        for parameter in xml::elements(child) {
            if xml::ignorable(parameter) {
                continue;
            }
            if !xml::is(parameter, &SSV_NS, "Parameter") {
                return Err(xml::unsupported(file, parameter, "expected ssv:Parameter"));
            }
            out.push(parameter_of(file, parameter)?);
        }
    }
    Ok(out)
}

fn parameter_of(file: &str, node: Node) -> Result<RawParameter, SspError> {
    let name = xml::required(file, node, "name")?.to_string();
    let mut typed = xml::elements(node).filter(|c| !xml::ignorable(*c));
    let Some(value_node) = typed.next() else {
        return Err(SspError::MissingAttribute {
            at: xml::at(file, node),
            attribute: "value (a typed child such as ssv:Real)",
        });
    };
    if let Some(extra) = typed.next() {
        return Err(xml::unsupported(
            file,
            extra,
            "a second value of one parameter",
        ));
    }
    let type_ = if value_node
        .tag_name()
        .namespace()
        .is_some_and(|n| SSV_NS.contains(&n))
    {
        ConnectorType::parse(value_node.tag_name().name())
    } else {
        None
    };
    let Some(type_) = type_ else {
        return Err(xml::unsupported(
            file,
            value_node,
            "a parameter type other than Real/Float*, Integer/Int*, Boolean, String, Enumeration",
        ));
    };
    let text = xml::required(file, value_node, "value")?;
    let bad = |expected| SspError::BadAttribute {
        at: xml::at(file, value_node),
        attribute: "value",
        value: text.to_string(),
        expected,
    };
    let value = match type_ {
        ConnectorType::Real => Value::Real(
            xml::number(file, value_node, "value")?.ok_or_else(|| bad("a finite number"))?,
        ),
        ConnectorType::Integer => {
            Value::Integer(text.trim().parse().map_err(|_| bad("an integer"))?)
        }
        ConnectorType::Boolean => Value::Boolean(match text.trim() {
            "true" | "1" => true,
            "false" | "0" => false,
            _ => return Err(bad("true, false, 1 or 0")),
        }),
        ConnectorType::String => Value::String(text.to_string()),
        ConnectorType::Enumeration => Value::Enumeration(text.to_string()),
    };
    Ok(RawParameter {
        name,
        value,
        unit: value_node.attribute("unit").map(str::to_string),
        at: xml::at(file, node),
    })
}
