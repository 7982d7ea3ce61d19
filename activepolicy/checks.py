"""Checks of settings values, shared by the settings dataclasses, the config schema and records.

A boolean is an ``int`` to Python (``isinstance(True, int)``), so "an integer" and "a number"
each need two tests; they are said once here, for every layer of ``activepolicy``: the module
imports nothing of the package (and numpy only), so reading a run's records does not load the
planner. (The simulator, which imports nothing of ``activepolicy``, says it once in
:mod:`sims.checks`.) The settings dataclasses keep their choice lists
in their fields' metadata (:func:`choice_field`), and the lowest value of an integer field
(:func:`integer_field`), which is also where the config schema reads them: each list and each
bound has one home.
"""

from __future__ import annotations

import dataclasses
from numbers import Real
from typing import Any

import numpy as np

__all__ = ["is_integer", "is_number", "check_integer", "check_choices", "choice_field",
           "choices_of", "integer_field", "lowest", "check_integers"]


def is_integer(value: Any, numpy: bool = False) -> bool:
    """Whether ``value`` is an integer and not a boolean (numpy's integers too if ``numpy``).

    Examples
    --------
    >>> from activepolicy.checks import is_integer
    >>> is_integer(3), is_integer(True), is_integer(3.0), is_integer(np.int64(3), numpy=True)
    (True, False, False, True)
    """
    kinds = (int, np.integer) if numpy else int
    return isinstance(value, kinds) and not isinstance(value, (bool, np.bool_))


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (int or float, numpy's too) and not a boolean.

    Examples
    --------
    >>> from activepolicy.checks import is_number
    >>> is_number(2), is_number(2.5), is_number(False), is_number("2")
    (True, True, False, False)
    """
    return isinstance(value, Real) and not isinstance(value, (bool, np.bool_))


def check_integer(name: str, value: Any, low: int | None = None, numpy: bool = False) -> int:
    """``value`` if it is an integer (>= ``low``, if given), else a ValueError naming ``name``.

    Raises
    ------
    ValueError
        ``"NAME must be an integer >= LOW, got VALUE"`` (without ``>= LOW`` when ``low`` is
        None).

    Examples
    --------
    >>> from activepolicy.checks import check_integer
    >>> check_integer("q", 2, low=1)
    2
    >>> check_integer("q", True, low=1)
    Traceback (most recent call last):
    ...
    ValueError: q must be an integer >= 1, got True
    """
    if not is_integer(value, numpy) or (low is not None and value < low):
        bound = "" if low is None else f" >= {low}"
        raise ValueError(f"{name} must be an integer{bound}, got {value!r}")
    return value


def choice_field(default: str, choices: tuple[str, ...]) -> Any:
    """A dataclass field whose value must be one of ``choices`` (kept in its metadata)."""
    return dataclasses.field(default=default, metadata={"choices": tuple(choices)})


def choices_of(cls: type, name: str) -> tuple[str, ...] | None:
    """The choices of field ``name`` of dataclass ``cls`` (None if it has no choice list).

    Examples
    --------
    >>> from activepolicy.planning import ControllerSettings
    >>> from activepolicy.checks import choices_of
    >>> choices_of(ControllerSettings, "horizon")
    ('receding', 'approaching', 'mission')
    """
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get("choices")
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def check_choices(settings: Any, skip: tuple[str, ...] = ()) -> None:
    """Check every field of a settings dataclass that has a choice list (but those in ``skip``).

    Raises
    ------
    ValueError
        ``"NAME must be one of CHOICES, got VALUE"`` for the first field whose value is not one
        of its choices.
    """
    for f in dataclasses.fields(settings):
        choices = f.metadata.get("choices")
        if choices is None or f.name in skip:
            continue
        value = getattr(settings, f.name)
        if value not in choices:
            raise ValueError(f"{f.name} must be one of {choices}, got {value!r}")


def integer_field(default: int, low: int) -> Any:
    """A dataclass field that must be an integer >= ``low`` (kept in its metadata)."""
    return dataclasses.field(default=default, metadata={"low": int(low)})


def lowest(cls: type, name: str) -> int | None:
    """The lowest value field ``name`` of dataclass ``cls`` takes (None if it says none).

    Examples
    --------
    >>> from activepolicy.planning import OptimizerSettings
    >>> from activepolicy.checks import lowest
    >>> lowest(OptimizerSettings, "n_init"), lowest(OptimizerSettings, "xi")
    (1, None)
    """
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get("low")
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def check_integers(settings: Any) -> None:
    """Check every :func:`integer_field` of a settings dataclass against its lowest value.

    Raises
    ------
    ValueError
        ``"NAME must be an integer >= LOW, got VALUE"`` for the first field that is not.
    """
    for f in dataclasses.fields(settings):
        if "low" in f.metadata:
            check_integer(f.name, getattr(settings, f.name), low=f.metadata["low"])
