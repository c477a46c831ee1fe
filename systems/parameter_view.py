"""A system's parameter dataclass rebuilt from its context once per parameter change.

A system of this package keeps the numbers a run may vary in a Drake numeric parameter and
reads them back as its parameter dataclass (``twosr_drake.parameter_vector.ParameterLayout``).
Rebuilding the dataclass copies every level it touches, and the updates and derivatives that
read it run thousands of times per run while the parameters never change within it. The view
is therefore a cache entry whose only prerequisite is the context's parameter ticket
(``all_parameters_ticket``): Drake recomputes it when a parameter of that context is written
(``set_*_params``, ``SetRandomContext``), never otherwise, and each context keeps its own.
The view is shared by every reader of the context: treat it as read-only.
"""

from __future__ import annotations

from collections.abc import Callable

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


def declare_parameter_view(system, description: str, view: Callable):
    """Declare on ``system`` a cache entry holding ``view(context)``, recomputed only when the
    context's parameters change; returns its CacheIndex (``system.get_cache_entry(index)
    .Eval(context)`` reads it).

    Args:
        system: the LeafSystem (any scalar type) whose numeric parameters ``view`` reads.
        description: the cache entry's name.
        view: ``view(context) -> dataclass``; pass a ``systems.lifetime.weak_callback`` so the
            entry (kept in C++) does not hold the system alive.
    """

    def calc(context, value):
        value.set_value(view(context))

    producer = ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=calc)
    # Only the index is kept by the caller: a CacheEntry held on the system would keep it alive.
    return system.DeclareCacheEntry(
        description, producer, {system.all_parameters_ticket()}
    ).cache_index()
