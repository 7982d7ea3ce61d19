"""The cost's terms travel with each evaluation into the log and back."""

from __future__ import annotations

import json

import numpy as np

from activepolicy.planning import Evaluation, FixedEndpoints, Scorer
from activepolicy.runs import records
from sims.costs import AMSECost
from sims.world import from_map


def test_a_scorer_records_the_terms_and_they_round_trip_through_json():
    world = from_map([[3.0, 1.0]], [0.0, 0.0, 0.0], goal=[6.0, 0.0],
                     walls=[[[2.0, 0.8], [4.0, 0.8], [4.0, 1.0], [2.0, 1.0]]])
    cost = AMSECost(world, n_samples=5, seed=2, backend="numpy", time_weight=0.5,
                    collision_penalty=3.0, clearance=1.0, clearance_weight=2.0)
    policy = FixedEndpoints(start=[0.0, 0.0], goal=[6.0, 0.0], n_waypoints=1,
                            box=[[0.0, 6.0], [-2.0, 2.0]])
    seen = []
    scorer = Scorer(policy, cost, world.prior, 0, 0, None, seen.append)
    evaluation = scorer.compute(np.array([3.0, 0.2]), "search", 0)
    report = cost(evaluation.waypoints, belief=world.prior)
    assert evaluation.terms == dict(report.terms) and evaluation.cost == report.value
    assert evaluation.terms["clearance"] > 0 and evaluation.terms["time"] > 0
    assert evaluation.measures == dict(report.measures)
    back = Evaluation.from_record(json.loads(records.dumps(evaluation.to_record())))
    assert back.terms == evaluation.terms and back.measures == evaluation.measures
    # A record written before the terms existed reads back with none.
    old = {k: v for k, v in evaluation.to_record().items() if k not in ("terms", "measures")}
    assert Evaluation.from_record(json.loads(records.dumps(old))).terms == {}
