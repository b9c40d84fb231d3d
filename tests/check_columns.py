#!/usr/bin/env python3
"""qcbench.log's columns against the independent PyPI `mcap` package's decoding, bit for bit
(run by tests/it/analysis.rs).

    python3 tests/check_columns.py RUN.mcap [RUN.mcap ...] [--nonfinite-copy DIR]

For each log: every message of every sample topic (/plant, /meas, /estimate, /command,
/timing, /fault) is read by mcap's own reader (CRCs validated) and decoded by the standard
library's `json` (a number left out of a message is taken from its IEEE-754 bits under
`nonfinite`); the columns are built from that alone (types from the channel's JSON schema:
number -> float64, integer with format uint32 -> uint32, any other integer -> uint64, string
-> text) and must equal `qcbench.log.read`'s, every value bit for bit, with the same topics,
column names and order. frame(), arrow() and polars() must wrap the arrays' own buffers (the same addresses: no copy).
Then each topic is read again alone over a window of ticks
(`read(path, topics=[t], ticks=(a, b))`), which must give the same rows and read fewer chunks.

--nonfinite-copy DIR: also writes a copy of the first log with mcap's own writer in which some
values are NaN (with payloads), +-inf, -0.0 and subnormals (the log's `nonfinite` convention),
and checks that copy the same way.

Exits 1 naming the first difference; prints one line per log otherwise.
"""

import argparse
import json
import os
import struct
import sys
import warnings

import numpy as np
from mcap.reader import make_reader
from mcap.writer import Writer

import qcbench.log

SAMPLE = ["/plant", "/meas", "/estimate", "/command", "/timing", "/fault"]


class Failure(Exception):
    pass


def bits_to_f64(text):
    return struct.unpack("<d", struct.pack("<Q", int(text, 16)))[0]


def column_types(schema):
    out = {}
    for name, p in json.loads(schema)["properties"].items():
        t = p.get("type")
        if name == "nonfinite":
            continue
        if t == "number":
            out[name] = np.float64
        elif t == "integer":
            out[name] = np.uint32 if p.get("format") == "uint32" else np.uint64
        elif t == "string":
            out[name] = object
        else:
            raise Failure(f"schema field {name} has type {t!r}")
    return out


