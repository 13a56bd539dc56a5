//! Malformed packages: each refused with an error naming the file inside the package and,
//! for a document, the element path and line.

mod common;

use common::{FMUS, SSD, SSV, edit, package, zip};
use cosync_ssp::{SspError, read};

const SYSTEM: &str = "/ssd:SystemStructureDescription/ssd:System";

/// The error of the package of `ssd` and `ssv`, checked to name `file` and `element`.
fn refused(ssd: &str, ssv: &str, file: &str, element: &str) -> SspError {
    let p = package(ssd, ssv);
    let err = read(&p.path).expect_err("the package must be refused");
    let text = err.to_string();
    assert!(text.contains(file), "the message names {file}: {text}");
    assert!(
        text.contains(element),
        "the message names {element}: {text}"
    );
    err
}

fn refused_ssd(ssd: &str, element: &str) -> SspError {
    refused(ssd, SSV, "SystemStructure.ssd", element)
}

#[test]
fn a_package_without_system_structure_ssd() {
    let p = zip(&[("resources/plant.ssv", SSV.as_bytes())]);
    let err = read(&p.path).unwrap_err();
    assert!(matches!(err, SspError::NoSsd { .. }), "{err:?}");
    assert!(err.to_string().contains("SystemStructure.ssd"), "{err}");
}

#[test]
fn a_file_that_is_not_a_zip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("system.ssp");
    std::fs::write(&path, SSD).unwrap();
    let err = read(&path).unwrap_err();
    assert!(matches!(err, SspError::NotAZip { .. }), "{err:?}");
    assert!(err.to_string().contains("system.ssp"), "{err}");
}

#[test]
fn bad_xml_names_file_line_and_column() {
    let ssd = edit(SSD, "<ssd:Elements>", "<ssd:Elements><unclosed>");
    let err = refused_ssd(&ssd, "SystemStructure.ssd");
    let SspError::Xml { source, .. } = &err else {
        panic!("{err:?}");
    };
    // The parser stops where the unclosed tag's parent closes.
    let line = 1 + ssd[..ssd.find("</ssd:Elements>").unwrap()]
        .matches('\n')
        .count() as u32;
    assert_eq!(source.pos().row, line, "{err}");
    assert!(err.to_string().contains(&format!("at {line}:")), "{err}");
}

#[test]
fn a_wrong_root_element() {
    let ssd = SSD.replace("ssd:SystemStructureDescription", "ssd:SystemDescription");
    let err = refused_ssd(&ssd, "/ssd:SystemDescription");
    assert!(matches!(err, SspError::Root { .. }), "{err:?}");
    assert!(
        err.to_string()
            .contains("expected <ssd:SystemStructureDescription>"),
        "{err}"
    );
}

#[test]
fn a_wrong_namespace() {
    let ssd = edit(
        SSD,
        "xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\"",
        "xmlns:ssd=\"http://example.org/NotSSP\"",
    );
    let err = refused_ssd(&ssd, "/ssd:SystemStructureDescription");
    assert!(
        err.to_string().contains("http://example.org/NotSSP"),
        "{err}"
    );
}

#[test]
fn an_unsupported_version() {
    let ssd = edit(
        SSD,
        "version=\"1.0\" name=\"chain-structure\"",
        "version=\"3.0\" name=\"chain-structure\"",
    );
    let err = refused_ssd(&ssd, "/ssd:SystemStructureDescription");
    assert!(matches!(err, SspError::Version { .. }), "{err:?}");
}

#[test]
fn a_component_whose_source_is_not_in_the_package() {
    let ssd = edit(SSD, "./resources/plant.fmu", "resources/missing.fmu");
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Elements/ssd:Component[2]"));
    assert!(err.to_string().contains("resources/missing.fmu"), "{err}");
}

