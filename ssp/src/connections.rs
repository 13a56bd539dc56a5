//! `ssd:Connections`: each end resolved to a declared connector, directions, types and units
//! checked, every sink driven at most once.

use roxmltree::Node;

use crate::ssd::SSD;
use crate::xml::{self, SSD_NS};
use crate::{Component, Connection, Connector, ConnectorKind, Endpoint, SspError};

/// The connector `endpoint` names, from the system's own or a component's.
fn lookup<'s>(
    node: Node,
    side: &'static str,
    endpoint: &Endpoint,
    system: &'s [Connector],
    components: &'s [Component],
) -> Result<&'s Connector, SspError> {
    let connectors = match &endpoint.element {
        None => system,
        Some(element) => match components.iter().find(|c| &c.name == element) {
            Some(c) => &c.connectors,
            None => {
                return Err(SspError::UnknownElement {
                    at: xml::at(SSD, node),
                    side,
                    element: element.clone(),
                });
            }
        },
    };
    connectors
        .iter()
        .find(|c| c.name == endpoint.connector)
        .ok_or_else(|| SspError::UnknownConnector {
            at: xml::at(SSD, node),
            side,
            endpoint: endpoint.to_string(),
        })
}

fn endpoint(node: Node, element: &str, connector: &'static str) -> Result<Endpoint, SspError> {
    let element = node.attribute(element).filter(|e| !e.is_empty());
    Ok(Endpoint {
        element: element.map(str::to_string),
        connector: xml::required(SSD, node, connector)?.to_string(),
    })
}

/// Whether `c` may not be the `start` (or end) of a connection: a component's input is
/// driven, never driving, and its output never driven; the system's own connectors face the
/// other way (signals enter at its inputs and leave at its outputs).
fn kind_refused(endpoint: &Endpoint, c: &Connector, start: bool) -> bool {
    let component = endpoint.element.is_some();
    let refused = if start == component {
        ConnectorKind::Input
    } else {
        ConnectorKind::Output
    };
    c.kind == refused
}

pub(crate) fn connections(
    node: Node,
    system: &[Connector],
    components: &[Component],
) -> Result<Vec<Connection>, SspError> {
    let mut out = Vec::new();
    // Each sink with the line of the connection that first drove it.
    let mut driven: Vec<(Endpoint, u32)> = Vec::new();
    for child in xml::elements(node) {
        if xml::ignorable(child) {
            continue;
        }
        if !xml::is(child, &SSD_NS, "Connection") {
            return Err(xml::unsupported(SSD, child, "expected ssd:Connection"));
        }
        if let Some(inner) = xml::elements(child).find(|c| !xml::ignorable(*c)) {
            return Err(xml::unsupported(
                SSD,
                inner,
                "transformations on connections (linear, mapping): cosync applies none",
            ));
        }
        let at = || xml::at(SSD, child);
        let start = endpoint(child, "startElement", "startConnector")?;
        let end = endpoint(child, "endElement", "endConnector")?;
        let from = lookup(child, "start", &start, system, components)?;
        let to = lookup(child, "end", &end, system, components)?;
        if kind_refused(&start, from, true) {
            return Err(SspError::Direction {
                at: at(),
                direction: "from",
                endpoint: start.to_string(),
                kind: from.kind.as_str(),
            });
        }
        if kind_refused(&end, to, false) {
            return Err(SspError::Direction {
                at: at(),
                direction: "into",
                endpoint: end.to_string(),
                kind: to.kind.as_str(),
            });
        }
        if from.type_ != to.type_ {
            return Err(SspError::TypeMismatch {
                at: at(),
                start: start.to_string(),
                end: end.to_string(),
                start_type: from.type_,
                end_type: to.type_,
            });
        }
        if let (Some(a), Some(b)) = (&from.unit, &to.unit)
            && a != b
        {
            return Err(SspError::UnitMismatch {
                at: at(),
                start: start.to_string(),
                end: end.to_string(),
                start_unit: a.clone(),
                end_unit: b.clone(),
            });
        }
        if let Some((_, line)) = driven.iter().find(|(e, _)| *e == end) {
            return Err(SspError::DrivenTwice {
                at: at(),
                endpoint: end.to_string(),
                first_line: *line,
            });
        }
        driven.push((end.clone(), at().line));
        out.push(Connection { start, end });
    }
    Ok(out)
}
