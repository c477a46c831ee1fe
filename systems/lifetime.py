"""Callbacks that let a Python LeafSystem be freed.

pydrake stores an output-port calc, an event handler or a witness function's callback in C++.
A bound method (or a lambda over ``self``) passed there holds the Python system, and the system
holds the C++ callback: a cycle through C++ that Python's garbage collector cannot see, so
the system, and every diagram it was added to, is never freed (drake issues #22515, #23930,
#24162; 40 runs in one process grew by ~3 MB each). ``weak_callback`` passes a function that
reaches the system through a weak reference instead: while the system lives (a diagram
that owns it keeps the Python object alive) it behaves as the method; the cycle is gone.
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
