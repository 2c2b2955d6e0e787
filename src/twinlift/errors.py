"""The package's exception and warning types, and the translation of validation errors.

Every bad input surfaces as one :class:`ScenarioError` (a ``ValueError``) whose message is one
line naming the field path (as written in the TOML file), the value and what is allowed::

    params.m_Q = -0.755: Input should be greater than 0
    solver.integrator = 'rk45': Input should be 'euler', 'rk4-zoh' or 'rk4' (did you mean 'rk4'?)
    params.mQ: unknown key (did you mean 'm_Q'?); allowed keys here: J_Q, J_r, J_r_rule, L_c, L_r,
    g, m_Q, m_r
    reference.position.kind = 'spline': unknown kind; allowed: 'lissajous', 'sines', 'setpoint'

The CLI prints that line and exits 2. The format is documented in ``docs/reliability.md``.
"""

from __future__ import annotations

import difflib
import re
import typing
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pydantic loads with the scenario code, not with the CLI's parser
    from pydantic import BaseModel, ValidationError


class ScenarioError(ValueError):
    """A scenario (or an override) is invalid.

    ``field`` holds the dotted path of the culprit (``"params.m_Q"``, ``"initial.q_r"``,
    ``"reference.position.kind"``), or a pseudo-field in angle brackets for problems that have no
    field: ``"<toml>"`` (malformed TOML), ``"<file>"`` (unreadable file).
    """

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


class TwinliftWarning(UserWarning):
    """Base of the package's warnings: filter or record them all with this class."""


class InitialStateProjectedWarning(TwinliftWarning):
    """Initial unit vectors were normalised or angular velocities projected (E28)."""


class StepSizeWarning(TwinliftWarning):
    """``solver.dt`` exceeds the integrator's stability estimate on the closed loop.

    See :mod:`twinlift.stability`; a run that then stops with a fatal event says so in its
    event message.
    """


class InfeasibleSetupWarning(TwinliftWarning):
    """The vehicle cannot produce what the set-up needs at rest (e.g. its thrust limit is below
    the hover share of each quadrotor); see :mod:`twinlift.feasibility`."""


#: the longest value representation put in a message (longer ones are shortened with "...")
MAX_VALUE_CHARS = 80


def _format_loc(loc: tuple[Any, ...] | list[Any]) -> str:
    path = ""
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        else:
            path += ("." if path else "") + str(part)
    return path or "<root>"