#[test]
fn a_component_source_outside_the_package() {
    let ssd = edit(SSD, "./resources/plant.fmu", "../plant.fmu");
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Elements/ssd:Component[2]"));
    assert!(
        matches!(
            err,
            SspError::BadAttribute {
                attribute: "source",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn a_connection_naming_an_unknown_element() {
    let ssd = edit(
        SSD,
        r#"startElement="plant" startConnector="y""#,
        r#"startElement="plnt" startConnector="y""#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[3]"));
    assert!(matches!(err, SspError::UnknownElement { .. }), "{err:?}");
    assert!(err.to_string().contains("plnt"), "{err}");
}

#[test]
fn a_connection_naming_an_unknown_connector() {
    let ssd = edit(
        SSD,
        r#"endElement="sensor" endConnector="u""#,
        r#"endElement="sensor" endConnector="v""#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[3]"));
    assert!(err.to_string().contains("sensor.v"), "{err}");
}

#[test]
fn a_connection_from_an_input() {
    let ssd = edit(
        SSD,
        r#"startElement="gain" startConnector="y""#,
        r#"startElement="gain" startConnector="u""#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[2]"));
    assert!(
        err.to_string().contains("from `gain.u`, which is input"),
        "{err}"
    );
}

#[test]
fn a_connection_into_an_output() {
    let ssd = edit(
        SSD,
        r#"endElement="plant" endConnector="u""#,
        r#"endElement="plant" endConnector="y""#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[2]"));
    assert!(
        err.to_string().contains("into `plant.y`, which is output"),
        "{err}"
    );
}

#[test]
fn a_connection_from_the_systems_output() {
    // The system's own connectors play the other role: its output is a sink.
    let ssd = edit(
        SSD,
        r#"startElement="" startConnector="r""#,
        r#"startElement="" startConnector="ym""#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[1]"));
    assert!(
        matches!(
            err,
            SspError::Direction {
                direction: "from",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn a_type_mismatch_across_a_connection() {
    let ssd = edit(
        SSD,
        r#"<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>"#,
        r#"<ssd:Connector name="u" kind="input"><ssc:Boolean/></ssd:Connector>"#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[2]"));
    assert!(
        err.to_string()
            .contains("`gain.y` is Real but `plant.u` is Boolean"),
        "{err}"
    );
}

#[test]
fn a_unit_mismatch_across_a_connection() {
    let ssd = edit(
        SSD,
        r#"<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>"#,
        r#"<ssd:Connector name="u" kind="input"><ssc:Real unit="km"/></ssd:Connector>"#,
    );
    let ssd = edit(
        &ssd,
        r#"<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>"#,
        r#"<ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>"#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[2]"));
    assert!(matches!(err, SspError::UnitMismatch { .. }), "{err:?}");
}

#[test]
fn an_input_driven_twice() {
    let ssd = edit(
        SSD,
        r#"<ssd:Connection startElement="sensor" startConnector="y" endConnector="ym"/>"#,
        r#"<ssd:Connection startElement="sensor" startConnector="y" endConnector="ym"/>
      <ssd:Connection startElement="" startConnector="r" endElement="sensor" endConnector="u"/>"#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Connections/ssd:Connection[5]"));
    assert!(
        err.to_string().contains("`sensor.u` is driven twice"),
        "{err}"
    );
}

#[test]
fn a_transformation_on_a_connection() {
    let ssd = edit(
        SSD,
        r#"<ssd:Connection startElement="gain" startConnector="y" endElement="plant" endConnector="u"/>"#,
        r#"<ssd:Connection startElement="gain" startConnector="y" endElement="plant" endConnector="u"><ssc:LinearTransformation factor="2"/></ssd:Connection>"#,
    );
    refused_ssd(
        &ssd,
        &format!("{SYSTEM}/ssd:Connections/ssd:Connection[2]/ssc:LinearTransformation"),
    );
}

#[test]
fn a_parameter_for_an_unknown_connector() {
    let ssv = edit(SSV, r#"name="order""#, r#"name="ordre""#);
    let err = refused(
        SSD,
        &ssv,
        "resources/plant.ssv",
        "/ssv:ParameterSet/ssv:Parameters/ssv:Parameter[2]",
    );
    assert!(err.to_string().contains("plant.ordre"), "{err}");
}

#[test]
fn a_parameter_of_the_wrong_type() {
    let ssv = edit(
        SSV,
        r#"<ssv:Integer value="2"/>"#,
        r#"<ssv:Real value="2"/>"#,
    );
    let err = refused(
        SSD,
        &ssv,
        "resources/plant.ssv",
        "/ssv:ParameterSet/ssv:Parameters/ssv:Parameter[2]",
    );
    assert!(
        err.to_string()
            .contains("is Real but connector `plant.order` is Integer"),
        "{err}"
    );
}

#[test]
fn an_inline_parameter_with_a_bad_value() {
    let ssd = edit(
        SSD,
        r#"<ssv:Boolean value="true"/>"#,
        r#"<ssv:Boolean value="yes"/>"#,
    );
    let err = refused_ssd(
        &ssd,
        &format!(
            "{SYSTEM}/ssd:Elements/ssd:Component[1]/ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter[2]/ssv:Boolean"
        ),
    );
    assert!(err.to_string().contains("true, false, 1 or 0"), "{err}");
}

#[test]
fn a_parameter_binding_an_output() {
    let ssv = edit(SSV, r#"name="order""#, r#"name="y""#);
    let ssv = edit(
        &ssv,
        r#"<ssv:Integer value="2"/>"#,
        r#"<ssv:Real value="2"/>"#,
    );
    let err = refused(
        SSD,
        &ssv,
        "resources/plant.ssv",
        "/ssv:ParameterSet/ssv:Parameters/ssv:Parameter[2]",
    );
    assert!(
        matches!(err, SspError::ParameterKind { kind: "output", .. }),
        "{err:?}"
    );
}

#[test]
fn a_parameter_set_missing_from_the_package() {
    let ssd = edit(
        SSD,
        r#"source="resources/plant.ssv""#,
        r#"source="resources/other.ssv""#,
    );
    let err = refused_ssd(
        &ssd,
        &format!("{SYSTEM}/ssd:ParameterBindings/ssd:ParameterBinding"),
    );
    assert!(err.to_string().contains("resources/other.ssv"), "{err}");
}

#[test]
fn a_parameter_set_with_a_wrong_root() {
    let ssv = SSV.replace("ssv:ParameterSet", "ssv:ParameterSets");
    refused(SSD, &ssv, "resources/plant.ssv", "/ssv:ParameterSets");
}

#[test]
fn a_parameter_bound_twice() {
    let ssd = edit(
        SSD,
        r#"<ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>"#,
        r#"<ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>
      <ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>"#,
    );
    let err = refused(
        &ssd,
        SSV,
        "resources/plant.ssv",
        "/ssv:ParameterSet/ssv:Parameters/ssv:Parameter[1]",
    );
    assert!(matches!(err, SspError::BoundTwice { .. }), "{err:?}");
}

#[test]
fn a_nested_system() {
    let ssd = edit(
        SSD,
        "</ssd:Elements>",
        r#"<ssd:System name="inner"><ssd:Elements/></ssd:System></ssd:Elements>"#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Elements/ssd:System"));
    assert!(err.to_string().contains("nested systems"), "{err}");
}

#[test]
fn a_component_that_is_an_ssp() {
    let ssd = edit(
        SSD,
        r#"<ssd:Component name="sensor" source="resources/sensor.fmu">"#,
        r#"<ssd:Component name="sensor" type="application/x-ssp-package" source="resources/sensor.fmu">"#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Elements/ssd:Component[3]"));
    assert!(err.to_string().contains("nested systems"), "{err}");
}

#[test]
fn signal_dictionaries() {
    let ssd = edit(
        SSD,
        "<ssd:Annotations>",
        r#"<ssd:SignalDictionaries><ssd:SignalDictionary name="bus"/></ssd:SignalDictionaries><ssd:Annotations>"#,
    );
    let err = refused_ssd(&ssd, &format!("{SYSTEM}/ssd:SignalDictionaries"));
    assert!(err.to_string().contains("signal dictionaries"), "{err}");
}

#[test]
fn a_parameter_mapping() {
    let ssd = edit(
        SSD,
        r#"<ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>"#,
        r#"<ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."><ssd:ParameterMapping source="resources/map.ssm"/></ssd:ParameterBinding>"#,
    );
    let err = refused_ssd(
        &ssd,
        &format!("{SYSTEM}/ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterMapping"),
    );
    assert!(err.to_string().contains("parameter mappings"), "{err}");
}

#[test]
fn an_unknown_element_is_refused_not_dropped() {
    let ssd = edit(SSD, "<ssd:Elements>", "<ssd:Elements><ssd:Gadget/>");
    refused_ssd(&ssd, &format!("{SYSTEM}/ssd:Elements/ssd:Gadget"));
}

#[test]
fn a_default_experiment_that_stops_before_it_starts() {
    let ssd = edit(
        SSD,
        r#"startTime="0" stopTime="10""#,
        r#"startTime="10" stopTime="10""#,
    );
    let err = refused_ssd(
        &ssd,
        "/ssd:SystemStructureDescription/ssd:DefaultExperiment",
    );
    assert!(matches!(err, SspError::Experiment { .. }), "{err:?}");
}

#[test]
fn nesting_beyond_the_fmu_readers_depth_limit() {
    for depth in [cosync_ssp::MAX_DEPTH, 100_000] {
        let deep = format!("{}{}", "<x>".repeat(depth), "</x>".repeat(depth));
        let ssd = edit(
            SSD,
            "<anything xmlns=\"urn:example\"/>",
            &format!("<anything xmlns=\"urn:example\">{deep}</anything>"),
        );
        let err = refused_ssd(
            &ssd,
            &format!("{SYSTEM}/ssd:Annotations/ssc:Annotation/anything/x/x"),
        );
        assert!(
            matches!(err, SspError::TooDeep { limit: 256, .. }),
            "{err:?}"
        );
    }
    // Just within the limit is read (the annotation's own levels count too).
    let within = cosync_ssp::MAX_DEPTH - 5;
    let deep = format!("{}{}", "<x>".repeat(within), "</x>".repeat(within));
    let ssd = edit(
        SSD,
        "<anything xmlns=\"urn:example\"/>",
        &format!("<anything xmlns=\"urn:example\">{deep}</anything>"),
    );
    let p = package(&ssd, SSV);
    read(&p.path).unwrap();
}

#[test]
fn a_zip_bomb_member() {
    // 8 MiB of zeros deflate to about 8 KiB: a thousandfold, above the FMU archives' ratio.
    let zeros = vec![0u8; 8 << 20];
    let mut files: Vec<(&str, &[u8])> = vec![
        ("SystemStructure.ssd", SSD.as_bytes()),
        ("resources/plant.ssv", SSV.as_bytes()),
        ("resources/bomb.bin", &zeros),
    ];
    for fmu in FMUS {
        files.push((fmu, b"placeholder"));
    }
    let p = zip(&files);
    let err = read(&p.path).unwrap_err();
    assert!(matches!(err, SspError::Member { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("resources/bomb.bin") && text.contains("zip bomb"),
        "{text}"
    );
}

#[test]
fn the_messages_docs_ssp_md_shows() {
    let ssd = edit(
        SSD,
        r#"endElement="sensor" endConnector="u""#,
        r#"endElement="sensor" endConnector="v""#,
    );
    let p = package(&ssd, SSV);
    let docs =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/ssp.md")).unwrap();
    let shown = read(&p.path).unwrap_err().to_string();
    assert!(docs.contains(&shown), "docs/ssp.md shows: {shown}");
    let ssv = edit(
        SSV,
        r#"<ssv:Integer value="2"/>"#,
        r#"<ssv:Real value="2"/>"#,
    );
    let p = package(SSD, &ssv);
    let shown = read(&p.path).unwrap_err().to_string();
    assert!(docs.contains(&shown), "docs/ssp.md shows: {shown}");
}
