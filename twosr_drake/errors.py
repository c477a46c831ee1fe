"""Errors the package raises for bad input, each naming where the problem is."""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad parameter or scenario input.

    The message reads ``<source>: <field>: <reason>``, so a user sees which file, which field
    and why without reading a traceback.
    """

    def __init__(self, field: str, reason: str, source: str | None = None):
        # One line, whatever a library's message holds (PyYAML's span two).
        field, reason = _one_line(field), _one_line(reason)
        source = _one_line(source) if source is not None else None
        self.field = field
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {reason}")

    def with_source(self, source: str) -> ConfigError:
        return ConfigError(self.field, self.reason, source)


def _one_line(text) -> str:
    """``text`` with its line breaks (any that str.splitlines knows) made single spaces."""
    lines = str(text).splitlines()
    return lines[0] if len(lines) == 1 else " ".join(line.strip() for line in lines if line.strip())
