//! Custom blocks: an agent executable that computes `[[block]]` participants besides (or
//! instead of) custom plants — `fmu-agent`'s FMU blocks. The block's element is any
//! [`Element`] the executable builds from its `params`; the SDK checks it against the
//! configuration (ports, initial state) and serves it as every participant is served, in a
//! multi-process run and inside `coordinator run --in-process`.

use std::fmt::Display;
use std::io::IsTerminal;

use cosync_core::element::Element;
use cosync_core::network::{ParticipantConfig, ParticipantKind};
use cosync_runtime::agent;

use crate::sdk::{ConfigError, Exit, PlantModel, custom_element, initial_state, serve_element};

/// What a block builder returns: the block's own initial state and its element.
pub type BuiltBlock = (Vec<f64>, Box<dyn Element>);

/// Builds the custom block of `participant` with `build(name, params)`: its initial state
/// (the topology's `x0`, checked against the element's states, else the element's own) and
/// the element, whose feedthrough must name one entry per input port.
pub(crate) fn block_element<G, E>(
    participant: &ParticipantConfig,
    build: &mut G,
) -> Result<BuiltBlock, ConfigError>
where
    G: FnMut(&str, &serde_json::Value) -> Result<BuiltBlock, E>,
    E: Display,
{
    let custom = custom_element(participant, ParticipantKind::Block)?;
    let (own, element) =
        build(&participant.name, &custom.params).map_err(|e| ConfigError::Params(e.to_string()))?;
    let ports = element.feedthrough().len();
    if ports != participant.inputs.len() {
        return Err(ConfigError::Ports {
            wiring: ports,
            listed: participant.inputs.len(),
        });
    }
    let x0 = initial_state(participant, element.state_names(), 0, own)?;
    Ok((x0, element))
}

/// [`crate::sdk::run_plant`] for an executable that also computes blocks: a configuration
/// for a block is built with `block(name, params)`, one for a plant with `plant(params)`; in
/// an in-process run both are called once per participant of their kind.
pub fn run_agent<P, F, E, G, E2>(mut plant: F, mut block: G) -> Result<(), Exit>
where
    P: PlantModel + 'static,
    F: FnMut(&serde_json::Value) -> Result<P, E>,
    E: Display,
    G: FnMut(&str, &serde_json::Value) -> Result<BuiltBlock, E2>,
    E2: Display,
{
    let program = std::env::args().next().unwrap_or_else(|| "agent".into());
    if std::io::stdin().is_terminal() {
        return Err(Exit::Terminal { program });
    }
    let line = agent::read_line().map_err(|source| Exit::Unreadable {
        program: program.clone(),
        source,
    })?;
    if let Some(request) = cosync_runtime::in_process::Request::parse(&line) {
        let request = request.map_err(|source| Exit::Unreadable {
            program: program.clone(),
            source,
        })?;
        let mut blocks = |p: &ParticipantConfig| block_element(p, &mut block);
        return crate::in_process::serve(&request, &mut plant, &mut blocks).map_err(|failed| {
            Exit::Failed {
                participant: failed.participant.unwrap_or(program),
                source: failed.source,
            }
        });
    }
    let config = agent::parse_config(&line).map_err(|source| Exit::Unreadable {
        program: program.clone(),
        source,
    })?;
    let failed = |source| Exit::Failed {
        participant: config.participant.name.clone(),
        source,
    };
    if config.participant.kind == ParticipantKind::Block {
        let (x0, mut element) =
            block_element(&config.participant, &mut block).map_err(|e| failed(e.into()))?;
        return serve_element(&config, x0, element.as_mut()).map_err(failed);
    }
    crate::sdk::serve_plant(&config, plant).map_err(failed)
}
