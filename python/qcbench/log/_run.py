"""Reader, phase 3: the checks (the bench's, with its messages) and the run read back.

Exactly one message per topic per tick, ticks 0..N contiguous on the four physics topics (and
on ``/timing`` if present); counts that agree with the summary statistics; a ``qcbench``
metadata record. A truncated file gives its readable prefix (whole ticks) with a warning.
"""

import json
import warnings

import numpy as np

from ._columns import Field, decode_topic, schema_fields
from ._errors import LogError, LogWarning
from ._scan import SCENARIO_GIVEN, SCENARIO_RESOLVED, scan

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

LOG_FORMAT = "1"
TICK_NS = 1_000_000
PHYSICS_TOPICS = ("/plant", "/meas", "/estimate", "/command")
TIMING_TOPIC = "/timing"
SUMMARY_TOPIC = "/summary"
SCHEMAS = {
    "/plant": "qcbench.PlantSample",
    "/meas": "qcbench.Measurement",
    "/estimate": "qcbench.Estimate",
    "/command": "qcbench.Command",
    "/timing": "qcbench.TickTiming",
    "/summary": "qcbench.Summary",
}
SAMPLE_TOPICS = PHYSICS_TOPICS + (TIMING_TOPIC,)
LOG_TIME_FIELD = Field("log_time_ns", np.uint64, "ns", "The message's log time: the simulated time t_k = k x 1 ms, ns.")


class Topic:
    """One topic as columns: ``log_time_ns`` (uint64, the simulated time t_k in ns), ``tick``
    and every field of its schema with the field's type, all of the same length.

    A mapping from column name to numpy array (``topic["x2"]``); ``fields`` gives each column's
    dtype, unit and description.
    """

    def __init__(self, name, columns, fields):
        self.name = name
        self._columns = columns
        self.fields = fields

    def __getitem__(self, column):
        try:
            return self._columns[column]
        except KeyError:
            raise KeyError(f"{self.name} has no column {column!r} (it has {', '.join(self._columns)})") from None

    def __contains__(self, column):
        return column in self._columns

    def __iter__(self):
        return iter(self._columns)

    def __len__(self):
        return len(self._columns["tick"])

    def keys(self):
        return self._columns.keys()

    def items(self):
        return self._columns.items()

    @property
    def columns(self):
        return list(self._columns)

    @property
    def units(self):
        return {n: self.fields[n].unit for n in self._columns}

    def frame(self):
        """A pandas DataFrame of the columns, indexed by the simulated time in seconds."""
        try:
            import pandas as pd
        except ModuleNotFoundError:
            raise ModuleNotFoundError(
                "qcbench.log: Topic.frame() needs pandas (pip install './python[pandas]')"
            ) from None
        index = pd.Index(self._columns["log_time_ns"] / 1e9, name="time_s")
        return pd.DataFrame(dict(self._columns), index=index, copy=False)

    def __repr__(self):
        return f"<Topic {self.name}: {len(self)} rows, columns {', '.join(self._columns)}>"


class Run:
    """A run read back from its log (see :func:`read`)."""

    def __init__(self, path):
        self.path = str(path)
        self.meta = {}
        self.scenario_given_toml = ""
        self.scenario_resolved_toml = ""
        self.summary = None
        self.counts = {}
        self.warnings = []
        self.truncated = False
        self.ticks = 0
        self.file_bytes = 0
        self._topics = {}

    bench_version = property(lambda self: self.meta.get("bench_version", ""))
    scenario_name = property(lambda self: self.meta.get("scenario_name", ""))
    seed = property(lambda self: int(self.meta.get("seed", 0)))
    mode = property(lambda self: self.meta.get("mode", ""))

    @property
    def scenario_given(self):
        """The scenario as given, parsed (a dict)."""
        return tomllib.loads(self.scenario_given_toml)

    @property
    def scenario_resolved(self):
        """The scenario after ``--set``, parsed (a dict): what ran."""
        return tomllib.loads(self.scenario_resolved_toml)

    @property
    def metrics(self):
        """The ``/summary``'s metrics (as the run printed them), or None."""
        return (self.summary or {}).get("metrics")

    @property
    def error(self):
        """Why the run failed (the ``/summary``'s ``error``), or None."""
        return (self.summary or {}).get("error")

    @property
    def failed(self):
        """The run did not complete: its ``/summary`` gives an error."""
        return self.error is not None

    @property
    def topics(self):
        """The sample topics of the log (``/timing`` only if the run recorded timing)."""
        return [t for t in SAMPLE_TOPICS if t in self._topics and (t != TIMING_TOPIC or len(self._topics[t]))]

    def topic(self, name):
        """The columns of one topic (``"/plant"``, ``"/meas"``, ``"/estimate"``, ``"/command"``,
        ``"/timing"``)."""
        try:
            return self._topics[name]
        except KeyError:
            raise KeyError(f"{self.path}: no topic {name!r} (topics: {', '.join(self._topics)})") from None

    def frame(self, name):
        """:meth:`topic` as a pandas DataFrame indexed by simulated time (seconds)."""
        return self.topic(name).frame()

    def export(self, out_dir, format="csv"):
        """Writes one file per topic into ``out_dir``, as ``bench export`` does; returns the paths."""
        from ._export import export_run

        return export_run(self, out_dir, format)

    def __repr__(self):
        state = "FAILED: " + str(self.error) if self.failed else ("truncated" if self.truncated else "complete")
        return f"<Run {self.scenario_name!r} seed {self.seed} ({self.mode}), {self.ticks} ticks, {state}>"


