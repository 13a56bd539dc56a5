"""cosync participants in Python.

    import cosync_agent

    class MyPlant(cosync_agent.Plant):
        state_names = ["x1", "x2"]
        initial_state = [1.0, 0.0]

        def __init__(self, params):
            self.nu = params.positive_or("nu", 1.0)

        def output(self, x):
            return x[1]

        def derivative(self, t, x, u, d):
            return [x[1], -x[0] + self.nu * (x[1] - x[1] ** 3 / 3.0) + u + d]

    if __name__ == "__main__":
        cosync_agent.run_plant(MyPlant)

The modules: `protocol` (handshake, command sequence), `barrier` (the control plane),
`transport` (the iceoryx2 data plane), `method` (the tableau of the start line), `control` (the node controller), `stage_loop`
(the participant's loop), `params` and `sdk` (`Plant`, `Edge`, the adapters, `run_plant`,
`run_edge`). docs/sdk.md of the cosync repository documents them.
"""

from .errors import AgentError, ConfigError
from .params import Params
from .protocol import PROTOCOL_VERSION
from .sdk import (
    Edge,
    EdgeAdapter,
    Plant,
    PlantAdapter,
    edge_element,
    plant_element,
    run_edge,
    run_plant,
    serve_edge,
    serve_plant,
)
from .stage_loop import FAULTS

__version__ = "0.1.0"

__all__ = [
    "AgentError",
    "ConfigError",
    "Edge",
    "EdgeAdapter",
    "FAULTS",
    "PROTOCOL_VERSION",
    "Params",
    "Plant",
    "PlantAdapter",
    "edge_element",
    "plant_element",
    "run_edge",
    "run_plant",
    "serve_edge",
    "serve_plant",
]
