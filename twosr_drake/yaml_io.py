"""Strict typed YAML loading for the project's dataclasses (and Drake config structs).

Drake's ``yaml_load_typed`` rejects unknown keys but its messages do not say which field of
which file failed, and it cannot build ``Optional[dataclass]`` fields. This loader walks the
type hints of the schema itself and raises ``ConfigError("<file>: <field.path>: <reason>")``.

Merging: a mapping in the YAML updates the defaults field by field (recursively for nested
dataclasses); a list or scalar replaces the default whole.

The parser refuses what would take it down before any field is looked at: texts over
MAX_YAML_BYTES, collections nested deeper than MAX_YAML_DEPTH, documents that expand (through
aliases) to more than MAX_YAML_NODES values or refer to themselves, and number literals longer
than MAX_NUMBER_CHARS (see twosr_drake.bounds).
"""

from __future__ import annotations

import copy
import dataclasses as dc
import functools
import math
import re
import types
import typing
from pathlib import Path
from typing import Any

import yaml

from twosr_drake.bounds import MAX_NUMBER_CHARS, MAX_YAML_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES
from twosr_drake.errors import ConfigError


def _where(node) -> str:
    mark = node.start_mark
    return f"line {mark.line + 1}, column {mark.column + 1}"


class _Yaml12FloatLoader(yaml.SafeLoader):
    """SafeLoader that reads YAML 1.2 floats (PyYAML, YAML 1.1, takes ``1e-4`` for a string) and
    refuses deep nesting, alias bombs, recursive aliases and overlong numbers."""

    _depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                mark = self.peek_event().start_mark
                raise ConfigError(
                    f"line {mark.line + 1}, column {mark.column + 1}",
                    f"collections nested more than {MAX_YAML_DEPTH} deep",
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_document(self, node):
        _check_expanded_size(node)
        return super().construct_document(node)


def _check_expanded_size(root) -> None:
    """Count the values of the document with every alias expanded, without expanding it."""
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise ConfigError(_where(node), "an alias refers to the collection that contains it")
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = node.value
        else:
            children = []
        total = 1
        for child in children:
            total += size(child)
            if total > MAX_YAML_NODES:
                raise ConfigError(
                    _where(root),
                    f"the document expands to more than {MAX_YAML_NODES} values (through aliases?)",
                )
        open_nodes.discard(key)
        sizes[key] = total
        return total

    size(root)


def _bounded_number(constructor):
    def construct(loader, node):
        if len(node.value) > MAX_NUMBER_CHARS:
            raise ConfigError(
                _where(node),
                f"a number of {len(node.value)} characters; at most {MAX_NUMBER_CHARS}",
            )
        return constructor(loader, node)

    return construct


for _tag, _constructor in (
    ("tag:yaml.org,2002:int", yaml.SafeLoader.construct_yaml_int),
    ("tag:yaml.org,2002:float", yaml.SafeLoader.construct_yaml_float),
):
    _Yaml12FloatLoader.add_constructor(_tag, _bounded_number(_constructor))


_Yaml12FloatLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                   |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


@functools.cache
def _fields_of(schema) -> dict[str, Any] | None:
    """Field name -> type for a dataclass or a pybind Drake config struct, else None.

    Cached per type (callers only read the dict): resolving the type hints took most of a
    scenario's conversion, which a sweep does once per run.
    """
    if dc.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dc.fields(schema)}
    drake_fields = getattr(schema, "__fields__", None)
    if isinstance(drake_fields, tuple) and all(hasattr(f, "name") for f in drake_fields):
        return {f.name: f.type for f in drake_fields}
    return None


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def convert(value, typ, path: str, default=None):
    """Convert a plain YAML value to ``typ``; ``default`` is merged under mappings."""
    origin = typing.get_origin(typ)
    args = typing.get_args(typ)
    if origin in (typing.Union, types.UnionType):
        non_none = [a for a in args if a is not type(None)]
        if value is None:
            if type(None) in args:
                return None
            raise ConfigError(path, "must not be empty")
        return convert(value, non_none[0], path, default)
    if typ is typing.Any:
        return value
    fields = _fields_of(typ)
    if fields is not None:
        if not isinstance(value, dict):
            raise ConfigError(
                path or "<top>", f"must be a mapping of {sorted(fields)}, got {_describe(value)}"
            )
        # A schema names the keys of earlier versions it no longer has (REMOVED_KEYS: key ->
        # what replaces it), so an old file says what to write instead of "unknown key".
        for name, reason in getattr(typ, "REMOVED_KEYS", {}).items():
            if name in value:
                raise ConfigError(f"{path}.{name}" if path else name, reason)
        unknown = sorted(set(value) - set(fields), key=str)
        if unknown:
            raise ConfigError(
                path or "<top>", f"unknown keys {unknown}; known keys are {sorted(fields)}"
            )
        result = copy.deepcopy(default) if default is not None else typ()
        for name, sub in value.items():
            sub_path = f"{path}.{name}" if path else name
            setattr(result, name, convert(sub, fields[name], sub_path, getattr(result, name, None)))
        return result
    if origin in (list, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(path, f"must be a list, got {_describe(value)}")
        (item_type,) = args or (typing.Any,)
        return [convert(v, item_type, f"{path}[{i}]") for i, v in enumerate(value)]
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(path, f"must be true or false, got {_describe(value)}")
        return value
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(path, f"must be a number, got {_describe(value)}")
        if not math.isfinite(value):
            raise ConfigError(path, f"must be finite, got {value}")
        return float(value)
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"must be an integer, got {_describe(value)}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(path, f"must be a string, got {_describe(value)}")
        return value
    raise TypeError(f"{path}: the loader does not know the type {typ!r}")


def read_yaml(filename: str | Path | None = None, data: str | None = None) -> Any:
    """Parse YAML text from a file or a string, turning syntax errors into ConfigError."""
    source = str(filename) if filename is not None else "<inline>"
    if "\0" in source:  # no file has one in its name (os.stat raises ValueError)
        raise ConfigError("<file>", "cannot read: the name holds a NUL byte", repr(source))
    try:
        if filename is not None and Path(filename).stat().st_size > MAX_YAML_BYTES:
            raise ConfigError("<file>", f"larger than {MAX_YAML_BYTES} bytes", source)
        text = Path(filename).read_text() if filename is not None else data
    except OSError as e:
        raise ConfigError("<file>", f"cannot read: {e.strerror}", source) from None
    except UnicodeDecodeError as e:
        raise ConfigError("<file>", f"not a UTF-8 text file (byte {e.start})", source) from None
    if text and len(text) > MAX_YAML_BYTES:
        raise ConfigError("<text>", f"longer than {MAX_YAML_BYTES} characters", source)
    try:
        return yaml.load(text, Loader=_Yaml12FloatLoader) if text else {}
    except ConfigError as e:
        raise e.with_source(source) from None
    except RecursionError:
        # The depth bound stops the composer; this catches what still recurses deeper.
        raise ConfigError("<yaml>", "nested too deeply", source) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "<yaml>"
        raise ConfigError(where, f"invalid YAML: {getattr(e, 'problem', e)}", source) from None


def overlay(base: Any, over: Any) -> Any:
    """Plain YAML value ``over`` on top of ``base``: a mapping merges into the mapping under it
    key by key, anything else replaces what is under it. Converting the result is converting
    ``over`` onto ``base``'s converted value (``convert`` merges a mapping into its default
    field by field and replaces anything else), in one conversion."""
    if not (isinstance(base, dict) and isinstance(over, dict)):
        return over
    merged = dict(base)
    for key, value in over.items():
        merged[key] = overlay(base[key], value) if key in base else value
    return merged


def load_typed(
    schema,
    *,
    filename: str | Path | None = None,
    data: str | None = None,
    defaults=None,
    child_name: str | None = None,
    overrides: str | None = None,
    overrides_source: str = "overrides",
):
    """Load ``schema`` from YAML on top of ``defaults`` (or the schema's own defaults).

    ``child_name`` selects one top-level entry of a file that holds several (Drake's
    ``hardware_sim`` scenario-file convention). ``overrides`` is YAML applied on top of that
    (``overlay``), converted with it once; an error that is the overrides' own names
    ``overrides_source``.
    """
    source = str(filename) if filename is not None else "<inline>"
    raw = read_yaml(filename, data)
    if raw is None:
        raw = {}
    if child_name is not None:
        if not isinstance(raw, dict) or child_name not in raw:
            known = sorted(raw, key=str) if isinstance(raw, dict) else []
            raise ConfigError(child_name, f"no such scenario name; the file has {known}", source)
        raw = raw[child_name]
    over = None
    if overrides is not None:
        try:
            over = read_yaml(data=overrides)
        except ConfigError as e:
            raise e.with_source(overrides_source) from None
        raw = overlay(raw, {} if over is None else over)
    try:
        return convert(raw, schema, "", defaults)
    except ConfigError as e:
        if over is not None:
            # A conversion error depends on the value at its field alone: when the overrides
            # fail on their own, the error is theirs.
            try:
                convert(over, schema, "")
            except ConfigError as own:
                raise own.with_source(overrides_source) from None
        raise e.with_source(source) from None


def to_plain(value) -> Any:
    """The inverse of ``convert``: dataclasses and Drake structs to plain YAML-able values."""
    # Annotated: mypy reads type(value) as type[Any], which it does not take as Hashable.
    value_type: type = type(value)
    fields = _fields_of(value_type)
    if fields is not None:
        return {name: to_plain(getattr(value, name)) for name in fields}
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def dump_typed(value) -> str:
    return yaml.safe_dump(to_plain(value), sort_keys=False)
