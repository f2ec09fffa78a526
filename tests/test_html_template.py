"""report.html's template: every value is escaped unless it is Markup; no placeholder is left."""

from __future__ import annotations

import re
from importlib import resources

import pytest

from kinotamp.viz.html import Markup, render_template

HOSTILE = '</script><img src=x onerror="alert(1)">'


def _keys() -> set[str]:
    text = resources.files("kinotamp.viz").joinpath("templates").joinpath("report.html").read_text()
    return set(re.findall(r"\$(\w+)", text))


def test_values_are_escaped_unless_they_are_markup():
    keys = _keys()
    assert {"problem", "tree", "nodes_json"} <= keys
    page = render_template("report.html", **{k: HOSTILE for k in keys - {"tree"}}, tree=Markup("<li>h0</li>"))
    assert HOSTILE not in page and "&lt;/script&gt;&lt;img src=x onerror=&quot;alert(1)&quot;&gt;" in page
    assert "<li>h0</li>" in page and "$" not in page.replace("$(", "")


def test_a_missing_value_is_an_error_not_a_hole_in_the_page():
    with pytest.raises(KeyError):
        render_template("report.html", problem="p")
