"""A strict reader for TOML tables: every error names the file, the key and what is allowed.

Written by hand rather than with a schema library because gaitd's runtime dependencies
are kept to the five the robot needs, and the messages must speak a robot builder's terms
("joints[3].lower"), which a generic validator's messages do not.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from firmware_host.description.suggest import did_you_mean, toml_value

T = TypeVar("T")


class ConfigError(ValueError):
    """A robot description is invalid. ``str()`` names file, key and the allowed values."""

    def __init__(self, file: str, key: str, message: str) -> None:
        self.file = file
        self.key = key
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


_MISSING: Any = object()


class TableReader:
    """Reads one TOML table; ``finish()`` rejects keys nobody asked for (typos)."""

    def __init__(self, data: Mapping[str, Any], file: str, path: str = "") -> None:
        self._data = data
        self._file = file
        self._path = path
        self._seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self._path}.{name}" if self._path else name

    def error(self, name: str, message: str) -> ConfigError:
        return ConfigError(self._file, self.key(name), message)

    def has(self, name: str) -> bool:
        return name in self._data

    def _raw(self, name: str, default: Any) -> Any:
        self._seen.add(name)
        if name in self._data:
            return self._data[name]
        if default is _MISSING:
            raise self.error(name, "required key is missing")
        return default

    def string(
        self, name: str, default: str = _MISSING, choices: Iterable[str] | None = None
    ) -> str:
        value = self._raw(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {toml_value(value)}")
        if choices is not None:
            allowed = list(choices)
            if value not in allowed:
                raise self.error(
                    name,
                    f"{toml_value(value)} is not one of: {', '.join(allowed)}"
                    + did_you_mean(value, allowed, toml_value),
                )
        return value

    def integer(
        self, name: str, default: int = _MISSING, lo: int | None = None, hi: int | None = None
    ) -> int:
        value = self._raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {toml_value(value)}")
        self._check_range(name, value, lo, hi)
        return value

    def number(
        self, name: str, default: float = _MISSING, lo: float | None = None, hi: float | None = None
    ) -> float:
        value = self._raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected a number, got {toml_value(value)}")
        if not math.isfinite(value):
            raise self.error(name, f"expected a finite number, got {toml_value(value)}")
        self._check_range(name, value, lo, hi)
        return float(value)

    def boolean(self, name: str, default: bool = _MISSING) -> bool:
        value = self._raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {toml_value(value)}")
        return value

    def strings(self, name: str, default: list[str] = _MISSING) -> list[str]:
        value = self._raw(name, default)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(name, f"expected a list of strings, got {toml_value(value)}")
        return list(value)

    def numbers(self, name: str, length: int, default: list[float] = _MISSING) -> list[float]:
        value = self._raw(name, default)
        ok = (
            isinstance(value, list)
            and len(value) == length
            and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in value
            )
        )
        if not ok:
            raise self.error(
                name, f"expected a list of {length} finite numbers, got {toml_value(value)}"
            )
        return [float(v) for v in value]

    def table(self, name: str, default: Mapping[str, Any] | None = _MISSING) -> TableReader:
        value = self._raw(name, default)
        if not isinstance(value, Mapping):
            raise self.error(name, f"expected a table, got {toml_value(value)}")
        return TableReader(value, self._file, self.key(name))

    def tables(self, name: str) -> list[TableReader]:
        value = self._raw(name, _MISSING)
        if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value):
            raise self.error(
                name, f"expected an array of tables ([[{name}]]), got {toml_value(value)}"
            )
        if not value:
            raise self.error(name, "must not be empty")
        return [TableReader(v, self._file, f"{self.key(name)}[{i}]") for i, v in enumerate(value)]

    def named_tables(self, name: str) -> dict[str, TableReader]:
        """A table of tables, e.g. ``[buses.bus0]``: name → reader."""
        outer = self.table(name)
        readers = {k: outer.table(k) for k in outer._data}
        outer.finish()
        if not readers:
            raise self.error(name, "must define at least one entry")
        return readers

    def raw(self, name: str, default: Mapping[str, Any]) -> Mapping[str, Any]:
        """A table handed on as it is, to be validated by the code that owns its keys."""
        value = self._raw(name, default)
        if not isinstance(value, Mapping):
            raise self.error(name, f"expected a table, got {toml_value(value)}")
        return value

    def raw_value(self, name: str) -> Any:
        """The value at ``name`` as the file holds it, unchecked (for error messages)."""
        self._seen.add(name)
        return self._data[name]

    def names(self) -> list[str]:
        """Every key this table holds."""
        return list(self._data)

    def scalar(self, name: str) -> str | int | bool:
        """A string, integer or boolean, whichever the file holds."""
        value = self._raw(name, _MISSING)
        if not isinstance(value, str | int | bool):
            raise self.error(
                name, f"expected a string, integer or boolean, got {toml_value(value)}"
            )
        return value

    def finish(self) -> None:
        unknown = sorted(set(self._data) - self._seen)
        if unknown:
            known = sorted(self._seen)
            raise self.error(
                unknown[0],
                f"unknown key; known keys here: {', '.join(known)}"
                + did_you_mean(unknown[0], known, str),
            )

    def _check_range(self, name: str, value: float, lo: float | None, hi: float | None) -> None:
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            bounds = f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
            raise self.error(name, f"{toml_value(value)} is outside the allowed range {bounds}")