def _format_value(value: Any) -> str:
    text = repr(value)
    if len(text) > MAX_VALUE_CHARS:
        text = text[: MAX_VALUE_CHARS - 3] + "..."
    return text


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic model classes inside an annotation (through Optional, Union, Annotated)."""
    from pydantic import BaseModel

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in getattr(annotation, "__args__", ()):
        found.extend(_models_in(arg))
    return found


def _kind_tag(model: type[BaseModel]) -> Any:
    field = model.model_fields.get("kind")
    return None if field is None else field.default


class _Location:
    """A pydantic error location resolved against the model tree.

    ``parts`` is the path as the user wrote it: the tags pydantic inserts for a discriminated
    union (``reference.position.lissajous.amplitude``) are removed. ``owners`` are the model
    classes that may own the last key (for "did you mean" hints); ``annotation`` is the type
    annotation of the last key when it is known.
    """

    def __init__(self, root: type[BaseModel], loc: tuple[Any, ...]):
        self.parts: list[Any] = []
        self.owners: list[type[BaseModel]] = [root]
        self.annotation: Any = None
        candidates: list[type[BaseModel]] = [root]
        annotation: Any = root
        for part in loc:
            if isinstance(part, int):
                self.parts.append(part)
                annotation = _element_annotation(annotation, part)
                candidates = _models_in(annotation) if annotation is not None else []
                continue
            owners = [m for m in candidates if part in m.model_fields]
            if owners:
                self.owners = candidates
                self.parts.append(part)
                annotation = owners[0].model_fields[part].annotation
                candidates = _models_in(annotation)
                continue
            tagged = [m for m in candidates if _kind_tag(m) == part]
            if len(candidates) > 1 and tagged:  # a union tag: not part of the user's path
                candidates = tagged
                annotation = tagged[0]
                continue
            self.owners = candidates
            self.parts.append(part)
            annotation = None
            candidates = []
        self.annotation = annotation

    @property
    def path(self) -> str:
        return _format_loc(self.parts)

    def allowed_keys(self) -> list[str]:
        return sorted(self.owners[0].model_fields) if len(self.owners) == 1 else []


def _strip_annotated(annotation: Any) -> Any:
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation


def _element_annotation(annotation: Any, index: int) -> Any:
    """The annotation of element ``index`` of a tuple/list annotation (None when unknown)."""
    annotation = _strip_annotated(annotation)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is tuple and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        return args[index] if index < len(args) else None
    if origin is list and args:
        return args[0]
    return None


def _describe_array(annotation: Any) -> str | None:
    """'an array of 3 numbers', 'a 3×3 array of numbers (3 rows of 3)', ... or None."""
    annotation = _strip_annotated(annotation)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is tuple and args and Ellipsis not in args:
        inner = _strip_annotated(args[0])
        if typing.get_origin(inner) is tuple:
            cols = len(typing.get_args(inner))
            return f"a {len(args)}×{cols} array of numbers ({len(args)} rows of {cols})"
        return f"an array of {len(args)} numbers"
    if origin is list and args:
        inner = _describe_array(args[0])
        return f"an array whose elements are each {inner}" if inner else "an array"
    return None


def _field_reason(where: _Location) -> str:
    """The ``reason`` a field declares for its admissible range (``json_schema_extra``)."""
    name = where.parts[-1] if where.parts else None
    owners = [m for m in where.owners if isinstance(name, str) and name in m.model_fields]
    if not owners:
        return ""
    extra = owners[0].model_fields[name].json_schema_extra
    return str(extra.get("reason", "")) if isinstance(extra, dict) else ""


_QUOTED = re.compile(r"'([^']*)'")


def did_you_mean(word: Any, allowed: list[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest allowed word (case and spaces ignored), or ''."""
    folded = {a.lower(): a for a in allowed}
    key = str(word).strip().lower()
    hint = difflib.get_close_matches(key, list(folded), n=1)
    return f" (did you mean '{folded[hint[0]]}'?)" if hint else ""


