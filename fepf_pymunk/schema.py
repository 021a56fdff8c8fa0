"""Typed, strict reading of TOML tables: every world and parameter file goes through here.

Each accessor names the field in its error (``uav[1].radius``), so a user is told the
file, the field and the reason in one line.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from fepf_pymunk.errors import InputError


def read_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(str(path), "", "file not found") from None
    except IsADirectoryError:
        raise InputError(str(path), "", "is a directory, not a file") from None
    except OSError as exc:
        raise InputError(str(path), "", f"cannot be read ({exc.strerror})") from None
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError(str(path), "", "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), "toml", f"syntax error: {exc}") from None


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


class Table:
    """A view of one TOML table that remembers which keys were read, to reject the rest."""

    def __init__(self, data: Any, path: str, where: str):
        self.path = str(path)
        self.where = where
        if not isinstance(data, dict):
            raise InputError(self.path, where, f"must be a table, got {_kind(data)}")
        self.data = data
        self._seen: set[str] = set()

    def field(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def error(self, key: str, reason: str) -> InputError:
        return InputError(self.path, self.field(key), reason)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self._seen.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(key, "is required")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, positive: bool = False,
               minimum: float | None = None, maximum: float | None = None) -> float:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        return check_number(value, self.path, self.field(key), positive=positive,
                            minimum=minimum, maximum=maximum)

    def integer(self, key: str, default: Any = ..., *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {_kind(value)}")
        if minimum is not None and value < minimum:
            raise self.error(key, f"must be at least {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise self.error(key, f"must be at most {maximum}, got {value}")
        return value

    def string(self, key: str, default: Any = ...) -> str:
        value = self.raw(key, default)
        if value is default and default is not ...:
            return value
        if not isinstance(value, str):
            raise self.error(key, f"must be a string, got {_kind(value)}")
        if not value.strip():
            raise self.error(key, "must not be empty")
        return value

    def vec2(self, key: str, *, positive: bool = False) -> tuple[float, float]:
        return check_vec2(self.raw(key), self.path, self.field(key), positive=positive)

    def points(self, key: str) -> tuple[tuple[float, float], ...]:
        value = self.raw(key)
        if not isinstance(value, list):
            raise self.error(key, f"must be an array of [x, y] points, got {_kind(value)}")
        return tuple(check_vec2(p, self.path, f"{self.field(key)}[{i}]") for i, p in enumerate(value))

    def table(self, key: str) -> "Table":
        return Table(self.raw(key), self.path, self.field(key))

    def tables(self, key: str) -> list["Table"]:
        value = self.raw(key, [])
        if not isinstance(value, list):
            raise self.error(key, f"must be an array of tables ([[{key}]]), got {_kind(value)}")
        return [Table(v, self.path, f"{self.field(key)}[{i}]") for i, v in enumerate(value)]

    def finish(self) -> None:
        """Reject every key that no accessor asked for."""
        for key in self.data:
            if key not in self._seen:
                raise self.error(key, "unknown key")


def check_number(value: Any, path: str, field: str, *, positive: bool = False,
                 minimum: float | None = None, maximum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(path, field, f"must be a number, got {_kind(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(path, field, f"must be finite, got {value}")
    if positive and value <= 0:
        raise InputError(path, field, f"must be > 0, got {value:g}")
    if minimum is not None and value < minimum:
        raise InputError(path, field, f"must be at least {minimum:g}, got {value:g}")
    if maximum is not None and value > maximum:
        raise InputError(path, field, f"must be at most {maximum:g}, got {value:g}")
    return value


def check_vec2(value: Any, path: str, field: str, *, positive: bool = False) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        got = f"{len(value)} elements" if isinstance(value, list) else _kind(value)
        raise InputError(path, field, f"must be a pair [x, y], got {got}")
    return (check_number(value[0], path, f"{field}[0]", positive=positive),
            check_number(value[1], path, f"{field}[1]", positive=positive))
