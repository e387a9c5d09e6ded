"""Benchmarks: raw MJX physics, the env step, the gait kernel, training against Brax PPO, the exploration-noise floor
and the XLA:CPU hang count, one ``python -m experiments.bench.<name>`` command each (docs/benchmarks.md)."""
