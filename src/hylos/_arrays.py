"""Read-only views for the arrays that frozen records and vehicles hand out."""

from __future__ import annotations

import dataclasses

import numpy as np


def readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (the caller's own array keeps its flags)."""
    v = a.view()
    v.setflags(write=False)
    return v


def freeze_array_fields(obj: object) -> None:
    """Replace every ndarray field of a (frozen) dataclass by a read-only view."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            object.__setattr__(obj, f.name, readonly(value))
