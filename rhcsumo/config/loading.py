"""The scenario: one typed, validated, frozen model loaded from YAML.

Every user mistake becomes a one-line :class:`~rhcsumo.errors.ConfigError` that names the file,
the key path and what was expected, for example::

    scenarios/x.yaml: simulation.end_s: must be greater than 0 (got -5)

Paths inside a scenario are relative to the scenario file. Command-line overrides
(``--set dispatch.period_s=300``) are applied to the raw mapping and validated the same way.
"""

from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    BaseModel,
    ValidationError,
)

from rhcsumo.config.dispatchers import RENAMED_KINDS, DispatcherConfig
from rhcsumo.config.scenario import HistoryScenario, Scenario
from rhcsumo.config.sections import DemandConfig
from rhcsumo.config.yaml_files import (
    MAX_YAML_CHARACTERS,
    MAX_YAML_VALUES,
    load_yaml_text,
    read_yaml,
    yaml_problem,
)
from rhcsumo.errors import ConfigError, clip

# names other modules import from here
__all__ = [
    "MAX_YAML_CHARACTERS",
    "MAX_YAML_VALUES",
    "load_scenario",
    "load_yaml_text",
    "read_yaml",
    "validate_scenario",
]

# ----------------------------------------------------------------------------- loading


def _loc_str(loc: tuple[Any, ...]) -> str:
    parts: list[str] = []
    for item in loc:
        if isinstance(item, int):
            parts.append(f"[{item}]")
        elif item in _TAGGED or _TYPE_TAG.match(str(item)):
            continue  # union tags, member types and validator names, not user keys
        else:
            key = str(item)
            key = key if key.isprintable() else repr(key)  # a key with a newline stays one line
            parts.append(("." if parts else "") + clip(key, 60, quote=False))
    return "".join(parts) or "(top level)"


# How pydantic names the member of a union a value failed (``float``, ``list[...]``,
# ``function-after[...]``): not a key the user wrote.
_TYPE_TAG = re.compile(
    r"^(float|int|str|bool|none|list\[.*\]|dict\[.*\]|literal\[.*\]|function-.*|"
    r"constrained-.*|lax-or-strict.*|json-or-python.*|is-instance\[.*\]|tagged-union.*)$"
)
# At most this many problems on the line; the rest are counted.
MAX_PROBLEMS = 5


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """The field names of the model that holds the unknown key at ``loc``."""
    current: Any = model
    for item in loc[:-1]:
        if isinstance(item, int):
            continue
        if item in _TAGGED:
            current = _TAGGED[item]
            continue
        model_cls = _unwrap(current)
        if model_cls is None or item not in model_cls.model_fields:
            return None
        current = model_cls.model_fields[item].annotation
    model_cls = _unwrap(current)
    return list(model_cls.model_fields) if model_cls is not None else None


