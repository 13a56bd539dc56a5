//! `fmu-agent`: the custom plant executable of every `plant = { model = "fmu", … }` node
//! (docs/fmi.md). It is a `cosync::sdk` plant whose model is a [`cosync_fmu::FmuPlant`], so a
//! multi-process run starts one per FMU instance (a crashing FMU takes down only its own
//! process) and `run --in-process` runs the whole network in one of them, through the same
//! element code. It also runs every `[[block]] kind = "fmu"` as a [`cosync_fmu::FmuBlock`]
//! (docs/fmi.md, "FMUs as blocks"), its wiring in the participant's params. Built with the
//! root package's cargo feature `fmi`.

use std::cell::RefCell;
use std::process::ExitCode;
use std::rc::Rc;

use cosync_core::topology::{FmuBlockConfig, FmuBlockConfigError, FmuParamsError, FmuPlantParams};
use cosync_fmu::{AnyPlant, BlockError, FmuBlock, FmuError, StageFault};

/// Why a node's FMU plant could not be built.
#[derive(Debug, thiserror::Error)]
enum BuildError {
    #[error(transparent)]
    Params(#[from] FmuParamsError),
    #[error(transparent)]
    Load(#[from] FmuError),
    #[error(transparent)]
    BlockParams(#[from] FmuBlockConfigError),
    #[error(transparent)]
    Block(#[from] BlockError),
}

type Faults = Rc<RefCell<Vec<Rc<RefCell<Option<StageFault>>>>>>;

fn main() -> ExitCode {
    let faults: Faults = Rc::default();
    let seen = Rc::clone(&faults);
    let mut count = 0usize;
    let build = move |params: &serde_json::Value| -> Result<AnyPlant, BuildError> {
        let params = FmuPlantParams::from_json(params)?;
        count += 1;
        let plant = AnyPlant::load(&params, &format!("cosync{count}"), 0.0)?;
        seen.borrow_mut().push(plant.fault());
        Ok(plant)
    };
    let seen = Rc::clone(&faults);
    let block = move |name: &str, params: &serde_json::Value| -> Result<_, BuildError> {
        let c = FmuBlockConfig::from_json(params)?;
        let spec = cosync_fmu::BlockSpec {
            inputs: c.inputs,
            outputs: c.outputs,
            parameters: c.parameters,
            input_index: c.input_index.into_iter().map(Some).collect(),
        };
        let mut b = FmuBlock::open_at(std::path::Path::new(&c.path), spec, name, 0.0)?;
        b.set_port_widths(&c.port_widths)?;
        seen.borrow_mut().push(b.fault());
        let own = b.initial_state();
        let element: Box<dyn cosync_core::element::Element> = Box::new(b);
        Ok((own, element))
    };
    match cosync::block::run_agent(build, block) {
        Ok(()) => ExitCode::SUCCESS,
        Err(exit) => {
            let cause = faults
                .borrow()
                .iter()
                .find_map(|f| f.borrow().clone())
                .map(|f| format!(" (the FMU's {f})"))
                .unwrap_or_default();
            eprintln!("{exit}{cause}");
            exit.code()
        }
    }
}
