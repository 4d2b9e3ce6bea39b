"""The campaign's summary: ``summary.md`` and ``plots/`` from the results table.

Per family: a run counts once for every family its world contains (a world of an L and a wall counts
for ``l_shape`` and for ``wall``); hand-made worlds count under their world's name. Plots: completion
rate and collisions per family (bars), coverage and volume error per family (box plots).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

SUMMARY_MD = "summary.md"
PLOTS_DIR = "plots"


def groups(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    """Rows by family (see the module docstring)."""
    out: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        for family in (str(row.get("families") or "") or str(row.get("world"))).split("+"):
            out.setdefault(family, []).append(row)
    return dict(sorted(out.items()))


def _values(rows: Sequence[Mapping[str, Any]], key: str) -> list[float]:
    return [
        float(r[key]) for r in rows if isinstance(r.get(key), (int, float)) and math.isfinite(float(r[key]))
    ]


def stats(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Completion, collisions, least clearance, coverage and volume-error figures of some rows."""
    cov, vol, clr = _values(rows, "coverage"), _values(rows, "volume_error"), _values(rows, "min_clearance_m")
    n = len(rows)
    return {
        "runs": n,
        "completion": round(sum(bool(r.get("complete")) for r in rows) / n, 3) if n else None,
        "collisions": sum(int(r.get("collisions") or 0) for r in rows),
        "runs_with_collision": sum(1 for r in rows if int(r.get("collisions") or 0) > 0),
        "min_clearance_m": round(min(clr), 3) if clr else None,
        "coverage_median": round(statistics.median(cov), 3) if cov else None,
        "coverage_min": round(min(cov), 3) if cov else None,
        "volume_error_median": round(statistics.median(vol), 3) if vol else None,
    }


def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def summary_markdown(name: str, rows: Sequence[Mapping[str, Any]], planned: int) -> str:
    """The summary page: totals, per family, per fault, and each run that did not complete."""
    total = stats(rows)
    lines = [
        f"# Campaign {name}",
        "",
        f"{len(rows)} of {planned} runs finished. Completion {_cell(total['completion'])}, "
        f"{total['collisions']} collisions in {total['runs_with_collision']} runs, least true clearance "
        f"{_cell(total['min_clearance_m'])} m, coverage median {_cell(total['coverage_median'])} "
        f"(min {_cell(total['coverage_min'])}), volume error median {_cell(total['volume_error_median'])}.",
        "",
    ]
    head = (
        "| {} | runs | completion | collisions | min clearance (m) | coverage median | coverage min "
        "| volume error median |"
    )
    for title, by in (
        ("family", groups(rows)),
        ("fault", _by(rows, "fault")),
        ("mission", _by(rows, "mission")),
    ):
        lines += [f"## By {title}", "", head.format(title), "|---|---|---|---|---|---|---|---|"]
        for key, sub in by.items():
            s = stats(sub)
            lines.append(
                f"| {key} | {s['runs']} | {_cell(s['completion'])} | {s['collisions']} | "
                f"{_cell(s['min_clearance_m'])} | {_cell(s['coverage_median'])} | "
                f"{_cell(s['coverage_min'])} | {_cell(s['volume_error_median'])} |"
            )
        lines.append("")
    failed = [r for r in rows if not r.get("complete")]
    lines += ["## Runs that did not complete", ""]
    if not failed:
        lines.append("None.")
    else:
        lines += ["| run | families | outcome | reason |", "|---|---|---|---|"]
        for r in failed:
            reason = str(r.get("failure_reason") or "").replace("|", "/")
            lines.append(
                f"| {r['run_id']} | {r.get('families') or r.get('world')} | {r.get('outcome')} | {reason} |"
            )
    return "\n".join(lines) + "\n"


def _by(rows: Sequence[Mapping[str, Any]], key: str) -> dict[str, list[Mapping[str, Any]]]:
    out: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        out.setdefault(str(row.get(key)), []).append(row)
    return out


def write_plots(rows: Sequence[Mapping[str, Any]], directory: Path) -> list[Path]:
    """completion.png, collisions.png, coverage.png, volume_error.png (none for an empty table)."""
    if not rows:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    by = groups(rows)
    names = list(by)
    written = []
    bars = (
        ("completion.png", "completion rate", [stats(by[n])["completion"] or 0.0 for n in names]),
        ("collisions.png", "runs with a collision", [stats(by[n])["runs_with_collision"] for n in names]),
    )
    for file, label, values in bars:
        fig, ax = plt.subplots(figsize=(max(4.0, 0.8 * len(names) + 2), 3.2))
        ax.bar(names, values, color="tab:blue" if "completion" in file else "tab:red")
        ax.set_ylabel(label)
        ax.set_title(f"{label} per family")
        if "completion" in file:
            ax.set_ylim(0, 1)
        ax.tick_params(axis="x", rotation=30)
        fig.tight_layout()
        fig.savefig(directory / file)
        plt.close(fig)
        written.append(directory / file)
    for file, key, label in (
        ("coverage.png", "coverage", "surface coverage"),
        ("volume_error.png", "volume_error", "volume error (relative)"),
    ):
        data = [_values(by[n], key) for n in names]
        fig, ax = plt.subplots(figsize=(max(4.0, 0.8 * len(names) + 2), 3.2))
        shown = [(n, d) for n, d in zip(names, data, strict=True) if d]
        if shown:
            ax.boxplot([d for _, d in shown])
            ax.set_xticks(range(1, len(shown) + 1), [n for n, _ in shown])
        ax.set_ylabel(label)
        ax.set_title(f"{label} per family")
        ax.tick_params(axis="x", rotation=30)
        fig.tight_layout()
        fig.savefig(directory / file)
        plt.close(fig)
        written.append(directory / file)
    return written
