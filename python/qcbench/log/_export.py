"""CSV and Parquet export of a run, the files ``bench export`` writes (see docs/analysis.md):

- one file per sample topic, ``plant``, ``meas``, ``estimate``, ``command``, (if the run
  recorded timing) ``timing`` and (for a run with signal faults) ``fault``, with ``.csv`` or
  ``.parquet``; columns ``log_time_ns``, ``tick`` and the schema's fields in message order;
- ``columns.csv``: file, column, type, unit and description of every column;
- ``summary.json``: the ``/summary`` object, if the log has one.

CSV: a header of the column names, integers in decimal, floats in the shortest text that
parses back to the same value (``repr``), ``NaN``, ``inf`` and ``-inf`` for the non-finite
ones, text as it is (quoted when it holds a comma, a quote or a line break). Parquet (by
pyarrow): float64, uint64, uint32 and string columns, no nulls, the units in the file's
key-value metadata ``qcbench.units``.
"""

import csv
import json
import os

import numpy as np

FORMATS = ("csv", "parquet")


def file_stem(topic):
    return topic.strip("/")


def export_run(run, out_dir, format="csv"):
    if format not in FORMATS:
        raise ValueError(f"export format {format!r}: expected one of {', '.join(FORMATS)}")
    os.makedirs(out_dir, exist_ok=True)
    written = []
    rows = []
    for name in run.topics:
        topic = run.topic(name)
        path = os.path.join(out_dir, f"{file_stem(name)}.{format}")
        if format == "csv":
            write_csv(topic, path)
        else:
            write_parquet(topic, path)
        written.append(path)
        for col in topic.columns:
            f = topic.fields[col]
            rows.append([os.path.basename(path), col, f.type_name, f.unit, f.description])
    cols_path = os.path.join(out_dir, "columns.csv")
    with open(cols_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["file", "column", "type", "unit", "description"])
        w.writerows(rows)
    written.append(cols_path)
    if run.summary is not None:
        sum_path = os.path.join(out_dir, "summary.json")
        with open(sum_path, "w", encoding="utf-8") as fh:
            json.dump(run.summary, fh, indent=2)
            fh.write("\n")
        written.append(sum_path)
    return written


def _quoted(s):
    """A CSV field, quoted when it holds a comma, a quote or a line break (as `bench export`)."""
    if any(c in s for c in ',"\n\r'):
        return '"' + s.replace('"', '""') + '"'
    return s


def _strings(a):
    """The CSV text of each value of a column."""
    if a.dtype == object:
        return [_quoted(str(v)) for v in a.tolist()]
    if a.dtype != np.float64:
        return list(map(str, a.tolist()))
    s = list(map(float.__repr__, a.tolist()))
    for i in np.flatnonzero(~np.isfinite(a)).tolist():
        v = a[i]
        s[i] = "NaN" if np.isnan(v) else ("inf" if v > 0 else "-inf")
    return s


def write_csv(topic, path):
    cols = [_strings(topic[c]) for c in topic.columns]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(topic.columns) + "\n")
        if len(topic):
            fh.write("\n".join(map(",".join, zip(*cols))))
            fh.write("\n")


def write_parquet(topic, path):
    try:
        import pyarrow.parquet as pq
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "qcbench.log: Parquet export needs pyarrow (pip install './python[parquet]')"
        ) from None
    pq.write_table(topic.arrow(), path, compression="zstd")
