"""The synthetic benchmark: ground truth simulated with the hand alone carrying the object
(`hoic.benchmark.synth`), corrupted by a tracker model (`hoic.benchmark.tracker`), and written
as train, validation and test splits of `hoic.sequence/1` files (`hoic.benchmark.splits`).

It sits above `hoic.physics` (it simulates and audits) and beside `hoic.envs`; nothing below it
imports it. See docs/benchmark.md.
"""
