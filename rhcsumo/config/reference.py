"""The scenario reference (``docs/scenario-reference.md``), rendered from the config models.

:func:`render` walks :class:`~rhcsumo.config.scenario.Scenario` and every model it holds (each
section, each demand kind, each dispatcher kind) and writes one Markdown table per model: key,
type, default, constraints (bounds, lengths, patterns, allowed values) and the field's
description, under the model's docstring. It reads nothing but the models, so the page cannot
drift from them; ``tests/config/test_reference.py`` checks that the committed page is what
:func:`render` gives. Regenerate it with::

    .venv/bin/python -m rhcsumo.config.reference > docs/scenario-reference.md
"""

from __future__ import annotations

import inspect
import os
import re
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, BeforeValidator
from pydantic.fields import FieldInfo

from rhcsumo.config.base import PROJECT_ROOT, _check_date, _resolve_path
from rhcsumo.config.scenario import HistoryScenario, Scenario

COMMAND = ".venv/bin/python -m rhcsumo.config.reference > docs/scenario-reference.md"

# Defaults computed from the machine (absolute paths): what each is relative to, so that the page
# is the same on every machine. A new default of this sort must be added here (render says so).
PATH_DEFAULT_BASES: dict[tuple[str, str], str] = {
    ("HistoryConfig", "traces"): "project",
    ("HistoryConfig", "cache_dir"): "project",
    ("OutputConfig", "folder"): "current",
}
_BASE_TEXT = {"project": "the project folder", "current": "the current folder"}


@dataclass(frozen=True)
class Section:
    """One model of the scenario, at the key path where it appears."""

    key: str  # e.g. "network.generator", "dispatchers"
    model: type[BaseModel]
    kind: str | None = None  # a union member's ``kind`` value(s), e.g. "`rhc` or `rhc-robust`"
    level: int = 2  # Markdown heading level


# ----------------------------------------------------------------------------- annotations


def _strip(annotation: Any) -> tuple[Any, list[Any]]:
    """The type inside ``Annotated[...]`` layers and the metadata found on the way."""
    metadata: list[Any] = []
    while typing.get_origin(annotation) is Annotated:
        args = typing.get_args(annotation)
        annotation, metadata = args[0], [*metadata, *args[1:]]
    return annotation, metadata


def _union_args(annotation: Any) -> tuple[Any, ...] | None:
    origin = typing.get_origin(annotation)
    if origin is typing.Union or origin is types.UnionType:
        return typing.get_args(annotation)
    return None


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The models an annotation holds (through Annotated, unions and lists), in order."""
    inner, _ = _strip(annotation)
    if isinstance(inner, type) and issubclass(inner, BaseModel):
        return [inner]
    found: list[type[BaseModel]] = []
    for arg in typing.get_args(inner):
        for model in _models_in(arg):
            if model not in found:
                found.append(model)
    return found


def _is_list(annotation: Any) -> bool:
    inner, _ = _strip(annotation)
    return typing.get_origin(inner) is list


def _validator_funcs(metadata: list[Any]) -> list[Any]:
    return [m.func for m in metadata if isinstance(m, BeforeValidator | AfterValidator)]


def _type_text(annotation: Any, metadata: list[Any] | None = None, in_union: bool = False) -> str:
    """A reader's name for a type: number, integer, path, list of ..., `auto` or path, ..."""
    inner, found = _strip(annotation)
    funcs = _validator_funcs([*(metadata or []), *found])
    if _check_date in funcs:
        return "date YYYY-MM-DD"
    if _resolve_path in funcs or inner is Path:
        return "path"
    union = _union_args(inner)
    if union is not None:
        parts = [_type_text(arg, in_union=True) for arg in union if arg is not type(None)]
        text = " or ".join(dict.fromkeys(parts))
        return f"{text} or null" if type(None) in union else text
    if typing.get_origin(inner) is Literal:
        values = typing.get_args(inner)
        if in_union:  # special values beside another type: `auto` or path
            return " or ".join(f"`{_value_text(v)}`" for v in values)
        return " or ".join(dict.fromkeys(_type_text(type(v)) for v in values))
    if typing.get_origin(inner) is list:
        (item,) = typing.get_args(inner) or (Any,)
        return f"list of {_type_text(item)}"
    if typing.get_origin(inner) is dict or inner is dict:
        return "mapping"
    if isinstance(inner, type) and issubclass(inner, BaseModel):
        return "section"
    names = {bool: "boolean", int: "integer", float: "number", str: "text"}
    if inner is Any:
        return "any"
    return names.get(inner, getattr(inner, "__name__", str(inner)))


