//! Valid packages read back exactly.

mod common;

use common::{FMUS, SSD, SSV, edit, package};
use cosync_ssp::*;

fn conn(e: &str, c: &str) -> Endpoint {
    Endpoint {
        element: (!e.is_empty()).then(|| e.to_string()),
        connector: c.to_string(),
    }
}

fn connector(
    name: &str,
    kind: ConnectorKind,
    type_: ConnectorType,
    unit: Option<&str>,
) -> Connector {
    Connector {
        name: name.into(),
        kind,
        type_,
        unit: unit.map(str::to_string),
    }
}

fn expected(version: SspVersion) -> System {
    use ConnectorKind::*;
    use ConnectorType as T;
    let component =
        |name: &str, source: &str, implementation: Option<&str>, connectors| Component {
            name: name.into(),
            kind: ComponentKind::Fmu,
            source: source.into(),
            implementation: implementation.map(str::to_string),
            connectors,
        };
    let value = |component: &str, parameter: &str, value, file: &str| ParameterValue {
        component: Some(component.into()),
        parameter: parameter.into(),
        value,
        file: file.into(),
    };
    System {
        version,
        structure_name: "chain-structure".into(),
        name: "chain".into(),
        connectors: vec![
            connector("r", Input, T::Real, Some("m")),
            connector("ym", Output, T::Real, Some("m")),
        ],
        components: vec![
            component(
                "gain",
                "resources/gain.fmu",
                Some("CoSimulation"),
                vec![
                    connector("u", Input, T::Real, Some("m")),
                    connector("y", Output, T::Real, None),
                    connector("k", Parameter, T::Real, None),
                    connector("saturate", Parameter, T::Boolean, None),
                ],
            ),
            component(
                "plant",
                "resources/plant.fmu",
                None,
                vec![
                    connector("u", Input, T::Real, None),
                    connector("y", Output, T::Real, Some("m")),
                    connector("tau", Parameter, T::Real, Some("s")),
                    connector("order", StructuralParameter, T::Integer, None),
                ],
            ),
            component(
                "sensor",
                "resources/sensor.fmu",
                None,
                vec![
                    connector("u", Input, T::Real, Some("m")),
                    connector("y", Output, T::Real, Some("m")),
                    connector("label", Parameter, T::String, None),
                ],
            ),
        ],
        connections: vec![
            Connection {
                start: conn("", "r"),
                end: conn("gain", "u"),
            },
            Connection {
                start: conn("gain", "y"),
                end: conn("plant", "u"),
            },
            Connection {
                start: conn("plant", "y"),
                end: conn("sensor", "u"),
            },
            Connection {
                start: conn("sensor", "y"),
                end: conn("", "ym"),
            },
        ],
        parameters: vec![
            value("plant", "tau", Value::Real(0.125), "resources/plant.ssv"),
            value("plant", "order", Value::Integer(2), "resources/plant.ssv"),
            value("gain", "k", Value::Real(2.5), "SystemStructure.ssd"),
            value(
                "gain",
                "saturate",
                Value::Boolean(true),
                "SystemStructure.ssd",
            ),
        ],
        default_experiment: Some(DefaultExperiment {
            start: Some(0.0),
            stop: Some(10.0),
        }),
    }
}

#[test]
fn a_chain_of_three_components_reads_back_exactly() {
    let p = package(SSD, SSV);
    assert_eq!(read(&p.path).unwrap(), expected(SspVersion::V1));
}

#[test]
fn an_unpacked_directory_reads_as_the_zip() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir(root.join("resources")).unwrap();
    std::fs::write(root.join("SystemStructure.ssd"), SSD).unwrap();
    std::fs::write(root.join("resources/plant.ssv"), SSV).unwrap();
    for fmu in FMUS {
        std::fs::write(root.join(fmu), b"placeholder").unwrap();
    }
    assert_eq!(read_dir(root).unwrap(), expected(SspVersion::V1));
    // A source missing from the directory is refused as from the zip.
    std::fs::remove_file(root.join("resources/sensor.fmu")).unwrap();
    let e = read_dir(root).unwrap_err().to_string();
    assert!(e.contains("resources/sensor.fmu"), "{e}");
    // So is one that is a link out of the directory.
    let outside = tempfile::NamedTempFile::new().unwrap();
    std::os::unix::fs::symlink(outside.path(), root.join("resources/sensor.fmu")).unwrap();
    let e = read_dir(root).unwrap_err();
    assert!(matches!(e, SspError::MissingFile { .. }), "{e:?}");
}

#[test]
fn ssp_2_0_with_its_sized_types_reads_as_1_0() {
    // SSP 2.0 keeps the SSP1 namespace URIs; its version attribute and its type names
    // (Float64, Int32) differ. Other prefixes than the usual ones are fine too.
    let ssd = SSD
        .replace(
            "version=\"1.0\" name=\"chain-structure\"",
            "version=\"2.0\" name=\"chain-structure\"",
        )
        .replace("ssc:", "common:")
        .replace("common:Real", "common:Float64")
        .replace("common:Integer", "common:Int32")
        .replace("xmlns:ssc=", "xmlns:common=");
    let ssv = edit(SSV, "ssv:Integer", "ssv:Int64");
    let ssv = edit(
        &ssv,
        "<ssv:Real value=\"0.125\"",
        "<ssv:Float64 value=\"0.125\"",
    );
    let p = package(&ssd, &ssv);
    assert_eq!(read(&p.path).unwrap(), expected(SspVersion::V2));
}

#[test]
fn system_level_names_and_component_level_names_bind_the_same_connectors() {
    // The plant's values inline at the system level under full names, the gain's from an
    // .ssv file bound at the component with a prefix that completes the names.
    let ssd = edit(
        SSD,
        r#"<ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>"#,
        r#"<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
             <ssv:Parameter name="sensor.label"><ssv:String value="position &amp; speed"/></ssv:Parameter>
           </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
           <ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>"#,
    );
    let p = package(&ssd, SSV);
    let system = read(&p.path).unwrap();
    assert_eq!(
        system.parameters[0],
        ParameterValue {
            component: Some("sensor".into()),
            parameter: "label".into(),
            value: Value::String("position & speed".into()),
            file: "SystemStructure.ssd".into(),
        }
    );
    assert_eq!(system.parameters.len(), 5);
}

#[test]
fn without_a_default_experiment_there_is_none() {
    let ssd = edit(
        SSD,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="10"/>"#,
        "",
    );
    let p = package(&ssd, SSV);
    assert_eq!(read(&p.path).unwrap().default_experiment, None);
}