def read(path):
    """Reads a run log: metadata, scenario, every sample (bit-exact) and the ``/summary``,
    with the bench's checks. A truncated file gives its readable prefix with a warning (a
    :class:`LogWarning`, also in ``run.warnings``); a damaged one raises :class:`LogError`."""
    sc = scan(path)
    run = Run(path)
    run.file_bytes = sc.size
    run.truncated = sc.truncated
    by_topic = _channels_by_topic(sc)
    _check_counts(sc, by_topic)
    run.meta = _run_meta(sc, run.warnings)
    run.scenario_given_toml = sc.attachments.get(SCENARIO_GIVEN, b"").decode("utf-8", "replace")
    run.scenario_resolved_toml = sc.attachments.get(SCENARIO_RESOLVED, b"").decode("utf-8", "replace")
    tables = {}
    for topic in SAMPLE_TOPICS:
        tables[topic] = _decode(sc, topic, by_topic.get(topic))
    run.counts = {t: len(sc.payloads[c.id]) for t, c in by_topic.items()}
    for t in SAMPLE_TOPICS + (SUMMARY_TOPIC,):
        run.counts.setdefault(t, 0)
    for t, c in by_topic.items():
        if t not in SCHEMAS:
            run.warnings.append(f"{len(sc.payloads[c.id])} message(s) on unknown topic {t} ignored")
    n = _ticks(sc, tables)
    run.ticks = n
    run.summary = _summary(sc, by_topic.get(SUMMARY_TOPIC))
    _end_warnings(sc, tables, n, run)
    run._topics = {t: _cut(cols, n, t, fields) for t, (cols, fields) in tables.items()}
    if run.failed:
        run.warnings.append(f"the run failed: {run.error}")
    for w in run.warnings:
        warnings.warn(f"{run.path}: {w}", LogWarning, stacklevel=2)
    return run


def _channels_by_topic(sc):
    """topic -> channel; each known topic's schema checked."""
    out = {}
    for c in sc.channels.values():
        want = SCHEMAS.get(c.topic)
        if want is not None:
            s = sc.schemas.get(c.schema_id)
            if s is None:
                raise LogError(
                    sc.path, "content", f"channel {c.topic} refers to schema {c.schema_id} which is not defined before it"
                )
            if s.name != want or s.encoding != "jsonschema":
                raise LogError(
                    sc.path, "content",
                    f"channel {c.topic} has schema `{s.name}` ({s.encoding}), expected `{want}` (jsonschema)",
                )
        out[c.topic] = c
    return out


def _check_counts(sc, by_topic):
    """The summary statistics (intact files) agree with what the data section holds."""
    st = sc.statistics
    if st is None:
        return
    for cid, n in st.channel_message_counts.items():
        c = sc.channels.get(cid)
        if c is None:
            continue
        have = len(sc.payloads.get(cid, ()))
        if have != n:
            raise LogError(
                sc.path, "damaged",
                f"the summary statistics count {n} messages on {c.topic} but the data section holds {have}",
            )


