"""The wire contract of qcbench as ``ctypes`` mirrors of ``processes/wire`` and
``processes/stages/src/types.rs`` (Rust ``#[repr(C)]`` types).

Field order, field types and the iceoryx2 type names must equal the Rust ones: iceoryx2 refuses
to connect a service whose payload differs in name, size or alignment, and a silent difference
of field order would swap values. The repository's test ``python_layout`` compares every size,
field offset and type name here with the Rust types' and fails on any difference.

This module imports nothing but ``ctypes``.
"""

import ctypes

#: Version of the contract (the service names carry it: ``qcb/<ID>/v1/<topic>``).
WIRE_VERSION = 1

#: Header flag: the run is over; the receiver forwards the flag downstream and exits.
FLAG_STOP = 1

_u64 = ctypes.c_uint64
_u32 = ctypes.c_uint32
_f64 = ctypes.c_double


class _Wire(ctypes.Structure):
    """A wire type: keyword construction, readable repr, and its iceoryx2 type name."""

    _type_name_ = ""

    @classmethod
    def type_name(cls) -> str:
        """The iceoryx2 type name (equal to the Rust type's ``ZeroCopySend::type_name``)."""
        return cls._type_name_

    def __repr__(self) -> str:
        fields = ", ".join(f"{n}={getattr(self, n)!r}" for n, _ in self._fields_)
        return f"{type(self).__name__}({fields})"

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and bytes(self) == bytes(other)  # type: ignore[arg-type]

    __hash__ = None  # type: ignore[assignment]


class Header(_Wire):
    """The header of every message: times are CLOCK_MONOTONIC ns of the sender (0 where not
    applicable)."""

    _type_name_ = "qcbench::Header"
    _fields_ = [
        ("tick", _u64),
        ("publish_ns", _u64),
        ("input_recv_ns", _u64),
        ("cmd_recv_ns", _u64),
        ("flags", _u32),
        ("_pad", _u32),
    ]


class PlantSample(_Wire):
    """The plant's true sample k (SI units; see docs/model.md)."""

    _type_name_ = "qcbench::PlantSample"
    _fields_ = [
        ("x1", _f64),
        ("x2", _f64),
        ("x3", _f64),
        ("x4", _f64),
        ("zr", _f64),
        ("w", _f64),
        ("acc_u", _f64),
        ("acc_s", _f64),
        ("fa_applied", _f64),
    ]


class Measurement(_Wire):
    """The sensor's measurement k: noisy accelerations and the applied force Fa_{k-1}."""

    _type_name_ = "qcbench::Measurement"
    _fields_ = [
        ("acc_u", _f64),
        ("acc_s", _f64),
        ("fa_applied", _f64),
    ]


class Estimate(_Wire):
    """The estimator's output k: x1..x4, the d_s0 in use, and whether the tick is active."""

    _type_name_ = "qcbench::Estimate"
    _fields_ = [
        ("x1", _f64),
        ("x2", _f64),
        ("x3", _f64),
        ("x4", _f64),
        ("ds0", _f64),
        ("p55", _f64),
        ("window_std", _f64),
        ("active", _u32),
        ("stop", _u32),
    ]


class Command(_Wire):
    """The controller's command k: ``fa`` is the force applied over [t_k, t_{k+1}] (N)."""

    _type_name_ = "qcbench::Command"
    _fields_ = [
        ("fa", _f64),
        ("fa_raw", _f64),
        ("u", _f64),
        ("s", _f64),
        ("ex_abs", _f64),
        ("active", _u32),
        ("saturated", _u32),
    ]


class TickMsg(_Wire):
    """Scheduler -> plant: tick k is released (``deadline_ns`` 0 for ``--pace max``)."""

    _type_name_ = "qcbench::TickMsg"
    _fields_ = [("hdr", Header), ("deadline_ns", _u64)]


class PlantMsg(_Wire):
    _type_name_ = "qcbench::PlantMsg"
    _fields_ = [("hdr", Header), ("body", PlantSample)]


class MeasMsg(_Wire):
    _type_name_ = "qcbench::MeasMsg"
    _fields_ = [("hdr", Header), ("body", Measurement)]


class EstimateMsg(_Wire):
    _type_name_ = "qcbench::EstimateMsg"
    _fields_ = [("hdr", Header), ("body", Estimate)]


class CommandMsg(_Wire):
    _type_name_ = "qcbench::CommandMsg"
    _fields_ = [("hdr", Header), ("body", Command)]


#: Every wire type, by its Rust name (what the layout test compares).
WIRE_TYPES = {
    "Header": Header,
    "PlantSample": PlantSample,
    "Measurement": Measurement,
    "Estimate": Estimate,
    "Command": Command,
    "TickMsg": TickMsg,
    "PlantMsg": PlantMsg,
    "MeasMsg": MeasMsg,
    "EstimateMsg": EstimateMsg,
    "CommandMsg": CommandMsg,
}

#: The topics in ring order, with the message type each carries.
TOPICS = {
    "tick": TickMsg,
    "plant": PlantMsg,
    "meas": MeasMsg,
    "estimate": EstimateMsg,
    "command": CommandMsg,
}


def layout(t: type) -> dict:
    """Size, alignment, type name and field offsets of a wire type (the layout test's view)."""
    return {
        "type_name": t.type_name(),
        "size": ctypes.sizeof(t),
        "align": ctypes.alignment(t),
        "fields": {name: getattr(t, name).offset for name, _ in t._fields_},
    }
