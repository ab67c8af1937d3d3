"""Reading the YAML of scenario, sweep and replay files, so that a file means what it says:
YAML 1.2's numbers and booleans, a key given twice refused naming both lines, merges in the
spec's order, and no file that expands (through aliases) or runs to a size no scenario has.
Errors are yaml.YAMLError for the callers to put on one line (:func:`yaml_problem`)."""

from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Any

import yaml

from rhcsumo.errors import ConfigError, clip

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
                f"it holds more than {MAX_YAML_VALUES:,} values (an alias *name counts its "
                "whole value again), far more than any scenario",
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
