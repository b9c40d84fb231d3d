"""The run read back: :func:`read` (the bench's own reader, ``qcbench.log._native``, built from
the bench's log crate) and the :class:`Run` and :class:`Topic` it returns.

The checks are the bench's, made by the same code: one message per topic per tick, ticks 0..N
contiguous on the four physics topics (and on ``/timing`` if present); counts that agree with
the summary statistics; the CRCs (the chunks', the data section's, the summary section's); a
``qcbench`` metadata record. A truncated file gives its readable prefix (whole ticks) with a
warning.
"""

import json
import warnings

import numpy as np

from ._columns import Field
from ._errors import LogError, LogWarning

try:
    from . import _native
except ImportError as e:  # pragma: no cover - a source tree without the built extension
    _native = None
    _NATIVE_ERROR = e

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

TICK_NS = 1_000_000
PHYSICS_TOPICS = ("/plant", "/meas", "/estimate", "/command")
TIMING_TOPIC = "/timing"
FAULT_TOPIC = "/fault"
SUMMARY_TOPIC = "/summary"
SAMPLE_TOPICS = PHYSICS_TOPICS + (TIMING_TOPIC, FAULT_TOPIC)
_NO_END = 2**64 - 1


class Topic:
    """One topic as columns: ``log_time_ns`` (uint64, the simulated time t_k in ns), ``tick``
    and every field of its schema with the field's type, all of the same length.

    A mapping from column name to numpy array (``topic["x2"]``); ``fields`` gives each column's
    dtype, unit and description. The arrays own the reader's memory (no copy was made);
    :meth:`frame`, :meth:`arrow` and :meth:`polars` wrap the same buffers.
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

    @property
    def nbytes(self):
        """Bytes of the numeric columns' values."""
        return sum(a.nbytes for a in self._columns.values() if a.dtype != object)

    def frame(self):
        """A pandas DataFrame of the columns, indexed by the simulated time in seconds. The
        numeric columns are the arrays themselves (no copy)."""
        try:
            import pandas as pd
        except ModuleNotFoundError:
            raise ModuleNotFoundError(
                "qcbench.log: Topic.frame() needs pandas (pip install './python[pandas]')"
            ) from None
        index = pd.Index(self._columns["log_time_ns"] / 1e9, name="time_s")
        return pd.DataFrame(dict(self._columns), index=index, copy=False)

    def arrow(self):
        """A ``pyarrow.Table`` of the columns over the arrays' own buffers (no copy; text as
        Arrow strings), with the topic and the units in its schema's metadata, as in the
        Parquet export."""
        try:
            import pyarrow as pa
        except ModuleNotFoundError:
            raise ModuleNotFoundError(
                "qcbench.log: Topic.arrow() needs pyarrow (pip install './python[arrow]')"
            ) from None
        arrays = []
        for name, a in self._columns.items():
            if a.dtype == object:
                arrays.append(pa.array(a.tolist(), type=pa.string()))
            else:
                arrays.append(pa.Array.from_buffers(pa.from_numpy_dtype(a.dtype), len(a), [None, pa.py_buffer(a)]))
        meta = {"qcbench.topic": self.name, "qcbench.units": json.dumps(self.units)}
        return pa.Table.from_arrays(arrays, names=self.columns, metadata=meta)

    def polars(self):
        """A polars DataFrame over the same buffers (through :meth:`arrow`: no copy)."""
        try:
            import polars as pl
        except ModuleNotFoundError:
            raise ModuleNotFoundError(
                "qcbench.log: Topic.polars() needs polars and pyarrow (pip install './python[polars]')"
            ) from None
        return pl.from_arrow(self.arrow(), rechunk=False)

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
        self.selection = (None, None)
        self.partial = False
        self.chunks_read = 0
        self.chunks_skipped = 0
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
        """The sample topics read (``/timing`` only if the run recorded timing, ``/fault`` only
        for a run with signal faults)."""
        return [t for t in SAMPLE_TOPICS if t in self._topics and (t != TIMING_TOPIC or len(self._topics[t]))]

    def topic(self, name):
        """The columns of one topic (``"/plant"``, ``"/meas"``, ``"/estimate"``, ``"/command"``,
        ``"/timing"``, ``"/fault"``)."""
        try:
            return self._topics[name]
        except KeyError:
            what = "was not selected" if name in SAMPLE_TOPICS and self.selection[0] is not None else "is not in the log"
            raise KeyError(f"{self.path}: topic {name!r} {what} (topics: {', '.join(self._topics)})") from None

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


