//! Building small SSP packages in a temporary directory: the SSD and SSV texts are the
//! tests' own, the FMUs placeholder bytes (the reader never loads them).

#![allow(dead_code)]

use std::io::Write;
use std::path::PathBuf;

use zip::write::SimpleFileOptions;

/// A package of three components, gain → plant → sensor, fed by the system's input `r` and
/// read at its output `ym`; parameters from an `.ssv` with a prefix and inline.
pub const SSD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    version="1.0" name="chain-structure">
  <ssd:System name="chain">
    <ssd:Connectors>
      <ssd:Connector name="r" kind="input"><ssc:Real unit="m"/></ssd:Connector>
      <ssd:Connector name="ym" kind="output"><ssc:Real unit="m"/></ssd:Connector>
    </ssd:Connectors>
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/plant.ssv" prefix="plant."/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="gain" type="application/x-fmu-sharedlibrary" source="resources/gain.fmu" implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="saturate" kind="parameter"><ssc:Boolean/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ElementGeometry x1="0" y1="0" x2="10" y2="10"/>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="gain-values">
                <ssv:Parameters>
                  <ssv:Parameter name="k"><ssv:Real value="2.5"/></ssv:Parameter>
                  <ssv:Parameter name="saturate"><ssv:Boolean value="true"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="plant" source="./resources/plant.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="tau" kind="parameter"><ssc:Real unit="s"/></ssd:Connector>
          <ssd:Connector name="order" kind="structuralParameter"><ssc:Integer/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="sensor" source="resources/sensor.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="label" kind="parameter"><ssc:String/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="" startConnector="r" endElement="gain" endConnector="u"/>
      <ssd:Connection startElement="gain" startConnector="y" endElement="plant" endConnector="u"/>
      <ssd:Connection startElement="plant" startConnector="y" endElement="sensor" endConnector="u"/>
      <ssd:Connection startElement="sensor" startConnector="y" endConnector="ym"/>
    </ssd:Connections>
    <ssd:Annotations>
      <ssc:Annotation type="org.example.tool"><anything xmlns="urn:example"/></ssc:Annotation>
    </ssd:Annotations>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="10"/>
</ssd:SystemStructureDescription>
"#;

pub const SSV: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="plant-values">
  <ssv:Parameters>
    <ssv:Parameter name="tau"><ssv:Real value="0.125" unit="s"/></ssv:Parameter>
    <ssv:Parameter name="order"><ssv:Integer value="2"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#;

/// The placeholder FMUs every package has.
pub const FMUS: [&str; 3] = [
    "resources/gain.fmu",
    "resources/plant.fmu",
    "resources/sensor.fmu",
];

pub struct Package {
    pub dir: tempfile::TempDir,
    pub path: PathBuf,
}

/// A zip of `files` (name, contents), deflated.
pub fn zip(files: &[(&str, &[u8])]) -> Package {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("system.ssp");
    let mut w = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    for (name, bytes) in files {
        w.start_file(*name, SimpleFileOptions::default()).unwrap();
        w.write_all(bytes).unwrap();
    }
    w.finish().unwrap();
    Package { dir, path }
}

/// The package with `ssd` and `ssv` for SystemStructure.ssd and resources/plant.ssv.
pub fn package(ssd: &str, ssv: &str) -> Package {
    let mut files: Vec<(&str, &[u8])> = vec![
        ("SystemStructure.ssd", ssd.as_bytes()),
        ("resources/plant.ssv", ssv.as_bytes()),
    ];
    for fmu in FMUS {
        files.push((fmu, b"placeholder FMU bytes"));
    }
    zip(&files)
}

/// `text` with `from` replaced by `to`, which must occur exactly once (so a test cannot go
/// on testing the valid package because its edit silently missed).
pub fn edit(text: &str, from: &str, to: &str) -> String {
    assert_eq!(text.matches(from).count(), 1, "`{from}` must occur once");
    text.replace(from, to)
}
