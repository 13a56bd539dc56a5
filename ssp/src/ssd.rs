//! `SystemStructure.ssd`: the root element, the one system, its components and connectors,
//! the default experiment. Everything not listed in docs/ssp.md is refused.

use roxmltree::Node;

use crate::package::{Package, is_inside};
use crate::xml::{self, SSC_NS, SSD_NS};
use crate::{
    Component, ComponentKind, Connector, ConnectorKind, ConnectorType, DefaultExperiment, SspError,
    SspVersion,
};

pub(crate) const SSD: &str = "SystemStructure.ssd";
const FMU_TYPE: &str = "application/x-fmu-sharedlibrary";

/// The root element checked: its name, namespace and version.
pub(crate) fn root<'a, 'i>(
    doc: &'a roxmltree::Document<'i>,
) -> Result<(Node<'a, 'i>, SspVersion, String), SspError> {
    let root = doc.root_element();
    if !xml::is(root, &SSD_NS, "SystemStructureDescription") {
        return Err(SspError::Root {
            at: xml::at(SSD, root),
            found: root.tag_name().name().to_string(),
            namespace: root.tag_name().namespace().map(str::to_string),
            expected: "ssd:SystemStructureDescription",
            expected_namespace: SSD_NS[0],
        });
    }
    let version_text = xml::required(SSD, root, "version")?;
    let version = if version_text.starts_with("1.") {
        SspVersion::V1
    } else if version_text.starts_with("2.") {
        SspVersion::V2
    } else {
        return Err(SspError::Version {
            at: xml::at(SSD, root),
            version: version_text.to_string(),
        });
    };
    let name = xml::required(SSD, root, "name")?.to_string();
    Ok((root, version, name))
}

/// The children of the root: the system element and the default experiment.
pub(crate) fn top<'a, 'i>(
    root: Node<'a, 'i>,
) -> Result<(Node<'a, 'i>, Option<DefaultExperiment>), SspError> {
    let mut system = None;
    let mut experiment = None;
    for child in xml::elements(root) {
        if xml::ignorable(child) {
            continue;
        }
        if xml::is(child, &SSD_NS, "System") && system.is_none() {
            system = Some(child);
        } else if xml::is(child, &SSD_NS, "DefaultExperiment") && experiment.is_none() {
            experiment = Some(default_experiment(child)?);
        } else if xml::is(child, &SSD_NS, "SSDVariant") {
            return Err(xml::unsupported(SSD, child, "SSD variants"));
        } else {
            return Err(xml::unsupported(
                SSD,
                child,
                "an element an SSD does not have here",
            ));
        }
    }
    let system = system.ok_or_else(|| SspError::MissingAttribute {
        at: xml::at(SSD, root),
        attribute: "ssd:System (the child element)",
    })?;
    Ok((system, experiment))
}

fn default_experiment(node: Node) -> Result<DefaultExperiment, SspError> {
    let start = xml::number(SSD, node, "startTime")?;
    let stop = xml::number(SSD, node, "stopTime")?;
    if let (Some(start), Some(stop)) = (start, stop)
        && stop <= start
    {
        return Err(SspError::Experiment {
            at: xml::at(SSD, node),
            start,
            stop,
        });
    }
    if let Some(child) = xml::elements(node).find(|c| !xml::ignorable(*c)) {
        return Err(xml::unsupported(
            SSD,
            child,
            "an element of a default experiment",
        ));
    }
    Ok(DefaultExperiment { start, stop })
}

/// `ssd:Connectors` of an element.
pub(crate) fn connectors(node: Node) -> Result<Vec<Connector>, SspError> {
    let mut out: Vec<Connector> = Vec::new();
    for connector in xml::elements(node) {
        if xml::ignorable(connector) {
            continue;
        }
        if !xml::is(connector, &SSD_NS, "Connector") {
            return Err(xml::unsupported(SSD, connector, "expected ssd:Connector"));
        }
        let name = xml::required(SSD, connector, "name")?.to_string();
        if out.iter().any(|c| c.name == name) {
            return Err(SspError::Duplicate {
                at: xml::at(SSD, connector),
                what: "connector",
                name,
            });
        }
        let kind_text = xml::required(SSD, connector, "kind")?;
        let kind = ConnectorKind::parse(kind_text).ok_or_else(|| SspError::BadAttribute {
            at: xml::at(SSD, connector),
            attribute: "kind",
            value: kind_text.to_string(),
            expected: "input, output, inout, parameter, calculatedParameter, structuralParameter, constant or local",
        })?;
        let mut typed = xml::elements(connector).filter(|c| !xml::ignorable(*c));
        let Some(type_node) = typed.next() else {
            return Err(SspError::MissingAttribute {
                at: xml::at(SSD, connector),
                attribute: "type (a child such as ssc:Real)",
            });
        };
        if let Some(extra) = typed.next() {
            return Err(xml::unsupported(
                SSD,
                extra,
                "a second type of one connector",
            ));
        }
        let type_ = type_node
            .tag_name()
            .namespace()
            .filter(|n| SSC_NS.contains(n))
            .and_then(|_| ConnectorType::parse(type_node.tag_name().name()))
            .ok_or_else(|| {
                xml::unsupported(
                    SSD,
                    type_node,
                    "a connector type other than Real/Float*, Integer/Int*, Boolean, String, Enumeration",
                )
            })?;
        out.push(Connector {
            name,
            kind,
            type_,
            unit: type_node.attribute("unit").map(str::to_string),
        });
    }
    Ok(out)
}

/// A component source as a package member: relative, `./` dropped, inside the package.
fn member_of(node: Node, source: &str) -> Result<String, SspError> {
    let member = source.strip_prefix("./").unwrap_or(source).to_string();
    if !is_inside(&member) {
        return Err(SspError::BadAttribute {
            at: xml::at(SSD, node),
            attribute: "source",
            value: source.to_string(),
            expected: "a relative path inside the package (no scheme, no `..`)",
        });
    }
    Ok(member)
}

/// One `ssd:Component`, its source checked against the package; its bindings are left to
/// the caller.
pub(crate) fn component(package: &Package, node: Node) -> Result<Component, SspError> {
    let name = xml::required(SSD, node, "name")?.to_string();
    let type_text = node.attribute("type").unwrap_or(FMU_TYPE);
    let kind = match type_text {
        FMU_TYPE => ComponentKind::Fmu,
        "application/x-ssp-definition" | "application/x-ssp-package" => {
            return Err(xml::unsupported(
                SSD,
                node,
                "nested systems (a component that is an SSD or SSP)",
            ));
        }
        other => ComponentKind::Other(other.to_string()),
    };
    let source = xml::required(SSD, node, "source")?;
    let member = member_of(node, source)?;
    if !package.contains(&member) {
        return Err(SspError::MissingFile {
            at: xml::at(SSD, node),
            what: "component source",
            source_path: member,
        });
    }
    let mut connectors = Vec::new();
    for child in xml::elements(node) {
        if xml::ignorable(child) || xml::is(child, &SSD_NS, "ParameterBindings") {
            continue;
        }
        if xml::is(child, &SSD_NS, "Connectors") {
            connectors = self::connectors(child)?;
        } else {
            return Err(xml::unsupported(
                SSD,
                child,
                "an element a component does not have",
            ));
        }
    }
    Ok(Component {
        name,
        kind,
        source: member,
        implementation: node.attribute("implementation").map(str::to_string),
        connectors,
    })
}
