"""A caller's step at the end of a run: files made from the records, inside the directory's lock.

The run layer writes records (configs, the evaluation log, trials, summaries) and knows nothing
of what is drawn from them. A caller that wants more (the figures and the recording of
:mod:`activepolicy.views`, say) passes a *finish* step to
:func:`activepolicy.runs.experiment.run` (a run), ``run_variants`` (its comparison) or
:func:`activepolicy.runs.benchmark.run_benchmark` (the leaderboard's drawings). The run calls it
once its records are written, still holding the directory's lock, and lists its files in the
manifest: the names the step declares (:meth:`Finish.files`) before it runs, so that a file of
that name the tool did not write is refused before anything runs and a kill leaves a manifest
that lists them; and any other file it reports having written, after it runs. So ``--force``
removes them as it removes the run's own.

A step's *subject* is what it is made from: the resolved config of a run, the list of ``(name,
config)`` of a config's variants, or the resolved suite of a benchmark.

Examples
--------
A step that writes one note beside the records:

>>> from pathlib import Path
>>> class Note:
...     def files(self, cfg):
...         return ["note.txt"]
...     def __call__(self, out, cfg):
...         (out / "note.txt").write_text(cfg.name)
...         return [out / "note.txt"]
>>> import tempfile
>>> from activepolicy.runs import experiment, rundir
>>> out = Path(tempfile.mkdtemp()) / "run"
>>> result = experiment.run({"cost": {"n_samples": 5}, "optimizer": {"n_calls": 3, "n_init": 3,
...                          "final_candidates": 0}}, out=out, finish=Note())
>>> (out / "note.txt").read_text(), "note.txt" in rundir.read_manifest(out)
('run', True)
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Protocol, TypeVar, runtime_checkable

from activepolicy.runs import rundir

__all__ = ["Finish", "declared", "run_finish"]

S = TypeVar("S", contravariant=True)


@runtime_checkable
class Finish(Protocol[S]):
    """What a finish step is: the names it writes, and the call that writes them."""

    def files(self, subject: S) -> Sequence[str]:
        """The files (relative to the directory) the step will write for ``subject``."""
        ...

    def __call__(self, out: Path, subject: S) -> Iterable[str | os.PathLike] | None:
        """Write the step's files into ``out`` from its records; return the paths written."""
        ...


def declared(finish: Any, subject: Any) -> list[str]:
    """The names ``finish`` declares for ``subject`` (none without a step or a ``files``)."""
    if finish is None:
        return []
    files = getattr(finish, "files", None)
    return [] if files is None else [str(name) for name in files(subject)]


def run_finish(finish: Any, out: Path, subject: Any, what: str = "run") -> tuple[Path, ...]:
    """Run step ``finish`` on directory ``out`` (the caller holds its lock), manifest first.

    ``finish`` is a :class:`Finish`, or any callable ``finish(out, subject)`` (it then declares
    nothing, and only the files it returns are listed, after it ran). ``what`` names the writer
    in a refusal (:func:`activepolicy.runs.rundir.claim`).

    Returns
    -------
    tuple of Path
        The files the step says it wrote, in its order.
    """
    if finish is None:
        return ()
    names = declared(finish, subject)
    rundir.claim(out, names, what)
    written = tuple(Path(p) for p in (finish(out, subject) or ()))
    root = Path(os.path.abspath(out))
    extra = []
    for path in written:
        absolute = Path(os.path.abspath(path))
        try:
            name = absolute.relative_to(root).as_posix()
        except ValueError:  # written elsewhere: not this directory's to list
            continue
        if name not in names and name != ".":
            extra.append(name)
    if extra:
        rundir.record_written(out, extra)
    return written
