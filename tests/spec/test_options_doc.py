"""docs/api.md's keyword table and docs/configuration.md's key table are held to the
option table (:data:`planner.spec.options.OPTIONS`): the same names and defaults."""

from __future__ import annotations

import re

from planner.spec.defaults import DEFAULTS, NOT_OPTIONS
from planner.spec.options import OPTIONS, keywords
from tests.conftest import ROOT

KEYWORD_OF = {"limit": "limits", "package_dir": "package_dirs"}  # options of another form


def shown(value) -> str:
    """A default as the docs write it."""
    if value is None or value == {}:
        return "–"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, float):
        return f"`{value:g}`"
    return f"`{value}`"


def api_rows() -> dict[str, list[str]]:
    text = (ROOT / "docs" / "api.md").read_text()
    table = text[text.index("| keyword | `plan` flag | default | value |"):]
    rows = {}
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        name = cells[0].strip("`")
        assert name not in rows, f"docs/api.md lists {name} twice"
        rows[name] = cells
    return rows


def test_api_md_lists_every_keyword_once():
    assert set(api_rows()) == set(keywords())


def test_api_md_shows_each_option_with_its_flag_and_default():
    rows = api_rows()
    for o in OPTIONS:
        _, flag, default, _ = rows[KEYWORD_OF.get(o.name, o.name)]
        assert flag.strip("`").split()[0] == o.flag, o.name
        assert default == shown(o.default), o.name


def test_defaults_are_the_table_s():
    assert {o.key: o.default for o in OPTIONS if o.key} == {
        k: v for k, v in DEFAULTS.items() if k not in NOT_OPTIONS}


def test_configuration_md_lists_every_key_with_its_default():
    text = (ROOT / "docs" / "configuration.md").read_text()
    table = text[text.index("| TOML key | option | unit | default |"):]
    rows = {}
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        for key in re.findall(r"`([a-z_0-9]+\.[a-z_0-9]+)`", cells[0]):
            rows[key] = cells
    for o in OPTIONS:
        if o.key is None or o.key == "limits":
            continue
        assert o.key in rows, f"docs/configuration.md does not list {o.key}"
        if o.default is not None and o.default != {}:
            shown_default = rows[o.key][3].split(",")
            index = re.findall(r"`([a-z_0-9]+\.[a-z_0-9]+)`", rows[o.key][0]).index(o.key)
            cell = shown_default[index].strip().strip("`")
            if isinstance(o.default, str):
                assert cell == o.default, o.key
            else:
                assert float(cell) == o.default, o.key
