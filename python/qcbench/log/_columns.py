"""The columns' descriptions: one :class:`Field` per column of a topic, from the bench's reader
(the log's schemas: names, types, units and descriptions, as ``bench export`` writes them in
``columns.csv``)."""

import numpy as np

_DTYPES = {"float64": np.float64, "uint64": np.uint64, "uint32": np.uint32, "string": object}


class Field:
    """One column of a topic: its name, numpy dtype (``object`` for text), unit ("" if none),
    description and type name (``float64``, ``uint64``, ``uint32`` or ``string``)."""

    __slots__ = ("name", "dtype", "unit", "description", "type_name")

    def __init__(self, name, type_name, unit, description):
        self.name, self.type_name, self.unit, self.description = name, type_name, unit, description
        self.dtype = _DTYPES[type_name]

    def __repr__(self):
        return f"Field({self.name!r}, {self.type_name}, unit={self.unit!r})"
