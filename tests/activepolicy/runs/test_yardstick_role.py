"""The straight path's score is role "yardstick"; the logs of older runs, which call it
"baseline", still read, summarise and resume as before."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from activepolicy.planning.evaluation import ROLES, YARDSTICK
from activepolicy.runs import config, experiment, records
from activepolicy.runs.variants import merge
from activepolicy.views import figures

ROOT = Path(__file__).resolve().parents[3]
TINY = {"cost": {"n_samples": 4, "validation_samples": 4},
        "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0},
        "output": {"figures": False, "replay": False}}


def _tiny_run(out: Path) -> config.RunConfig:
    raw = merge(config.read_toml(ROOT / "configs" / "quickstart.toml"), TINY)
    cfg = config.resolve(raw)
    experiment.run(cfg, out=out)
    return cfg


def _as_an_older_run_wrote_it(log: Path) -> int:
    """Rename the role and label back to their old words; the number of records changed."""
    lines, changed = [], 0
    for line in log.read_text().splitlines():
        record = json.loads(line)
        if record["role"] == YARDSTICK:
            record["role"], record["label"] = "baseline", "baseline: straight path"
            changed += 1
        lines.append(records.dumps(record))
    log.write_text("\n".join(lines) + "\n")
    return changed


def test_the_straight_path_is_a_yardstick_not_a_baseline():
    assert YARDSTICK in ROLES and "baseline" not in ROLES
    assert records.OLD_ROLES == {"baseline": YARDSTICK}


@pytest.mark.slow
def test_an_older_run_directory_that_says_baseline_reads_summarises_and_resumes(tmp_path):
    cfg = _tiny_run(tmp_path)
    log = tmp_path / records.EVALUATIONS_FILE
    new = records.read_evaluations(log, check=True)
    summary = records.read_json(tmp_path / records.SUMMARY_FILE)
    straight = summary["trials"][0]["first_plan"]["straight_cost"]
    assert [e["cost"] for e in new if e["role"] == YARDSTICK] == [straight]

    assert _as_an_older_run_wrote_it(log) == 1
    assert '"role": "baseline"' in log.read_text()
    old = records.read_evaluations(log, check=True)
    assert old == new  # the old role and label read under their new words
    assert figures.straight_cost_of(old) == straight
    trials = records.list_trials(tmp_path)
    again = experiment.summarise(cfg, trials, old)
    assert again["trials"][0]["first_plan"] == summary["trials"][0]["first_plan"]

    # the trial resumed from the old log (its file gone, as after a kill before it was
    # written): every evaluation, the yardstick's too, is taken from the log, none made again
    (tmp_path / records.TRIALS_DIR / "trial_000.npz").unlink()
    before = log.read_bytes()
    experiment.run(cfg, out=tmp_path, resume=True)
    assert log.read_bytes() == before
    assert records.read_json(tmp_path / records.SUMMARY_FILE) == summary
