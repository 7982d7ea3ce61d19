"""The documentation site's sources: every public name has a page and an example that runs, the
config reference covers every key with its default, and the cross-reference check tells an
existing object from a broken name. No site is built here (CI builds it with -W)."""

from __future__ import annotations

import doctest
import importlib
import inspect
import re
import runpy
import sys
from pathlib import Path

import pytest

import activepolicy
import sims

DOCS = Path(__file__).resolve().parents[1] / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
import apdocs  # noqa: E402  (the site's own extension: docs/_ext/apdocs.py)

PUBLIC = [(package.__name__, name) for package in (activepolicy, sims)
          for name in package.__all__ if name != "__version__"]
EXAMPLES = re.compile(r"^Examples\n-{8,}\n", re.MULTILINE)


def _object(package: str, name: str):
    return getattr(importlib.import_module(package), name)


@pytest.mark.parametrize("package", ["activepolicy", "sims"])
def test_the_api_pages_list_exactly_the_public_names(package):
    page = apdocs.api_page(package)
    listed = re.findall(r"^   (\w+)$", page, flags=re.MULTILINE)
    expected = [name for p, name in PUBLIC if p == package]
    assert sorted(listed) == sorted(expected)
    assert f".. module:: {package}" in page and ":toctree: generated/" in page


def test_the_api_index_links_both_packages():
    index = (DOCS / "api" / "index.rst").read_text()
    assert "   activepolicy\n" in index and "   sims\n" in index


@pytest.mark.parametrize(("package", "name"), PUBLIC, ids=[f"{p}.{n}" for p, n in PUBLIC])
def test_every_public_name_has_an_examples_section_with_a_doctest(package, name):
    doc = inspect.getdoc(_object(package, name)) or ""
    match = EXAMPLES.search(doc)
    assert match, f"{package}.{name}: no Examples section"
    assert ">>> " in doc[match.end():], f"{package}.{name}: its Examples section runs no code"


@pytest.mark.parametrize(("package", "name"), PUBLIC, ids=[f"{p}.{n}" for p, n in PUBLIC])
def test_the_examples_run(package, name):
    obj = _object(package, name)
    doc = inspect.getdoc(obj) or ""
    if not EXAMPLES.search(doc):
        pytest.fail(f"{package}.{name}: no Examples section")
    globs = {"ap": activepolicy, "sims": sims, "np": importlib.import_module("numpy")}
    test = doctest.DocTestParser().get_doctest(doc, globs, f"{package}.{name}", None, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted > 0 and result.failed == 0, f"{package}.{name}: {result}"


def _leaves(table, prefix=""):
    for key, value in table.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def test_the_config_reference_has_every_key_of_a_resolved_config_with_its_default():
    pytest.importorskip("numpydoc")
    from activepolicy.runs import config

    rst = apdocs.schema_rst(apdocs.schema_sections())
    tables = dict(re.findall(r"^(\S[^\n]*)\n-+\n\n(.*?)(?=^\S[^\n]*\n-+\n|\Z)", rst,
                             flags=re.MULTILINE | re.DOTALL))
    # the default config, and one of every other kind, each resolved by the code
    raws = [{}, {"scenario": {"kind": "random_map"}, "policy": {"kind": "relative"},
                 "cost": {"kind": "pcrb"}}]
    raws += [{"scenario": {"kind": k}, "policy": {"kind": "relative"}}
             for k in config.SCENARIO_KINDS if k not in ("fixed_horizon", "map")]
    raws.append({"scenario": {"kind": "map", "landmarks": [[1.0, 2.0]], "start": [0, 0, 0]},
                 "policy": {"kind": "relative"}})
    checked = 0
    for raw in raws:
        resolved = config.resolve(raw).to_dict()
        kinds = {s: resolved[s]["kind"] for s in ("scenario", "policy", "cost")}
        for path, value in _leaves(resolved):
            head, _, key = path.rpartition(".")
            if key == "kind" or head == "":
                title = "Top level" if head == "" else None
                if title is None:
                    continue
            elif head in kinds:
                title = f'[{head}], kind = "{kinds[head]}"'
            else:
                title = f"[{head}]"
            if raw and path in ("scenario.landmarks", "scenario.start"):
                continue  # given above, not defaults
            table = tables.get(title)
            assert table is not None, f"no table {title!r} for {path}"
            row = re.search(rf"^   \* - ``{re.escape(key)}``\n     - ``(.*?)``$", table,
                            flags=re.MULTILINE)
            assert row, f"{path}: not in the table {title!r}"
            if isinstance(value, float):
                assert float(row.group(1)) == pytest.approx(value, rel=1e-5), path
            elif isinstance(value, bool):
                assert row.group(1) == str(value).lower(), path
            elif isinstance(value, int | str):
                assert row.group(1).strip('"') == str(value), path
            checked += 1
    assert checked > 100


def test_ranges_are_read_from_the_checks():
    from activepolicy.runs import config

    assert apdocs._check_text(config.TOP_LEVEL["trials"].check) == ">= 1"
    assert apdocs._check_text(config._at_least(0.0, strict=True)) == "> 0.0"
    assert apdocs._check_text(config.COST_KINDS["amse"]["discount"].check) == "in (0, 1]"
    assert "1e+06" in apdocs._check_text(config.SCENARIO_KINDS["map"]["landmark_prior_std"].check)


class _Node(dict):
    """What Sphinx hands the missing-reference handler: a pending cross-reference."""


@pytest.mark.parametrize(("target", "context", "exists"), [
    ("sims.maps.load_map", {}, True),
    ("sims.rollout.SampleNoise", {}, True),
    ("loop_centreline", {"py:module": "sims.scenarios"}, True),
    # a name of the module that defines RunConfig (activepolicy.runs.sections)
    ("typed", {"refdoc": "api/generated/activepolicy.RunConfig"}, True),
    ("resolve", {"refdoc": "api/activepolicy"}, True),
    ("resolve", {"refdoc": "api/sims"}, False),
    ("sims.Rollout.collided", {}, True),
    ("tuple[~activepolicy.planning.planner.PlanRecord", {}, True),
    ("sims.maps.load_mapp", {}, False),
    ("resolve_everything", {"refdoc": "api/generated/activepolicy.RunConfig"}, False),
    ("sims.NoSuchCost", {}, False),
    ("tuple[~activepolicy.planning.planner.NoRecord", {}, False),
])
def test_the_reference_check_tells_existing_objects_from_broken_names(target, context, exists):
    node = _Node(refdomain="py", reftarget=target, **context)
    assert (apdocs._existing(node) is not None) is exists


@pytest.mark.parametrize("script", sorted((DOCS / "extending").glob("*.py")),
                         ids=lambda p: p.name)
def test_the_extending_examples_run(script, capsys):
    runpy.run_path(str(script), run_name="__main__")
    assert capsys.readouterr().out.strip()


def test_the_gallery_has_six_examples_each_titled_and_drawing():
    scripts = sorted((DOCS / "examples").glob("plot_*.py"))
    assert len(scripts) >= 6
    for script in scripts:
        text = script.read_text()
        title = re.match(r'"""\n(.+)\n(=+)\n', text)
        assert title and len(title.group(2)) >= len(title.group(1)), script.name
        assert "plt.show()" in text, f"{script.name} draws no figure"