def _run_meta(sc, warns):
    md = sc.metadata.get("qcbench")
    if md is None:
        if sc.truncated:
            raise LogError(sc.path, "truncated", f"the file ends at byte {sc.size}, before the run's metadata: nothing to read")
        raise LogError(sc.path, "content", "no `qcbench` metadata record (not a qcbench run log)")
    fmt = md.get("log_format")
    if fmt is not None and fmt != LOG_FORMAT:
        raise LogError(sc.path, "content", f"log format {fmt} is not supported (this reader reads format {LOG_FORMAT})")
    seed = md.get("seed")
    if seed is None:
        warns.append("the qcbench metadata has no seed")
    elif not (seed.isdigit() and int(seed) < 2**64):
        raise LogError(sc.path, "content", f"metadata seed `{seed}` is not a u64")
    if SCENARIO_GIVEN not in sc.attachments or SCENARIO_RESOLVED not in sc.attachments:
        warns.append("the scenario attachments are missing")
    return dict(md)


def _decode(sc, topic, channel):
    """(columns, fields) of a sample topic; empty columns if the log has no such channel."""
    if channel is None:
        fields = {"log_time_ns": LOG_TIME_FIELD, "tick": Field("tick", np.uint64, "", "Tick number k.")}
        return {n: np.empty(0, np.uint64) for n in fields}, fields
    schema = sc.schemas[channel.schema_id]
    fields = schema_fields(sc.path, topic, schema.data)
    cols = decode_topic(sc.path, topic, fields, sc.payloads[channel.id])
    log_time = np.array(sc.log_times[channel.id], dtype=np.uint64)
    return {"log_time_ns": log_time, **cols}, {"log_time_ns": LOG_TIME_FIELD, **fields}


def _contiguous(sc, topic, ticks):
    expect = np.arange(len(ticks), dtype=np.uint64)
    if np.array_equal(ticks, expect):
        return
    i = int(np.argmax(ticks != expect))
    t = int(ticks[i])
    if t > i:
        raise LogError(sc.path, "content", f"missing message on {topic} at tick {i} (the next one is tick {t})")
    raise LogError(sc.path, "content", f"repeated or out-of-order message on {topic}: tick {t} after tick {i - 1}")


def _ticks(sc, tables):
    """N, the complete ticks (of a truncated file: those every physics topic holds)."""
    for t in SAMPLE_TOPICS:
        _contiguous(sc, t, tables[t][0]["tick"])
    lens = [len(tables[t][0]["tick"]) for t in PHYSICS_TOPICS]
    n, top = min(lens), max(lens)
    if n != top and not sc.truncated:
        short, long_ = PHYSICS_TOPICS[lens.index(n)], PHYSICS_TOPICS[lens.index(top)]
        raise LogError(
            sc.path, "content", f"missing message on {short} at tick {n} ({long_} has {top} ticks, {short} has {n})"
        )
    timing_n = len(tables[TIMING_TOPIC][0]["tick"])
    if timing_n and timing_n != n and not sc.truncated:
        detail = (
            f"missing message on /timing at tick {timing_n} ({n} ticks of physics)"
            if timing_n < n
            else f"/timing has {timing_n} messages for {n} ticks of physics"
        )
        raise LogError(sc.path, "content", detail)
    return n


def _summary(sc, channel):
    if channel is None:
        return None
    msgs = sc.payloads[channel.id]
    if len(msgs) > 1:
        raise LogError(sc.path, "content", f"{len(msgs)} messages on /summary (expected one)")
    if not msgs:
        return None
    try:  # the standard library's parser: every number correctly rounded, as the bench's
        return json.loads(msgs[0])
    except ValueError as e:
        raise LogError(sc.path, "content", f"the /summary message does not decode: {e}") from None


def _end_warnings(sc, tables, n, run):
    top = max(len(tables[t][0]["tick"]) for t in PHYSICS_TOPICS)
    if sc.truncated:
        what = "all data is present, the summary section is incomplete" if sc.data_end else "the summary section is missing"
        run.warnings.append(
            f"file truncated at byte {sc.size} (not a complete MCAP file): read {n} complete ticks; {what}"
        )
        if top > n:
            run.warnings.append(f"the incomplete last tick {n} was left out")
    elif run.summary is None:
        run.warnings.append("the log has no /summary message")


def _cut(cols, n, topic, fields):
    """The first n ticks of a topic (the whole ticks of a truncated file)."""
    return Topic(topic, {k: v[:n] if len(v) > n else v for k, v in cols.items()}, fields)
