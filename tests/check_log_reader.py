#!/usr/bin/env python3
"""qcbench.log against the bench's own reading of one log (run by tests/it/analysis.rs).

    python3 tests/check_log_reader.py RUN.mcap --score SCORE.json --bench-csv DIR \
        --bench-parquet DIR --expect complete|truncated|failed [--timing]

- every column of every topic equals, bit for bit, what `bench export` wrote from the bench's
  reader (its Parquet read by pandas and by polars, its CSV read by pandas), same names, order
  and types; the same topics; the same columns.csv;
- the metrics `bench score` printed are recomputed from the arrays (RMS and max of the
  deflections, force RMS, saturation, ...) to 1e-12 relative, with the same tick counts;
  a complete run's /summary metrics equal them bit for bit;
- the Python export (CSV and Parquet) reads back identical to the arrays;
- `--expect` says what kind of log it is: complete (no warning), truncated (the prefix with a
  warning naming the byte), failed (the run says so).

Exits 1 with a message naming the first difference; prints one line of figures otherwise.
"""

import argparse
import json
import os
import sys
import tempfile
import warnings

import numpy as np
import pandas as pd
import polars as pl

import qcbench.log


class Failure(Exception):
    pass


def same_bits(a, b, where):
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype:
        raise Failure(f"{where}: dtype {a.dtype} vs {b.dtype}")
    if a.shape != b.shape:
        raise Failure(f"{where}: {a.shape} vs {b.shape} values")
    if a.dtype == np.float64:
        ua, ub = a.view(np.uint64), b.view(np.uint64)
        diff = ua != ub
    else:
        diff = a != b
    if diff.any():
        i = int(np.argmax(diff))
        raise Failure(f"{where}: first difference at row {i}: {a[i]!r} vs {b[i]!r}")


def same_values_nan_aware(a, b, where):
    """CSV cannot carry a NaN's payload: NaN where NaN, every other value bit for bit."""
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype == np.float64:
        na, nb = np.isnan(a), np.isnan(b)
        if (na != nb).any():
            raise Failure(f"{where}: NaN at row {int(np.argmax(na != nb))} in one only")
        a, b = np.where(na, 0.0, a), np.where(nb, 0.0, b)
    same_bits(a, b, where)


def csv_frame(path, columns_csv):
    types = pd.read_csv(columns_csv, keep_default_na=False)
    name = os.path.basename(path)
    mine = types[types["file"] == name]
    dtypes = dict(zip(mine["column"], mine["type"]))
    # pandas 3 parses floats correctly rounded by default (and deprecates the option); before
    # it, only "round_trip" does.
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    return pd.read_csv(path, dtype=dtypes, **exact)


def check_tables(run, bench_csv, bench_parquet):
    names = lambda d, ext: sorted(f[: -len(ext)] for f in os.listdir(d) if f.endswith(ext) and f != "columns.csv")
    want = sorted(t.strip("/") for t in run.topics)
    for d, ext in ((bench_csv, ".csv"), (bench_parquet, ".parquet")):
        if names(d, ext) != want:
            raise Failure(f"topics: the reader has {want}, bench export wrote {names(d, ext)} in {d}")
    for t in run.topics:
        topic = run.topic(t)
        stem = t.strip("/")
        pq_df = pd.read_parquet(os.path.join(bench_parquet, stem + ".parquet"))
        pl_df = pl.read_parquet(os.path.join(bench_parquet, stem + ".parquet"))
        csv_df = csv_frame(os.path.join(bench_csv, stem + ".csv"), os.path.join(bench_csv, "columns.csv"))
        for label, df in (("parquet/pandas", pq_df), ("parquet/polars", pl_df), ("csv/pandas", csv_df)):
            if list(df.columns) != topic.columns:
                raise Failure(f"{t} {label}: columns {list(df.columns)} vs the reader's {topic.columns}")
        for c in topic.columns:
            same_bits(topic[c], pq_df[c].to_numpy(), f"{t}.{c} (bench parquet, pandas)")
            same_bits(topic[c], pl_df[c].to_numpy(), f"{t}.{c} (bench parquet, polars)")
            same_values_nan_aware(topic[c], csv_df[c].to_numpy(), f"{t}.{c} (bench csv, pandas)")
        frame = run.frame(t)
        same_bits(frame.index.to_numpy(), topic["log_time_ns"] / 1e9, f"{t} frame index")


def check_python_export(run, bench_csv, bench_parquet):
    with tempfile.TemporaryDirectory() as d:
        for fmt in ("csv", "parquet"):
            out = os.path.join(d, fmt)
            run.export(out, fmt)
            bench_dir = bench_csv if fmt == "csv" else bench_parquet
            with open(os.path.join(out, "columns.csv"), "rb") as a, open(os.path.join(bench_dir, "columns.csv"), "rb") as b:
                if a.read() != b.read():
                    raise Failure(f"columns.csv of the Python {fmt} export differs from bench export's")
            if run.summary is not None:
                with open(os.path.join(out, "summary.json")) as a, open(os.path.join(bench_dir, "summary.json")) as b:
                    if json.load(a) != json.load(b):
                        raise Failure("summary.json differs from bench export's")
            for t in run.topics:
                path = os.path.join(out, t.strip("/") + "." + fmt)
                if fmt == "csv":
                    df = csv_frame(path, os.path.join(out, "columns.csv"))
                    check = same_values_nan_aware
                else:
                    df = pd.read_parquet(path)
                    check = same_bits
                for c in run.topic(t).columns:
                    check(run.topic(t)[c], df[c].to_numpy(), f"{t}.{c} (Python {fmt} export)")


