"""``key=value`` onto a nested, typed configuration: one reader for every config (training, task, model).

A config is shown as a tree of sections (``train``, ``task.rewards``, ``model.options.search``, ...) whose leaves
carry a type. :func:`apply_items` turns that tree into an OmegaConf structured config, so a value is converted to
its leaf's type and a key that is not in the tree is refused, both with a message naming the key. A key may be
given by its full path (``task.rewards.success=10``) or by its leaf name alone where that is unique
(``success=10``), the habit of every earlier command line. Two conveniences are ours: an integer may be written
``1e6``, and a tuple ``a,b`` as well as ``[a,b]``.

A key given twice is an error too (:func:`unique_keys`): the last value would win without a word, and which one
was meant is not known.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any

from mtnav.errors import OptionError

Tree = dict[str, Any]  # nested {name: value or Tree}


def unique_keys(items: Iterable[str], what: str = "option") -> None:
    """Refuse a ``key=value`` list that gives one key twice (``seed=0 seed=1``), naming the key and both values;
    items that are not ``key=value`` are left to the parser that reads them."""
    seen: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            continue
        if key in seen:
            raise OptionError(f"{what} {key!r} is given twice ({key}={seen[key]} and {key}={value.strip()}): "
                              "give it once")
        seen[key] = value.strip()


def dataclass_tree(obj: Any, skip: Iterable[str] = ()) -> tuple[Tree, Tree]:
    """(values, types) of a dataclass instance as trees; a field that is itself a dataclass is a subtree.
    ``skip``: dotted paths left out (fields the program sets, not the user)."""
    skip = set(skip)
    hints = typing.get_type_hints(type(obj))
    values: Tree = {}
    kinds: Tree = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            inner = {p.partition(".")[2] for p in skip if p.startswith(f.name + ".")}
            values[f.name], kinds[f.name] = dataclass_tree(value, inner)
        else:
            values[f.name], kinds[f.name] = value, hints[f.name]
    return values, kinds


def leaf_paths(kinds: Tree, prefix: str = "") -> dict[str, Any]:
    """Every leaf of a types tree by its dotted path."""
    out: dict[str, Any] = {}
    for name, kind in kinds.items():
        path = f"{prefix}{name}"
        if isinstance(kind, dict):
            out.update(leaf_paths(kind, path + "."))
        else:
            out[path] = kind
    return out


def parse_items(values: Tree, kinds: Tree, items: Iterable[str] | Mapping[str, Any], what: str = "option",
                aliases: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The typed values of ``items`` (``["lr=3e-4", "task.collisions=any"]``, or a mapping of keys to values
    already typed) by full path, each converted to its leaf's type by OmegaConf over the tree ``values``.

    ``what`` names the config in errors (``"training option"``). ``aliases``: more short names (``model`` for
    ``model.preset``); a leaf name is a short name of its own path where no other leaf has it. A later item
    overrides an earlier one of the same path, so layers of options compose (the command line refuses a key
    given twice: :func:`unique_keys`).
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    paths = leaf_paths(kinds)
    short = _short_names(paths, aliases or {})
    pairs = items.items() if isinstance(items, Mapping) else (_split_item(item, what) for item in items)
    merged = OmegaConf.structured(_dataclass_of("Config", values, kinds))
    given: list[str] = []
    text: list[str] = []  # consecutive text items, merged as one dotlist (in order: a later item of a path wins)
    try:
        for key, value in pairs:
            path = _resolve(key, paths, short, what)
            given.append(path)
            if isinstance(value, str) and paths[path] is not str:  # a string option is taken as it is, never parsed
                text.append(f"{path}={_literal(_normal_text(paths[path], value))}")
                continue
            value = _literal(value)
            if text:
                merged, text = OmegaConf.merge(merged, OmegaConf.from_dotlist(text)), []
            OmegaConf.update(merged, path, list(value) if isinstance(value, tuple) else value, merge=False)
        if text:
            merged = OmegaConf.merge(merged, OmegaConf.from_dotlist(text))
    except OmegaConfBaseException as e:
        raise OptionError(f"{what} {e.full_key or '?'!r}: {str(e).splitlines()[0]}") from None
    out = {path: _plain(_select(merged, path)) for path in dict.fromkeys(given)}
    for path, value in out.items():
        check_number(path, value, what)
    return out


INT_LIMIT = 2**63  # what a C long long (numpy's int64, torch's seeds and sizes) holds
SEED_LIMIT = 2**31  # a run's seed (train, eval): ranks and env workers derive theirs from it below 2**32
ENV_SEED_LIMIT = 2**32  # an env's reset(seed=...): one 32-bit word, what numpy's seeding and the env workers use


def check_seed(seed: Any, name: str = "seed", limit: int = SEED_LIMIT) -> int:
    """``seed`` as an int in 0 .. ``limit`` - 1, or an :class:`OptionError` naming ``name``. One rule for a run's
    seed in train and eval (0 .. 2**31 - 1) and one for the Gymnasium envs' ``reset(seed=...)`` (0 .. 2**32 - 1,
    the seeds a run derives for its envs); a number beyond them, or not an integer, is refused by name instead of
    overflowing deep inside numpy or torch."""
    bound = "2**31 - 1" if limit == SEED_LIMIT else "2**32 - 1" if limit == ENV_SEED_LIMIT else str(limit - 1)
    if isinstance(seed, bool) or not isinstance(seed, (int, np_integer())):
        raise OptionError(f"{name} must be an integer in 0 .. {bound}, got {seed!r}")
    if not 0 <= int(seed) < limit:
        raise OptionError(f"{name} must be in 0 .. {bound}, got {seed}")
    return int(seed)


def np_integer() -> type:
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a dependency
        return int
    return np.integer


def check_number(name: str, value: Any, what: str = "option") -> None:
    """Refuse a number no option can mean: a NaN or infinite float, an integer beyond 64 bits (in a tuple too).
    Each config then checks its own ranges; this is the floor every option gets when it is parsed."""
    if isinstance(value, tuple):
        for v in value:
            check_number(name, v, what)
    elif isinstance(value, float) and not math.isfinite(value):
        raise OptionError(f"{what} {name!r} must be a finite number, got {value}")
    elif isinstance(value, int) and not isinstance(value, bool) and not -INT_LIMIT <= value < INT_LIMIT:
        raise OptionError(f"{what} {name!r} is out of range: {value} does not fit in 64 bits")


def flat(tree: Mapping[str, Any], skip: Iterable[str] = (), prefix: str = "") -> dict[str, Any]:
    """A values tree as ``{dotted path: value}``, leaving out the paths in ``skip``."""
    skip = set(skip)
    out: dict[str, Any] = {}
    for name, value in tree.items():
        path = f"{prefix}{name}"
        if path in skip:
            continue
        if isinstance(value, Mapping):
            out.update(flat(value, skip, path + "."))
        else:
            out[path] = value
    return out


def apply_items(values: Tree, kinds: Tree, items: Iterable[str] | Mapping[str, Any], what: str = "option",
                aliases: Mapping[str, str] | None = None) -> Tree:
    """``values`` with ``items`` applied (typed as :func:`parse_items` types them); a new tree."""
    out = _copy(values)
    for path, value in parse_items(values, kinds, items, what, aliases).items():
        *parents, leaf = path.split(".")
        node = out
        for name in parents:
            node = node[name]
        node[leaf] = value
    return out


def _select(cfg: Any, path: str) -> Any:
    from omegaconf import OmegaConf

    value = OmegaConf.select(cfg, path)
    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


def _copy(tree: Tree) -> Tree:
    return {k: _copy(v) if isinstance(v, dict) else v for k, v in tree.items()}


def _split_item(item: str, what: str) -> tuple[str, str]:
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise OptionError(f"{what}s are key=value, got {item!r}")
    return key.strip(), value.strip()


def _short_names(paths: Mapping[str, Any], aliases: Mapping[str, str]) -> dict[str, str | None]:
    """Leaf name -> its path where unique, None where several leaves share it; then the aliases."""
    short: dict[str, str | None] = {}
    for path in paths:
        leaf = path.rpartition(".")[2]
        short[leaf] = None if leaf in short else path
    short.update(aliases)
    return short


def _resolve(key: str, paths: Mapping[str, Any], short: Mapping[str, str | None], what: str) -> str:
    if key in paths:
        return key
    if key in short:
        path = short[key]
        if path is None:
            where = ", ".join(p for p in paths if p.rpartition(".")[2] == key)
            raise OptionError(f"{what} {key!r} is ambiguous: give its full name ({where})")
        return path
    near = difflib.get_close_matches(key, list(dict.fromkeys([*paths, *(k for k, v in short.items() if v)])), n=3)
    hint = f"; did you mean {' or '.join(near)}?" if near else " (`mtnav config show` lists them all)"
    raise OptionError(f"unknown {what} {key!r}{hint}")


def _literal(value: Any) -> Any:
    """A value with OmegaConf's interpolation escaped: ``${oc.env:HOME}`` in an option is those characters, never
    the environment's value (nor another option's), from the command line, a budget file or a config.yaml alike."""
    if isinstance(value, str):
        return value.replace("\\${", "\\\\${").replace("${", "\\${") if "${" in value else value
    if isinstance(value, (tuple, list)):
        return type(value)(_literal(v) for v in value)
    return value


def _normal_text(kind: Any, text: str) -> str:
    """The text OmegaConf reads as ``kind``: ``1e6`` as an integer, ``a,b`` as a tuple."""
    if kind is int and "e" in text.lower():
        try:
            number = float(text)
        except ValueError:
            return text
        return str(int(number)) if number.is_integer() else text
    if typing.get_origin(kind) is tuple and not text.startswith("["):
        return f"[{text}]"
    return text


def _dataclass_of(name: str, values: Tree, kinds: Tree) -> type:
    """A dataclass whose fields are the tree's leaves (typed, with the tree's values as defaults)."""
    fields = []
    for key, kind in kinds.items():
        if isinstance(kind, dict):
            sub = _dataclass_of(f"{name}_{key}", values[key], kind)
            fields.append((key, sub, dataclasses.field(default_factory=sub)))
        else:
            fields.append((key, _omegaconf_type(kind), dataclasses.field(default=values[key])))
    return dataclasses.make_dataclass(name, fields, frozen=False)


def _omegaconf_type(kind: Any) -> Any:
    """``int | None`` as ``Optional[int]``; a ``Literal`` or another union as ``str`` or ``Any``."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        return typing.Optional[args[0]] if len(args) == 1 else Any
    if origin is typing.Literal:
        return str
    return kind


def _plain(tree: Any) -> Any:
    """OmegaConf's lists back as the tuples the configs hold."""
    if isinstance(tree, dict):
        return {k: _plain(v) for k, v in tree.items()}
    if isinstance(tree, list):
        return tuple(_plain(v) for v in tree)
    return tree