def _bounds(metadata: list[Any]) -> list[str]:
    """Bounds, lengths and patterns in the metadata of a field or a list item."""
    out: list[str] = []
    lengths: dict[str, int] = {}
    for m in metadata:
        if isinstance(m, FieldInfo):  # Annotated[int, Field(ge=1)] inside a list
            out += _bounds(m.metadata)
            continue
        # annotated_types' Ge, Gt, Le, Lt, MinLen, MaxLen and pydantic's pattern, by attribute
        for attr, op in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
            if getattr(m, attr, None) is not None:
                out.append(f"{op} {_value_text(getattr(m, attr))}")
        for attr, end in (("min_length", "min"), ("max_length", "max")):
            if getattr(m, attr, None) is not None:
                lengths[end] = getattr(m, attr)
        if getattr(m, "pattern", None) is not None:
            out.append(f"matches `{m.pattern}`")
    if lengths:
        low, high = lengths.get("min"), lengths.get("max")
        if low is not None and low == high:
            out.append(f"length {low}")
        else:
            out += [f"length >= {low}"] if low is not None else []
            out += [f"length <= {high}"] if high is not None else []
    return out


def _item_bounds(annotation: Any) -> list[str]:
    """Bounds on the items of the lists in an annotation (``each >= 1``)."""
    inner, _ = _strip(annotation)
    union = _union_args(inner)
    if union is not None:
        return [b for arg in union for b in _item_bounds(arg)]
    if typing.get_origin(inner) is list:
        (item,) = typing.get_args(inner) or (Any,)
        _, item_meta = _strip(item)
        return [f"each {b}" for b in _bounds(item_meta)]
    return []


def _literals(annotation: Any) -> list[Any]:
    """The allowed values of a field that is a ``Literal`` (not one inside a union)."""
    inner, _ = _strip(annotation)
    return list(typing.get_args(inner)) if typing.get_origin(inner) is Literal else []


# ----------------------------------------------------------------------------- values


def _value_text(value: Any) -> str:
    """A value as it would be written in YAML."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_value_text(v)}" for k, v in value.items()) + "}"
    return str(value)


def _default_text(model: type[BaseModel], name: str, field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    factory = field.default_factory
    value = field.default if factory is None else factory()  # type: ignore[call-arg]
    if isinstance(value, BaseModel):
        return "the section's defaults"
    if isinstance(value, Path) and value.is_absolute():
        base = PATH_DEFAULT_BASES.get((model.__name__, name))
        if base is None:
            raise ValueError(
                f"{model.__name__}.{name}: the default {value} depends on the machine; add it to "
                "rhcsumo.config.reference.PATH_DEFAULT_BASES"
            )
        start = PROJECT_ROOT if base == "project" else Path.cwd()
        return f"`{Path(os.path.relpath(value, start)).as_posix()}` in {_BASE_TEXT[base]}"
    return f"`{_value_text(value)}`"


# ----------------------------------------------------------------------------- text


def _markdown(doc: str) -> str:
    """A docstring in Markdown: ``code`` -> `code`, :class:`~a.b.C` -> `C`."""
    doc = re.sub(r":(?:class|mod|func|data|meth|attr):`~?([^`]+)`", _role, doc)
    return doc.replace("``", "`")


def _role(match: re.Match[str]) -> str:
    target = match.group(1)
    return f"`{target.rsplit('.', 1)[-1]}`" if match.group(0).count("~") else f"`{target}`"


def _own_doc(model: type[BaseModel]) -> str:
    """The model's own docstring (not an inherited one), in Markdown."""
    doc = model.__dict__.get("__doc__")
    return _markdown(inspect.cleandoc(doc)) if doc else ""


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _kind_of(model: type[BaseModel]) -> str | None:
    field = model.model_fields.get("kind")
    if field is None:
        return None
    values = _literals(field.annotation)
    return " or ".join(f"`{v}`" for v in values) if values else None


# ----------------------------------------------------------------------------- the walk


def sections() -> list[Section]:
    """Every model of a scenario below the top level, in the order of the scenario's fields."""
    out: list[Section] = []

    def walk(model: type[BaseModel], prefix: str, level: int) -> None:
        for name, field in model.model_fields.items():
            key = f"{prefix}{field.alias or name}"
            members = _models_in(field.annotation)
            union = len(members) > 1
            for member in members:
                out.append(Section(key, member, _kind_of(member) if union else None, level))
                walk(member, f"{key}.", level + 1)

    walk(Scenario, "", 2)
    return out


