"""A skyhook-like controller: a damper between the body and the wheel, Fa = -c (x4 - x3),
with c = 1500 N s/m (x4 sprung, x3 unsprung velocity, from the estimator; no saturation).

    [stages]
    controller = ["python3", "examples/python/skyhook.py"]
"""

from qcbench import Command, run_stage


def step(tick, estimate):
    return Command(fa=-1500.0 * (estimate.x4 - estimate.x3))


run_stage("controller", step)