def _topics_arg(topics):
    if topics is None:
        return None
    if isinstance(topics, str):
        topics = [topics]
    topics = list(topics)
    for t in topics:
        if t not in SAMPLE_TOPICS:
            raise ValueError(f"qcbench.log.read: no topic {t!r} (the sample topics: {', '.join(SAMPLE_TOPICS)})")
    return topics


def _ticks_arg(ticks):
    if ticks is None:
        return None
    try:
        a, b = ticks
    except (TypeError, ValueError):
        raise ValueError(f"qcbench.log.read: ticks={ticks!r}: expected a pair (first, end), the ticks first..end-1") from None
    b = _NO_END if b is None else b
    ok = all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in (a, b))
    if not ok or not 0 <= a <= b:
        raise ValueError(f"qcbench.log.read: ticks={ticks!r}: expected 0 <= first <= end, integers")
    return int(a), min(int(b), _NO_END)


def read(path, topics=None, ticks=None):
    """Reads a run log with the bench's own reader: metadata, scenario, every sample (bit-exact)
    and the ``/summary``, with the bench's checks. A truncated file gives its readable prefix
    with a warning (a :class:`LogWarning`, also in ``run.warnings``); a damaged one, or a file
    that is not a qcbench log, raises :class:`LogError` naming the file.

    ``topics`` (a topic name or a list of them) and ``ticks`` (``(first, end)``: the ticks
    ``first .. end - 1``; ``end`` None for the rest) read only those: on a complete log only the
    chunks that hold them are read, through the log's chunk index (the physics topics share
    chunks, ``/timing`` has its own). ``run.ticks`` is then still the log's tick count, and each
    topic holds the selected ticks.
    """
    if _native is None:
        raise ImportError(
            f"qcbench.log: the native reader qcbench.log._native is not built ({_NATIVE_ERROR}); "
            "install the package with `pip install ./python` (it needs a Rust toolchain: https://rustup.rs)"
        )
    sel_topics, sel_ticks = _topics_arg(topics), _ticks_arg(ticks)
    r = _native.read(path, sel_topics, sel_ticks)
    run = Run(path)
    run.meta = r["metadata"]
    run.scenario_given_toml = r["scenario_given"]
    run.scenario_resolved_toml = r["scenario_resolved"]
    run.counts = r["counts"]
    run.warnings = list(r["warnings"])
    run.truncated = r["truncated"]
    run.ticks = r["ticks"]
    run.file_bytes = r["file_bytes"]
    run.selection = (sel_topics, sel_ticks)
    run.partial, run.chunks_read, run.chunks_skipped = r["partial"], r["chunks_read"], r["chunks_skipped"]
    for topic, cols in r["tables"]:
        columns, fields = {}, {}
        for name, type_name, unit, description, values in cols:
            if type_name == "string":
                a = np.empty(len(values), dtype=object)
                a[:] = values
                values = a
            columns[name] = values
            fields[name] = Field(name, type_name, unit, description)
        run._topics[topic] = Topic(topic, columns, fields)
    if r["summary"] is not None:
        try:  # the standard library's parser: every number correctly rounded, as the bench's
            run.summary = json.loads(r["summary"])
        except ValueError as e:
            raise LogError(path, "content", f"the /summary message does not decode: {e}") from None
    if run.failed:
        run.warnings.append(f"the run failed: {run.error}")
    for w in run.warnings:
        warnings.warn(f"{run.path}: {w}", LogWarning, stacklevel=2)
    return run
