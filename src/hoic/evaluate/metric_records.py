"""The metrics hoic reports, one record each: what the evaluation computes, the reports print,
the targets bound and the experiments tabulate all read these records, so a metric's name,
unit, direction and precision are written once.

To add a metric: compute it (`hoic.evaluate.metrics` for a per-sequence metric, the evaluation
runner for one of the refinement's own), add its `Metric` here, and give it a target in
`hoic.evaluate.targets` if it has one.
"""

from __future__ import annotations

from dataclasses import dataclass

from hoic.errors import ConfigError


@dataclass(frozen=True)
class Metric:
    """One metric.

    Attributes:
        key: The JSON and CSV key.
        label: The Markdown row label, without the unit.
        unit: Unit of the value ("" when it has none).
        higher_is_better: Direction of improvement (↑ when true, ↓ otherwise).
        decimals: Digits after the point in Markdown.
        per_sequence: Whether `hoic.evaluate.metrics.evaluate_sequence` computes it from a
            sequence alone (of any method); otherwise it comes from a refinement's own
            bookkeeping, and a table shows it only when some column reports it.
        paper: Whether it is a column of the HOIC paper's Table 2.
    """

    key: str
    label: str
    unit: str
    higher_is_better: bool
    decimals: int
    per_sequence: bool = True
    paper: bool = False

    @property
    def optional(self) -> bool:
        """Whether a table shows the metric only when some column reports it."""
        return not self.per_sequence

    @property
    def heading(self) -> str:
        """The Markdown row label: name, unit and direction, e.g. ``"APE (px) ↓"``."""
        unit = f" ({self.unit})" if self.unit else ""
        return f"{self.label}{unit} {'↑' if self.higher_is_better else '↓'}"


METRICS: tuple[Metric, ...] = (
    Metric("ape_px", "APE", "px", False, 2, paper=True),
    Metric("obj_iou", "Object IoU", "0–1", True, 3, paper=True),
    Metric("phys_ratio", "Phys. ratio", "%", True, 1, paper=True),
    Metric("penetration_mm", "Penetration", "mm", False, 2, paper=True),
    Metric("hand_accel", "Hand acceleration", "m/s²", False, 2, paper=True),
    Metric("object_accel", "Object acceleration", "m/s²", False, 2, paper=True),
    Metric("tip_err_mm", "Fingertip error", "mm", False, 2),
    Metric("mpjpe_mm", "MPJPE", "mm", False, 2),
    Metric("obj_pos_err_mm", "Object position error", "mm", False, 2),
    Metric("obj_rot_err_deg", "Object rotation error", "deg", False, 2),
    Metric("comp_share", "Compensation share", "‖f_c‖/(m‖g‖)", False, 3, per_sequence=False),
    Metric("contact_support", "Contact support", "0–1", True, 3, per_sequence=False),
    Metric("resets_per_min", "Resets", "per min", False, 1, per_sequence=False),
)
"""Every metric, in table order: the HOIC paper's, the errors against ground truth, then the
refinement's own (the compensation metrics of design.md and the resets)."""

_BY_KEY: dict[str, Metric] = {m.key: m for m in METRICS}

SEQUENCE_METRICS: tuple[str, ...] = tuple(m.key for m in METRICS if m.per_sequence)
"""The keys of `evaluate_sequence`'s summary, in table order."""

PAPER_METRICS: tuple[str, ...] = tuple(m.key for m in METRICS if m.paper)
"""The keys of the paper's Table 2 columns."""

COMPENSATION_METRICS: tuple[str, ...] = ("comp_share", "contact_support")
"""Who carries the object: the compensation wrench's share of its weight, and the share of its
required force that the simulated contacts supply."""


def metric(key: str) -> Metric:
    """Returns the record of `key`.

    Raises:
        ConfigError: `key` names no metric.
    """
    found = _BY_KEY.get(key)
    if found is None:
        raise ConfigError(f"metric = {key!r} is unknown; use one of {', '.join(_BY_KEY)}")
    return found


def is_metric(key: str) -> bool:
    """Whether `key` names a metric."""
    return key in _BY_KEY
