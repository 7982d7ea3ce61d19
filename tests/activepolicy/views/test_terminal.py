"""The run table: the crashes of the real robot and its goal, in new and in older summaries."""

from __future__ import annotations

from activepolicy.views import terminal


def _trial(k: int, **extra) -> dict:
    return {"trial": k, "steps": 40, "plans": 1, "evaluations": 8, "failed_evaluations": 0,
            "landmarks_seen": 3, "final_filter_trace": 0.5, "final_squared_error": 1.25,
            **extra}


def _stats(mean: float) -> dict:
    return {"mean": mean, "std": 0.1, "median": mean, "min": mean, "max": mean, "n": 2}


def test_the_table_shows_where_each_trial_hit_a_wall_and_whether_it_reached_its_goal():
    summary = {"name": "office", "trials": [
        _trial(0, collided=True, collision_step=17, reached_goal=False),
        _trial(1, collided=False, collision_step=None, reached_goal=True)],
        "aggregate": {key: _stats(1.0) for key in ("final_filter_trace",
                                                    "final_squared_error", "landmarks_seen",
                                                    "steps")}
        | {"crashes": {"collisions": 1, "trials": 2, "collision_rate": 0.5,
                       "reached_goal": 1, "with_goal": 2}}}
    lines = terminal.run_report(summary).splitlines()
    header = next(line for line in lines if line.lstrip().startswith("trial"))
    assert "hit a wall" in header and "reached goal" in header
    rows = {line.split()[0]: line.split() for line in lines[3:6]}
    assert rows["0"][6:9] == ["step", "17", "no"]
    assert rows["1"][6:8] == ["no", "yes"]
    assert "1/2" in lines[5] and lines[5].count("1/2") == 2
    assert any(line.startswith("(hit a wall: the step") for line in lines)


def test_an_older_summary_shows_unknown_crashes_and_goals():
    summary = {"name": "old", "trials": [_trial(0)], "aggregate": {}}
    lines = terminal.run_report(summary).splitlines()
    row = lines[3].split()
    assert row[6:8] == ["-", "-"]
    assert not any("hit a wall: the step" in line for line in lines)
