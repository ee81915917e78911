"""The acceptance targets of a refinement (`hoic.evaluate.targets`) on hand-made metric tables."""

from __future__ import annotations

import math

import pytest

from hoic.errors import ConfigError
from hoic.evaluate.targets import TARGETS, Target, check_targets, format_checks


def test_an_absolute_lower_bound() -> None:
    target = Target("phys_ratio", absolute=90.0)
    assert target.rule() == "≥ 90"
    assert target.check(90.0, math.nan).met  # the input does not matter
    assert not target.check(89.9, 100.0).met
    assert target.check(95.0, 0.0).bound == 90.0


def test_an_absolute_upper_bound() -> None:
    target = Target("comp_share", absolute=0.2)
    assert target.rule() == "≤ 0.2"
    assert target.check(0.2, math.nan).met
    assert not target.check(0.21, math.nan).met


def test_a_relative_bound_scales_the_input() -> None:
    target = Target("hand_accel", relative=0.8)
    assert target.rule() == "≤ 0.8 × input"
    check = target.check(0.8, 1.0)
    assert check.met and check.bound == pytest.approx(0.8)
    assert not target.check(0.81, 1.0).met
    higher = Target("obj_iou", relative=1.0)
    assert higher.rule() == "≥ input"
    assert higher.check(0.7, 0.7).met and not higher.check(0.69, 0.7).met


def test_a_strict_relative_bound_with_an_absolute_one() -> None:
    """Penetration: at most 1 mm and less than the input's; the bound is the tighter one."""
    target = Target("penetration_mm", absolute=1.0, relative=1.0, strict_relative=True)
    assert target.rule() == "≤ 1 and < input"
    assert not target.check(0.5, 0.5).met  # equal to the input: not less
    assert target.check(0.49, 0.5).met
    assert target.check(0.49, 0.5).bound == 0.5
    above = target.check(1.1, 2.0)  # less than the input, above 1 mm
    assert not above.met and above.bound == 1.0
    strict_higher = Target("obj_iou", relative=1.0, strict_relative=True)
    assert strict_higher.rule() == "> input"
    assert not strict_higher.check(1.0, 1.0).met and strict_higher.check(1.01, 1.0).met


@pytest.mark.parametrize(
    ("value", "reference"), [(math.nan, 1.0), (0.1, math.nan), (math.nan, math.nan)]
)
def test_a_missing_value_or_input_is_not_met(value: float, reference: float) -> None:
    target = Target("tip_err_mm", relative=1.0)
    check = target.check(value, reference)
    assert not check.met
    assert math.isnan(check.bound) == math.isnan(reference)


def test_an_absolute_target_with_a_missing_value_is_not_met() -> None:
    check = Target("contact_support", absolute=0.8).check(math.nan, 1.0)
    assert not check.met and check.bound == 0.8 and math.isnan(check.value)


def _table(hoic: dict[str, float | None], inputs: dict[str, float | None]):
    keys = set(hoic) | set(inputs)
    return {k: {"input": inputs.get(k), "hoic": hoic.get(k)} for k in keys}


GOOD_INPUT = {
    "phys_ratio": 70.0,
    "penetration_mm": 0.9,
    "hand_accel": 1.0,
    "object_accel": 2.0,
    "tip_err_mm": 6.0,
    "obj_pos_err_mm": 4.0,
    "obj_iou": 0.6,
    "ape_px": 4.0,
    "resets_per_min": 0.0,
    "contact_support": None,  # kinematic columns have none
    "comp_share": None,
}
GOOD_HOIC = {
    "phys_ratio": 95.0,
    "penetration_mm": 0.3,
    "hand_accel": 0.5,
    "object_accel": 1.0,
    "tip_err_mm": 5.0,
    "obj_pos_err_mm": 4.0,
    "obj_iou": 0.585,
    "ape_px": 4.4,
    "resets_per_min": 2.0,
    "contact_support": 0.9,
    "comp_share": 0.05,
}


def test_check_targets_reads_a_metric_table() -> None:
    checks = check_targets(_table(GOOD_HOIC, GOOD_INPUT))
    assert [c.metric for c in checks] == [t.metric for t in TARGETS]
    assert all(c.met for c in checks), [c for c in checks if not c.met]
    by_metric = {c.metric: c for c in checks}
    assert by_metric["hand_accel"].bound == pytest.approx(0.8)
    assert by_metric["object_accel"].bound == pytest.approx(1.6)
    assert by_metric["obj_iou"].bound == pytest.approx(0.58)  # 0.02 below the input's
    assert by_metric["ape_px"].bound == pytest.approx(4.4)
    assert by_metric["penetration_mm"].bound == 0.5
    assert by_metric["tip_err_mm"].value == 5.0
    worse = {"obj_iou": 0.579, "ape_px": 4.41, "resets_per_min": 2.01, "phys_ratio": 94.9}
    checks = check_targets(_table({**GOOD_HOIC, **worse}, GOOD_INPUT))
    assert {c.metric for c in checks if not c.met} == set(worse)


def test_each_failed_target_is_reported() -> None:
    hoic = {**GOOD_HOIC, "hand_accel": 0.9, "obj_iou": float("nan"), "comp_share": 3.1}
    del hoic["contact_support"]
    checks = {c.metric: c for c in check_targets(_table(hoic, GOOD_INPUT))}
    failed = {name for name, c in checks.items() if not c.met}
    assert failed == {"hand_accel", "obj_iou", "contact_support", "comp_share"}
    assert math.isnan(checks["contact_support"].value)
    # an input without the metric: the relative target cannot be met
    inputs = {**GOOD_INPUT, "tip_err_mm": float("nan")}
    assert not {c.metric: c for c in check_targets(_table(GOOD_HOIC, inputs))}["tip_err_mm"].met


def test_other_columns_and_targets() -> None:
    metrics = {"phys_ratio": {"pd_only": 0.4, "smoothing": 72.0}}
    targets = (Target("phys_ratio", absolute=50.0), Target("hand_accel", 1.0))
    checks = check_targets(metrics, column="smoothing", reference="pd_only", targets=targets)
    assert [(c.metric, c.met) for c in checks] == [("phys_ratio", True), ("hand_accel", False)]


def test_format_checks_is_a_markdown_table() -> None:
    hoic = {**GOOD_HOIC, "comp_share": 3.129}
    checks = check_targets(_table(hoic, GOOD_INPUT))
    lines = format_checks(checks).splitlines()
    assert lines[0] == "| target | refined | bound | met |"
    assert lines[1] == "|:---|---:|---:|:---:|"
    assert len(lines) == 2 + len(TARGETS)
    assert "| phys_ratio ≥ 95 | 95 | 95 | yes |" in lines
    assert "| penetration_mm ≤ 0.5 | 0.3 | 0.5 | yes |" in lines
    assert "| comp_share ≤ 0.05 | 3.13 | 0.05 | no |" in lines
    assert "| hand_accel ≤ 0.8 × input | 0.5 | 0.8 | yes |" in lines
    assert "| obj_iou ≥ input − 0.02 | 0.585 | 0.58 | yes |" in lines
    missing = format_checks([Target("obj_iou", relative=1.0).check(math.nan, math.nan)])
    assert missing.splitlines()[2] == "| obj_iou ≥ input | — | — | no |"


def test_a_target_takes_its_direction_from_the_metric_record() -> None:
    assert Target("obj_iou", absolute=0.5).rule() == "≥ 0.5"
    assert Target("ape_px", absolute=5.0).rule() == "≤ 5"
    with pytest.raises(ConfigError, match="metric = 'iou' is unknown"):
        Target("iou", absolute=0.5)
