"""Tactile success by calibration and condition, from `tactile-grasp bench` outputs.

    python scripts/bench_figure.py OUT.svg BENCH.json [BENCH.json ...]

Each bench.json's "summary" rows (one per calibration, rule, condition, rate and scene
category) are merged; a later file's rows replace an earlier file's rows of the same
configuration. The figure shows the attainable scenes: one panel per closing rule and rate,
calibrations as groups, conditions as bars. Needs matplotlib (not a dependency of the package).
"""

from __future__ import annotations

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CONDITIONS = ["near", "no-tare", "far"]
ORDER = ["none", "model-based", "paper-mlp", "full-state-mlp", "residual-mlp", "oracle"]


def main(out: str, paths: list[str]) -> None:
    rows: dict[tuple, dict] = {}
    for p in paths:
        with open(p) as f:
            for r in json.load(f)["summary"]:
                if r["category"] == "attainable":
                    rows[(r["calibration"], r["rule"], r["condition"], r["rate_hz"])] = r
    panels = sorted({(k[1], k[3]) for k in rows}, key=lambda p: (-p[1], p[0] != "regulated"))
    cals = [c for c in ORDER if any(k[0] == c for k in rows)]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.2), sharey=True)
    if len(panels) == 1:
        axes = [axes]
    width = 0.8 / len(CONDITIONS)
    for ax, (rule, rate) in zip(axes, panels):
        for j, cond in enumerate(CONDITIONS):
            xs, ys = [], []
            for i, cal in enumerate(cals):
                r = rows.get((cal, rule, cond, rate))
                if r:
                    xs.append(i - 0.4 + width * (j + 0.5))
                    ys.append(r["tactile_successes"] / max(r["trials"], 1))
            ax.bar(xs, ys, width * 0.95, label=cond)
        ax.set_xticks(range(len(cals)))
        ax.set_xticklabels(cals, rotation=30, ha="right")
        ax.set_title(f"{rule} closing, {rate} Hz")
        ax.set_ylim(0, 1.05)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("tactile success, attainable scenes")
    axes[-1].legend(title="condition", loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("A real contact, closed on the object, lifted and held: by calibration and condition")
    fig.tight_layout()
    fig.savefig(out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
