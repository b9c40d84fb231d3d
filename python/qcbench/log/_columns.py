"""Reader, phase 2: one topic's messages decoded into typed columns.

The messages are flat JSON objects ``{"tick":k, <field>:<value>, ...}`` (orjson decodes a whole
topic in one call). Field types come from the channel's JSON schema: ``number`` -> float64,
``integer`` with format ``uint32`` / ``uint64`` -> uint32 / uint64. A float field that was NaN or
+-inf is left out of its message and its IEEE-754 bits are under the same name in ``nonfinite``
(16 hex digits): the column gets exactly those bits back.
"""

import re
from operator import itemgetter

import numpy as np
import orjson

from ._errors import LogError

NONFINITE = "nonfinite"
_INT_DTYPES = {"uint32": np.uint32, "uint64": np.uint64, "int32": np.int32, "int64": np.int64}
_HEX16 = re.compile(r"^[0-9a-fA-F]{16}$")
# A unit at the end of a field's description: "..., m." / "..., m/s^2." / "..., N."
_UNIT = re.compile(r",\s*([A-Za-z][A-Za-z0-9/^*.-]{0,11})\.$")


class Field:
    """One column of a topic: its name, numpy dtype, unit ("" if none) and description."""

    __slots__ = ("name", "dtype", "unit", "description")

    def __init__(self, name, dtype, unit, description):
        self.name, self.dtype, self.unit, self.description = name, dtype, unit, description

    def __repr__(self):
        return f"Field({self.name!r}, {np.dtype(self.dtype).name}, unit={self.unit!r})"


def unit_of(name, description):
    """The unit of a field, from its description's last words (", m.") or its name (_ns)."""
    if name.endswith("_ns"):
        return "ns"
    m = _UNIT.search(description or "")
    return m.group(1) if m else ""


def schema_fields(path, topic, schema_text):
    """The fields of a sample topic's JSON schema, in schema order (the message order is taken
    from the messages themselves), without ``nonfinite``."""
    try:
        schema = orjson.loads(schema_text)
        props = schema["properties"]
    except (orjson.JSONDecodeError, KeyError, TypeError):
        raise LogError(path, "content", f"channel {topic}: its schema is not a JSON object schema") from None
    fields = {}
    for name, p in props.items():
        if name == NONFINITE:
            continue
        kind = p.get("type")
        if kind == "number":
            dtype = np.float64
        elif kind == "integer":
            dtype = _INT_DTYPES.get(p.get("format"), np.int64)
        else:
            raise LogError(path, "content", f"channel {topic}: field `{name}` has type {kind!r}")
        desc = p.get("description", "")
        fields[name] = Field(name, dtype, unit_of(name, desc), desc)
    return fields


def message_order(fields, dicts):
    """Field names in message order: the key order of the first message without `nonfinite`
    (tick first), else the schema's."""
    for d in dicts:
        if NONFINITE not in d:
            if set(d) == set(fields):
                return list(d)
            break
    rest = [n for n in fields if n != "tick"]
    return ["tick"] + rest if "tick" in fields else rest


def decode_topic(path, topic, fields, payloads):
    """The columns (name -> numpy array, message order) of one topic's messages."""
    if not payloads:
        order = message_order(fields, [])
        return {n: np.empty(0, dtype=fields[n].dtype) for n in order}
    dicts = _parse_all(path, topic, payloads)
    patches = _take_nonfinite(path, topic, fields, dicts)
    order = message_order(fields, dicts)
    _check_keys(path, topic, order, dicts)
    cols = {}
    floats = [n for n in order if fields[n].dtype is np.float64]
    ints = [n for n in order if fields[n].dtype is not np.float64]
    if floats:
        block = _float_block(path, topic, floats, dicts)
        for j, n in enumerate(floats):
            cols[n] = np.ascontiguousarray(block[:, j])
    for n in ints:
        cols[n] = _int_column(path, topic, n, fields[n].dtype, dicts)
    for i, name, bits in patches:
        cols[name].view(np.uint64)[i] = bits
    return {n: cols[n] for n in order}


