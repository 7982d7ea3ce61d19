"""The public names at the top of both packages: present, documented, and listed in __all__."""

from __future__ import annotations

import inspect
import subprocess
import sys

import pytest

import activepolicy
import sims


@pytest.mark.parametrize("package", [activepolicy, sims], ids=lambda p: p.__name__)
def test_every_public_name_exists_and_is_documented(package):
    assert package.__version__ and "__version__" in package.__all__
    for name in package.__all__:
        if name == "__version__":
            continue
        value = getattr(package, name)
        doc = inspect.getdoc(value)
        assert doc and len(doc.split()) >= 3, f"{package.__name__}.{name} has no docstring"


def test_the_names_the_readme_promises_are_at_the_top():
    for name in ("minimize", "BayesianOptimizer", "GaussianProcess", "plan", "run_trial", "run",
                 "load_config", "FixedEndpoints", "RelativeWaypoints", "OptimizerSettings",
                 "ControllerSettings", "RunConfig"):
        assert name in activepolicy.__all__
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        activepolicy.nope  # noqa: B018


def test_importing_the_package_imports_no_optimiser():
    code = ("import sys, activepolicy; "
            "print(any(m.split('.')[0] in ('scipy', 'sklearn', 'numba') for m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.strip() == "False"


def test_an_unknown_keyword_names_the_function_the_user_called():
    with pytest.raises(TypeError, match=r"^minimize\(\) got an unexpected keyword argument"):
        activepolicy.minimize(lambda x: 0.0, [(0.0, 1.0)], n_calls=3, n_init=2, bogus=1)
