//! Reading SSP packages (System Structure and Parameterization 1.0 and 2.0, docs/ssp.md):
//! `SystemStructure.ssd`, the components' sources and the `.ssv` parameter sets, as a typed
//! [`System`] whose names are all resolved. What cosync will not run (nested systems, signal
//! dictionaries, parameter mappings, transformations, unit conversion) is refused with an
//! [`SspError`] naming the file, the element path and the line, never dropped silently.
//!
//! The reader only: `coordinator run` does not take SSP packages yet.

#![forbid(unsafe_code)]

mod bindings;
mod connections;
mod depth;
mod error;
mod package;
mod ssd;
mod ssv;
mod types;
mod xml;

use std::path::Path;

pub use error::{At, SspError};
pub use types::{
    Component, ComponentKind, Connection, Connector, ConnectorKind, ConnectorType,
    DefaultExperiment, Endpoint, ParameterValue, SspVersion, System, Value,
};
pub use xml::MAX_DEPTH;

use bindings::Scope;
use package::Package;
use ssd::SSD;
use xml::SSD_NS;

/// Reads the `.ssp` zip at `path`.
pub fn read(path: &Path) -> Result<System, SspError> {
    system_of(&Package::open_zip(path)?)
}

/// Reads an unpacked package: the directory holding `SystemStructure.ssd`.
pub fn read_dir(path: &Path) -> Result<System, SspError> {
    system_of(&Package::open_dir(path)?)
}

fn system_of(package: &Package) -> Result<System, SspError> {
    let bytes = package.read(SSD).ok_or_else(|| SspError::NoSsd {
        path: package.path(),
    })??;
    let text = xml::utf8(SSD, &bytes)?;
    let doc = xml::parse(SSD, text)?;
    let (root, version, structure_name) = ssd::root(&doc)?;
    let (system, default_experiment) = ssd::top(root)?;
    let name = xml::required(SSD, system, "name")?.to_string();

    let mut connectors = Vec::new();
    let mut components: Vec<roxmltree::Node> = Vec::new();
    let mut bindings = None;
    let mut connections = None;
    for child in xml::elements(system) {
        if xml::ignorable(child) {
            continue;
        }
        let name = child.tag_name().name();
        let ssd_ns = child
            .tag_name()
            .namespace()
            .is_some_and(|n| SSD_NS.contains(&n));
        match (ssd_ns, name) {
            (true, "Connectors") => connectors = ssd::connectors(child)?,
            (true, "ParameterBindings") => bindings = Some(child),
            (true, "Connections") => connections = Some(child),
            (true, "Elements") => components.extend(xml::elements(child)),
            (true, "SignalDictionaries") => {
                return Err(xml::unsupported(SSD, child, "signal dictionaries"));
            }
            _ => {
                return Err(xml::unsupported(
                    SSD,
                    child,
                    "an element a system does not have",
                ));
            }
        }
    }

    let mut read_components: Vec<Component> = Vec::new();
    let mut component_nodes = Vec::new();
    for node in components {
        if xml::ignorable(node) {
            continue;
        }
        if xml::is(node, &SSD_NS, "System") {
            return Err(xml::unsupported(SSD, node, "nested systems"));
        }
        if xml::is(node, &SSD_NS, "SignalDictionaryReference") {
            return Err(xml::unsupported(SSD, node, "signal dictionaries"));
        }
        if !xml::is(node, &SSD_NS, "Component") {
            return Err(xml::unsupported(
                SSD,
                node,
                "an element other than ssd:Component",
            ));
        }
        let component = ssd::component(package, node)?;
        if read_components.iter().any(|c| c.name == component.name) {
            return Err(SspError::Duplicate {
                at: xml::at(SSD, node),
                what: "element",
                name: component.name,
            });
        }
        read_components.push(component);
        component_nodes.push(node);
    }

    let connections = match connections {
        Some(node) => connections::connections(node, &connectors, &read_components)?,
        None => Vec::new(),
    };

    let mut parameters = Vec::new();
    if let Some(node) = bindings {
        let scope = Scope::System {
            connectors: &connectors,
            components: &read_components,
        };
        bindings::bind(package, node, &scope, &mut parameters)?;
    }
    for (component, node) in read_components.iter().zip(&component_nodes) {
        for child in xml::elements(*node).filter(|c| xml::is(*c, &SSD_NS, "ParameterBindings")) {
            bindings::bind(
                package,
                child,
                &Scope::Component(component),
                &mut parameters,
            )?;
        }
    }

    Ok(System {
        version,
        structure_name,
        name,
        connectors,
        components: read_components,
        connections,
        parameters,
        default_experiment,
    })
}