def close(a, b, what):
    if not (a == b or abs(a - b) <= 1e-12 * abs(b)):
        raise Failure(f"{what}: recomputed {a!r}, bench score {b!r}")


def check_score(run, score, expect):
    plant, cmd = run.topic("/plant"), run.topic("/command")
    if score["ticks"] != run.ticks or score["ticks"] != len(plant):
        raise Failure(f"ticks: reader {run.ticks}, bench score {score['ticks']}")
    if score["truncated"] != run.truncated:
        raise Failure(f"truncated: reader {run.truncated}, bench score {score['truncated']}")
    if score["mode"] != run.mode or score["seed"] != run.seed:
        raise Failure(f"mode/seed: reader {run.mode!r}/{run.seed}, bench score {score['mode']!r}/{score['seed']}")
    active = cmd["active"] != 0
    start = int(np.argmax(active)) if active.any() else len(active)
    if score["active_start_tick"] != start or score["active_ticks"] != len(plant) - start:
        raise Failure(f"active phase: reader starts at {start}, bench score at {score['active_start_tick']}")
    rms = lambda x: float(np.sqrt(np.mean(x * x))) if len(x) else 0.0
    mx = lambda x: float(np.max(np.abs(x))) if len(x) else 0.0
    x2, x1 = plant["x2"][start:] * 1000.0, plant["x1"][start:] * 1000.0
    mine = {
        "accel_rms": rms(plant["acc_s"][start:]),
        "susp_defl_rms_mm": rms(x2),
        "susp_defl_max_mm": mx(x2),
        "tyre_defl_rms_mm": rms(x1),
        "tyre_defl_max_mm": mx(x1),
        "force_rms_n": rms(cmd["fa"][start:]),
        "saturation_fraction": float(np.count_nonzero(cmd["saturated"][start:])) / max(len(x2), 1),
        "ex_abs_max": float(np.max(cmd["ex_abs"][start:], initial=0.0)),
    }
    for k, v in mine.items():
        close(v, score[k], k)
    if expect == "complete":
        for k, v in run.metrics.items():
            if isinstance(v, float) and np.float64(v).view(np.uint64) != np.float64(score[k]).view(np.uint64):
                raise Failure(f"/summary metric {k}: {v!r}, bench score {score[k]!r}")
    return mine


def check_kind(run, caught, expect, timing):
    texts = [str(w.message) for w in caught if issubclass(w.category, qcbench.log.LogWarning)]
    if texts != [f"{run.path}: {w}" for w in run.warnings]:
        raise Failure(f"the warnings raised {texts} are not run.warnings {run.warnings}")
    if expect == "complete" and (run.warnings or run.truncated or run.failed):
        raise Failure(f"a complete run: warnings {run.warnings}, truncated {run.truncated}, failed {run.failed}")
    if expect == "truncated":
        if not run.truncated or not any(w.startswith("file truncated at byte") for w in run.warnings):
            raise Failure(f"a truncated log: truncated {run.truncated}, warnings {run.warnings}")
        if run.counts["/plant"] < run.ticks:
            raise Failure("counts below the ticks read")
    if expect == "failed":
        if not run.failed or not run.error or "FAILED" not in repr(run) or not any("the run failed" in w for w in run.warnings):
            raise Failure(f"a failed run: failed {run.failed}, error {run.error!r}, {run!r}")
    if timing and "/timing" not in run.topics:
        raise Failure(f"the run recorded timing but the reader has topics {run.topics}")
    if not timing and "/timing" in run.topics:
        raise Failure("an in-process run has no timing, the reader has /timing")
    for key in ("bench_version", "scenario_name", "seed", "mode"):
        if not run.meta.get(key):
            raise Failure(f"metadata {key} is missing: {run.meta}")
    if run.scenario_resolved.get("name") != run.scenario_name or "name" not in run.scenario_given:
        raise Failure("the scenario attachments do not parse to the run's scenario")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("log")
    ap.add_argument("--score", required=True)
    ap.add_argument("--bench-csv", required=True)
    ap.add_argument("--bench-parquet", required=True)
    ap.add_argument("--expect", choices=["complete", "truncated", "failed"], required=True)
    ap.add_argument("--timing", action="store_true")
    a = ap.parse_args()
    with open(a.score) as f:
        score = json.load(f)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = qcbench.log.read(a.log)
    try:
        check_kind(run, caught, a.expect, a.timing)
        check_tables(run, a.bench_csv, a.bench_parquet)
        mine = check_score(run, score, a.expect)
        check_python_export(run, a.bench_csv, a.bench_parquet)
    except Failure as e:
        sys.exit(f"check_log_reader: {a.log}: {e}")
    print(
        f"check_log_reader: {a.log}: {a.expect}, {run.ticks} ticks, topics {' '.join(run.topics)}: "
        f"bit for bit the bench's; accel_rms {mine['accel_rms']:.6g} = bench score's"
    )


if __name__ == "__main__":
    main()
