"""Reading qcbench run logs (MCAP) into numpy arrays and pandas DataFrames, and exporting
them to CSV and Parquet, the same files ``bench export`` writes::

    import qcbench.log
    run = qcbench.log.read("runs/osmc/run.mcap")
    run.scenario_name, run.seed, run.mode, run.metrics      # metadata and the /summary
    plant = run.topic("/plant")                              # columns: numpy arrays
    plant["x2"], plant.units["x2"]                           # suspension deflection, "m"
    df = run.frame("/command")                               # pandas, indexed by time_s
    run.export("out/", format="parquet")                     # one file per topic

Reads with the bench's own reader (``qcbench.log._native``, built from the bench's log crate
qc-log by ``pip install ./python``), at the bench's speed, into numpy arrays that own the
reader's memory; every float comes back bit for bit, NaN and +-inf included (the log's
``nonfinite`` convention). The checks are the bench's: the CRCs (chunks, data and summary
sections), one message per topic per tick, ticks 0..N; a truncated file gives its readable
prefix with a :class:`LogWarning`, a damaged one raises :class:`LogError` naming the file.
``read(path, topics=["/plant"], ticks=(1000, 2000))`` reads only the chunks that hold those.
"""

from ._errors import LogError, LogWarning
from ._run import FAULT_TOPIC, PHYSICS_TOPICS, SUMMARY_TOPIC, TICK_NS, TIMING_TOPIC, Run, Topic, read

__all__ = [
    "read",
    "export",
    "Run",
    "Topic",
    "LogError",
    "LogWarning",
    "TICK_NS",
    "PHYSICS_TOPICS",
    "TIMING_TOPIC",
    "FAULT_TOPIC",
    "SUMMARY_TOPIC",
]


def export(path, out_dir, format="csv"):
    """Reads the log at ``path`` and writes one file per topic into ``out_dir`` (``"csv"`` or
    ``"parquet"``), the files ``bench export`` writes; returns their paths."""
    return read(path).export(out_dir, format)