def _parse_all(path, topic, payloads):
    try:
        dicts = orjson.loads(b"[" + b",".join(payloads) + b"]")
    except orjson.JSONDecodeError:
        for i, p in enumerate(payloads):
            try:
                orjson.loads(p)
            except orjson.JSONDecodeError as e:
                raise LogError(path, "content", f"{topic} message #{i} does not decode: {e}") from None
        raise LogError(path, "content", f"{topic}: a message does not decode") from None
    bad = next((i for i, d in enumerate(dicts) if type(d) is not dict), None)
    if bad is not None:
        raise LogError(path, "content", f"{topic} message #{bad} is not a JSON object")
    return dicts


def _take_nonfinite(path, topic, fields, dicts):
    """Moves each `nonfinite` entry into its message as a placeholder 0.0; returns the exact
    bits to write into the columns afterwards: (message index, field, bits)."""
    patches = []
    for i, d in enumerate(dicts):
        nf = d.get(NONFINITE)
        if nf is None:
            continue
        del d[NONFINITE]
        if type(nf) is not dict:
            raise LogError(path, "content", f"{topic} message #{i}: `nonfinite` is not an object")
        for name, text in nf.items():
            f = fields.get(name)
            if f is None or f.dtype is not np.float64:
                raise LogError(path, "content", f"{topic} message #{i}: nonfinite.{name} is not a float field")
            if name in d:
                raise LogError(
                    path, "content",
                    f"{topic} message #{i}: field `{name}` is given both as a number and in `nonfinite`",
                )
            if type(text) is not str or not _HEX16.match(text):
                raise LogError(path, "content", f"{topic} message #{i}: nonfinite bits `{text}` are not 16 hex digits")
            bits = int(text, 16)
            if np.isfinite(np.array([bits], dtype=np.uint64).view(np.float64)[0]):
                raise LogError(path, "content", f"{topic} message #{i}: nonfinite.{name} = {text} is a finite value")
            d[name] = 0.0
            patches.append((i, name, bits))
    return patches


def _check_keys(path, topic, order, dicts):
    """Every message has exactly the schema's fields (the bench's reader denies unknown ones)."""
    want = len(order)
    if all(len(d) == want for d in dicts):
        return
    names = set(order)
    for i, d in enumerate(dicts):
        missing = [n for n in order if n not in d]
        if missing:
            raise LogError(path, "content", f"{topic} message #{i}: field `{missing[0]}` is missing")
        extra = [k for k in d if k not in names]
        if extra:
            raise LogError(path, "content", f"{topic} message #{i}: unknown field `{extra[0]}`")


def _float_block(path, topic, names, dicts):
    get = itemgetter(*names)
    rows = list(map(get, dicts))
    if len(names) == 1:
        rows = [(r,) for r in rows]
    try:
        return np.array(rows, dtype=np.float64).reshape(len(dicts), len(names))
    except (TypeError, ValueError):
        for i, r in enumerate(rows):
            for n, v in zip(names, r):
                if type(v) not in (float, int):
                    raise LogError(path, "content", f"{topic} message #{i}: field `{n}` is not a number") from None
        raise


def _int_column(path, topic, name, dtype, dicts):
    values = list(map(itemgetter(name), dicts))
    info = np.iinfo(dtype)
    arr = np.array(values)
    if arr.dtype.kind in "iu" and arr.size and info.min <= arr.min() and arr.max() <= info.max:
        return arr.astype(dtype)
    for i, v in enumerate(values):
        if type(v) is not int or not (info.min <= v <= info.max):
            raise LogError(
                path, "content",
                f"{topic} message #{i}: field `{name}` = {v!r} is not a {np.dtype(dtype).name}",
            )
    return np.array(values, dtype=dtype)
