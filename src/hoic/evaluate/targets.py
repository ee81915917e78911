"""The acceptance targets of a refinement, checked against its kinematic input.

A refinement should be physically real (the paper's Phys. ratio, little penetration, smoother
than the input), as accurate as its input against ground truth (fingertips, object position,
IoU, APE), rarely put back on the input, and carried by its contacts rather than by the
compensation wrench. `check_targets` reads the ``metrics`` mapping of `MetricTable.to_json`
(``{metric: {column: value}}``), as ``metrics.json`` holds it, plus ``resets_per_min``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from hoic.evaluate.metric_records import metric as metric_record


@dataclass(frozen=True)
class TargetCheck:
    """One target and whether the refinement meets it.

    Attributes:
        metric: The metric key (`hoic.evaluate.metric_records.METRICS`).
        rule: The target, readable (e.g. ``≤ 0.8 × input``).
        value: The refinement's value (NaN when missing).
        bound: The value it is compared with (NaN when missing).
        met: Whether the target holds (False when a value is missing).
    """

    metric: str
    rule: str
    value: float
    bound: float
    met: bool


@dataclass(frozen=True)
class Target:
    """A bound on one metric: ``value <op> max/min(absolute, relative × input + offset)``.

    A metric where higher is better (`hoic.evaluate.metric_records`) gets a lower bound
    (``≥``), the others an upper bound (``≤``).

    Attributes:
        metric: The metric key.
        absolute: A fixed bound, or None.
        relative: A multiple of the input's value, or None.
        strict_relative: Whether the relative bound is strict (``<``/``>``).
        offset: Added to the relative bound (e.g. −0.02: IoU at most 0.02 below the input's).
    """

    metric: str
    absolute: float | None = None
    relative: float | None = None
    strict_relative: bool = False
    offset: float = 0.0

    def __post_init__(self) -> None:
        metric_record(self.metric)  # a known metric

    @property
    def higher_is_better(self) -> bool:
        """Whether the bound is a lower one (the metric's direction)."""
        return metric_record(self.metric).higher_is_better

    def rule(self) -> str:
        """The target in words, e.g. ``≤ 1 and < input``."""
        parts = []
        if self.absolute is not None:
            parts.append(f"{'≥' if self.higher_is_better else '≤'} {self.absolute:g}")
        if self.relative is not None:
            op = ">" if self.higher_is_better else "<"
            op = op if self.strict_relative else op + "="
            op = {"<=": "≤", ">=": "≥"}.get(op, op)
            scale = "" if self.relative == 1.0 else f"{self.relative:g} × "
            shift = "" if not self.offset else f" {'+−'[self.offset < 0]} {abs(self.offset):g}"
            parts.append(f"{op} {scale}input{shift}")
        return " and ".join(parts)

    def check(self, value: float, reference: float) -> TargetCheck:
        """Checks the refinement's `value` against the input's `reference`."""
        bounds = []
        met = math.isfinite(value)
        if self.absolute is not None:
            bounds.append(self.absolute)
            met = met and (
                value >= self.absolute if self.higher_is_better else value <= self.absolute
            )
        if self.relative is not None:
            bound = self.relative * reference + self.offset
            bounds.append(bound)
            if not math.isfinite(bound):
                met = False
            elif self.higher_is_better:
                met = met and (value > bound if self.strict_relative else value >= bound)
            else:
                met = met and (value < bound if self.strict_relative else value <= bound)
        tightest = (max if self.higher_is_better else min)(bounds) if bounds else math.nan
        return TargetCheck(self.metric, self.rule(), value, tightest, met)


TARGETS: tuple[Target, ...] = (
    Target("tip_err_mm", relative=1.0),
    Target("obj_pos_err_mm", relative=1.0),
    Target("obj_iou", relative=1.0, offset=-0.02),
    Target("ape_px", relative=1.1),
    Target("resets_per_min", absolute=2.0),
    Target("phys_ratio", absolute=95.0),
    Target("penetration_mm", absolute=0.5),
    Target("contact_support", absolute=0.9),
    Target("comp_share", absolute=0.05),
    Target("hand_accel", relative=0.8),
    Target("object_accel", relative=0.8),
)
"""The targets of a refinement on a test sequence against its kinematic input: as accurate as
the input, at most 2 resets a minute, and physical."""


def check_targets(
    metrics: Mapping[str, Mapping[str, float | None]],
    column: str = "hoic",
    reference: str = "input",
    targets: tuple[Target, ...] = TARGETS,
) -> list[TargetCheck]:
    """Checks one column of a metric table against the targets.

    Args:
        metrics: ``{metric: {column: value}}``, None or NaN where missing.
        column: The refinement's column.
        reference: The kinematic input's column.
        targets: The targets.
    """

    def value(metric: str, name: str) -> float:
        number = metrics.get(metric, {}).get(name)
        return math.nan if number is None else float(number)

    return [t.check(value(t.metric, column), value(t.metric, reference)) for t in targets]


def format_checks(checks: list[TargetCheck]) -> str:
    """The checks as a Markdown table."""
    lines = ["| target | refined | bound | met |", "|:---|---:|---:|:---:|"]
    for c in checks:
        value, bound = (f"{x:.3g}" if math.isfinite(x) else "—" for x in (c.value, c.bound))
        lines.append(f"| {c.metric} {c.rule} | {value} | {bound} | {'yes' if c.met else 'no'} |")
    return "\n".join(lines)
