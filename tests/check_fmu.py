"""Checks an FMU with FMPy, an FMI importer independent of the bench (tests/it/fmu.rs runs it on the
example FMU, examples/fmu/linear):

1. `fmpy.validation.validate_fmu`: the modelDescription.xml against the FMI 2.0 schema and rules;
2. FMPy's co-simulation interface (`FMU2Slave`) steps it 2000 times with 1 ms steps on inputs that
   saturate the force both ways, and every output is compared bit for bit with the law written
   here in Python, operation for operation (the law of processes/stages/src/controller.rs);
3. `fmpy.simulate_fmu` runs it as FMPy would for any user.

usage: python3 tests/check_fmu.py FMU      prints one JSON object; exit 0 when the FMU passed.
"""

import json
import random
import shutil
import struct
import sys

import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu


def bits(x):
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def law(k, fa_max, x):
    fa_raw = -(k[0] * x[0] + k[1] * x[1] + k[2] * x[2] + k[3] * x[3])
    fa = fa_raw
    if fa < -fa_max:
        fa = -fa_max
    if fa > fa_max:
        fa = fa_max
    return fa, fa_raw, 1 if abs(fa_raw) > fa_max else 0


def main(path):
    out = {"fmpy": fmpy.__version__}
    out["problems"] = [str(p) for p in validate_fmu(path)]
    md = read_model_description(path)
    out["fmi_version"] = md.fmiVersion
    out["co_simulation"] = md.coSimulation is not None
    vr = {v.name: v.valueReference for v in md.modelVariables}
    k = [20000.0, -40000.0, -800.0, 3000.0]
    fa_max = 300.0
    unzipped = extract(path)
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="fmpy-check",
    )
    fmu.instantiate()
    fmu.setReal([vr["k1"], vr["k2"], vr["k3"], vr["k4"], vr["fa_max"]], k + [fa_max])
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    rng = random.Random(14)
    xs = [[0.0, 0.0, 0.0, 0.0], [-0.0, 0.0, -0.0, 0.0]]
    while len(xs) < 2000:
        xs.append([rng.uniform(-0.01, 0.01), rng.uniform(-0.02, 0.02), rng.uniform(-0.5, 0.5),
                   rng.uniform(-0.3, 0.3)])
    ins = [vr["x1"], vr["x2"], vr["x3"], vr["x4"]]
    mismatches, saturated, negative_zero = [], [0, 0], 0
    for n, x in enumerate(xs):
        fmu.setReal(ins, x)
        fmu.doStep(currentCommunicationPoint=n * 0.001, communicationStepSize=0.001)
        fa, fa_raw = fmu.getReal([vr["fa"], vr["fa_raw"]])
        sat = fmu.getInteger([vr["saturated"]])[0]
        want = law(k, fa_max, x)
        if (bits(fa), bits(fa_raw), sat) != (bits(want[0]), bits(want[1]), want[2]):
            mismatches.append({"step": n, "fmu": [fa, fa_raw, sat], "python": list(want)})
        if sat:
            saturated[0 if fa > 0 else 1] += 1
        negative_zero += bits(fa) == bits(-0.0)
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipped, ignore_errors=True)
    out["steps"] = len(xs)
    out["mismatches"] = mismatches[:5]
    out["mismatch_count"] = len(mismatches)
    out["saturated_pos_neg"] = saturated
    out["negative_zero"] = negative_zero
    res = fmpy.simulate_fmu(path, stop_time=0.1, step_size=0.001, output_interval=0.001,
                            start_values={"k4": 3000.0, "fa_max": 2100.0})
    out["simulate_rows"] = len(res)
    out["simulate_outputs"] = [n for n in res.dtype.names if n != "time"]
    ok = not out["problems"] and not mismatches and out["co_simulation"]
    out["ok"] = ok
    print(json.dumps(out))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
