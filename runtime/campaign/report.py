"""``DIR/report.md`` of a campaign with its plots (``DIR/plots/*.png``, matplotlib): success of
objective (5) per base scenario, histograms of the maximum distance, speed error and yaw error
after the transient, and success against each drawn or grid parameter."""

from __future__ import annotations

import math
import os
import pathlib
from typing import Any

import numpy as np
from quadpath.campaign import store
from quadpath.campaign.spec import Campaign

_HISTOGRAMS = (
    ("max_dist_after_transient", "max distance after the transient (m)", 1.0),
    ("max_speed_error_after_transient", "max speed error after the transient (m/s)", 1.0),
    ("max_yaw_error_after_transient", "max yaw error after the transient (deg)", 180.0 / math.pi),
)


def _success_columns(campaign: Campaign) -> list[tuple[str, str]]:
    return [("objective_5_met", "objective (5)")] + [(f"{n}_met", n) for n in campaign.thresholds]


def _rate(values: list[Any]) -> float:
    return float(np.mean([bool(v) for v in values])) if values else float("nan")


def _plot_bases(cols: dict[str, list], campaign: Campaign, file: pathlib.Path) -> None:
    import matplotlib.pyplot as plt

    bases = [b.name for b in campaign.bases]
    success = _success_columns(campaign)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.8 * len(bases) + 2), 4), constrained_layout=True)
    width = 0.8 / len(success)
    x = np.arange(len(bases))
    for j, (col, label) in enumerate(success):
        rates = [100 * _rate([m for m, b in zip(cols[col], cols["base"], strict=True) if b == name]) for name in bases]
        ax.bar(x + (j - (len(success) - 1) / 2) * width, rates, width, label=label)
    ax.set_xticks(x, bases, rotation=30, ha="right")
    ax.set_ylabel("flights meeting the thresholds (%)")
    ax.set_ylim(0, 100)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.savefig(file, dpi=150)
    plt.close(fig)


def _plot_histograms(cols: dict[str, list], file: pathlib.Path) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), constrained_layout=True)
    for ax, (col, label, scale) in zip(axes, _HISTOGRAMS, strict=True):
        v = np.array([x * scale for x in cols[col] if x is not None and math.isfinite(x) and x > 0])
        if v.size:
            bins = np.logspace(math.log10(v.min()), math.log10(v.max()) + 1e-9, 30) if v.max() > v.min() else 10
            ax.hist(v, bins=bins)
            ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("flights")
    fig.savefig(file, dpi=150)
    plt.close(fig)


def _plot_parameter(cols: dict[str, list], key: str, file: pathlib.Path) -> None:
    import matplotlib.pyplot as plt

    met = np.array([bool(m) for m in cols["objective_5_met"]])
    values = cols[key]
    fig, ax = plt.subplots(figsize=(5.5, 3.4), constrained_layout=True)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values) and len(set(values)) > 8:
        v = np.asarray(values, dtype=float)
        edges = np.unique(np.quantile(v, np.linspace(0, 1, 11)))
        idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, len(edges) - 2)
        centers = [0.5 * (edges[i] + edges[i + 1]) for i in range(len(edges) - 1)]
        rates = [100 * met[idx == i].mean() if np.any(idx == i) else np.nan for i in range(len(edges) - 1)]
        ax.plot(centers, rates, "o-")
        ax.set_xlabel(f"{key} (deciles)")
    else:
        cats = sorted(set(values), key=str)
        rates = [100 * met[[v == c for v in values]].mean() for c in cats]
        ax.bar([str(c) for c in cats], rates)
        ax.set_xlabel(key)
    ax.set_ylabel("objective (5) met (%)")
    ax.set_ylim(0, 100)
    fig.savefig(file, dpi=150)
    plt.close(fig)


def _fmt(x: Any, scale: float = 1.0) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x * scale:.4g}"


def write_report(campaign: Campaign, out_dir: str | os.PathLike) -> pathlib.Path:
    """Write ``out_dir/report.md`` and ``out_dir/plots/`` from the stored rows; returns the report."""
    import matplotlib

    matplotlib.use("Agg")
    out = pathlib.Path(out_dir)
    table = store.read_rows(out)
    if table is None:
        raise ValueError(f"out_dir: no flights stored in {store.dataset_dir(out)}")
    cols = table.to_pydict()
    n = len(cols["flight"])
    plots = out / "plots"
    plots.mkdir(exist_ok=True)
    _plot_bases(cols, campaign, plots / "success_per_base.png")
    _plot_histograms(cols, plots / "histograms.png")
    params = [d.key for d in campaign.draws] + [k for k, _ in campaign.grid]
    for key in params:
        _plot_parameter(cols, key, plots / f"success_vs_{key}.png")

    success = _success_columns(campaign)
    lines = [f"# Campaign {campaign.name}", "",
             f"{n} of {campaign.total_flights} flights stored (`{store.DATASET}`), seed {campaign.seed}, "
             f"bases: {', '.join(b.name for b in campaign.bases)}."
             + ("" if campaign.engine is None else f" Engine: {campaign.engine}."), ""]
    thresholds = ", ".join(f"{label}: {campaign.thresholds[label]}" for _, label in success[1:])
    lines += ["Success = the thresholds met for every sample after the transient; objective (5) uses each "
              "scenario's `[objective]`" + (f"; {thresholds}." if thresholds else "."), ""]
    header = "| base | flights | " + " | ".join(label for _, label in success) + " | diverged | errors |"
    lines += [header, "|" + "---|" * (4 + len(success))]
    for name in ["all"] + [b.name for b in campaign.bases]:
        sel = [i for i in range(n) if name == "all" or cols["base"][i] == name]
        if not sel:
            continue
        cells = [f"{sum(bool(cols[c][i]) for i in sel)} ({100 * _rate([cols[c][i] for i in sel]):.1f} %)"
                 for c, _ in success]
        div = sum(cols["diverged"][i] is True for i in sel)
        err = sum(cols["error"][i] is not None for i in sel)
        lines.append(f"| {name} | {len(sel)} | " + " | ".join(cells) + f" | {div} | {err} |")
    lines += ["", "| metric (completed flights) | median | 90th percentile | max |", "|---|---|---|---|"]
    for col, label, scale in _HISTOGRAMS:
        v = np.array([x for x in cols[col] if x is not None and math.isfinite(x)])
        q = np.percentile(v, [50, 90, 100]) if v.size else [float("nan")] * 3
        lines.append(f"| {label} | {_fmt(q[0], scale)} | {_fmt(q[1], scale)} | {_fmt(q[2], scale)} |")
    wall = [w for w in cols["wall_s"] if w is not None]
    lines += ["", f"Flight wall time on the workers: median {np.median(wall):.3g} s, total {sum(wall):.4g} s.", "",
              "![success per base scenario](plots/success_per_base.png)", "",
              "![histograms](plots/histograms.png)", ""]
    lines += [f"![success against {k}](plots/success_vs_{k}.png)" for k in params]
    errors = [(cols["flight"][i], cols["error"][i]) for i in range(n) if cols["error"][i] is not None]
    if errors:
        lines += ["", f"## Flights that raised ({len(errors)})", ""]
        lines += [f"- flight {f}: {e}" for f, e in errors[:20]]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