def _unwrap(annotation: Any) -> type[BaseModel] | None:
    """The one model class inside an annotation (through Optional, list, Annotated), or None."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    found = {m for arg in typing.get_args(annotation) if (m := _unwrap(arg)) is not None}
    return found.pop() if len(found) == 1 else None


def _kinds(union: Any) -> dict[str, type[BaseModel]]:
    """Kind -> model of a discriminated union of configs (one place to add a kind)."""
    out = {}
    for arg in typing.get_args(typing.get_args(union)[0]):
        cls = _unwrap(arg)
        for kind in typing.get_args(cls.model_fields["kind"].annotation):
            out[kind] = cls
    return out


_DISPATCHER_KINDS = _kinds(DispatcherConfig)
_DEMAND_KINDS = _kinds(DemandConfig)
# Union tags appear in error locations; they are not user keys.
_TAGGED: dict[str, type[BaseModel]] = {**_DISPATCHER_KINDS, **_DEMAND_KINDS}


_MESSAGE_REWRITES = [
    (re.compile(r"^Input should be greater than or equal to (.+)$"), r"must be >= \1"),
    (re.compile(r"^Input should be greater than (.+)$"), r"must be greater than \1"),
    (re.compile(r"^Input should be less than or equal to (.+)$"), r"must be <= \1"),
    (re.compile(r"^Input should be less than (.+)$"), r"must be less than \1"),
    (re.compile(r"^Value error, "), ""),
]


def _describe(error: dict[str, Any], model: type[BaseModel] | None = None) -> str:
    model = model or Scenario
    loc = tuple(error["loc"])
    where = _loc_str(loc)
    kind = error["type"]
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, loc)
        hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        return f"{where}: unknown key{hint}"
    if kind == "union_tag_invalid":
        tag = error.get("ctx", {}).get("tag", error.get("input"))
        what, kinds = (
            ("demand", _DEMAND_KINDS) if where == "demand" else ("dispatcher", _DISPATCHER_KINDS)
        )
        current = ", ".join(k for k in kinds if k not in RENAMED_KINDS)
        return f"{where}: unknown {what} kind {clip(tag)}; choose one of: {current}"
    if kind == "missing":
        return f"{where}: required key is missing"
    message = str(error["msg"])
    if kind == "string_pattern_mismatch" and "A-Za-z0-9_.-" in str(error.get("ctx", {})):
        message = "must be a folder name of letters, digits and _ . - (not only dots)"
    for pattern, replacement in _MESSAGE_REWRITES:
        message = pattern.sub(replacement, message)
    got = error.get("input")
    shown = "" if kind.startswith("value_error") or isinstance(got, dict) else f" (got {clip(got)})"
    if kind == "bool_type" and isinstance(got, str):
        shown += "; write true or false"
    elif kind in ("float_type", "int_type") and isinstance(got, str) and _looks_numeric(got):
        shown += "; a number in quotes is text: remove the quotes"
    elif kind in ("float_type", "int_type") and isinstance(got, str) and ":" in got:
        shown += "; give seconds as a number (17:00 is 61200)"
    elif kind == "int_type" and isinstance(got, float) and got.is_integer() and abs(got) < 1e18:
        shown += f"; a whole number is written without a dot or exponent: {int(got)}"
    if where == "(top level)":
        return f"{message}{shown}"
    return f"{where}: {message}{shown}"


def format_validation_error(
    source: str, exc: ValidationError, model: type[BaseModel] | None = None
) -> str:
    """One line: the source, then each problem as ``key.path: what was expected``."""
    seen: list[str] = []
    for error in exc.errors(include_url=False):
        text = _describe(dict(error), model or Scenario)
        if text not in seen:
            seen.append(text)
    more = len(seen) - MAX_PROBLEMS
    text = f"{source}: " + "; ".join(seen[:MAX_PROBLEMS])
    if more > 0:
        text += f"; and {more} more problem{'s' if more > 1 else ''}"
    return " ".join(text.splitlines())  # values quoted in a message may hold line breaks


def parse_override(text: str) -> tuple[list[str | int], Any]:
    """Split ``a.b.0.c=VALUE`` into its key path and a YAML-parsed value."""
    if "=" not in text:
        raise ConfigError(
            f"--set {clip(text)}: expected KEY.PATH=VALUE, for example dispatch.period_s=300"
        )
    key, raw = text.split("=", 1)
    path = parse_key_path(key, f"--set {clip(text)}")
    try:
        value = load_yaml_text(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        problem = yaml_problem(exc, raw)
        raise ConfigError(f"--set {clip(text)}: the value is not valid YAML {problem}") from None
    return path, value


def parse_key_path(key: str, source: str) -> list[str | int]:
    """``a.b.0.c`` as its parts (digits as list indices); ``source`` starts the error."""
    if not isinstance(key, str):
        raise ConfigError(f"{source}: a key path is text such as fleet.size (got {clip(key)})")
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"{source}: empty key in the path {clip(key)}")
    if "=" in key:
        raise ConfigError(f"{source}: a key path has no '=' (got {clip(key)})")
    return [int(p) if p.isascii() and p.isdigit() else p for p in key.split(".")]


def check_overrides(overrides: list[str] | tuple[str, ...]) -> None:
    """ConfigError when two overrides set one key (the last would win silently); the options
    ``--replications``, ``--dates`` and ``--baseline`` are overrides of theirs too."""
    seen: dict[tuple[str | int, ...], str] = {}
    for text in overrides:
        path = tuple(parse_override(text)[0])
        if path in seen:
            raise ConfigError(
                f"{clip(seen[path])} and {clip(text)} set the same key (from --set, or "
                "--replications, --dates, --baseline); give it once"
            )
        seen[path] = text


def apply_override(data: dict[str, Any], text: str) -> dict[str, Any]:
    """Return a copy of the raw scenario mapping with one ``--set`` override applied."""
    path, value = parse_override(text)
    return set_value(data, path, value, f"--set {clip(text)}")


def _item_label(item: Any) -> str | None:
    """A dispatcher entry's label in a raw mapping: its name, else its kind (a renamed kind by
    its new name, as validation will give it)."""
    if isinstance(item, dict):
        kind = item.get("kind")
        if isinstance(kind, str):
            kind = RENAMED_KINDS.get(kind, kind)
        label = item.get("name") or kind
        return str(label) if label is not None else None
    return None


def _list_item(node: list[Any], part: str | int, where: str, parent: Any, source: str) -> int:
    """The index of ``part`` in a list: a dispatcher by its label (``dispatchers.rhc``), or by
    position where that is unambiguous (any list but ``dispatchers``, or a single dispatcher)."""
    by_label = parent == "dispatchers"
    labels = [_item_label(item) for item in node] if by_label else []
    if isinstance(part, int) and not (by_label and len(node) > 1 and str(part) not in labels):
        if not 0 <= part < len(node):
            raise ConfigError(f"{source}: {where} is not an index of a list of {len(node)}")
        return part
    if by_label:
        found = [i for i, label in enumerate(labels) if label == str(part)]
        if len(found) == 1:
            return found[0]
        known = ", ".join(str(label) for label in labels)
        renamed = RENAMED_KINDS.get(str(part))
        if renamed is not None and renamed in labels:
            raise ConfigError(
                f"{source}: {where}: no dispatcher named {clip(part)}: kind {part} was renamed "
                f"{renamed}, name it dispatchers.{renamed} (have: {known})"
            )
        if isinstance(part, int):
            raise ConfigError(
                f"{source}: {where} names a dispatcher by its position, which changes when the "
                f"list is reordered; name it instead (one of: {known}), e.g. "
                f"dispatchers.{labels[part] if 0 <= part < len(labels) else labels[0]}"
            )
        raise ConfigError(f"{source}: {where}: no dispatcher named {clip(part)} (have: {known})")
    raise ConfigError(f"{source}: {where} is not an index of a list of {len(node)}")


def set_value(
    data: dict[str, Any], path: list[str | int], value: Any, source: str
) -> dict[str, Any]:
    """A copy of a raw scenario mapping with ``value`` at the key path (dict keys, list
    indices, and dispatchers by name: ``dispatchers.rhc.beta_per_km``); errors start with
    ``source`` (the override or sweep axis that asked)."""
    import copy

    result = copy.deepcopy(data)
    node: Any = result
    parent: Any = None
    for depth, part in enumerate(path):
        where = ".".join(str(p) for p in path[: depth + 1])
        last = depth == len(path) - 1
        if isinstance(node, list):
            index = _list_item(node, part, where, parent, source)
            if last:
                node[index] = value
            else:
                node = node[index]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        elif last:
            raise ConfigError(f"{source}: cannot set a key inside a value")
        else:
            raise ConfigError(f"{source}: {where} is not a section")
        parent = part
    return result


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_file_kind(data: dict[str, Any], source: str, wanted: str) -> None:
    """ConfigError when a file of another kind is given to a command: a sweep file (``base``
    and ``axes``), a trace replay scenario (``replay``) or a road scenario."""
    if "levers" in data and "fit_dates" in data and wanted != "calibration":
        raise ConfigError(
            f"{source}: this is a calibration file (base, fit_dates, levers); run it with "
            "python -m rhcsumo calibrate"
        )
    if "base" in data and "axes" in data and wanted != "sweep":
        raise ConfigError(
            f"{source}: this is a sweep file (base, axes); run it with python -m rhcsumo sweep "
            "(or replay, for a sweep over a replay scenario)"
        )
    if wanted == "road" and "replay" in data and "simulation" not in data:
        raise ConfigError(
            f"{source}: this is a trace replay scenario (it has a replay section); run it with "
            "python -m rhcsumo replay"
        )
    if wanted == "replay" and "simulation" in data and "replay" not in data:
        raise ConfigError(
            f"{source}: this is a road scenario for SUMO (it has a simulation section); run it "
            "with python -m rhcsumo run, or give replay a replay scenario (scenarios/paper.yaml)"
        )


def validate_scenario(data: dict[str, Any], source: str, base_dir: Path) -> Scenario:
    check_file_kind(data, source, "road")
    try:
        return Scenario.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from None


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load, override and validate a scenario file; raise ConfigError with one line on failure."""
    path = Path(path)
    data = read_yaml(path)
    check_overrides(overrides)
    for text in overrides:
        data = apply_override(data, text)
    source = str(path) + (" (with --set overrides)" if overrides else "")
    return validate_scenario(data, source, path.resolve().parent)


