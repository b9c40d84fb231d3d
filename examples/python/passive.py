"""The passive car as a Python controller: Fa = 0 on every active tick.

Bit-identical to the bench's `controller.kind = "passive"` (the test `python` checks it):

    [stages]
    controller = ["python3", "examples/python/passive.py"]
"""

from qcbench import Command, run_stage


def step(tick, estimate):
    return Command(fa=0.0)


run_stage("controller", step)
