"""The shared key=value parser: every config's overrides get the annotated type, or an error naming the option."""

from __future__ import annotations

import pytest

from mtnav.options import typed_value


def test_values_take_the_annotated_type():
    assert typed_value(int, "500000", "x") == 500000
    assert typed_value(int, "5e5", "x") == 500000  # scientific notation for step counts
    assert typed_value(float, "3e-4", "x") == pytest.approx(3e-4)
    assert typed_value(bool, "Off", "x") is False and typed_value(bool, "yes", "x") is True
    assert typed_value(tuple[str, ...], "[intuition, search]", "x") == ("intuition", "search")
    assert typed_value(str | None, " data/ithor ", "x") == "data/ithor"


@pytest.mark.parametrize("kind,text,word", [(int, "2.5", "an integer"), (float, "fast", "a number"), (bool, "maybe", "true or false")])
def test_wrong_types_name_the_option(kind, text, word):
    with pytest.raises(ValueError, match=f"training option 'lr' expects {word}"):
        typed_value(kind, text, "training option 'lr'")


def test_options_that_key_value_cannot_set_are_refused():
    with pytest.raises(KeyError, match="cannot be set"):
        typed_value(dict[str, int], "a=1", "training option 'model_overrides'", KeyError)


def test_a_key_given_twice_is_an_error_naming_it_and_both_values():
    from mtnav.errors import OptionError
    from mtnav.options import unique_keys

    unique_keys(["seed=0", "lr=1e-4", "not-an-option"])  # distinct keys; non key=value items are the parser's
    with pytest.raises(OptionError, match=r"option 'seed' is given twice \(seed=0 and seed=1\): give it once"):
        unique_keys(["seed=0", "lr=1e-4", " seed = 1"])


@pytest.mark.parametrize("argv", [
    ["train", "quick", "data={tmp}/none", "seed=0", "seed=1"],  # no data: a regression fails fast, never trains
    ["train", "quick", "data={tmp}/none", "--run-dir", "{tmp}/run", "total_steps=640", "total_steps=1280"],
    ["model", "summary", "small", "lstm_hidden=8", "lstm_hidden=16"],
    ["eval", "--agent", "random", "--data", "{tmp}", "--split", "val", "--task", "collisions=any",
     "--task", "collisions=move_ahead"],
])
def test_the_command_line_refuses_a_repeated_option_before_it_starts(argv, tmp_path, capsys):
    from mtnav.cli.main import main

    key = argv[-1].split("=")[0]
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert f"error: {'--task' if '--task' in argv else 'option'} '{key}' is given twice" in err
    assert "Traceback" not in err and not (tmp_path / "run").exists()
