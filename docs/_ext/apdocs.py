"""Pages of the documentation generated from the code at build time, so that they cannot drift.

- ``.. config-schema::`` draws one table per config section from the schema tables of
  :mod:`activepolicy.runs.config` (``TOP_LEVEL``, ``SCENARIO_KINDS``, ``SETTINGS_SECTIONS``,
  ``POLICY_KINDS``, ``COST_KINDS``, ``SECTIONS``): every key with its default, its type and range,
  and its meaning. Ranges are read from the key's own check (the bound an ``_at_least`` check
  holds, the named range of a std or a length), and for the sections built from a settings
  dataclass from the numpydoc ``Attributes`` of that dataclass, which document them.
- :func:`write_api_pages` writes ``api/activepolicy.rst`` and ``api/sims.rst`` with one
  ``autosummary`` entry per name of the package's ``__all__``, grouped by the layer that
  defines it; autosummary then generates a page for each (signature, docstring, examples).
- Unresolved cross-references to a public object under its defining module's path
  (``sims.costs.amse.AMSECost``) are resolved to its public page (``sims.AMSECost``).

The generators are plain functions, used by the tests without building the site.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

#: The packages whose ``__all__`` is the public API, and the layers the API page groups by.
PACKAGES = ("activepolicy", "sims")
LAYERS = {
    "activepolicy.optimize": "The optimiser: any black box over a box",
    "activepolicy.planning": "Planning: policies, one plan, controllers",
    "activepolicy.runs": "Runs: configs and experiments",
    "sims.world": "Worlds and their settings",
    "sims.scenarios": "Worlds and their settings",
    "sims.walls": "Worlds and their settings",
    "sims.rollout": "Journeys",
    "sims.costs": "Costs",
}


# ----------------------------------------------------------------------------------------------
# The API reference
# ----------------------------------------------------------------------------------------------
def public_names(package: str) -> list[str]:
    """The documented public names of a package: its ``__all__`` less ``__version__``."""
    module = importlib.import_module(package)
    return [name for name in module.__all__ if name != "__version__"]


def _layer(package: str, name: str) -> str:
    obj = getattr(importlib.import_module(package), name)
    where = getattr(obj, "__module__", package) or package
    for prefix, title in LAYERS.items():
        if where == prefix or where.startswith(prefix + "."):
            return title
    return "Other"


def api_page(package: str) -> str:
    """The reStructuredText of one package's API page: autosummary tables by layer."""
    module = importlib.import_module(package)
    title = f"``{package}``"
    lines = [f".. _api-{package}:", "", title, "=" * len(title), ""]
    summary = (inspect.getdoc(module) or "").split("\n\n")[0]
    lines += [f".. module:: {package}", "", summary, ""]
    groups: dict[str, list[str]] = {}
    for name in public_names(package):
        groups.setdefault(_layer(package, name), []).append(name)
    for group, names in groups.items():
        lines += [group, "-" * len(group), "", ".. autosummary::", "   :toctree: generated/",
                  "   :nosignatures:", ""]
        lines += [f"   {name}" for name in names]
        lines.append("")
    return "\n".join(lines)


def write_api_pages(srcdir: str | Path) -> list[Path]:
    """Write ``api/PACKAGE.rst`` for each package, only where the text changed."""
    folder = Path(srcdir) / "api"
    folder.mkdir(exist_ok=True)
    written = []
    for package in PACKAGES:
        path = folder / f"{package}.rst"
        text = api_page(package)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        written.append(path)
    return written


@functools.cache
def _public_paths() -> dict[str, str]:
    """Map ``defining.module.Name`` to the public ``package.Name`` it is documented under."""
    paths = {}
    for package in PACKAGES:
        module = importlib.import_module(package)
        for name in public_names(package):
            obj = getattr(module, name)
            where = getattr(obj, "__module__", None)
            if where:
                paths[f"{where}.{getattr(obj, '__qualname__', name)}"] = f"{package}.{name}"
    return paths