def _field_rows(model: type[BaseModel], prefix: str = "") -> Iterator[str]:
    """The table of a model's fields; ``prefix`` is the key path of the model (``network.``).
    The description column is there when a field has a description."""
    described = any(field.description for field in model.model_fields.values())
    columns = ["key", "type", "default", "constraints", *(["description"] if described else [])]
    yield "| " + " | ".join(columns) + " |"
    yield "|" + "---|" * len(columns)
    for name, field in model.model_fields.items():
        key = field.alias or name
        members = _models_in(field.annotation)
        if members:
            what = "list of sections" if _is_list(field.annotation) else "section"
            kinds = " (by `kind`)" if len(members) > 1 else ""
            path = f"{prefix}{key}"
            type_text = f"{what}{kinds}, see [`{path}`](#{_anchor(path)})"
        else:
            type_text = _type_text(field.annotation, field.metadata)
        limits = _bounds(field.metadata) + _item_bounds(field.annotation)
        literals = [f"`{_value_text(v)}`" for v in _literals(field.annotation)]
        if len(literals) == 1:
            limits.append(f"must be {literals[0]}")
        elif literals:
            limits.append("one of " + ", ".join(literals))
        cells = [
            f"`{key}`",
            type_text,
            _default_text(model, name, field),
            ", ".join(limits),
            *([field.description or ""] if described else []),
        ]
        yield "| " + " | ".join(_cell(c) for c in cells) + " |"


def _anchor(key: str) -> str:
    """GitHub's anchor of a heading made only of ``key`` in backticks."""
    return re.sub(r"[^a-z0-9_-]", "", key.lower().replace(" ", "-"))


def _strictness() -> str:
    config = Scenario.model_config
    notes = []
    if config.get("extra") == "forbid":
        notes.append("an unknown key is an error that lists the allowed ones")
    if config.get("strict"):
        notes.append(
            'types are strict: quoted text is not taken for a number or a boolean (`"3"`, '
            '`"true"`), nor a number for text; an integer is taken for a number'
        )
    if config.get("allow_inf_nan") is False:
        notes.append("`.inf` and `.nan` are not numbers here")
    return "; ".join(notes)


def render() -> str:
    """The scenario reference as Markdown (``docs/scenario-reference.md``)."""
    learn = ", ".join(f"`{k}`" for k in HistoryScenario.model_fields)
    lines = [
        "# Scenario reference",
        "",
        "<!-- Generated from the config models by rhcsumo/config/reference.py; do not edit.",
        f"     Regenerate: {COMMAND} -->",
        "",
        "A scenario is one YAML file, validated once into a frozen model "
        "(`rhcsumo.config.scenario.Scenario`). Paths are relative to the scenario file; "
        f"{_strictness()}. Overrides (`--set KEY.PATH=VALUE`) and sweep axes use the key paths "
        "below (a dispatcher by its `name`, else its `kind`: `dispatchers.rhc.beta_per_km`) "
        "and are validated the same way. Each section's text is its model's docstring; checks "
        "that span keys or sections (the model validators in `rhcsumo/config/`) are not "
        "listed in the tables, and their errors say what to change.",
        "",
        f"A scenario for `learn-demand` needs only {learn} "
        "(`rhcsumo.config.scenario.HistoryScenario`).",
        "",
        "## The top level",
        "",
        *_field_rows(Scenario),
    ]
    done_headings: set[str] = set()
    for section in sections():
        heading = "#" * min(section.level, 4)
        if section.kind is not None:
            if section.key not in done_headings:  # the union's own heading, then one per kind
                done_headings.add(section.key)
                lines += ["", f"{heading} `{section.key}`", "", "One of these, chosen by `kind`."]
            sub = "#" * min(section.level + 1, 4)
            title = f"{sub} `{section.key}` with kind {section.kind}"
        else:
            title = f"{heading} `{section.key}`"
        lines += ["", title, "", f"Model: `{section.model.__name__}`.", ""]
        doc = _own_doc(section.model)
        if doc:
            lines += [doc, ""]
        lines += list(_field_rows(section.model, f"{section.key}."))
    from rhcsumo.config.replay import ReplayScenario, ReplaySection

    lines += [
        "",
        "## A replay scenario",
        "",
        "Model: `ReplayScenario` (`rhcsumo.config.replay`), read by `python -m rhcsumo replay` "
        "(docs/paper-replay.md): the sections of `learn-demand`, `replay` and `dispatchers` "
        "(`historical`, `nearest` and the four RHC kinds, with `alpha_deg` and `beta_per_deg`; "
        "`alpha_m` and `beta_per_km` are refused).",
        "",
        *_field_rows(ReplayScenario),
        "",
        "### `replay`",
        "",
        f"Model: `{ReplaySection.__name__}`.",
        "",
        _own_doc(ReplaySection),
        "",
        *_field_rows(ReplaySection, "replay."),
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(render(), end="")
