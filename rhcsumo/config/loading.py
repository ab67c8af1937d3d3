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
from rhcsumo.errors import ConfigError, clip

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


# YAML 1.1, which PyYAML reads, has scalars that mean something else than they say: ``1e3``
# (no dot) is text, ``010`` is 8, ``17:00`` is 1020 and ``no`` is false. A scenario reads
# them as YAML 1.2's core schema does: ``1e3`` is a number, ``010`` is 10, and ``17:00`` and
# ``no`` stay text (a key that wants a number or true/false then says so). ``1_000`` and
# ``0x10`` still read as numbers.
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_INT = re.compile(r"^(?:[-+]?[0-9][0-9_]*|0x[0-9a-fA-F_]+|0o[0-7_]+|0b[01_]+)$")
_FLOAT = re.compile(
    r"^(?:[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
# How many values a file may expand to through its aliases (*name): far more than any
# scenario, far less than an "entity expansion" file of nested aliases needs.
MAX_YAML_VALUES = 100_000
MAX_YAML_CHARACTERS = 250_000  # a scenario file is a few kB; 2,500 rates are 15 kB
_REPLACED = ("bool", "int", "float")  # the resolvers replaced by the three above


class _ScenarioLoader(yaml.SafeLoader):
    """YAML's safe loader with YAML 1.2's numbers and booleans (above); a date-like scalar
    that is no date (``2008-13-01``) stays text, so that validation names its key instead of
    the parser failing; a key given twice in one mapping is an error naming both lines."""

    yaml_implicit_resolvers: typing.ClassVar[dict[str, list[Any]]] = {
        first: [(tag, regexp) for tag, regexp in resolvers if not tag.endswith(_REPLACED)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def flatten_mapping(self, node: yaml.MappingNode) -> None:
        """YAML's merge key ``<<``: the mapping's own keys win over merged ones, and of the
        merged mappings (``<<: [*a, *b]``) the earlier wins, as the merge spec says (PyYAML's
        own version lets key length decide). One ``<<`` per mapping."""
        merged: list[tuple[yaml.Node, yaml.Node]] = []
        own: list[tuple[yaml.Node, yaml.Node]] = []
        merges = 0
        for key_node, value_node in node.value:
            if key_node.tag != "tag:yaml.org,2002:merge":
                if key_node.tag == "tag:yaml.org,2002:value":
                    key_node.tag = "tag:yaml.org,2002:str"
                own.append((key_node, value_node))
                continue
            merges += 1
            if merges > 1:
                raise yaml.constructor.ConstructorError(
                    None, None, "a second '<<' in one mapping; merge a list: <<: [*a, *b]",
                    key_node.start_mark,
                )  # fmt: skip
            sources = (
                value_node.value if isinstance(value_node, yaml.SequenceNode) else [value_node]
            )
            for source in reversed(sources):  # the earliest last: it overrides the later ones
                if not isinstance(source, yaml.MappingNode):
                    raise yaml.constructor.ConstructorError(
                        None, None, "'<<' merges mappings (or a list of them) only",
                        source.start_mark,
                    )  # fmt: skip
                self.flatten_mapping(source)
                merged.extend(source.value)
        node.value = merged + own

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first_line: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue  # keys merged in from an anchor may be overridden
            key = self.construct_object(key_node, deep=True)
            try:
                seen = key in first_line
            except TypeError:
                continue  # an unhashable key: the safe loader says so
            line = key_node.start_mark.line + 1
            if seen:
                raise yaml.constructor.ConstructorError(
                    None,
                    None,
                    f"key {clip(key)} is given twice, at line {first_line[key]} and at line "
                    f"{line}; keep one",
                    key_node.start_mark,
                )
            first_line[key] = line
        return super().construct_mapping(node, deep=deep)


def _timestamp_or_text(loader: yaml.SafeLoader, node: yaml.Node) -> Any:
    try:
        return yaml.SafeLoader.construct_yaml_timestamp(loader, node)
    except ValueError:
        return loader.construct_scalar(node)


def _int(loader: yaml.SafeLoader, node: yaml.Node) -> int | str:
    text = str(loader.construct_scalar(node))
    digits = text.replace("_", "").lstrip("+-")
    base = {"0x": 16, "0o": 8, "0b": 2}.get(digits[:2], 10)
    if len(digits) > 40:  # no scenario number has so many digits: text, which a key refuses
        return text
    try:
        value = int(digits[2:] if base != 10 else digits, base)
    except ValueError:  # only underscores after 0x: text, which a number key refuses
        return text
    return -value if text.startswith("-") else value


def _float(loader: yaml.SafeLoader, node: yaml.Node) -> float | str:
    try:
        return yaml.SafeLoader.construct_yaml_float(loader, node)
    except ValueError:  # "._": text, which a number key refuses
        return str(loader.construct_scalar(node))


_ScenarioLoader.add_constructor("tag:yaml.org,2002:timestamp", _timestamp_or_text)
_ScenarioLoader.add_constructor("tag:yaml.org,2002:int", _int)
_ScenarioLoader.add_constructor("tag:yaml.org,2002:float", _float)
for _tag, _pattern, _first in (
    ("bool", _BOOL, "tTfF"),
    ("int", _INT, "-+0123456789"),
    ("float", _FLOAT, "-+0123456789."),
):
    _ScenarioLoader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}", _pattern, list(_first))


def _expanded_size(root: yaml.Node) -> int:
    """How many values the document holds once its aliases are expanded (each alias counts
    its whole subtree again); a YAMLError if an alias holds itself."""
    sizes: dict[int, int] = {}
    on_path: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in on_path:
            raise yaml.composer.ComposerError(
                None, None, "an alias refers to the value that holds it", node.start_mark
            )
        on_path.add(key)
        total = 1
        if isinstance(node, yaml.MappingNode):
            total += sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            total += sum(size(child) for child in node.value)
        on_path.discard(key)
        sizes[key] = min(total, MAX_YAML_VALUES + 1)
        return sizes[key]

    return size(root)


def load_yaml_text(text: str) -> Any:
    """Parse YAML text as a scenario reads it (safe; YAML 1.2 numbers; impossible dates stay
    text; a repeated key, or aliases that expand past :data:`MAX_YAML_VALUES`, is an error)."""
    if len(text) > MAX_YAML_CHARACTERS:
        raise yaml.YAMLError(
            f"{len(text):,} characters, more than the {MAX_YAML_CHARACTERS:,} of any scenario"
        )
    loader = _ScenarioLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _expanded_size(node) > MAX_YAML_VALUES:
            raise yaml.composer.ComposerError(
                None,
                None,
                f"the file expands to more than {MAX_YAML_VALUES:,} values through its aliases "
                "(*name); write the values out instead",
                node.start_mark,
            )
        return loader.construct_document(node)
    except RecursionError:
        raise yaml.YAMLError("nested too deeply") from None
    finally:
        loader.dispose()


def yaml_problem(exc: yaml.YAMLError, text: str = "") -> str:
    """A YAML error on one line: ``at line L, column C: what`` where the parser knows it."""
    if isinstance(exc, yaml.reader.ReaderError):  # a character YAML does not allow
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        position = exc.position
        line = text.count("\n", 0, position) + 1
        column = position - text.rfind("\n", 0, position)
        return f"at line {line}, column {column}: {exc.reason} (#x{code:04x})"
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None)
    if mark is not None and problem:
        return f"at line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return "(" + " ".join(str(exc).split()) + ")"


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping; syntax errors name the line and column."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: scenario file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the scenario file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a UTF-8 text file") from None
    try:
        data = load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML {yaml_problem(exc, text)}") from None
    except RecursionError:
        raise ConfigError(f"{path}: invalid YAML: nested too deeply") from None
    if not isinstance(data, dict):
        kind = "empty" if data is None else f"a {type(data).__name__}"
        raise ConfigError(
            f"{path}: a scenario must be a mapping of sections, but the file is {kind}"
        )
    return data


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def check_file_kind(data: dict[str, Any], source: str, wanted: str) -> None:
    """ConfigError when a file of another kind is given to a command: a sweep file (``base``
    and ``axes``), a trace replay scenario (``replay``) or a road scenario."""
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
    for text in overrides:
        data = apply_override(data, text)
    source = str(path) + (" (with --set overrides)" if overrides else "")
    model = Scenario if any(key in data for key in RUN_SECTIONS) else HistoryScenario
    try:
        return model.model_validate(data, context={"base_dir": path.resolve().parent})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc, model)) from None
