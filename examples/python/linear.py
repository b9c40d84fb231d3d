"""Linear state feedback on the estimated states, the Python port of the bench's
`controller.kind = "linear"` (processes/stages/src/controller.rs), operation for operation:

    fa_raw = -(k1 x1 + k2 x2 + k3 x3 + k4 x4)     (summed left to right, no fused multiply-add)
    fa     = fa_raw clamped to [-fa_max, fa_max]
    saturated = |fa_raw| > fa_max

The gains and fa_max come from the run's scenario (`[controller.linear] k = [k1, k2, k3, k4]`,
`controller.fa_max`), so one scenario file drives both: the test `python` checks that the two
runs are bit-identical (`bench compare` finds no difference).
"""

from qcbench import Command, run_stage, stage_scenario

scenario = stage_scenario()
k1, k2, k3, k4 = (float(v) for v in scenario["controller"]["linear"]["k"])
fa_max = float(scenario["controller"]["fa_max"])


def step(tick, e):
    fa_raw = -(k1 * e.x1 + k2 * e.x2 + k3 * e.x3 + k4 * e.x4)
    # f64::clamp(-fa_max, fa_max): NaN stays NaN, -0.0 stays -0.0.
    fa = fa_raw
    if fa < -fa_max:
        fa = -fa_max
    if fa > fa_max:
        fa = fa_max
    return Command(fa=fa, fa_raw=fa_raw, active=1, saturated=1 if abs(fa_raw) > fa_max else 0)


run_stage("controller", step)