def _find(path: str) -> bool:
    """Whether a dotted path names an importable module or an attribute of one."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            try:
                obj = inspect.getattr_static(obj, name)
            except AttributeError:
                # a dataclass field without a class-level default, or an annotated attribute
                fields = getattr(obj, "__dataclass_fields__", {})
                return name == parts[-1] and (name in fields
                                              or name in getattr(obj, "__annotations__", {}))
        return True
    return False


def _defining_module(name: str) -> str | None:
    """The module that defines the object a generated page (``api/generated/NAME``) is for."""
    package, _, attribute = name.partition(".")
    if package not in PACKAGES or not attribute:
        return None
    try:
        obj = getattr(importlib.import_module(package), attribute.split(".")[0])
    except (ImportError, AttributeError):
        return None
    return getattr(obj, "__module__", None)


def _existing(node: Any) -> str | None:
    """The object of the project a reference names, by the rules of the Python domain.

    A docstring names its module's objects relative to that module, but its page is written
    under the public name (``activepolicy.RunConfig``): the defining module is tried too.
    """
    target = node.get("reftarget", "").lstrip("~.")
    if "[" in target:  # a subscripted type hint, split by Sphinx: check each name in it
        names = [n.lstrip("~") for n in re.findall(r"~?[A-Za-z_][\w.]*", target)]
        ours = [n for n in names if n.split(".")[0] in PACKAGES]
        return target if ours and all(_find(n) for n in ours) else None
    module, cls = node.get("py:module"), node.get("py:class")
    page = Path(node.get("refdoc", ""))
    places = [module, _defining_module(page.name)]
    if page.parent.name == "api" and page.name in PACKAGES:
        # an autosummary table quotes each name's first docstring line: its own module's terms
        places += [_defining_module(f"{page.name}.{n}") for n in public_names(page.name)]
    candidates = []
    for where in dict.fromkeys(m for m in places if m):
        if cls:
            candidates.append(f"{where}.{cls}.{target}")
        candidates.append(f"{where}.{target}")
    candidates.append(target)
    for candidate in candidates:
        if candidate.split(".")[0] in PACKAGES and _find(candidate):
            return candidate
    return None


def _resolve_public(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve a reference to a public object under its defining module's path to its page;
    accept, unlinked, one to an existing object of the project that has no page of its own
    (a module-level helper a docstring names); leave every other one missing, which nitpicky
    mode reports and ``-W`` makes an error: a broken reference."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    paths = _public_paths()
    found = _existing(node)
    for prefix in sorted(paths, key=len, reverse=True):
        if found and (found == prefix or found.startswith(prefix + ".")):
            public = paths[prefix] + found[len(prefix):]
            break
        if target == prefix or target.startswith(prefix + "."):
            public = paths[prefix] + target[len(prefix):]
            break
    else:
        return contnode if found else None
    domain = env.get_domain("py")
    new = node.deepcopy()
    new["reftarget"] = public
    resolved = domain.resolve_xref(env, node.get("refdoc"), app.builder, node["reftype"],
                                   public, new, contnode)
    if resolved is None:
        resolved = domain.resolve_any_xref(env, node.get("refdoc"), app.builder, public, new,
                                           contnode)
        resolved = resolved[0][1] if resolved else None
    return resolved if resolved is not None else (contnode if found else None)


# ----------------------------------------------------------------------------------------------
# The config reference
# ----------------------------------------------------------------------------------------------
def _number(value: float) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, int):
        return str(value)
    if value == 0:
        return "0.0"
    text = f"{value:.6g}"
    return text if ("." in text or "e" in text) else text + ".0"


def _toml(value: Any) -> str:
    """A default written as it would be in TOML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return _number(value)
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


_KIND_TEXT = {
    "int": "integer",
    "float": "float",
    "str": "string",
    "bool": "boolean",
    "floats": "list of floats",
    "box": "[[min, max], ...] per dimension",
    "points": "list of [x, y]",
    "pose": "[x, y, heading]",
    "point": "[x, y] or []",
    "polygons": "list of polygons, each >= 3 [x, y]",
    "stds": "list of floats > 0",
}


def _check_text(check: Any) -> str:
    """The range a key's check enforces, read from the check itself."""
    from activepolicy.runs import config

    if check is None:
        return ""
    if check is getattr(config, "_std", None):
        low, high = config.STD_RANGE
        return f"in [{low:g}, {high:g}]"
    if check is getattr(config, "_length", None):
        return f"in (0, {config.MAX_LENGTH:g}]"
    if check is getattr(config, "_in_unit_interval", None):
        return "in (0, 1]"
    if check is getattr(config, "_path_component", None):
        return "one path component: letters, digits, ``_``, ``-``, ``.``; at most 100"
    bound = inspect.getclosurevars(check).nonlocals
    if "low" in bound:
        return f"{'>' if bound.get('strict') else '>='} {_number(bound['low'])}"
    doc = inspect.getdoc(check)
    return doc.splitlines()[0] if doc else "checked when the config is resolved"


def _type_text(key: Any) -> str:
    text = _KIND_TEXT.get(key.kind, key.kind)
    if key.kind == "floats" and key.length:
        text = f"list of {key.length} floats"
    if key.choices:
        text = "one of " + ", ".join(f'``"{c}"``' for c in key.choices)
    extra = _check_text(key.check)
    return f"{text}, {extra}" if extra else text


def attribute_docs(cls: type, owner: str = "") -> dict[str, tuple[str, str]]:
    """Field name -> (type text, description) from a dataclass's numpydoc ``Attributes``.

    ``owner`` is the public path of the class: a ``:meth:`name``` of the description, relative
    to the class in its own docstring, is made absolute so that it resolves in a table.
    """
    from numpydoc.docscrape import NumpyDocString

    doc = NumpyDocString(inspect.getdoc(cls) or "")
    out = {}
    for entry in [*doc["Attributes"], *doc["Parameters"]]:
        text = " ".join(entry.desc)
        if owner:
            text = re.sub(r":(meth|attr):`([A-Za-z_]\w*)`", rf":\1:`~{owner}.\2`", text)
        for name in entry.name.split(","):
            out[name.strip()] = (entry.type, text)
    return out


