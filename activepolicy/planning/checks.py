"""The checks of settings values, now :mod:`activepolicy.checks` (this old path still imports).

They moved below every layer so that the run layer's readers of records can use them without
loading the planner.
"""

from activepolicy.checks import (  # noqa: F401 - re-exported
    __all__,
    check_choices,
    check_integer,
    check_integers,
    choice_field,
    choices_of,
    integer_field,
    is_integer,
    is_number,
    lowest,
)
