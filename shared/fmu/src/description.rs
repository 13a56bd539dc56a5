//! `modelDescription.xml` (FMI 2.0 and 3.0): what cosync needs of it — version, kinds and
//! their model identifiers, the real variables with causality and start values, the
//! continuous states in the FMU's order, and whether the FMU declares events.

use crate::FmuError;

/// The FMI major version.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

impl std::fmt::Display for FmiVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::V2 => "2.0",
            Self::V3 => "3.0",
        })
    }
}

/// Model Exchange or Co-Simulation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    ModelExchange,
    CoSimulation,
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::ModelExchange => "Model Exchange",
            Self::CoSimulation => "Co-Simulation",
        })
    }
}

/// One model variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    /// `input`, `output`, `parameter`, `local`, … (FMI's default `local` when absent).
    pub causality: String,
    /// The element type: `Real` (2.0) or `Float64` (3.0) are the ones cosync sets and reads.
    pub type_name: String,
    pub start: Option<f64>,
}

impl Variable {
    pub fn is_real(&self) -> bool {
        self.type_name == "Real" || self.type_name == "Float64"
    }
}

/// The deepest element nesting read: FMI descriptions nest five or six levels, and a parser
/// walking a document 200,000 levels deep runs out of stack.
pub const MAX_DEPTH: usize = 256;
/// The most XML nodes read (elements, attributes' text, text): far above the largest FMUs.
const MAX_NODES: u32 = 20_000_000;

/// The line where elements of `text` first nest deeper than `limit`, if they do. A scan of
/// the markup only: comments, CDATA, processing instructions and declarations are skipped
/// and quoted attribute values are not looked into, so what it counts are the elements a
/// parser would open; malformed text is left to the parser.
fn deeper_than(text: &str, limit: usize) -> Option<usize> {
    let b = text.as_bytes();
    let skip_to = |from: usize, end: &[u8]| -> usize {
        b[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(b.len(), |p| from + p + end.len())
    };
    let (mut i, mut depth) = (0, 0usize);
    while let Some(p) = b[i..].iter().position(|&c| c == b'<') {
        i += p;
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = skip_to(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_to(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_to(i + 2, b"?>");
        } else if rest.starts_with(b"<!") || rest.starts_with(b"</") {
            depth = depth.saturating_sub(usize::from(rest[1] == b'/'));
            i = skip_to(i + 2, b">");
        } else {
            // An opening tag: to its `>` outside quotes; `/>` closes it at once.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'"' | b'\'') => quote = Some(b[j]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if b.get(j.wrapping_sub(1)) != Some(&b'/') {
                depth += 1;
                if depth > limit {
                    return Some(1 + b[..i].iter().filter(|&&c| c == b'\n').count());
                }
            }
            i = j + 1;
        }
        if i >= b.len() {
            break;
        }
    }
    None
}

/// What cosync reads of `modelDescription.xml`.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelDescription {
    pub version: FmiVersion,
    pub model_name: String,
    /// `guid` (2.0) or `instantiationToken` (3.0).
    pub token: String,
    /// The Model Exchange model identifier (the binary's file stem), if the FMU has that kind.
    pub model_exchange: Option<String>,
    pub co_simulation: Option<String>,
    /// Other kinds declared (FMI 3.0 `ScheduledExecution`).
    pub other_kinds: Vec<String>,
    pub variables: Vec<Variable>,
    /// The continuous states, in the FMU's state vector order: (state, derivative) variable
    /// indices into `variables`.
    pub states: Vec<(usize, usize)>,
    /// Declared event indicators (2.0 `numberOfEventIndicators`, 3.0 `<EventIndicator>`).
    pub event_indicators: usize,
    /// The Model Exchange interface needs `completedIntegratorStep` after every step, which
    /// may ask for event mode (a step event): FMI 2.0 unless `<ModelExchange
    /// completedIntegratorStepNotNeeded="true">`, FMI 3.0 when `needsCompletedIntegratorStep
    /// ="true"` (each standard's default).
    pub needs_completed_step: bool,
    /// The Model Exchange interface can get, set and serialise its FMU state: both
    /// `canGetAndSetFMUstate` and `canSerializeFMUstate` (3.0: `…FMUState`) are true. A resume
    /// from a checkpoint of a run in which the FMU has events needs it (docs/checkpoints.md).
    pub can_serialize_state: bool,
    /// The outputs of `ModelStructure` (2.0 `<Outputs><Unknown>`, 3.0 `<Output>`): each
    /// output's variable index into `variables` and the variable indices it depends on;
    /// `None` when the `dependencies` attribute is absent, which both standards define as
    /// "depends on every known" (an empty attribute: on none), and when it names a variable
    /// that does not exist (read as the same conservative "everything"). An entry without a
    /// valid index is left out: the plant path never read these, so they refuse no FMU, and
    /// an output missing here is taken to depend on everything.
    pub output_dependencies: Vec<(usize, Option<Vec<usize>>)>,
}

