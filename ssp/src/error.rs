//! Why a package cannot be read. Every variant about a document names the file inside the
//! package, the element path and the line and column ([`At`]), so a user can find the place
//! without knowing cosync's reader.

use crate::types::ConnectorType;

/// A place in an XML file of the package.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct At {
    /// The file inside the package (`SystemStructure.ssd`, `resources/params.ssv`).
    pub file: String,
    /// The element path, `/ssd:SystemStructureDescription/ssd:System/...`, with `[n]` where
    /// an element has siblings of its name.
    pub element: String,
    pub line: u32,
    pub column: u32,
}

impl std::fmt::Display for At {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.element
        )
    }
}

/// Why an SSP package is refused.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    #[error("cannot read SSP package {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not an SSP package: not a zip archive")]
    NotAZip { path: String },
    /// A member the archive limits refuse (the limits of `.fmu` archives: a zip bomb, a
    /// member that cannot be unpacked). The archive reader's message names the package and
    /// the member already.
    #[error("{source} (SSP packages are read within the limits of FMU archives)")]
    Member {
        path: String,
        member: String,
        source: Box<cosync_fmu::FmuError>,
    },
    #[error("{path}: package file {member}: {source}")]
    MemberIo {
        path: String,
        member: String,
        source: std::io::Error,
    },
    #[error("{path} is not an SSP package: it has no SystemStructure.ssd at its root")]
    NoSsd { path: String },
    #[error("{file}: not UTF-8 text: {source}")]
    NotUtf8 {
        file: String,
        source: std::str::Utf8Error,
    },
    #[error("{file}: bad XML: {source}")]
    Xml {
        file: String,
        source: roxmltree::Error,
    },
    #[error(
        "{at}: elements nest more than {limit} deep (the limit of FMU descriptions; an SSD nests a few levels)"
    )]
    TooDeep { at: Box<At>, limit: usize },
    #[error(
        "{at}: the root element is <{found}> in namespace {namespace:?}; expected <{expected}> in namespace {expected_namespace}"
    )]
    Root {
        at: Box<At>,
        found: String,
        namespace: Option<String>,
        expected: &'static str,
        expected_namespace: &'static str,
    },
    #[error("{at}: version {version:?} is not supported: expected SSP 1.x or 2.x")]
    Version { at: Box<At>, version: String },
    #[error("{at}: not supported by cosync: {what}")]
    Unsupported { at: Box<At>, what: &'static str },
    #[error("{at}: missing attribute `{attribute}`")]
    MissingAttribute {
        at: Box<At>,
        attribute: &'static str,
    },
    #[error("{at}: attribute `{attribute}` is {value:?}; expected {expected}")]
    BadAttribute {
        at: Box<At>,
        attribute: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("{at}: {what} `{name}` is declared twice")]
    Duplicate {
        at: Box<At>,
        what: &'static str,
        name: String,
    },
    #[error("{at}: the {what} {source_path:?} is not in the package")]
    MissingFile {
        at: Box<At>,
        what: &'static str,
        source_path: String,
    },
    #[error(
        "{at}: {side} element `{element}` is neither a component of the system nor empty (the system itself)"
    )]
    UnknownElement {
        at: Box<At>,
        side: &'static str,
        element: String,
    },
    #[error("{at}: {side} connector `{endpoint}` is not declared")]
    UnknownConnector {
        at: Box<At>,
        side: &'static str,
        endpoint: String,
    },
    #[error("{at}: a connection {direction} `{endpoint}`, which is {kind}")]
    Direction {
        at: Box<At>,
        direction: &'static str,
        endpoint: String,
        kind: &'static str,
    },
    #[error(
        "{at}: `{start}` is {start_type} but `{end}` is {end_type}: a connection joins connectors of one type"
    )]
    TypeMismatch {
        at: Box<At>,
        start: String,
        end: String,
        start_type: ConnectorType,
        end_type: ConnectorType,
    },
    #[error(
        "{at}: `{start}` is in unit {start_unit:?} but `{end}` in {end_unit:?}: cosync applies no unit conversion"
    )]
    UnitMismatch {
        at: Box<At>,
        start: String,
        end: String,
        start_unit: String,
        end_unit: String,
    },
    #[error("{at}: `{endpoint}` is driven twice (first by the connection at line {first_line})")]
    DrivenTwice {
        at: Box<At>,
        endpoint: String,
        first_line: u32,
    },
    #[error("{at}: parameter `{name}` names no connector of {scope}")]
    UnknownParameter {
        at: Box<At>,
        name: String,
        scope: String,
    },
    #[error("{at}: parameter `{name}` is {found} but connector `{target}` is {expected}")]
    ParameterType {
        at: Box<At>,
        name: String,
        target: String,
        expected: ConnectorType,
        found: ConnectorType,
    },
    #[error(
        "{at}: parameter `{name}` binds connector `{target}`, which is {kind}: only parameters, structural parameters and inputs (start values) are bound"
    )]
    ParameterKind {
        at: Box<At>,
        name: String,
        target: String,
        kind: &'static str,
    },
    #[error(
        "{at}: parameter `{name}` is in unit {found:?} but connector `{target}` in {expected:?}: cosync applies no unit conversion"
    )]
    ParameterUnit {
        at: Box<At>,
        name: String,
        target: String,
        expected: String,
        found: String,
    },
    #[error("{at}: `{target}` is bound twice (first in {first_file})")]
    BoundTwice {
        at: Box<At>,
        target: String,
        first_file: String,
    },
    #[error("{at}: stopTime {stop} is not after startTime {start}")]
    Experiment { at: Box<At>, start: f64, stop: f64 },
}
