"""The evaluation report: the metric table's JSON layout, Markdown and CSV writers, missing values,
and the per-frame plot."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hoic.errors import ConfigError
from hoic.evaluate.report import (
    METRICS,
    MetricTable,
    plot_frames,
    write_csv,
    write_json,
    write_markdown,
)

REQUIRED = (
    "ape_px",
    "obj_iou",
    "phys_ratio",
    "penetration_mm",
    "hand_accel",
    "object_accel",
    "tip_err_mm",
    "mpjpe_mm",
    "obj_pos_err_mm",
    "obj_rot_err_deg",
)
HOIC = {
    "ape_px": 13.094,
    "obj_iou": 0.78141,
    "phys_ratio": 91.06,
    "penetration_mm": 1.5749,
    "hand_accel": 0.7028,
    "object_accel": 0.7072,
    "tip_err_mm": 6.125,
    "mpjpe_mm": 5.5,
    "obj_pos_err_mm": 4.0,
    "obj_rot_err_deg": 2.25,
    "comp_share": 0.1234,
}
INPUT = {"ape_px": 12.75, "obj_iou": math.nan, "phys_ratio": 59.56, "penetration_mm": None}


@pytest.fixture()
def table() -> MetricTable:
    # Given out of order: the table puts input before hoic.
    return MetricTable.from_results({"hoic": HOIC, "input": INPUT})


def test_json_layout_is_exact(table: MetricTable, tmp_path: Path) -> None:
    path = write_json(table, tmp_path / "metrics.json")
    parsed = json.loads(path.read_text(encoding="utf-8"))
    expected_metrics = {
        key: {"input": INPUT.get(key), "hoic": HOIC[key]} for key in (*REQUIRED, "comp_share")
    }
    expected_metrics["obj_iou"]["input"] = None  # NaN
    assert parsed == {"columns": ["input", "hoic"], "metrics": expected_metrics}
    assert list(parsed["metrics"]) == [*REQUIRED, "comp_share"]  # row order kept
    assert "NaN" not in path.read_text(encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]  # no temporary left


def test_optional_rows_appear_only_when_reported() -> None:
    plain = MetricTable.from_results({"input": INPUT})
    assert [m.key for m in plain.rows] == list(REQUIRED)
    both = MetricTable.from_results({"hoic": {"contact_support": 0.8}, "pd_only": {}})
    assert both.columns == ("pd_only", "hoic")
    assert both.to_json()["metrics"]["contact_support"] == {"pd_only": None, "hoic": 0.8}
    assert "comp_share" not in both.to_json()["metrics"]


def test_markdown_has_every_row_and_column(table: MetricTable, tmp_path: Path) -> None:
    text = write_markdown(table, tmp_path / "metrics.md").read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[0] == "| metric | input | hoic |"
    rows = {line.split(" | ")[0].lstrip("| "): line for line in lines[2:] if line.startswith("|")}
    assert len(rows) == len(REQUIRED) + 1
    for metric in METRICS:
        if metric.key in (*REQUIRED, "comp_share"):
            assert metric.heading in rows
    assert rows["APE (px) ↓"] == "| APE (px) ↓ | 12.75 | 13.09 |"
    assert rows["Object IoU (0–1) ↑"] == "| Object IoU (0–1) ↑ | — | 0.781 |"
    assert rows["Phys. ratio (%) ↑"] == "| Phys. ratio (%) ↑ | 59.6 | 91.1 |"
    assert rows["Penetration (mm) ↓"] == "| Penetration (mm) ↓ | — | 1.57 |"
    assert rows["Hand acceleration (m/s²) ↓"].endswith("| — | 0.70 |")
    assert "↓ lower is better, ↑ higher is better" in text


def test_csv_round_trips(table: MetricTable, tmp_path: Path) -> None:
    path = write_csv(table, tmp_path / "metrics.csv")
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["metric"] for row in rows] == [*REQUIRED, "comp_share"]
    by_key = {row["metric"]: row for row in rows}
    assert by_key["hand_accel"]["unit"] == "m/s²"
    for key, row in by_key.items():
        assert float(row["hoic"]) == HOIC[key]  # full precision, not the Markdown rounding
        value = INPUT.get(key)
        if value is None or math.isnan(value):
            assert row["input"] == ""
        else:
            assert float(row["input"]) == value


@pytest.mark.parametrize(
    "results",
    [
        {"refined": {"ape_px": 1.0}},
        {"hoic": {"ape": 1.0}},
        {"hoic": {"ape_px": "12"}},
        {"hoic": {"ape_px": True}},
    ],
)
def test_bad_results_are_refused(results: dict) -> None:
    with pytest.raises(ConfigError, match="report"):
        MetricTable.from_results(results)


def test_plot_frames_writes_one_panel_per_quantity(tmp_path: Path) -> None:
    time = np.arange(90) / 30.0
    per_frame = {
        "residual force (N)": {"hoic": 0.1 * np.abs(np.sin(time)), "pd_only": np.abs(np.cos(time))},
        "tip error (mm)": {"input": 6.0 + np.sin(3 * time), "smoothing": 5.0 + 0 * time},
        "contacts": {"hoic": np.arange(80) % 7},
    }
    path = plot_frames(per_frame, 30.0, tmp_path / "frames.png", title="box")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as image:
        width, height = image.size
    assert width == 11 * 90 and height == round((2.3 * 3 + 0.6) * 90)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames.png"]


@pytest.mark.parametrize(
    "per_frame",
    [{}, {"tip error (mm)": {"ours": np.zeros(3)}}, {"force (N)": {"hoic": np.zeros((3, 3))}}],
)
def test_plot_frames_refuses_bad_input(per_frame: dict, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="plot_frames"):
        plot_frames(per_frame, 30.0, tmp_path / "frames.png")
    assert not (tmp_path / "frames.png").exists()


def test_every_table_and_target_names_a_metric_record() -> None:
    from hoic.evaluate.metric_records import SEQUENCE_METRICS, is_metric, metric
    from hoic.evaluate.targets import TARGETS
    from hoic.experiments import ablation, ceiling, table2

    keys = [*table2.METRICS, *ablation.REPORTED, *ablation.ABLATION_METRICS]
    keys += [t.metric for t in TARGETS] + [m.key for m in ceiling.METRICS[:-1]]
    assert all(is_metric(key) for key in keys)
    assert all(metric(key).per_sequence for key in SEQUENCE_METRICS)
    assert not metric("resets_per_min").per_sequence
