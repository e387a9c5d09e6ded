"""Declared settings: a dataclass field that carries its default, its rule and its meaning.

``setting(default, rule, doc)`` is a dataclass field whose ``metadata`` holds a ``Rule`` (a predicate that writes
its own description: ``ints(1)`` is "an int >= 1", ``floats(0, 1, lo_open=True)`` "a float in (0, 1]") and the
one-line meaning. ``ppo.config`` declares the training settings this way and ``experiments.common.options`` every
command's keys, so each command's ``--help``, its checks and its one-line errors come from one declaration.
``on_resume=True`` marks a training setting that may change when a run is resumed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from typing import Any


@dataclasses.dataclass(frozen=True)
class Rule:
    """What a setting may be: ``ok(value)`` decides, ``allowed`` says it in words (the error's and --help's text),
    ``bad`` is a value it refuses (None: it refuses none of its type; the tests feed it to every command)."""

    ok: Callable[[Any], bool]
    allowed: str
    bad: Any = None
    refusal: str | Callable[[Any], str] = "is out of range"  # or value -> the words after "name=value"

    def __call__(self, value: Any) -> bool:
        return bool(self.ok(value))

    def check(self, name: str, value: Any) -> None:
        """ValueError (one line, naming the value and what is allowed) unless ``ok(value)``."""
        if not self(value):
            shown = ",".join(map(str, value)) if isinstance(value, tuple) else value  # as typed
            refusal = self.refusal(value) if callable(self.refusal) else self.refusal
            raise ValueError(f"{name}={shown!r} {refusal}; allowed: {self.allowed}")


def _fmt(v: float) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _bounds_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {_fmt(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {_fmt(hi)}"
    return ""


def _number(
    kind: str,
    cast: type,
    lo: float | None,
    hi: float | None,
    lo_open: bool,
    hi_open: bool,
    special: dict[Any, str] | None,
) -> Rule:
    special = dict(special or {})

    def in_bounds(v: Any) -> bool:
        if lo is not None and (v <= lo if lo_open else v < lo):
            return False
        return hi is None or (v < hi if hi_open else v <= hi)

    bounds = _bounds_text(lo, hi, lo_open, hi_open)
    text = f"{kind} {bounds}".rstrip()
    inside = {k: m for k, m in special.items() if in_bounds(k)}
    outside = {k: m for k, m in special.items() if not in_bounds(k)}
    if inside:  # "an int >= 0 (0: off)"
        text += " (" + "; ".join(f"{_fmt(k)}: {m}" for k, m in inside.items()) + ")"
    if outside:  # "-1 (from the cluster environment) or an int >= 0"
        text = " or ".join([*(f"{_fmt(k)} ({m})" for k, m in outside.items()), text])

    def ok(v: Any) -> bool:
        return v in outside or in_bounds(v)

    bad = None
    for candidate in (
        (lo if lo_open else lo - 1) if lo is not None else None,
        (hi if hi_open else hi + 1) if hi is not None else None,
    ):
        if candidate is not None:
            candidate = cast(candidate)
            while candidate in outside:
                candidate -= 1
            if not ok(candidate):
                bad = candidate
                break
    return Rule(ok, text, bad)


def ints(lo: int | None = None, hi: int | None = None, *, special: dict[int, str] | None = None) -> Rule:
    """lo <= v <= hi (None: unbounded); ``special``: values with a meaning of their own, allowed even outside."""
    return _number("an int", int, lo, hi, False, False, special)


def floats(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    special: dict[float, str] | None = None,
) -> Rule:
    """lo <= v <= hi (``lo_open``: lo < v; ``hi_open``: v < hi); ``special`` as for ``ints``."""
    return _number("a float", float, lo, hi, lo_open, hi_open, special)


def choice(options: Iterable[str], empty: str | None = None) -> Rule:
    """One of ``options``; ``empty``: what the empty string means, where it is allowed too."""
    options = tuple(options)
    allowed = "one of " + ", ".join(options) + (f" (empty: {empty})" if empty is not None else "")
    return Rule(lambda v: v in options or (empty is not None and v == ""), allowed, "__unknown__", "is unknown")


def boolean(also: str = "") -> Rule:
    """true or false; ``also``: the other words the command line takes for it (then no value is refused there)."""
    return Rule(
        lambda v: v in (True, False), "true or false" + (f", {also}" if also else ""), None if also else "maybe"
    )


def text(allowed: str = "any text", ok: Callable[[str], bool] | None = None, bad: str | None = None) -> Rule:
    """A free string (a path, a label): ``allowed`` says what it is; ``ok`` (default: anything) what it may be."""
    return Rule(ok or (lambda v: True), allowed, bad)


def int_list(lo: int = 1) -> Rule:
    """A non-empty tuple of ints >= lo (typed ``1024,4096``)."""
    return Rule(lambda v: len(v) >= 1 and all(x >= lo for x in v), f"a comma-separated list of ints >= {lo}", (lo - 1,))


def _items(v: str) -> list[str]:
    """The comma-separated items of ``v`` (none for an empty ``v``); an empty item ("a,,b") stays, to be refused."""
    return [p.strip() for p in str(v).split(",")] if str(v).strip() else []


def names(options: Sequence[str]) -> Rule:
    """A non-empty comma-separated list, each item one of ``options``."""
    options = tuple(options)
    return Rule(
        lambda v: bool(_items(v)) and all(p in options for p in _items(v)),
        "a comma-separated list of " + ", ".join(options),
        "__unknown__",
        lambda v: (
            f"has {next(p for p in _items(v) if p not in options)!r}, which is unknown" if _items(v) else "is empty"
        ),
    )


def float_list(lo: float | None = None, hi: float | None = None) -> Rule:
    """A non-empty comma-separated list of numbers, each in [lo, hi]."""

    def ok(v: str) -> bool:
        try:
            values = [float(p) for p in _items(v)]
        except ValueError:
            return False
        return bool(values) and all((lo is None or x >= lo) and (hi is None or x <= hi) for x in values)

    def refusal(v: str) -> str:
        try:
            values = [float(p) for p in _items(v)]
        except ValueError:
            return "is not a comma-separated list of numbers"
        outside = [x for x in values if not ((lo is None or x >= lo) and (hi is None or x <= hi))]
        return f"has {outside[0]:g}, which is out of range" if outside else "is empty"

    bounds = _bounds_text(lo, hi, False, False)
    bad = str(lo - 1) if lo is not None else (str(hi + 1) if hi is not None else "x")
    return Rule(ok, f"a comma-separated list of numbers {bounds}".rstrip(), bad, refusal)


POSITIVE = floats(0.0, lo_open=True)
NON_NEGATIVE = floats(0.0)
POSITIVE_INT = ints(1)


def setting(default: Any, rule: Rule, doc: str, on_resume: bool = False) -> Any:
    """A dataclass field with its rule and meaning in ``metadata`` (see the module docstring)."""
    if not isinstance(rule, Rule):
        raise TypeError(f"setting's rule must be a ppo.settings.Rule, got {rule!r}")
    if not rule(default):
        raise ValueError(f"the default {default!r} breaks its own rule ({rule.allowed})")
    return dataclasses.field(default=default, metadata={"rule": rule, "doc": doc, "on_resume": on_resume})


def like(cls: type, name: str, default: Any) -> Any:
    """``cls``'s setting ``name`` with another default (a command's own default of a shared key)."""
    (f,) = [f for f in dataclasses.fields(cls) if f.name == name]
    return setting(default, f.metadata["rule"], f.metadata["doc"], f.metadata["on_resume"])


def declared(cls: type) -> tuple[dataclasses.Field, ...]:
    """The fields of a dataclass declared with ``setting``."""
    return tuple(f for f in dataclasses.fields(cls) if "rule" in f.metadata)


def rules(cls: type) -> dict[str, Rule]:
    return {f.name: f.metadata["rule"] for f in declared(cls)}


def check_fields(obj: Any) -> None:
    """ValueError (one line, naming the value and what is allowed) for the first field outside its rule."""
    for name, rule in rules(type(obj)).items():
        rule.check(name, getattr(obj, name))