# Sections only a SUMO run needs; a file with none of them is read as a HistoryScenario.
RUN_SECTIONS = ("simulation", "network", "fleet", "demand", "dispatchers")


def load_history_scenario(
    path: str | Path, overrides: list[str] | tuple[str, ...] = ()
) -> HistoryScenario:
    """Load a scenario for ``learn-demand``: a full scenario, or one with only the sections it
    reads (name, regions, dispatch, history, output)."""
    path = Path(path)
    data = read_yaml(path)
    check_overrides(overrides)
    for text in overrides:
        data = apply_override(data, text)
    source = str(path) + (" (with --set overrides)" if overrides else "")
    model = Scenario if any(key in data for key in RUN_SECTIONS) else HistoryScenario
    try:
        return model.model_validate(data, context={"base_dir": path.resolve().parent})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, model)) from None


def check_overlaps(paths: list[list[str | int]], source: str) -> None:
    """ConfigError when one key path is inside another (``fleet`` and ``fleet.size``): which
    value wins would depend on their order."""
    for i, a in enumerate(paths):
        for b in paths[i + 1 :]:
            short, long_ = sorted((a, b), key=len)
            if long_[: len(short)] == short:
                names = " and ".join(".".join(map(str, p)) for p in (short, long_))
                raise ConfigError(
                    f"{source}: axes {clip(names, 200, quote=False)} overlap (one is inside the "
                    "other); give one of them"
                )


def based_on(path: Path, base: Any, fixed: Any) -> tuple[dict[str, Any], Path]:
    """The scenario mapping a sweep or calibration file ``path`` builds on: its ``base`` file
    (relative to ``path``) with the ``set`` overrides ``fixed`` applied, and the base's folder
    (what the base's own paths are relative to); ConfigError (one line) otherwise."""
    base_path = (Path(path).resolve().parent / base).resolve()
    if not base_path.is_file():
        raise ConfigError(f"{path}: base scenario not found: {base_path}")
    data = read_yaml(base_path)
    fixed = fixed or {}
    if not isinstance(fixed, dict):
        raise ConfigError(f"{path}: set must be a mapping of key paths to values")
    check_overlaps([parse_key_path(k, f"{path}: set.{clip(k)}") for k in fixed], f"{path}: set")
    for key, value in fixed.items():
        data = set_value(
            data, parse_key_path(key, f"{path}: set.{clip(key)}"), value, f"{path}: set.{key}"
        )
    return data, base_path.parent
