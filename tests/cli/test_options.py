"""The shared key=value parser: every config's overrides get the annotated type, or an error naming the option."""

from __future__ import annotations

import pytest

from mtnav.errors import OptionError
from mtnav.config.options import apply_items, flat, parse_items

VALUES = {"train": {"lr": 1e-4, "total_steps": 0, "data": "data/ithor", "amsgrad": True},
          "task": {"collisions": "move_ahead", "rewards": {"success": 5.0, "search": 0.01}},
          "model": {"thinkings": ("intuition",), "search": 8, "preset": "small"}}
KINDS = {"train": {"lr": float, "total_steps": int, "data": str, "amsgrad": bool},
         "task": {"collisions": str, "rewards": {"success": float, "search": float}},
         "model": {"thinkings": tuple[str, ...], "search": int, "preset": str}}


def test_values_take_the_leafs_type_by_path_or_unique_name():
    got = parse_items(VALUES, KINDS, ["total_steps=5e5", "train.lr=3e-4", "amsgrad=Off", "success=10",
                                      "thinkings=[intuition, search]", "data= runs/a b:c "])
    assert got == {"train.total_steps": 500_000, "train.lr": pytest.approx(3e-4), "train.amsgrad": False,
                   "task.rewards.success": 10.0, "model.thinkings": ("intuition", "search"),
                   "train.data": "runs/a b:c"}  # a string is taken as it is, never parsed
    assert parse_items(VALUES, KINDS, ["thinkings=intuition,search"]) == {"model.thinkings": ("intuition", "search")}
    assert parse_items(VALUES, KINDS, {"lr": 0.5, "thinkings": ("a",)}) == {"train.lr": 0.5, "model.thinkings": ("a",)}
    assert parse_items(VALUES, KINDS, ["lr=1", "train.lr=2"]) == {"train.lr": 2.0}  # layers: the later one wins


def test_apply_items_returns_a_new_tree_and_leaves_the_old_one():
    tree = apply_items(VALUES, KINDS, ["success=2", "model=paper"], aliases={"model": "model.preset"})
    assert tree["task"]["rewards"] == {"success": 2.0, "search": 0.01} and tree["model"]["preset"] == "paper"
    assert VALUES["task"]["rewards"]["success"] == 5.0
    assert flat(tree, skip=("model",))["task.rewards.success"] == 2.0 and "model.preset" not in flat(tree, ("model",))


@pytest.mark.parametrize("item,message", [
    ("total_steps=2.5", "option 'train.total_steps': Value '2.5' of type 'float' could not be converted to Integer"),
    ("lr=fast", "option 'train.lr': Value 'fast' of type 'str' could not be converted to Float"),
    ("amsgrad=maybe", "option 'train.amsgrad': Value 'maybe' is not a valid bool"),
    ("search=1", "option 'search' is ambiguous: give its full name (task.rewards.search, model.search)"),
    ("lrr=1", "unknown option 'lrr'; did you mean lr?"),
    ("train.lr", "options are key=value, got 'train.lr'"),
])
def test_bad_items_name_the_option(item, message):
    with pytest.raises(OptionError) as e:
        parse_items(VALUES, KINDS, [item] if isinstance(item, str) else item)
    assert str(e.value).startswith(message)


def test_a_key_given_twice_is_an_error_naming_it_and_both_values():
    from mtnav.errors import OptionError
    from mtnav.config.options import unique_keys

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
    assert f"error: {'--task option' if '--task' in argv else 'option'} '{key}' is given twice" in err
    assert "Traceback" not in err and not (tmp_path / "run").exists()
