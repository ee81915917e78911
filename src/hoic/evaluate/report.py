"""Evaluation reports: a table of metrics (rows) by method (columns), written as Markdown, CSV and
JSON, and per-frame curves of the methods over time.

The columns are the methods `hoic evaluate` compares, always in the order of `COLUMNS`: the
tracker's ``input``, the ``smoothing`` baseline (`hoic.evaluate.baselines`), ``pd_only`` (PD
tracking of the input in the simulator, without a policy) and ``hoic``; a table holds any subset.
The rows are the metrics of `hoic.evaluate.metric_records.METRICS`, in that order; the optional
ones (the refinement's own) appear only when a column reports them. A missing or non-finite
value is written as "—" (Markdown), an empty cell (CSV) or ``null`` (JSON).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hoic.errors import ConfigError
from hoic.evaluate.metric_records import METRICS, Metric, is_metric
from hoic.io_utils import atomic_path, json_safe, write_json_atomic, write_text_atomic

COLUMNS: tuple[str, ...] = ("input", "smoothing", "pd_only", "hoic")
"""The methods, in column order."""

MISSING = "—"
"""How Markdown shows a missing value."""

_COLOURS: dict[str, str] = {"input": "C0", "smoothing": "C1", "pd_only": "C2", "hoic": "C3"}


@dataclass(frozen=True)
class MetricTable:
    """Metric values by method. Build it with `MetricTable.from_results`.

    Attributes:
        columns: The methods present, in `COLUMNS` order (or the order given).
        rows: The metrics shown, in `METRICS` order: every required one, and the optional ones
            that some column reports.
        values: ``values[metric][column]``: the value, NaN where missing.
    """

    columns: tuple[str, ...]
    rows: tuple[Metric, ...]
    values: Mapping[str, Mapping[str, float]]

    @classmethod
    def from_results(
        cls,
        results: Mapping[str, Mapping[str, float | None]],
        order: tuple[str, ...] = COLUMNS,
    ) -> MetricTable:
        """Collects per-method results into a table.

        Args:
            results: For each method (a name of `order`), its metrics by key (`METRICS`), e.g.
                what the evaluation computed for that method's output; ``None`` or NaN for a
                value that could not be computed. Keys a method lacks are missing.
            order: The known methods, in column order (`COLUMNS`; an experiment's variants).

        Raises:
            ConfigError: A method or metric name is unknown, or a value is not a number.
        """
        for column, metrics in results.items():
            if column not in order:
                raise ConfigError(
                    f"report column = {column!r} is unknown; use one of {', '.join(order)}"
                )
            for key, value in metrics.items():
                if not is_metric(key):
                    raise ConfigError(
                        f"report metric = {key!r} (column {column!r}) is unknown; use one of "
                        f"{', '.join(m.key for m in METRICS)}"
                    )
                if value is not None and not _is_real(value):
                    raise ConfigError(
                        f"report value {column}.{key} = {value!r} is not a number; give a float "
                        "(None or NaN where it is missing)"
                    )
        columns = tuple(c for c in order if c in results)
        reported = {key for metrics in results.values() for key in metrics}
        rows = tuple(m for m in METRICS if not m.optional or m.key in reported)
        values = {m.key: {c: _as_float(results[c].get(m.key)) for c in columns} for m in rows}
        return cls(columns=columns, rows=rows, values=values)

    def to_json(self) -> dict[str, object]:
        """Returns ``{"columns": [...], "metrics": {METRIC: {COLUMN: value or None}}}``."""
        return {
            "columns": list(self.columns),
            "metrics": {
                m.key: json_safe({c: self.values[m.key][c] for c in self.columns})
                for m in self.rows
            },
        }

    def to_markdown(self) -> str:
        """Returns a Markdown table (rows labelled with unit and direction) and a legend line."""
        lines = [
            "| metric | " + " | ".join(self.columns) + " |",
            "|:---|" + "---:|" * len(self.columns),
        ]
        for m in self.rows:
            cells = [_format(self.values[m.key][c], m.decimals) for c in self.columns]
            lines.append(f"| {m.heading} | " + " | ".join(cells) + " |")
        lines += ["", f"↓ lower is better, ↑ higher is better; {MISSING} not available."]
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """Returns CSV text: a header ``metric,unit,<columns>``, then one row per metric with
        the values at full precision (``repr``), empty where missing."""
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["metric", "unit", *self.columns])
        for m in self.rows:
            cells = [self.values[m.key][c] for c in self.columns]
            writer.writerow([m.key, m.unit, *(repr(v) if math.isfinite(v) else "" for v in cells)])
        return buffer.getvalue()


def write_markdown(
    table: MetricTable,
    path: str | os.PathLike[str],
    sections: Mapping[str, MetricTable] | None = None,
) -> Path:
    """Writes `MetricTable.to_markdown` to `path` atomically and returns the path.

    Args:
        table: The table.
        path: The output file.
        sections: More tables under their headings (e.g. the metrics over some frames),
            written after it.
    """
    parts = [table.to_markdown()]
    parts += [f"\n## {heading}\n\n{t.to_markdown()}" for heading, t in (sections or {}).items()]
    write_text_atomic(path, "".join(parts))
    return Path(path)


def write_csv(table: MetricTable, path: str | os.PathLike[str]) -> Path:
    """Writes `MetricTable.to_csv` to `path` atomically and returns the path."""
    write_text_atomic(path, table.to_csv())
    return Path(path)


def write_json(
    table: MetricTable,
    path: str | os.PathLike[str],
    subsets: Mapping[str, MetricTable] | None = None,
) -> Path:
    """Writes `MetricTable.to_json` (indented, missing values as null) to `path` atomically and
    returns the path.

    Args:
        table: The table.
        path: The output file.
        subsets: More tables by key, each written as its ``metrics`` under that key.
    """
    document = table.to_json()
    document.update({key: t.to_json()["metrics"] for key, t in (subsets or {}).items()})
    write_json_atomic(path, document, indent=2)
    return Path(path)


def plot_frames(
    per_frame: Mapping[str, Mapping[str, NDArray[np.floating]]],
    fps: float,
    path: str | os.PathLike[str],
    title: str | None = None,
) -> Path:
    """Draws per-frame curves over time: one subplot per quantity, one line per method.

    Args:
        per_frame: For each quantity, its y-axis label with the unit (e.g. ``"tip error
            (mm)"``), the per-frame values (T,) of each method (names of `COLUMNS`; the
            methods may have different T).
        fps: Frame rate (Hz) of the values.
        path: Output PNG (written atomically).
        title: Figure title, or None.

    Returns:
        The path written.

    Raises:
        ConfigError: Nothing to plot, an unknown method, or values that are not (T,).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not per_frame:
        raise ConfigError("plot_frames got no quantities; pass {quantity: {method: values}}")
    curves = {quantity: _curves(quantity, series) for quantity, series in per_frame.items()}
    figure = Figure(figsize=(11, 2.3 * len(curves) + 0.6), constrained_layout=True)
    FigureCanvasAgg(figure)
    axes = figure.subplots(len(curves), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (quantity, series) in zip(axes, curves.items(), strict=True):
        for column, values in series.items():
            time = np.arange(values.size) / fps
            ax.plot(time, values, lw=0.9, color=_COLOURS[column], label=column)
        ax.set_ylabel(quantity)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    if title:
        figure.suptitle(title)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=90, format="png")
    return Path(path)


def _curves(
    quantity: str, series: Mapping[str, NDArray[np.floating]]
) -> dict[str, NDArray[np.float64]]:
    """The quantity's curves as float arrays, in `COLUMNS` order."""
    for column, values in series.items():
        if column not in COLUMNS:
            raise ConfigError(
                f"plot_frames method = {column!r} ({quantity!r}) is unknown; use one of "
                f"{', '.join(COLUMNS)}"
            )
        if np.ndim(values) != 1:
            raise ConfigError(
                f"plot_frames values of {column!r} for {quantity!r} have shape "
                f"{np.shape(values)}; give one value per frame, shape (T,) (take the norm of "
                "vectors first)"
            )
    return {c: np.asarray(series[c], dtype=np.float64) for c in COLUMNS if c in series}


def _is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def _as_float(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _format(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}" if math.isfinite(value) else MISSING
