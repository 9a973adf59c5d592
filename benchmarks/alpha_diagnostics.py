"""What ACPPO's coefficient alpha does in a sweep: its diagnostics over training, per reading.

    python benchmarks/alpha_diagnostics.py --root docs/results/ablation/runs \\
        --out docs/results/ablation

reads every ACPPO run under ``--root`` (run directories or ``reproduce.py --archive`` copies:
``run.json`` and ``metrics.csv``) and writes

- ``diagnostics.csv``: per task x algorithm x overrides, the mean over seeds of each diagnostic
  averaged over the run's iterations (``charts/alpha_low_fraction``, ``..._high_fraction``,
  ``..._interior_fraction``, ``charts/delta_same_sign_fraction``,
  ``charts/advantage_explained_variance``), and the seed count;
- ``diagnostics-<task>.png``: each diagnostic against env steps, one line per reading (mean over
  seeds, trailing mean over 10 iterations), so the readings can be compared at a glance.

Runs without the diagnostics (baselines, earlier versions) are left out. It prints the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
from collections import defaultdict
from pathlib import Path

DIAGNOSTICS = (
    "charts/alpha_low_fraction",
    "charts/alpha_high_fraction",
    "charts/alpha_interior_fraction",
    "charts/delta_same_sign_fraction",
    "charts/advantage_explained_variance",
)
LABELS = {
    "charts/alpha_low_fraction": "alpha at 1 - eps (hard: 0)",
    "charts/alpha_high_fraction": "alpha at 1 + eps (hard: 1)",
    "charts/alpha_interior_fraction": "alpha in between",
    "charts/delta_same_sign_fraction": "samples whose deltas share a sign",
    "charts/advantage_explained_variance": "advantage net: explained variance",
}


def _float(text: str | None) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _mean(values) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return sum(finite) / len(finite) if finite else math.nan


def smooth(values: list[float], window: int = 10) -> list[float]:
    """Trailing mean over ``window`` iterations (the diagnostics are noisy per batch)."""
    return [_mean(values[max(0, i - window + 1) : i + 1]) for i in range(len(values))]


def load(root: Path) -> dict[tuple[str, str, str], list[list[dict[str, str]]]]:
    """``(task, algo, overrides) -> [metrics rows of each seed]`` of the runs with diagnostics."""
    groups: dict[tuple[str, str, str], list[list[dict[str, str]]]] = defaultdict(list)
    for directory in sorted(p for p in root.iterdir() if p.is_dir()):
        meta_path, metrics_path = directory / "run.json", directory / "metrics.csv"
        if not (meta_path.exists() and metrics_path.exists()):
            continue
        with metrics_path.open() as f:
            rows = list(csv.DictReader(f))
        if not rows or DIAGNOSTICS[0] not in rows[0]:
            continue
        meta = json.loads(meta_path.read_text())
        overrides = " ".join(f"{k}={v}" for k, v in sorted(meta["overrides"].items()))
        groups[(meta["task"], meta["algo"], overrides)].append(rows)
    return dict(groups)


def table(groups) -> list[dict[str, object]]:
    """One row per group: the diagnostics averaged over iterations, then over seeds."""
    out = []
    for (task, algo, overrides), seeds in sorted(groups.items()):
        row: dict[str, object] = {
            "task": task,
            "algo": algo,
            "overrides": overrides,
            "seeds": len(seeds),
        }
        for key in DIAGNOSTICS:
            row[key] = _mean(_mean(_float(r.get(key)) for r in rows) for rows in seeds)
        out.append(row)
    return out


def plot(groups, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for task in sorted({k[0] for k in groups}):
        fig, axes = plt.subplots(1, len(DIAGNOSTICS), figsize=(4 * len(DIAGNOSTICS), 3.4))
        for (t, algo, overrides), seeds in sorted(groups.items()):
            if t != task:
                continue
            label = f"{algo} {overrides}".replace("agent_obsk=None", "").strip()
            label = re.sub(r"\d+\.\d{6,}", lambda m: f"{float(m.group()):.4g}", label)
            steps = [int(r["global_step"]) for r in seeds[0]]
            for ax, key in zip(axes, DIAGNOSTICS):
                curve = [
                    _mean(_float(rows[i].get(key)) for rows in seeds if i < len(rows))
                    for i in range(len(steps))
                ]
                ax.plot(steps, smooth(curve), label=f"{label} ({len(seeds)} seeds)", lw=1)
        for ax, key in zip(axes, DIAGNOSTICS):
            ax.set_ylim(-0.05, 1.05) if "fraction" in key else ax.set_ylim(-0.5, 1.0)
            ax.set_title(LABELS[key], fontsize=9)
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=6)
        fig.suptitle(f"{task}: ACPPO's coefficient diagnostics per reading", fontsize=10)
        fig.tight_layout()
        path = out / f"diagnostics-{task}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--root", type=Path, required=True, help="run directories (or an archive)")
    p.add_argument("--out", type=Path, required=True, help="where the CSV and plots go")
    args = p.parse_args(argv)
    if not args.root.is_dir():
        p.error(f"--root {args.root} is not a directory")
    groups = load(args.root)
    if not groups:
        print(f"no ACPPO run with diagnostics under {args.root}")
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    rows = table(groups)
    columns = ["task", "algo", "overrides", "seeds", *DIAGNOSTICS]
    with (args.out / "diagnostics.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    print("| task | algo | overrides | seeds | low | high | interior | same sign | expl. var |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        cells = " | ".join(f"{r[k]:.3f}" for k in DIAGNOSTICS)
        print(f"| {r['task']} | {r['algo']} | {r['overrides']} | {r['seeds']} | {cells} |")
    for path in plot(groups, args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
