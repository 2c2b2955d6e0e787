"""A small TOML writer for scenarios: inline arrays and the unit of each field as a comment.

``tomli_w`` is correct but puts every array element on its own line; a scenario printed by
``twinlift scenario show`` is where users start their own, so it should read like a config file.
Only the types a scenario holds are supported: tables, strings, booleans, numbers, (nested)
arrays of numbers. The output is parsed back by ``tomllib`` in the tests (round trip).
"""

from __future__ import annotations

import json
import math
from typing import Any

from pydantic import BaseModel


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write a non-finite number to TOML: {v}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")  # TOML forbids raw DEL
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"unsupported TOML value: {v!r}")


def dumps_model(model: BaseModel) -> str:
    """TOML text of a pydantic model (``None`` fields omitted), field descriptions as comments."""
    lines: list[str] = []
    _table(model, [], lines)
    return "\n".join(lines).strip() + "\n"


def _table(model: BaseModel, path: list[str], lines: list[str]) -> None:
    fields = type(model).model_fields
    data = model.model_dump(mode="json", exclude_none=True)
    subtables = []
    own: list[str] = []
    for name in fields:
        if name not in data:
            continue
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            subtables.append((name, value))
            continue
        line = f"{name} = {_value(data[name])}"
        if fields[name].description:
            line += f"  # {fields[name].description}"
        own.append(line)
    if path and own:
        lines.extend(["", f"[{'.'.join(path)}]"])
    lines.extend(own)
    for name, value in subtables:
        _table(value, [*path, name], lines)
