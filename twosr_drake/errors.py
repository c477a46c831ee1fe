"""Errors the package raises for bad input, each naming where the problem is."""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad parameter or scenario input.

    The message reads ``<source>: <field>: <reason>``, so a user sees which file, which field
    and why without reading a traceback.
    """

    def __init__(self, field: str, reason: str, source: str | None = None):
        self.field = field
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {reason}")

    def with_source(self, source: str) -> "ConfigError":
        return ConfigError(self.field, self.reason, source)
