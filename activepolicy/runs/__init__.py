"""Runs: configs (schema and validation), experiments (trials in parallel), and their records.

- :mod:`activepolicy.runs.config`: load, resolve and validate TOML configs;
- :mod:`activepolicy.runs.experiment`: build a run's pieces from a config and run its trials;
- :mod:`activepolicy.runs.records`: the run directory (atomic writes, the evaluation log, the
  trial arrays).
"""
