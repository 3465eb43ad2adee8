"""Typed configs without Hydra, the ground floor every package's schema uses: :func:`from_mapping` builds a
config dataclass from a plain mapping, :class:`Checks` is the one range checker (ranges written on the fields,
``field(metadata=rng(lo=0, hi=1))``, or called by name), whose messages name the key the user typed.

:func:`from_mapping` follows OmegaConf's structured-merge rules for the types the schemas use (``int`` into a
``float`` field becomes a float, nested dataclasses from nested mappings, ``Optional``, typed lists, unknown
keys refused), so a dict gives the same dataclass that ``OmegaConf.to_object(OmegaConf.merge(structured(cls),
data))`` gives."""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import typing
from collections.abc import Mapping
from typing import Any


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _coerce(tp, value, key: str):
    """``value`` as the annotation ``tp`` wants it (ValueError naming ``key`` when it cannot be)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Union:  # Optional[X]
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _coerce(inner[0], value, key) if len(inner) == 1 else value
    if value is None:
        raise ValueError(f"{key}: must not be null")
    if dataclasses.is_dataclass(tp):
        return from_mapping(tp, value, prefix=key)
    if origin in (list, tuple) or tp in (list, tuple):
        if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
            raise ValueError(f"{key}: expected a list, got {value!r}")
        item = args[0] if args else Any
        return [_coerce(item, v, f"{key}[{i}]") for i, v in enumerate(value)]
    if tp is float:
        if isinstance(value, bool):
            raise ValueError(f"{key}: expected a number, got {value!r}")
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, str):
            try:
                return float(value)
            except ValueError:
                pass
        raise ValueError(f"{key}: expected a number, got {value!r}")
    if tp is int:
        if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, float) and
                                                                      math.isfinite(value) and value == int(value))):
            if isinstance(value, str) and value.strip().lstrip("+-").isdigit():
                return int(value)
            raise ValueError(f"{key}: expected an integer, got {value!r}")
        return int(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{key}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if isinstance(value, (Mapping, list, tuple)):
            raise ValueError(f"{key}: expected a string, got {value!r}")
        return str(value)
    return value


def from_mapping(cls, data, *, prefix: str = ""):
    """A ``cls`` instance from ``data``: a ``cls`` instance (returned as is), another dataclass or a mapping of
    field values (missing fields take the schema defaults, nested dataclass fields take nested mappings).
    Unknown keys and values of the wrong type raise ValueError naming ``<prefix>.<field>``."""
    if isinstance(data, cls):
        return data
    if dataclasses.is_dataclass(data) and not isinstance(data, type):
        data = {f.name: getattr(data, f.name) for f in dataclasses.fields(data)}
    if not isinstance(data, Mapping):
        raise ValueError(f"{prefix or cls.__name__}: expected a mapping of {cls.__name__} fields, got {data!r}")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in data.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if key not in names:
            raise ValueError(f"{path}: not a field of {cls.__name__} (known: {', '.join(sorted(names))})")
        values[key] = _coerce(hints[key], value, path)
    return cls(**values)


# ---- range checks: one checker for every package's ranges -------------------------------------------------
ABSENT = object()  # a path the config does not hold
SEED_MAX = 2**63 - 1  # torch generators take any 64-bit seed; derived seeds add offsets to it


def describe(*, lo, hi, lo_open, hi_open, integer, none, inf, note) -> str:
    """The allowed range in words: ``a finite number in (0, 1]``, ``an integer >= 1``, ``null or ...``."""
    kind = "an integer" if integer else ("a number" if inf else "a finite number")
    if lo is not None and hi is not None:
        text = f"{kind} in {'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    elif lo is not None:
        text = f"{kind} {'>' if lo_open else '>='} {lo}"
    elif hi is not None:
        text = f"{kind} {'<' if hi_open else '<='} {hi}"
    else:
        text = kind
    if note:
        text += f" ({note})"
    elif inf and not integer:
        text += " (inf allowed)"
    return f"null or {text}" if none else text


class Checks:
    """Range checks on plain config data (nested dicts and lists, interpolations already resolved): each check
    reads a dotted path and raises one ValueError line ``<key>: must be <range>, got <value>`` naming
    ``key_of(path)`` (the key the user typed; the path itself by default). ``source`` is the object the data came
    from (for rules that need more than values); warnings go to ``log``."""

    def __init__(self, data: dict, key_of=None, *, source=None, log: logging.Logger | None = None):
        self.data = data
        self.cfg = data if source is None else source
        self._key_of = key_of or (lambda path: path)
        self._log = log or logging.getLogger(__name__)

    def value(self, path: str):
        node: Any = self.data
        for part in path.split("."):
            if not isinstance(node, dict) or part not in node:
                return ABSENT
            node = node[part]
        return node

    def key(self, path: str) -> str:
        return self._key_of(path)

    def fail(self, path: str, requirement: str, value) -> None:
        raise ValueError(f"{self.key(path)}: must be {requirement}, got {value!r}")

    def number(self, path: str, *, lo=None, hi=None, lo_open: bool = False, hi_open: bool = False,
               integer: bool = False, none: bool = False, inf: bool = False, note: str = "",
               hi_text: str | None = None):
        """The value at ``path`` (None / absent passed through), or a ValueError naming the key and the range."""
        value = self.value(path)
        if value is ABSENT:
            return None
        requirement = describe(lo=lo, hi=hi_text or hi, lo_open=lo_open, hi_open=hi_open, integer=integer,
                               none=none, inf=inf, note=note)
        if value is None:
            if none:
                return None
            self.fail(path, requirement, value)
        numeric = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not numeric:
            self.fail(path, requirement, value)
        if isinstance(value, float) and (math.isnan(value) or (math.isinf(value) and not (inf and value > 0))):
            self.fail(path, requirement, value)
        if lo is not None and (value <= lo if lo_open else value < lo):
            self.fail(path, requirement, value)
        if hi is not None and (value >= hi if hi_open else value > hi):
            self.fail(path, requirement, value)
        return value

    def integers(self, path: str, *, lo: int, min_len: int = 1):
        """A list of integers >= ``lo`` with at least ``min_len`` entries (network widths)."""
        value = self.value(path)
        if value is ABSENT:
            return None
        ok = isinstance(value, list) and len(value) >= min_len and all(
            isinstance(v, int) and not isinstance(v, bool) and v >= lo for v in value)
        if not ok:
            self.fail(path, f"a list of at least {min_len} integer(s) >= {lo}", value)
        return value

    def seed(self, path: str, *, none: bool = False):
        return self.number(path, lo=0, hi=SEED_MAX, integer=True, none=none, hi_text="2**63 - 1")

    def warn(self, path: str, message: str) -> None:
        self._log.warning("%s: %s", self.key(path), message)

    def fields(self, schema, prefix: str) -> None:
        """Every field of the dataclass ``schema`` whose metadata holds ``range`` (the keyword arguments of
        :meth:`number`, see :func:`rng`) checked at ``<prefix>.<field>``, in field order."""
        for f in dataclasses.fields(schema):
            spec = f.metadata.get("range")
            if spec is not None:
                self.number(f"{prefix}.{f.name}", **spec)


def rng(**spec) -> dict:
    """Field metadata of a range, ``field(default=..., metadata=rng(lo=0, hi=1))``: the keyword arguments of
    :meth:`Checks.number` (lo, hi, lo_open, hi_open, integer, none, inf, note), read by :meth:`Checks.fields`."""
    return {"range": spec}
