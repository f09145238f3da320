"""Typed ``key=value`` options from the command line, one parser for every config (model, training, ...).

A value's type comes from the config dataclass's annotation; text that does not fit is an error that names the
option, so a typo never silently becomes a string. A key given twice is an error too (``unique_keys``): the
last value would win without a word, and which one was meant is not known.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Iterable
from typing import Any

from mtnav.errors import OptionError

TRUE = frozenset({"true", "1", "yes", "on"})
FALSE = frozenset({"false", "0", "no", "off"})


def typed_value(kind: Any, text: str, what: str, error: type[Exception] = OptionError) -> Any:
    """``text`` as ``kind`` (bool, int — ``1e6`` included —, float, str, or a tuple of strings from ``a,b``/
    ``[a,b]``); ``what`` names the option in the error, e.g. ``"model option 'lstm_hidden'"``."""
    text = text.strip()
    if kind is bool:
        low = text.lower()
        if low in TRUE or low in FALSE:
            return low in TRUE
        raise error(f"{what} expects true or false, got {text!r}")
    if kind is int:
        try:
            if "e" in text.lower() and float(text).is_integer():
                return int(float(text))
            return int(text)
        except ValueError:
            raise error(f"{what} expects an integer, got {text!r}") from None
    if kind is float:
        try:
            return float(text)
        except ValueError:
            raise error(f"{what} expects a number, got {text!r}") from None
    if typing.get_origin(kind) is tuple:
        inner = text[1:-1] if text.startswith("[") and text.endswith("]") else text
        return tuple(part.strip() for part in inner.split(",") if part.strip())
    if kind is str or typing.get_origin(kind) in (typing.Union, types.UnionType, typing.Literal):
        return text
    raise error(f"{what} cannot be set with key=value")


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
