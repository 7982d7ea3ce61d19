"""Runs: configs (schema and validation), experiments (trials in parallel), and their records.

- :mod:`activepolicy.runs.config`: load, resolve and validate TOML configs;
- :mod:`activepolicy.runs.build`: a run's pieces (scenario, true world, policy, cost) from a
  config; :mod:`activepolicy.runs.trial`: one trial, as a worker runs it;
- :mod:`activepolicy.runs.experiment`: a run's trials, in parallel
  (:mod:`activepolicy.runs.parallel`), its summary (:mod:`activepolicy.runs.summary`), and the
  caller's finish step (:mod:`activepolicy.runs.finish`);
- :mod:`activepolicy.runs.records` and :mod:`activepolicy.runs.rundir`: the run directory
  (atomic writes, the evaluation log, the trial arrays; the lock and the manifest);
- :mod:`activepolicy.runs.suite`, :mod:`~activepolicy.runs.sweep`,
  :mod:`~activepolicy.runs.stats`, :mod:`~activepolicy.runs.ranking` and
  :mod:`~activepolicy.runs.benchmark`: a benchmark's suite, statistics, leaderboard and running.

The run layer writes records and draws nothing: the views (:mod:`activepolicy.views`) are
handed to it as a finish step by :mod:`activepolicy.api`.
"""
