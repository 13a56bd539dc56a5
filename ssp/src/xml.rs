//! The XML side shared by the SSD and SSV readers: parsing within the FMU reader's limits,
//! element paths with line and column for messages, and namespace-aware names.

use roxmltree::{Document, Node};

use crate::{At, SspError};

/// The deepest element nesting accepted: the FMU description reader's limit
/// (`cosync-fmu`'s `MAX_DEPTH`); an SSD nests a handful of levels.
pub const MAX_DEPTH: usize = 256;
/// The most XML nodes read, as for FMU descriptions.
const MAX_NODES: u32 = 20_000_000;

pub(crate) const SSD_NS: [&str; 2] = [
    "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "http://ssp-standard.org/SSP2/SystemStructureDescription",
];
pub(crate) const SSC_NS: [&str; 2] = [
    "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "http://ssp-standard.org/SSP2/SystemStructureCommon",
];
pub(crate) const SSV_NS: [&str; 2] = [
    "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "http://ssp-standard.org/SSP2/SystemStructureParameterValues",
];
const SSM_NS: [&str; 2] = [
    "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "http://ssp-standard.org/SSP2/SystemStructureParameterMapping",
];
const SSB_NS: [&str; 2] = [
    "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "http://ssp-standard.org/SSP2/SystemStructureSignalDictionary",
];

/// The usual prefix of a namespace, so paths read the same whatever prefixes a file chose.
fn prefix_of(ns: Option<&str>) -> Option<&'static str> {
    let ns = ns?;
    [
        (&SSD_NS, "ssd"),
        (&SSC_NS, "ssc"),
        (&SSV_NS, "ssv"),
        (&SSM_NS, "ssm"),
        (&SSB_NS, "ssb"),
    ]
    .into_iter()
    .find(|(uris, _)| uris.contains(&ns))
    .map(|(_, p)| p)
}

/// Whether `node` is the element `name` of one of the namespaces `ns`.
pub(crate) fn is(node: Node, ns: &[&str; 2], name: &str) -> bool {
    node.is_element()
        && node.tag_name().name() == name
        && node.tag_name().namespace().is_some_and(|n| ns.contains(&n))
}

/// The text of `file`, parsed; refused when not UTF-8, not XML, or nested deeper than
/// [`MAX_DEPTH`].
pub(crate) fn parse<'a>(file: &str, text: &'a str) -> Result<Document<'a>, SspError> {
    let options = roxmltree::ParsingOptions {
        nodes_limit: MAX_NODES,
        ..roxmltree::ParsingOptions::default()
    };
    if let Some((open, line, column)) = crate::depth::deeper_than(text, MAX_DEPTH) {
        return Err(SspError::TooDeep {
            at: Box::new(At {
                file: file.to_string(),
                element: format!("/{}", open.join("/")),
                line,
                column,
            }),
            limit: MAX_DEPTH,
        });
    }
    let doc = Document::parse_with_options(text, options).map_err(|source| SspError::Xml {
        file: file.to_string(),
        source,
    })?;
    Ok(doc)
}

/// The text of a package member as UTF-8.
pub(crate) fn utf8<'a>(file: &str, bytes: &'a [u8]) -> Result<&'a str, SspError> {
    std::str::from_utf8(bytes).map_err(|source| SspError::NotUtf8 {
        file: file.to_string(),
        source,
    })
}

/// `prefix:name` of an element, with `[n]` when its parent has other elements of its name.
fn step(node: Node) -> String {
    let tag = node.tag_name();
    let name = match prefix_of(tag.namespace()).or_else(|| {
        tag.namespace()
            .and_then(|ns| node.lookup_prefix(ns))
            .filter(|p| !p.is_empty())
    }) {
        Some(p) => format!("{p}:{}", tag.name()),
        None => tag.name().to_string(),
    };
    let Some(parent) = node.parent().filter(|p| p.is_element()) else {
        return name;
    };
    let same: Vec<Node> = parent
        .children()
        .filter(|c| c.is_element() && c.tag_name() == tag)
        .collect();
    if same.len() < 2 {
        return name;
    }
    let index = same.iter().position(|c| *c == node).unwrap_or(0) + 1;
    format!("{name}[{index}]")
}

/// Where `node` is: its file, element path, line and column.
pub(crate) fn at(file: &str, node: Node) -> Box<At> {
    let mut steps: Vec<String> = node
        .ancestors()
        .filter(|n| n.is_element())
        .map(step)
        .collect();
    steps.reverse();
    let pos = node.document().text_pos_at(node.range().start);
    Box::new(At {
        file: file.to_string(),
        element: format!("/{}", steps.join("/")),
        line: pos.row,
        column: pos.col,
    })
}

/// The element children of `node`.
pub(crate) fn elements<'a, 'i>(node: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    node.children().filter(Node::is_element)
}

/// Attribute `name`, required.
pub(crate) fn required<'a>(
    file: &str,
    node: Node<'a, '_>,
    name: &'static str,
) -> Result<&'a str, SspError> {
    node.attribute(name)
        .ok_or_else(|| SspError::MissingAttribute {
            at: at(file, node),
            attribute: name,
        })
}

/// Attribute `name` as a finite number, when present.
pub(crate) fn number(file: &str, node: Node, name: &'static str) -> Result<Option<f64>, SspError> {
    let Some(text) = node.attribute(name) else {
        return Ok(None);
    };
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        _ => Err(SspError::BadAttribute {
            at: at(file, node),
            attribute: name,
            value: text.to_string(),
            expected: "a finite number",
        }),
    }
}

/// The refusal of an element cosync does not read.
pub(crate) fn unsupported(file: &str, node: Node, what: &'static str) -> SspError {
    SspError::Unsupported {
        at: at(file, node),
        what,
    }
}

/// Whether `node` is metadata cosync may ignore: annotations, graphics, metadata.
pub(crate) fn ignorable(node: Node) -> bool {
    let ns = node.tag_name().namespace();
    let standard =
        ns.is_some_and(|n| SSD_NS.contains(&n) || SSC_NS.contains(&n) || SSV_NS.contains(&n));
    standard
        && matches!(
            node.tag_name().name(),
            "Annotations"
                | "ElementGeometry"
                | "SystemGeometry"
                | "ConnectorGeometry"
                | "ConnectionGeometry"
                | "GraphicalElements"
                | "MetaData"
                | "Signature"
                | "Enumerations"
                | "Units"
        )
}
