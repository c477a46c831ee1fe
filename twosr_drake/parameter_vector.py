"""Numeric fields of a parameter dataclass as one flat vector: a Drake numeric parameter.

A Drake system that takes, say, ``ThermalParams`` declares the numbers a sweep may vary as a
numeric parameter (``ParameterLayout.vector`` gives its default) and rebuilds the dataclass
from its context in every calculation (``ParameterLayout.apply``), so each context of one
diagram carries its own physics. What stays in the constructor is what shapes the system
itself (sizes, periods, solver choice).

A layout names fields as dotted paths: ``ambient_degC``, ``segments[0].latent_heat_J``, or a
field holding a list of numbers (``rigid_state_weights``), which takes one entry per number.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")


def _tokens(path: str) -> tuple:
    tokens = tuple(
        m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _TOKEN.finditer(path)
    )
    if not tokens or "".join(str(t) for t in tokens) != re.sub(r"[.\[\]]", "", path):
        raise ValueError(f"{path!r} is not a dotted field path (a.b, a[2].c)")
    return tokens


def _get(obj, tokens: tuple):
    for token in tokens:
        obj = obj[token] if isinstance(token, int) else getattr(obj, token)
    return obj


def _replace(obj, changes: dict):
    """``obj`` with ``changes`` (token tuple -> value) applied, one copy per level touched."""
    groups: dict = {}
    for tokens, value in changes.items():
        groups.setdefault(tokens[0], {})[tokens[1:]] = value
    if isinstance(obj, list):
        new = list(obj)
        for index, sub in groups.items():
            new[index] = sub[()] if () in sub else _replace(obj[index], sub)
        return new
    return dc.replace(
        obj,
        **{
            name: sub[()] if () in sub else _replace(getattr(obj, name), sub)
            for name, sub in groups.items()
        },
    )


@dc.dataclass(frozen=True)
class ParameterLayout:
    """Which numeric fields of a parameter dataclass a numeric parameter vector carries.

    Args:
        fields: dotted paths of the fields, in vector order.
        sizes: entries each field takes (1 for a number, len(list) for a list of numbers).
        lists: whether each field holds a list of numbers (else one number).
    """

    fields: tuple
    sizes: tuple
    lists: tuple

    @classmethod
    def of(cls, params: Any, fields: Sequence[str]) -> ParameterLayout:
        """The layout of ``fields`` as they are in ``params`` (list lengths from it)."""
        values = [_get(params, _tokens(path)) for path in fields]
        lists = tuple(isinstance(v, (list, tuple, np.ndarray)) for v in values)
        sizes = tuple(len(v) if is_list else 1 for v, is_list in zip(values, lists))
        return cls(tuple(fields), sizes, lists)

    @functools.cached_property
    def _paths(self) -> tuple:
        return tuple(_tokens(path) for path in self.fields)

    @property
    def size(self) -> int:
        return int(sum(self.sizes))

    def vector(self, params: Any) -> np.ndarray:
        """The fields of ``params`` as one float vector."""
        values = []
        for path, tokens, size in zip(self.fields, self._paths, self.sizes):
            value = _get(params, tokens)
            flat = np.atleast_1d(np.asarray(value, dtype=float))
            if flat.shape != (size,):
                raise ValueError(f"{path}: needs {size} numbers, got {flat.shape[0]}")
            values.append(flat)
        return np.concatenate(values) if values else np.zeros(0)

    def apply(self, params: Any, values: Sequence) -> Any:
        """A copy of ``params`` with the fields set from ``values`` (any scalar type: float,
        AutoDiffXd, Expression); ``params`` is not changed."""
        if len(values) != self.size:
            raise ValueError(f"needs {self.size} values, got {len(values)}")
        changes, start = {}, 0
        for tokens, size, is_list in zip(self._paths, self.sizes, self.lists):
            changes[tokens] = list(values[start : start + size]) if is_list else values[start]
            start += size
        return _replace(params, changes)
