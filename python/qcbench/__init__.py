"""qcbench: a stage of the qcbench HIL bench written in Python.

A controller under test is a script::

    from qcbench import run_stage, Command

    def step(tick, estimate):            # called once per tick with the stage's input
        return Command(fa=-1500.0 * (estimate.x4 - estimate.x3))

    run_stage("controller", step)

that a scenario names as the stage (``[stages] controller = ["python3", "my_controller.py"]``).
``qcbench.wire`` holds the ``ctypes`` mirrors of the wire contract; ``run_stage`` the loop.
"""

from .stage import REQUIRED_ICEORYX2, run_stage, stage_args, stage_scenario
from .wire import (
    FLAG_STOP,
    WIRE_VERSION,
    Command,
    CommandMsg,
    Estimate,
    EstimateMsg,
    Header,
    Measurement,
    MeasMsg,
    PlantMsg,
    PlantSample,
    TickMsg,
)

__version__ = "0.1.0"

__all__ = [
    "run_stage",
    "stage_args",
    "stage_scenario",
    "REQUIRED_ICEORYX2",
    "FLAG_STOP",
    "WIRE_VERSION",
    "Header",
    "TickMsg",
    "PlantSample",
    "PlantMsg",
    "Measurement",
    "MeasMsg",
    "Estimate",
    "EstimateMsg",
    "Command",
    "CommandMsg",
]
