"""Shared pieces of the configuration models: the strict base model, TOML in and out.

Every section is a pydantic model with ``extra="forbid"`` (a misspelt key is an error, not a
silently ignored setting) and every field a ``Field`` with a description and bounds, as in
frigate's ``frigate/config/``. :func:`load_toml` returns the model or raises
:class:`ConfigError`, whose ``problems`` list every bad key as ``(toml path, value, why)``.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo, field_validator

M = TypeVar("M", bound=BaseModel)


LISTEN = re.compile(r"^(?P<host>[^:\s]+|\[[0-9A-Fa-f:]+\]):(?P<port>\d{1,5})$")


def split_listen(address: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[v6]:PORT`` too) → (host, port); ValueError naming the address."""
    match = LISTEN.match(address)
    if match is None or not 0 <= int(match["port"]) <= 65535:
        raise ValueError(f"{address!r} is not HOST:PORT, e.g. 127.0.0.1:8080")
    return match["host"].strip("[]"), int(match["port"])


class Strict(BaseModel):
    """Base of every config section: unknown keys are refused, values validated on set, numbers
    finite (TOML's ``nan`` and ``inf`` are refused by key), and an integer field takes no
    decimal number (``id = 1e3`` is refused, not read as 1000)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _integers_are_integers(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, float) and info.field_name is not None \
                and cls.model_fields[info.field_name].annotation in _INTEGER_TYPES:
            raise ValueError(f"must be an integer, not {value!r}")
        return value


_INTEGER_TYPES = (int, int | None)


class ConfigError(ValueError):
    """A configuration that cannot be used; ``problems`` holds (path, value, message)."""

    def __init__(self, source: str, problems: list[tuple[str, Any, str]]):
        self.source = source
        self.problems = problems
        super().__init__(self.render())

    def render(self) -> str:
        lines = [f"{self.source}: {len(self.problems)} error(s)"]
        for path, value, message in self.problems:
            shown = "" if value is _MISSING else f" = {_show(value)}"
            lines.append(f"  {path}{shown}: {message}")
        return "\n".join(lines)


_MISSING = object()


def _show(value: Any) -> str:
    if isinstance(value, dict):
        return "{…}"
    text = json.dumps(value) if isinstance(value, (str, int, float, bool, list)) else repr(value)
    return text if len(text) <= 60 else text[:57] + "…"


def problems_of(error: ValidationError) -> list[tuple[str, Any, str]]:
    """pydantic errors as (dotted TOML path, offending value, message), unknown keys named."""
    out = []
    for err in error.errors():
        path = ".".join(str(p) for p in err["loc"]) or "(top level)"
        if err["type"] == "extra_forbidden":
            message = "unknown key (misspelt, or not valid in this section)"
        elif err["type"] == "missing":
            out.append((path, _MISSING, "required key is missing"))
            continue
        else:
            message = err["msg"]
        out.append((path, err.get("input", _MISSING), message))
    return out


def validate(model: type[M], data: dict[str, Any], source: str) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(source, problems_of(exc)) from None


def load_toml(model: type[M], path: str | Path) -> M:
    """Read a TOML file into ``model``; any problem raises :class:`ConfigError`."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(str(path), [("(file)", _MISSING, "no such file")]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), [("(file)", _MISSING, f"cannot read: {exc}")]) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(path), [("(syntax)", _MISSING, f"not valid TOML: {exc}")]) from None
    return validate(model, data, str(path))


# --- writing ---------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value!r} to TOML")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def to_toml(data: dict[str, Any], header: str = "") -> str:
    """A nested dict (as ``model_dump`` gives) as TOML: scalars first, then tables."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def emit(table: dict[str, Any], prefix: str) -> None:
        scalars = {k: v for k, v in table.items() if v is not None and not _is_table(v) and not _is_table_list(v)}
        if prefix and (scalars or not table):
            lines.append(f"\n[{prefix}]")
        for key, value in scalars.items():
            lines.append(f"{key} = {_toml_value(value)}")
        for key, value in table.items():
            name = f"{prefix}.{key}" if prefix else key
            if _is_table(value):
                emit(value, name)
            elif _is_table_list(value):
                for item in value:
                    lines.append(f"\n[[{name}]]")
                    for k, v in item.items():
                        if v is not None:
                            lines.append(f"{k} = {_toml_value(v)}")

    emit(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def _is_table(value: Any) -> bool:
    return isinstance(value, dict)


def _is_table_list(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)
