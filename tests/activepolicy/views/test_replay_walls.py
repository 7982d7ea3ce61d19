"""The replay of a map with walls: the walls, and where journeys and the real robot hit one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from activepolicy import api
from activepolicy.runs import config, records
from activepolicy.views import replay

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

#: A wall across the whole box between the start and the goal: every path runs into it.
BARRIER = [[5.0, -20.0], [5.3, -20.0], [5.3, 20.0], [5.0, 20.0]]


@pytest.fixture(scope="module")
def walled_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cfg = config.resolve({
        "name": "walled",
        "scenario": {"kind": "map", "landmarks": [[3.0, 1.0], [8.0, -1.0]],
                     "start": [0.0, 0.0, 0.0], "goal": [10.0, 0.0], "walls": [BARRIER]},
        "policy": {"kind": "fixed_endpoints", "n_waypoints": 1, "box": [[1.0, 4.0], [-2, 2]]},
        "cost": {"n_samples": 4, "collision_penalty": 1.0},
        "optimizer": {"n_calls": 3, "n_init": 3},
        "controller": {"kind": "olc", "horizon": "approaching", "total_steps": 60},
        "output": {"figures": False},
    })
    out = tmp_path_factory.mktemp("walled") / "run"
    api.run(cfg, out=out)
    return out


def _rows(path: Path) -> dict[str, list[dict]]:
    reader = RrdReader(path)
    (store,) = reader.recordings()
    out: dict[str, list[dict]] = {}
    for chunk in reader.stream(store=store):
        table = chunk.to_record_batch().to_pydict()
        for i in range(chunk.num_rows):
            out.setdefault(chunk.entity_path, []).append({k: v[i] for k, v in table.items()})
    return out


def _component(rows: list[dict], suffix: str) -> list:
    return [v for r in rows for k, v in r.items() if k.endswith(suffix) and v is not None]


def test_the_replay_draws_the_walls_and_marks_the_collisions(walled_run: Path) -> None:
    rows = _rows(walled_run / replay.RECORDING_FILE)
    root = "/" + replay.trial_entity(0)
    (ring,) = _component(rows[f"{root}/walls"], "LineStrips2D:strips")[0]
    np.testing.assert_allclose(np.asarray(ring, dtype=float), [*BARRIER, BARRIER[0]])
    # The real robot was stopped before the wall, at the step whose position repeats.
    (trial,) = records.list_trials(walled_run)
    truth = trial.true_states
    assert truth[-1, 0] < 5.0 and np.array_equal(truth[-1, :2], truth[-2, :2])
    (points,) = _component(rows[f"{root}/robot/collisions"], "Points2D:positions")
    np.testing.assert_allclose(np.asarray(points, dtype=float), [truth[-1, :2]], rtol=1e-6)
    # Every candidate's journeys hit the wall: each evaluation has its red mark.
    evaluations = records.read_evaluations(walled_run / records.EVALUATIONS_FILE)
    assert all(e["measures"]["collision_fraction"] == 1.0 for e in evaluations)
    marked = [r for r in rows[f"{root}/plans/collided"] if r.get("evaluation") is not None]
    assert len(marked) == len(evaluations)


def test_blocked_steps_needs_a_repeat_near_a_wall() -> None:
    segments = np.array([[5.0, -1.0, 5.0, 1.0]])
    states = np.array([[0.0, 0, 0], [3.0, 0, 0], [3.0, 0, 0.1], [4.5, 0, 0], [4.5, 0, 0]])
    np.testing.assert_array_equal(replay.blocked_steps(states, segments, 1.0), [4])
    np.testing.assert_array_equal(replay.blocked_steps(states, segments, 0.1), [])
    assert replay.blocked_steps(states, np.zeros((0, 4)), 1.0).size == 0
