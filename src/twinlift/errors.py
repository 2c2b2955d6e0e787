"""The package's exception and warning types, and the translation of validation errors.

Every bad input surfaces as one :class:`ScenarioError` (a ``ValueError``) whose message names the
field path, the value and what is allowed; the CLI prints that line and exits 2.
"""

from __future__ import annotations

import difflib
from typing import Any

from pydantic import BaseModel, ValidationError


class ScenarioError(ValueError):
    """A scenario (or an override) is invalid. ``field`` holds the dotted path of the culprit."""

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


class InitialStateProjectedWarning(UserWarning):
    """Initial unit vectors were normalised or angular velocities projected (``equations.md`` E28)."""


def _format_loc(loc: tuple[Any, ...]) -> str:
    path = ""
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        else:
            path += ("." if path else "") + str(part)
    return path or "<root>"


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic model classes inside an annotation (through Optional, Union, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in getattr(annotation, "__args__", ()):
        found.extend(_models_in(arg))
    return found


def _allowed_keys(root: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The keys allowed beside the last element of ``loc`` (for 'did you mean' hints)."""
    candidates: list[type[BaseModel]] = [root]
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        owners = [m for m in candidates if part in m.model_fields]
        if owners:
            candidates = _models_in(owners[0].model_fields[part].annotation)
        else:  # a discriminated-union tag: keep the member whose `kind` is that tag
            candidates = [m for m in candidates
                          if "kind" in m.model_fields and m.model_fields["kind"].default == part]
        if not candidates:
            return []
    return sorted(candidates[0].model_fields) if len(candidates) == 1 else []


def scenario_error_from(exc: ValidationError, root: type[BaseModel], prefix: str = "") -> ScenarioError:
    """One readable line from a pydantic ``ValidationError`` (the first error, plus a count)."""
    errors = exc.errors(include_url=False)
    # a misspelt key also leaves its intended key "missing": report the typo, which is the cause
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = tuple(first["loc"])
    path = _format_loc(((prefix,) if prefix else ()) + loc)
    value = first.get("input")
    kind = first["type"]
    if kind == "extra_forbidden":
        allowed = _allowed_keys(root, loc)
        hint = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        message = f"{path}: unknown key"
        if hint:
            message += f" (did you mean '{hint[0]}'?)"
        if allowed:
            message += f"; allowed keys here: {', '.join(allowed)}"
    elif kind == "missing":
        message = f"{path}: required field is missing"
    else:
        reason = first["msg"].removeprefix("Value error, ")
        if isinstance(value, dict):  # a check across several fields of one table
            message = f"{path}: {reason}"
        else:
            message = f"{path} = {value!r}: {reason}"
    if len(errors) > 1:
        message += f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
    return ScenarioError(message, field=path)
