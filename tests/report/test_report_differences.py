"""The README's table of differences is made from the code's defaults and cannot go stale."""

from __future__ import annotations

from pathlib import Path

import pytest

from mtnav.report.differences import ROWS, Row, block, default_of, readme_block, stale_rows

README = Path(__file__).resolve().parents[2] / "README.md"


@pytest.mark.slow
def test_every_stated_default_is_the_code_s() -> None:
    assert stale_rows() == []
    assert sum(len(r.checks) for r in ROWS) >= 25  # the rows that name an option are all checked


def test_the_readme_shows_the_generated_table() -> None:
    assert readme_block(README.read_text(), README) == block(), (
        "README.md's differences table is not the generated one: run `python -m mtnav.report.differences README.md`")


def test_a_changed_default_makes_its_row_stale() -> None:
    row = Row("the Done gate", "silent", "x", "y", (("model.done_gate", "boost"), ("build.visibility", "sphere")))
    assert stale_rows((row,)) == [
        "the Done gate: model.done_gate is 'release' in the code, the row says 'boost'",
        "the Done gate: build.visibility is 'capsule' in the code, the row says 'sphere'",
    ]


def test_defaults_are_read_from_each_config() -> None:
    assert default_of("paper.total_episodes") == 3_000_000 and default_of("quick.total_steps") == 2_000_000
    assert default_of("rewards.success") == 5.0 and default_of("memory.tomg_capacity") == 27
    with pytest.raises(KeyError, match="unknown option scope in 'colour.red'"):
        default_of("colour.red")


def test_every_switch_of_the_table_can_be_set():
    """Each `key=value` a row names as its switch is an option of `mtnav train` (placeholders N, C, P filled in,
    each alternative of a|b tried), so the table never names a switch the command line refuses."""
    import re

    from mtnav.report.differences import ROWS
    from mtnav.config.train_presets import train_config

    filled = {"N": "7", "C": "0.5", "P": "0.1"}
    items = set()
    for row in ROWS:
        for chunk in re.findall(r"`([^`]+)`", row.switch):
            if chunk.startswith(("mtnav", "-")):
                continue
            for token in chunk.split():
                key, sep, value = token.partition("=")
                if sep and not key.startswith("-"):
                    items.update(f"{key}={filled.get(v, v)}" for v in value.split("|"))
    assert len(items) >= 20  # the table names switches at all: the parse above found them
    for item in sorted(items):
        train_config("quick", [item])  # raises, naming the option, if the command line refused it
