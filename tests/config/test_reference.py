"""docs/scenario-reference.md: rendered from the config models, committed, and complete."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
from pathlib import Path

from pydantic import BaseModel

from rhcsumo.config import dispatchers, reference, scenario, sections

PAGE = Path(__file__).resolve().parents[2] / "docs" / "scenario-reference.md"
TOP_LEVEL = "The top level"


def config_models() -> list[type[BaseModel]]:
    """Every public model class defined in the config modules (found without the renderer)."""
    found: list[type[BaseModel]] = []
    for module in (sections, dispatchers, scenario):
        for name, obj in vars(module).items():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseModel)
                and obj.__module__ == module.__name__
                and not name.startswith("_")
            ):
                found.append(obj)
    return found


def keys_by_model(text: str) -> dict[str, list[list[str]]]:
    """Model name -> the keys of each table under a heading that names it (``Model: `X`.``);
    the top-level table is the Scenario's."""
    tables: dict[str, list[list[str]]] = {}
    for chunk in re.split(r"^#+ ", text, flags=re.MULTILINE)[1:]:
        title = chunk.splitlines()[0]
        named = re.search(r"^Model: `(\w+)`\.$", chunk, flags=re.MULTILINE)
        model = "Scenario" if title == TOP_LEVEL else named.group(1) if named else None
        if model is not None:
            keys = re.findall(r"^\| `([^`]+)` \|", chunk, flags=re.MULTILINE)
            tables.setdefault(model, []).append(keys)
    return tables


def test_the_committed_page_is_what_render_gives() -> None:
    committed = PAGE.read_text(encoding="utf-8") if PAGE.is_file() else ""
    assert committed == reference.render(), (
        f"docs/scenario-reference.md differs from the config models; regenerate it with: "
        f"{reference.COMMAND}"
    )


def test_every_field_of_every_model_is_in_the_page() -> None:
    tables = keys_by_model(reference.render())
    models = config_models()
    assert {m.__name__ for m in models} >= {"Scenario", "RhcDispatcherConfig", "HistoryConfig"}
    for model in models:
        expected = [field.alias or name for name, field in model.model_fields.items()]
        if model is scenario.HistoryScenario:  # its fields are the top level's first ones
            found = tables["Scenario"]
            assert all(set(expected) <= set(keys) for keys in found), (model.__name__, found)
            continue
        assert model.__name__ in tables, f"{model.__name__} has no section in the reference"
        for keys in tables[model.__name__]:
            assert keys == expected, (model.__name__, keys, expected)


def test_rows_show_types_defaults_and_constraints() -> None:
    text = reference.render()
    assert "| `end_s` | number | required | > 0, <= 2678400 |" in text
    assert "| `seed` | integer | `42` | >= 0, < 2147483648 |" in text
    assert "| `grid` | list of integer or null | `null` | length 2, each >= 1, each <= 50 |" in text
    assert "| `solver` | text | `clarabel` | one of `clarabel`, `highs` |" in text
    assert "| `class` | text | required | length >= 3, length <= 1000 |" in text
    assert "| `model` | `auto` or `leave-day-out` or path or null | `null` |" in text
    assert "| `date` | date YYYY-MM-DD | required |" in text
    # defaults computed from the machine are shown relative to where they are computed from
    assert "| `folder` | path | `results` in the current folder |" in text
    assert "`../shared/data/cabspotting` in the project folder" in text
    assert str(Path.cwd()) not in text and str(reference.PROJECT_ROOT) not in text


def test_the_module_prints_the_page() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "rhcsumo.config.reference"],
        capture_output=True,
        text=True,
        cwd=PAGE.parents[1],
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == reference.render()