def independent(path):
    """topic -> (column names in message order, {name: array}) by mcap and json alone."""
    rows, types, log_times, order = {}, {}, {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            t = channel.topic
            if t not in SAMPLE:
                continue
            d = json.loads(message.data)
            if t not in order and "nonfinite" not in d:
                order[t] = list(d)  # the message order of the fields
            for name, bits in d.pop("nonfinite", {}).items():
                d[name] = bits_to_f64(bits)
            rows.setdefault(t, []).append(d)
            log_times.setdefault(t, []).append(message.log_time)
            types.setdefault(t, column_types(schema.data))
    out = {}
    for t, ds in rows.items():
        names = order.get(t, list(types[t]))
        if sorted(names) != sorted(types[t]):
            raise Failure(f"{t}: message fields {names}, schema fields {list(types[t])}")
        cols = {"log_time_ns": np.array(log_times[t], dtype=np.uint64)}
        for name in names:
            values = [d[name] for d in ds]
            kind = types[t][name]
            if kind is object:
                a = np.empty(len(values), dtype=object)
                a[:] = values
            elif kind is np.float64:  # a /fault value that was not finite is written as null
                a = np.array([float("nan") if v is None else v for v in values], dtype=np.float64)
            else:
                a = np.array(values, dtype=kind)
            cols[name] = a
        out[t] = (["log_time_ns"] + names, cols)
    return out


def same(a, b, where):
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype != b.dtype or a.shape != b.shape:
        raise Failure(f"{where}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}")
    if a.dtype == np.float64:
        diff = a.view(np.uint64) != b.view(np.uint64)
    else:
        diff = a != b
    if np.any(diff):
        i = int(np.argmax(diff))
        raise Failure(f"{where}: row {i}: {a[i]!r} vs {b[i]!r}")


def check(path):
    want = independent(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = qcbench.log.read(path)
    have_topics = [t for t in run.topics]
    want_topics = [t for t in SAMPLE if t in want]
    if have_topics != want_topics:
        raise Failure(f"topics: qcbench.log {have_topics}, mcap {want_topics}")
    for t in want_topics:
        names, cols = want[t]
        topic = run.topic(t)
        if topic.columns != names:
            raise Failure(f"{path}: {t}: columns {topic.columns}, mcap's {names}")
        for c in names:
            same(topic[c], cols[c], f"{path}: {t}.{c}")
    # Each topic alone over a window: the same rows, fewer chunks.
    for t in want_topics:
        n = len(run.topic(t))
        a, b = n // 3, n // 3 + max(n // 10, 1)
        ticks = run.topic(t)["tick"]
        lo, hi = (int(ticks[a]), int(ticks[min(b, n - 1)])) if n else (0, 0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            part = qcbench.log.read(path, topics=[t], ticks=(lo, hi))
        rows = (ticks >= lo) & (ticks < hi)
        if part.topics != ([t] if t != "/timing" or len(part.topic(t)) else []):
            raise Failure(f"{t} alone: topics {part.topics}")
        for c in run.topic(t).columns:
            same(part.topic(t)[c], run.topic(t)[c][rows], f"{path}: {t}.{c} ticks {lo}..{hi} alone")
        if not run.truncated and part.chunks_read >= run.chunks_read and run.chunks_read > 3:
            raise Failure(f"{t} alone read {part.chunks_read} chunks, the whole read {run.chunks_read}")
    return run, want_topics


def no_copy(run):
    """frame(), arrow() and polars() wrap the columns' own buffers: every numeric column of
    every topic is at the same address in each (no copy)."""
    for t in run.topics:
        topic = run.topic(t)
        df, tb, pl = topic.frame(), topic.arrow(), topic.polars()
        for c in topic.columns:
            a = topic[c]
            if a.dtype == object or len(a) == 0:
                continue
            at = a.ctypes.data
            if not np.shares_memory(df[c].to_numpy(), a):
                raise Failure(f"{run.path}: {t}.{c}: frame() copied the column")
            if tb.column(c).chunks[0].buffers()[1].address != at:
                raise Failure(f"{run.path}: {t}.{c}: arrow() copied the column")
            if pl[c].to_arrow().buffers()[1].address != at:
                raise Failure(f"{run.path}: {t}.{c}: polars() copied the column")


def nonfinite_copy(path, out):
    """The log rewritten by mcap's writer with awkward values in some messages."""
    awkward = {
        ("/plant", 3): ("x2", "7ff8deadbeef0001"),     # NaN with a payload
        ("/plant", 4): ("zr", "7ff0000000000000"),     # +inf
        ("/estimate", 5): ("window_std", "fff0000000000000"),  # -inf
        ("/command", 6): ("s", "fff8000000000000"),    # negative NaN
        ("/meas", 7): ("acc_u", None),                  # subnormal, as a number
        ("/command", 8): ("fa", None),                  # -0.0, as a number
    }
    with open(path, "rb") as f, open(out, "wb") as g:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        w = Writer(g)
        w.start(profile="", library="check_columns.py")
        schema_ids, channel_ids = {}, {}
        for sid, s in sorted(summary.schemas.items()):
            schema_ids[sid] = w.register_schema(s.name, s.encoding, s.data)
        for cid, c in sorted(summary.channels.items()):
            channel_ids[cid] = w.register_channel(c.topic, c.message_encoding, schema_ids[c.schema_id], c.metadata)
        for a in reader.iter_attachments():
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            data = message.data
            key = (channel.topic, message.log_time // 1_000_000)
            if key in awkward:
                d = json.loads(data)
                name, bits = awkward[key]
                if bits is None:
                    d[name] = 5e-324 if name == "acc_u" else -0.0
                else:
                    del d[name]
                    d.setdefault("nonfinite", {})[name] = bits
                data = json.dumps(d, separators=(",", ":")).encode()
            w.add_message(channel_ids[channel.id], message.log_time, data, message.publish_time, message.sequence)
        w.finish()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--nonfinite-copy")
    a = ap.parse_args()
    logs = list(a.logs)
    if a.nonfinite_copy:
        logs.append(nonfinite_copy(logs[0], os.path.join(a.nonfinite_copy, "nonfinite.mcap")))
    try:
        for p in logs:
            run, topics = check(p)
            no_copy(run)
            if p.endswith("nonfinite.mcap"):
                x2 = run.topic("/plant")["x2"]
                if x2.view(np.uint64)[3] != 0x7FF8DEADBEEF0001:
                    raise Failure(f"{p}: the NaN payload of /plant.x2 at tick 3 is lost")
            print(f"check_columns: {p}: {run.ticks} ticks, {' '.join(topics)}: every column equals the mcap package's decoding bit for bit; each topic alone over a window too; frame, arrow and polars without a copy")
    except Failure as e:
        sys.exit(f"check_columns: {e}")


if __name__ == "__main__":
    main()
