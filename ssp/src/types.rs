//! What a package describes, as the runner will need it: plain data, every name resolved.

/// The SSP version of the package's SSD (its `version` attribute; SSP 2.0 kept the SSP 1.0
/// namespaces, so the attribute is what tells them apart).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SspVersion {
    V1,
    V2,
}

/// A whole package: one system of components.
#[derive(Clone, Debug, PartialEq)]
pub struct System {
    pub version: SspVersion,
    /// The SSD's `name`.
    pub structure_name: String,
    /// The `ssd:System`'s `name`.
    pub name: String,
    /// The system's own connectors (its interface to the outside).
    pub connectors: Vec<Connector>,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    /// Every binding of the system and its components, resolved to a component's (or the
    /// system's) connector, in document order.
    pub parameters: Vec<ParameterValue>,
    pub default_experiment: Option<DefaultExperiment>,
}

impl System {
    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }
}

/// What a component is implemented by (its MIME `type`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ComponentKind {
    /// `application/x-fmu-sharedlibrary` (the default).
    Fmu,
    /// Any other type than FMUs and nested SSDs/SSPs (which are refused), kept as written.
    Other(String),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Component {
    pub name: String,
    pub kind: ComponentKind,
    /// The member of the package, relative to its root (`resources/gain.fmu`).
    pub source: String,
    /// `implementation` (`ModelExchange`, `CoSimulation`, `any`) when given.
    pub implementation: Option<String>,
    pub connectors: Vec<Connector>,
}

impl Component {
    pub fn connector(&self, name: &str) -> Option<&Connector> {
        self.connectors.iter().find(|c| c.name == name)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConnectorKind {
    Input,
    Output,
    Inout,
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Constant,
    Local,
}

impl ConnectorKind {
    pub(crate) fn parse(text: &str) -> Option<Self> {
        Some(match text {
            "input" => Self::Input,
            "output" => Self::Output,
            "inout" => Self::Inout,
            "parameter" => Self::Parameter,
            "calculatedParameter" => Self::CalculatedParameter,
            "structuralParameter" => Self::StructuralParameter,
            "constant" => Self::Constant,
            "local" => Self::Local,
            _ => return None,
        })
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Input => "input",
            Self::Output => "output",
            Self::Inout => "inout",
            Self::Parameter => "parameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::StructuralParameter => "structuralParameter",
            Self::Constant => "constant",
            Self::Local => "local",
        }
    }
}

/// A connector's or value's type. SSP 2.0's sized types map onto these: `Float32`/`Float64`
/// are `Real`, `Int8`…`UInt64` are `Integer`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConnectorType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl ConnectorType {
    /// The type of an `ssc:`/`ssv:` type element's local name; `None` for types cosync does
    /// not carry (`Binary`, `Clock`) and unknown names.
    pub(crate) fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "Real" | "Float64" | "Float32" => Self::Real,
            "Integer" | "Int8" | "UInt8" | "Int16" | "UInt16" | "Int32" | "UInt32" | "Int64"
            | "UInt64" => Self::Integer,
            "Boolean" => Self::Boolean,
            "String" => Self::String,
            "Enumeration" => Self::Enumeration,
            _ => return None,
        })
    }
}

impl std::fmt::Display for ConnectorType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Enumeration => "Enumeration",
        })
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Connector {
    pub name: String,
    pub kind: ConnectorKind,
    pub type_: ConnectorType,
    /// The `unit` of a real connector, when given.
    pub unit: Option<String>,
}

/// One side of a connection: a component's connector, or the system's own when `element` is
/// `None` (an empty or absent `startElement`/`endElement`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    pub element: Option<String>,
    pub connector: String,
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.element {
            Some(e) => write!(f, "{e}.{}", self.connector),
            None => f.write_str(&self.connector),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Connection {
    pub start: Endpoint,
    pub end: Endpoint,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
    /// The item's name.
    Enumeration(String),
}

impl Value {
    pub fn type_(&self) -> ConnectorType {
        match self {
            Self::Real(_) => ConnectorType::Real,
            Self::Integer(_) => ConnectorType::Integer,
            Self::Boolean(_) => ConnectorType::Boolean,
            Self::String(_) => ConnectorType::String,
            Self::Enumeration(_) => ConnectorType::Enumeration,
        }
    }
}

/// A parameter binding resolved: `component.parameter = value`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterValue {
    /// `None` for the system's own connector.
    pub component: Option<String>,
    pub parameter: String,
    pub value: Value,
    /// The file the value was read from: an `.ssv` member, or `SystemStructure.ssd` for
    /// inline values.
    pub file: String,
}

/// `ssd:DefaultExperiment`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    pub start: Option<f64>,
    pub stop: Option<f64>,
}
