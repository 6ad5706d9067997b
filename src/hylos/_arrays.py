"""Read-only views for the arrays that frozen records and vehicles hand out."""

from __future__ import annotations

import dataclasses

import numpy as np


def readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (the caller's own array keeps its flags)."""
    v = a.view()
    v.setflags(write=False)
    return v


#: the field names of each dataclass frozen so far (``dataclasses.fields`` costs more than
#: the freezing itself: these records are built at every controller tick and step)
_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def freeze_array_fields(obj: object) -> None:
    """Replace every ndarray field of a (frozen) dataclass by a read-only view."""
    names = _FIELD_NAMES.get(type(obj))
    if names is None:
        names = _FIELD_NAMES[type(obj)] = tuple(f.name for f in dataclasses.fields(obj))
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, np.ndarray):
            object.__setattr__(obj, name, readonly(value))