def _message(error: dict[str, Any], where: _Location) -> tuple[str, str]:
    """``(field path, message)`` of one pydantic error."""
    kind = error["type"]
    value = error.get("input")
    ctx = error.get("ctx") or {}
    path = where.path
    shown = _format_value(value)
    got = "None" if value is None else type(value).__name__
    if kind == "extra_forbidden":
        allowed = where.allowed_keys()
        message = f"{path}: unknown key" + did_you_mean(where.parts[-1], allowed)
        if allowed:
            message += f"; allowed keys here: {', '.join(allowed)}"
        return path, message
    if kind == "missing":
        if where.parts and isinstance(where.parts[-1], int) and isinstance(value, list | tuple):
            # a fixed-length array given too few elements: name the array, not the element
            parent = _format_loc(where.parts[:-1])
            return parent, (f"{parent} = {shown}: too few elements ({len(value)} given); "
                            f"element [{where.parts[-1]}] is missing")
        return path, f"{path}: required field is missing"
    if kind == "union_tag_invalid":
        tags = _QUOTED.findall(str(ctx.get("expected_tags", "")))
        tag = ctx.get("tag")
        return f"{path}.kind", (f"{path}.kind = {tag!r}: unknown kind{did_you_mean(tag, tags)}; "
                                f"allowed: {ctx.get('expected_tags', '')}")
    if kind == "union_tag_not_found":
        tags = sorted(str(_kind_tag(m)) for m in _models_in(where.annotation) if _kind_tag(m))
        allowed = f"; allowed: {', '.join(repr(t) for t in tags)}" if tags else ""
        return f"{path}.kind", (f"{path}.kind: required field is missing (it selects the kind of "
                                f"{path.rsplit('.', 1)[-1]}){allowed}")
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return path, (f"{path} = {shown}: must be a table of keys (a [section] or an inline "
                      f"{{...}} in TOML), got {got}")
    if kind in ("tuple_type", "list_type"):
        what = _describe_array(where.annotation) or "an array"
        return path, f"{path} = {shown}: must be {what}, got {got}"
    if kind == "too_long":
        what = _describe_array(where.annotation) or "an array"
        return path, (f"{path} = {shown}: too many elements ({ctx.get('actual_length', '?')} "
                      f"given); must be {what}")
    if kind == "literal_error":
        allowed = _QUOTED.findall(str(ctx.get("expected", "")))
        return path, f"{path} = {shown}: {error['msg']}" + did_you_mean(value, allowed)
    if kind in ("float_type", "int_type", "string_type", "bool_type"):
        return path, f"{path} = {shown}: {error['msg']}, got {got}"
    if kind == "finite_number":
        return path, f"{path} = {shown}: {error['msg']} (NaN and ±inf are not allowed)"
    reason = str(error["msg"]).removeprefix("Value error, ")
    why = _field_reason(where)
    if why and kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        reason += f"; {why}"
    if isinstance(value, dict):  # a check across several fields of one table
        # the validator's message starts with "<field> = ...": that field is the culprit
        named = _named_field(where, reason)
        if path == "<root>":  # a rule across tables: its message names its own fields
            return named or "<root>", reason if named else f"scenario: {reason}"
        return named or path, f"{path}: {reason}"
    return path, f"{path} = {shown}: {reason}"


_LEADING_PATH = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*) = ")


def _named_field(where: _Location, reason: str) -> str | None:
    """The full path of the field a cross-field validator names first (``"dt = ..."``), if any.

    A model-level validator of table ``solver`` that raises ``"dt = 0.1 must not exceed ..."``
    is about ``solver.dt``; one of the root that raises ``"disturbance.cable_1.hold = ..."`` is
    about that path. The first name must be a field of the table, else None.
    """
    found = _LEADING_PATH.match(reason)
    models = _models_in(where.annotation)
    if not found or len(models) != 1:
        return None
    first = re.split(r"[.\[]", found.group(1), maxsplit=1)[0]
    if first not in models[0].model_fields:
        return None
    return found.group(1) if where.path == "<root>" else f"{where.path}.{found.group(1)}"


def malformed_toml(source: str, text: str, exc: Exception) -> ScenarioError:
    """The :class:`ScenarioError` of a ``tomllib.TOMLDecodeError``, quoting the offending line.

    ``tomllib`` reports ``... (at line 7, column 10)``; the line itself (shortened) is appended
    so that the one-line message shows what to fix.
    """
    message = f"{source}: malformed TOML: {exc}"
    found = re.search(r"at line (\d+)", str(exc))
    lines = text.splitlines()
    if found and 1 <= int(found.group(1)) <= len(lines):
        line = lines[int(found.group(1)) - 1].strip()
        message += f": {_format_value(line)}"
    return ScenarioError(message, field="<toml>")


def scenario_error_from(exc: ValidationError, root: type[BaseModel],
                        prefix: str = "") -> ScenarioError:
    """One readable line from a pydantic ``ValidationError`` (the first error, plus a count)."""
    errors = exc.errors(include_url=False)
    # a misspelt key also leaves its intended key "missing": report the typo, which is the cause
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    where = _Location(root, tuple(first["loc"]))
    path, message = _message(first, where)
    if prefix:
        path = f"{prefix}.{path}" if path != "<root>" else prefix
        message = f"{prefix}.{message}" if not message.startswith("<root>") else \
            prefix + message.removeprefix("<root>")
    if len(errors) > 1:
        message += f" (and {len(errors) - 1} more error{'s' if len(errors) > 2 else ''})"
    # one line, whatever a validator wrote
    message = " ".join(message.split("\n"))
    return ScenarioError(message, field=path)
