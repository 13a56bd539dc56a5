//! The agent's side of `coordinator run --in-process` with custom plants
//! ([`cosync_runtime::in_process`]): this executable builds every participant's element — its
//! own plant at the nodes whose plant it is, the built-in elements elsewhere — and runs the
//! whole network in its process with the in-process reference, streaming the rows back.

use std::fmt::Display;

use cosync_core::element::Element;
use cosync_core::network::{ParticipantConfig, ParticipantKind};
use cosync_runtime::in_process::Request;

use crate::sdk::{ConfigError, PlantModel, SdkError, plant_element};

/// Why an in-process run of custom plants failed, and which participant it concerns (when one
/// does).
pub(crate) struct Failed {
    pub participant: Option<String>,
    pub source: SdkError,
}

/// Runs `request`.
pub(crate) fn serve<P, F, E, B>(
    request: &Request,
    build: &mut F,
    block: &mut B,
) -> Result<(), Failed>
where
    P: PlantModel + 'static,
    F: FnMut(&serde_json::Value) -> Result<P, E>,
    E: Display,
    B: FnMut(&ParticipantConfig) -> Result<crate::block::BuiltBlock, ConfigError>,
{
    let run = &request.in_process;
    let mut participants = run.participants.clone();
    let mut elements: Vec<Box<dyn Element>> = Vec::with_capacity(participants.len());
    for p in &mut participants {
        let element: Box<dyn Element> = match p.element.build() {
            Some(built_in) => built_in,
            None if p.kind == ParticipantKind::Plant => {
                let (x0, element) = plant_element(p, &mut *build).map_err(|e| Failed {
                    participant: Some(p.name.clone()),
                    source: e.into(),
                })?;
                p.x0 = x0;
                Box::new(element)
            }
            None if p.kind == ParticipantKind::Block => {
                let (x0, element) = block(p).map_err(|e| Failed {
                    participant: Some(p.name.clone()),
                    source: e.into(),
                })?;
                p.x0 = x0;
                element
            }
            // The coordinator runs custom edges multi-process only.
            None => {
                let refused = ConfigError::WrongKind {
                    runs: "plant",
                    got: "edge",
                };
                return Err(Failed {
                    participant: Some(p.name.clone()),
                    source: refused.into(),
                });
            }
        };
        elements.push(element);
    }
    cosync_runtime::in_process::serve(run, &participants, elements, request.params()).map_err(|e| {
        Failed {
            participant: None,
            source: e.into(),
        }
    })
}