/// The attributes an FMU declares its FMU state serialisation with, for messages.
pub fn state_capability(version: FmiVersion) -> &'static str {
    match version {
        FmiVersion::V2 => "canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\"",
        FmiVersion::V3 => "canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\"",
    }
}

impl ModelDescription {
    /// Parses the text of `modelDescription.xml` of the FMU at `path` (for messages).
    pub fn parse(path: &str, text: &str) -> Result<Self, FmuError> {
        let bad = |why: String| FmuError::Description {
            path: path.to_string(),
            why,
        };
        if let Some(line) = deeper_than(text, MAX_DEPTH) {
            return Err(bad(format!(
                "elements nest more than {MAX_DEPTH} deep at line {line} (an FMU's description nests a few levels)"
            )));
        }
        let options = roxmltree::ParsingOptions {
            nodes_limit: MAX_NODES,
            ..roxmltree::ParsingOptions::default()
        };
        let doc = roxmltree::Document::parse_with_options(text, options)
            .map_err(|e| bad(e.to_string()))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(bad(format!(
                "the root element is <{}>, expected <fmiModelDescription>",
                root.tag_name().name()
            )));
        }
        let version_text = root.attribute("fmiVersion").unwrap_or("");
        let version = if version_text.starts_with("2.") {
            FmiVersion::V2
        } else if version_text.starts_with("3.") {
            FmiVersion::V3
        } else {
            return Err(FmuError::UnsupportedVersion {
                path: path.to_string(),
                version: version_text.to_string(),
            });
        };
        let token = match version {
            FmiVersion::V2 => root.attribute("guid"),
            FmiVersion::V3 => root.attribute("instantiationToken"),
        }
        .unwrap_or("")
        .to_string();
        let child = |name: &str| root.children().find(|c| c.has_tag_name(name));
        let identifier = |name: &str| {
            child(name).map(|c| c.attribute("modelIdentifier").unwrap_or("").to_string())
        };
        let other_kinds = ["ScheduledExecution"]
            .iter()
            .filter(|k| child(k).is_some())
            .map(|k| k.to_string())
            .collect();
        let mut variables = Vec::new();
        // FMI 2.0: the `derivative` attribute is a 1-based index into ModelVariables;
        // FMI 3.0: the value reference of the state.
        let mut derivative_of: Vec<Option<u64>> = Vec::new();
        let vars = child("ModelVariables");
        for v in vars
            .iter()
            .flat_map(|n| n.children().filter(|c| c.is_element()))
        {
            let (typed, type_name) = match version {
                FmiVersion::V2 => {
                    let Some(t) = v.children().find(|c| c.is_element()) else {
                        continue;
                    };
                    (t, t.tag_name().name().to_string())
                }
                FmiVersion::V3 => (v, v.tag_name().name().to_string()),
            };
            let name = v.attribute("name").unwrap_or("").to_string();
            let value_reference = v
                .attribute("valueReference")
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| bad(format!("variable `{name}` has no valid valueReference")))?;
            variables.push(Variable {
                name,
                value_reference,
                causality: v.attribute("causality").unwrap_or("local").to_string(),
                type_name,
                start: typed.attribute("start").and_then(|s| s.trim().parse().ok()),
            });
            derivative_of.push(typed.attribute("derivative").and_then(|s| s.parse().ok()));
        }
        let structure = child("ModelStructure");
        let mut derivatives = Vec::new();
        let mut event_indicators = 0;
        let mut output_dependencies = Vec::new();
        match version {
            FmiVersion::V2 => {
                if let Some(d) = structure
                    .iter()
                    .flat_map(|s| s.children())
                    .find(|c| c.has_tag_name("Derivatives"))
                {
                    for u in d.children().filter(|c| c.has_tag_name("Unknown")) {
                        let index: usize = u
                            .attribute("index")
                            .and_then(|s| s.parse().ok())
                            .filter(|&i| i >= 1 && i <= variables.len())
                            .ok_or_else(
                                || bad("a Derivatives/Unknown has no valid index".into()),
                            )?;
                        derivatives.push(index - 1);
                    }
                }
                if let Some(o) = structure
                    .iter()
                    .flat_map(|s| s.children())
                    .find(|c| c.has_tag_name("Outputs"))
                {
                    // Indices are 1-based into ModelVariables, for the output and its
                    // dependencies alike.
                    let index_of = |text: &str| {
                        text.parse::<usize>()
                            .ok()
                            .filter(|&i| i >= 1 && i <= variables.len())
                            .map(|i| i - 1)
                    };
                    for u in o.children().filter(|c| c.has_tag_name("Unknown")) {
                        if let Some(index) = u.attribute("index").and_then(index_of) {
                            let deps = u.attribute("dependencies").and_then(|d| {
                                d.split_whitespace()
                                    .map(index_of)
                                    .collect::<Option<Vec<_>>>()
                            });
                            output_dependencies.push((index, deps));
                        }
                    }
                }
                event_indicators = root
                    .attribute("numberOfEventIndicators")
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(0);
            }
            FmiVersion::V3 => {
                for c in structure.iter().flat_map(|s| s.children()) {
                    if c.has_tag_name("ContinuousStateDerivative") {
                        let vr: u32 = c
                            .attribute("valueReference")
                            .and_then(|s| s.parse().ok())
                            .ok_or_else(|| {
                                bad("a ContinuousStateDerivative has no valid valueReference"
                                    .into())
                            })?;
                        let index = variables
                            .iter()
                            .position(|v| v.value_reference == vr)
                            .ok_or_else(|| bad(format!("no variable has valueReference {vr}")))?;
                        derivatives.push(index);
                    } else if c.has_tag_name("EventIndicator") {
                        event_indicators += 1;
                    } else if c.has_tag_name("Output") {
                        // Value references, for the output and its dependencies alike.
                        let by_vr = |text: &str| {
                            let vr: u32 = text.parse().ok()?;
                            variables.iter().position(|v| v.value_reference == vr)
                        };
                        if let Some(index) = c.attribute("valueReference").and_then(by_vr) {
                            let deps = c.attribute("dependencies").and_then(|d| {
                                d.split_whitespace().map(by_vr).collect::<Option<Vec<_>>>()
                            });
                            output_dependencies.push((index, deps));
                        }
                    }
                }
            }
        }
        let mut states = Vec::with_capacity(derivatives.len());
        for der in derivatives {
            let Some(of) = derivative_of[der] else {
                return Err(bad(format!(
                    "the derivative `{}` names no state (no `derivative` attribute)",
                    variables[der].name
                )));
            };
            let state = match version {
                FmiVersion::V2 => usize::try_from(of)
                    .ok()
                    .filter(|&i| i >= 1 && i <= variables.len())
                    .map(|i| i - 1),
                FmiVersion::V3 => variables
                    .iter()
                    .position(|v| u64::from(v.value_reference) == of),
            }
            .ok_or_else(|| {
                bad(format!(
                    "the state of `{}` does not exist",
                    variables[der].name
                ))
            })?;
            states.push((state, der));
        }
        let flag = |c: roxmltree::Node<'_, '_>, name: &str| {
            matches!(c.attribute(name), Some("true") | Some("1"))
        };
        let needs_completed_step = child("ModelExchange").is_some_and(|me| match version {
            FmiVersion::V2 => !flag(me, "completedIntegratorStepNotNeeded"),
            FmiVersion::V3 => flag(me, "needsCompletedIntegratorStep"),
        });
        let can_serialize_state = child("ModelExchange").is_some_and(|me| match version {
            FmiVersion::V2 => flag(me, "canGetAndSetFMUstate") && flag(me, "canSerializeFMUstate"),
            FmiVersion::V3 => flag(me, "canGetAndSetFMUState") && flag(me, "canSerializeFMUState"),
        });
        Ok(Self {
            version,
            model_name: root.attribute("modelName").unwrap_or("").to_string(),
            token,
            model_exchange: identifier("ModelExchange"),
            co_simulation: identifier("CoSimulation"),
            other_kinds,
            variables,
            states,
            event_indicators,
            needs_completed_step,
            can_serialize_state,
            output_dependencies,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    pub fn kinds(&self) -> Vec<String> {
        let mut kinds = Vec::new();
        if self.model_exchange.is_some() {
            kinds.push("ModelExchange".to_string());
        }
        if self.co_simulation.is_some() {
            kinds.push("CoSimulation".to_string());
        }
        kinds.extend(self.other_kinds.iter().cloned());
        kinds
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V2: &str = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{g}" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="m"/>
  <ModelVariables>
    <ScalarVariable name="b" valueReference="7" causality="local"><Real start="3"/></ScalarVariable>
    <ScalarVariable name="a" valueReference="5" causality="local"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="der(a)" valueReference="6"><Real derivative="2"/></ScalarVariable>
    <ScalarVariable name="der(b)" valueReference="8"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="2" causality="input"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Derivatives><Unknown index="3"/><Unknown index="4"/></Derivatives></ModelStructure>
</fmiModelDescription>"#;

    #[test]
    fn fmi2_states_follow_the_derivatives_order_and_types_are_kept() {
        let md = ModelDescription::parse("x.fmu", V2).unwrap();
        assert_eq!(md.version, FmiVersion::V2);
        assert_eq!(md.model_exchange.as_deref(), Some("m"));
        assert_eq!(md.co_simulation, None);
        // der(a) is listed first, so `a` (index 2) is state 1.
        assert_eq!(md.states, vec![(1, 2), (0, 3)]);
        assert_eq!(md.variables[1].start, Some(1.0));
        assert_eq!(md.variables[0].causality, "local");
        assert!(md.variable("u").unwrap().is_real());
        assert!(!md.variable("n").unwrap().is_real());
    }

    #[test]
    fn fmi3_states_are_found_by_value_reference_and_event_indicators_counted() {
        let text = r#"<fmiModelDescription fmiVersion="3.0" modelName="M" instantiationToken="{t}">
  <CoSimulation modelIdentifier="c"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent"/>
    <Float64 name="x" valueReference="4" start="2"/>
    <Float64 name="der(x)" valueReference="9" derivative="4"/>
  </ModelVariables>
  <ModelStructure><ContinuousStateDerivative valueReference="9"/><EventIndicator valueReference="4"/></ModelStructure>
</fmiModelDescription>"#;
        let md = ModelDescription::parse("y.fmu", text).unwrap();
        assert_eq!(md.version, FmiVersion::V3);
        assert_eq!(md.token, "{t}");
        assert_eq!(md.kinds(), vec!["CoSimulation".to_string()]);
        assert_eq!(md.states, vec![(1, 2)]);
        assert_eq!(md.event_indicators, 1);
    }

    #[test]
    fn output_dependencies_are_read_with_absent_meaning_everything() {
        // FMI 2.0: 1-based indices; u is variable 5 (index 4), b is 1 (index 0).
        let v2 = V2.replace(
            "<ModelStructure>",
            r#"<ModelStructure><Outputs><Unknown index="5" dependencies="1 5"/><Unknown index="1" dependencies=""/><Unknown index="2"/><Unknown index="99"/><Unknown index="3" dependencies="1 77"/></Outputs>"#,
        );
        let md = ModelDescription::parse("x.fmu", &v2).unwrap();
        assert_eq!(
            md.output_dependencies,
            vec![
                (4, Some(vec![0, 4])),
                (0, Some(vec![])),
                (1, None),
                (2, None)
            ]
        );
        // FMI 3.0: value references.
        let v3 = r#"<fmiModelDescription fmiVersion="3.0" modelName="M" instantiationToken="{t}">
  <ModelExchange modelIdentifier="m"/>
  <ModelVariables>
    <Float64 name="u" valueReference="10" causality="input"/>
    <Float64 name="y" valueReference="20" causality="output"/>
    <Float64 name="z" valueReference="30" causality="output"/>
  </ModelVariables>
  <ModelStructure><Output valueReference="20" dependencies="10"/><Output valueReference="30"/></ModelStructure>
</fmiModelDescription>"#;
        let md = ModelDescription::parse("y.fmu", v3).unwrap();
        assert_eq!(md.output_dependencies, vec![(1, Some(vec![0])), (2, None)]);
    }

    #[test]
    fn other_versions_and_broken_xml_are_refused() {
        let v1 = V2.replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\"");
        assert!(matches!(
            ModelDescription::parse("x.fmu", &v1),
            Err(FmuError::UnsupportedVersion { version, .. }) if version == "1.0"
        ));
        assert!(matches!(
            ModelDescription::parse("x.fmu", "<fmiModelDescription"),
            Err(FmuError::Description { .. })
        ));
        let dangling = V2.replace("derivative=\"2\"", "derivative=\"99\"");
        assert!(ModelDescription::parse("x.fmu", &dangling).is_err());
    }

    #[test]
    fn deep_nesting_is_refused_before_parsing_and_ordinary_markup_is_not() {
        let deep = format!(
            "<fmiModelDescription fmiVersion=\"2.0\">{}{}</fmiModelDescription>",
            "<a>".repeat(200_000),
            "</a>".repeat(200_000)
        );
        let e = ModelDescription::parse("x.fmu", &deep).unwrap_err();
        assert!(e.to_string().contains("nest more than 256"), "{e}");
        // Self-closing tags, comments, CDATA and quoted `>` open nothing.
        let flat = format!(
            "<r>{}</r>",
            "<a x=\"/>\" y='>'/><!-- <b> --><![CDATA[<c>]]><?pi <d>?>".repeat(1000)
        );
        assert_eq!(deeper_than(&flat, 2), None);
        assert_eq!(deeper_than("<a><b><c/></b></a>", 2), None);
        assert_eq!(deeper_than("<a>\n<b>\n<c>", 2), Some(3));
        assert!(ModelDescription::parse("x.fmu", V2).is_ok());
    }
}
