"""How a Python LeafSystem of this package stays collectable (and its diagrams with it).

Two things made every system immortal, and with it each diagram it was added to, its
contexts and logs (40 runs in one process grew by 2.6 MiB each; benchmarks/README.md):

1. A Python subclass of ``LeafSystem`` gets an instance ``__dict__`` of its own beside the
   base's managed one, and the garbage collector visits that dict twice, so it miscounts it
   and never frees a cycle through the system. pydrake makes such a cycle for every declared
   port (a ``ref_cycle`` between port and system). Each system therefore declares
   ``__slots__ = ()``: attributes then live in the base's dict, visited once.
2. pydrake stores an output-port calc, an event handler or a witness function's callback in
   C++. A bound method (or a lambda over ``self``) passed there holds the system, and the
   system holds the C++ callback: a cycle through C++ that the collector cannot see (drake
   issues #22515, #23930, #24162). ``weak_callback`` passes a function that reaches the
   system through a weak reference instead; while the system lives (a diagram that owns it
   keeps the Python object alive) it behaves as the method.
"""

from __future__ import annotations

import weakref


def weak_callback(method, *extra_args):
    """A function calling the bound ``method(*args, *extra_args)`` without holding its object.

    Args:
        method: a bound method of the system that declares the callback.
        extra_args: appended after the arguments Drake passes (e.g. a segment index).

    Raises:
        RuntimeError: when called after its system was freed (never in a live diagram).
    """
    reference = weakref.WeakMethod(method)
    name = method.__qualname__  # the closure must not hold ``method`` itself

    def call(*args):
        bound = reference()
        if bound is None:
            raise RuntimeError(f"{name} called after its system was freed")
        return bound(*args, *extra_args)

    call.__qualname__ = f"weak_callback({name})"
    return call
