"""Drake scalar types (float, AutoDiffXd, symbolic Expression) where a decision needs a number."""

from __future__ import annotations


def float_value(x) -> float:
    """The float value of a float, an AutoDiffXd, or a constant Expression.

    A system converted with ``ToAutoDiffXd()`` or ``ToSymbolic()`` still takes discrete
    decisions (the stiffness mode, which witness to watch) on numbers; an Expression with free
    variables there is an error (``Evaluate`` raises), never a silent guess.
    """
    if hasattr(x, "value") and hasattr(x, "derivatives"):
        return float(x.value())
    if hasattr(x, "Evaluate"):
        return float(x.Evaluate())
    return float(x)