@dataclasses.dataclass(frozen=True)
class Row:
    """One key of the config reference."""

    key: str
    default: str
    type: str
    meaning: str


def _key_rows(keys: Mapping[str, Any], docs: Mapping[str, tuple[str, str]] | None = None
              ) -> list[Row]:
    rows = []
    for name, key in keys.items():
        meaning = key.doc
        kind = _type_text(key)
        if docs and name in docs:
            doc_type, doc_text = docs[name]
            meaning = meaning or doc_text
            if not key.choices and not key.check and doc_type:
                kind = doc_type
        rows.append(Row(name, _toml(key.default), kind, meaning))
    return rows


def _settings_rows(cls: type) -> list[Row]:
    docs = attribute_docs(cls, f"sims.{cls.__name__}")
    rows = []
    for f in dataclasses.fields(cls):
        doc_type, doc_text = docs.get(f.name, ("", ""))
        rows.append(Row(f.name, _toml(f.default), doc_type or type(f.default).__name__, doc_text))
    return rows


def schema_sections() -> list[tuple[str, str, list[Row]]]:
    """Every config table: (title, what it is, rows), read from the schema of the code."""
    from activepolicy.planning import ControllerSettings, OptimizerSettings
    from activepolicy.runs import config

    sections = [("Top level", "The keys outside any table.", _key_rows(config.TOP_LEVEL))]
    for kind, keys in config.SCENARIO_KINDS.items():
        sections.append((f'[scenario], kind = "{kind}"',
                         f'The world of ``scenario.kind = "{kind}"``.', _key_rows(keys)))
    for name, cls in config.SETTINGS_SECTIONS.items():
        what = (inspect.getdoc(cls) or "").splitlines()[0] + f" (:class:`sims.{cls.__name__}`)"
        sections.append((f"[scenario.{name}]", what, _settings_rows(cls)))
    for kind, keys in config.POLICY_KINDS.items():
        sections.append((f'[policy], kind = "{kind}"', f'The policy ``kind = "{kind}"``.',
                         _key_rows(keys)))
    for kind, keys in config.COST_KINDS.items():
        sections.append((f'[cost], kind = "{kind}"', f'The cost ``kind = "{kind}"``.',
                         _key_rows(keys)))
    dataclass_of = {"optimizer": OptimizerSettings, "controller": ControllerSettings}
    for name, keys in config.SECTIONS.items():
        cls = dataclass_of.get(name)
        if cls is None:
            sections.append((f"[{name}]", f"The ``[{name}]`` table.", _key_rows(keys)))
            continue
        owner = f"activepolicy.{cls.__name__}"
        what = (inspect.getdoc(cls) or "").splitlines()[0] + f" (:class:`{owner}`)"
        sections.append((f"[{name}]", what, _key_rows(keys, attribute_docs(cls, owner))))
    return sections


def _cell(text: str) -> str:
    """One table cell: one line, and a ``|`` outside literals kept as text (not a substitution)."""
    parts = re.split(r"(``.*?``)", " ".join(str(text).split()))
    text = "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)
    return text or "\\ "


def schema_rst(sections: Iterable[tuple[str, str, list[Row]]]) -> str:
    lines: list[str] = []
    for title, what, rows in sections:
        lines += [title, "-" * len(title), "", what, "", ".. list-table::",
                  "   :header-rows: 1", "   :widths: 18 14 24 44", "",
                  "   * - key", "     - default", "     - type and range", "     - meaning"]
        for row in rows:
            lines += [f"   * - ``{row.key}``", f"     - ``{_cell(row.default)}``",
                      f"     - {_cell(row.type)}", f"     - {_cell(row.meaning)}"]
        lines.append("")
    return "\n".join(lines)


def _config_schema_directive() -> type:
    """``.. config-schema::``: the tables of every config key, generated from the schema.

    Made when the extension is set up, so that the generators above import without Sphinx.
    """
    from docutils import nodes
    from docutils.statemachine import StringList
    from sphinx.util.docutils import SphinxDirective
    from sphinx.util.nodes import nested_parse_with_titles

    class ConfigSchema(SphinxDirective):
        has_content = False

        def run(self) -> list[nodes.Node]:
            schema = importlib.import_module("activepolicy.runs.config")
            self.env.note_dependency(inspect.getfile(schema))
            text = schema_rst(schema_sections())
            container = nodes.section()
            container.document = self.state.document
            nested_parse_with_titles(self.state, StringList(text.splitlines(), "config-schema"),
                                     container)
            return container.children

    return ConfigSchema


def _on_config_inited(app: Any, config: Any) -> None:
    write_api_pages(app.srcdir)


def setup(app: Any) -> dict[str, Any]:
    app.add_directive("config-schema", _config_schema_directive())
    app.connect("config-inited", _on_config_inited)
    app.connect("missing-reference", _resolve_public)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
