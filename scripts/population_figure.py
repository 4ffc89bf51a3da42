"""The crew population's principal moments beside Table 2's: a figure for the docs and the
spans it shows.

    python scripts/population_figure.py [--out docs/figures/population.png] [--draws 20000]

Draws plants from `massprops_env.core.world.population.CrewPopulation` (seed 0) and from the same
population widened 1.5x (the out-of-range plants), plots each draw's sorted principal
moments pairwise with Table 2 and the population's certified smallest moment marked, and
prints each moment's span relative to Table 2's, the largest principal-axis tilt and c.m.
offset.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA
from massprops_env.core.world.population import CrewPopulation, principal_axis_tilt


def draws(population: CrewPopulation, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    inertia, com = population.mass_properties(population.sample_members(rng, n))
    moments = np.linalg.eigvalsh(inertia)
    tilts = np.array([principal_axis_tilt(i, TABLE2_INERTIA) for i in inertia])
    offsets = np.linalg.norm(com - TABLE2_COM, axis=1)
    return moments, np.degrees(tilts), offsets


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures/population.png"))
    parser.add_argument("--draws", type=int, default=20000)
    args = parser.parse_args()
    table2 = np.linalg.eigvalsh(TABLE2_INERTIA)
    population = CrewPopulation()
    sets = {"population": population, "widened 1.5x": population.widened(1.5)}
    results = {name: draws(p, args.draws) for name, p in sets.items()}
    for name, (moments, tilts, offsets) in results.items():
        spans = ", ".join(
            f"{moments[:, k].min() / table2[k]:.2f}-{moments[:, k].max() / table2[k]:.2f}x"
            for k in range(3)
        )
        print(
            f"{name}: principal moments {spans} Table 2's ({', '.join(f'{v:.1f}' for v in table2)}"
            f" kg m^2); tilt up to {tilts.max():.0f} deg (median {np.median(tilts):.0f}); c.m. "
            f"offset up to {100 * offsets.max():.1f} cm (median {100 * np.median(offsets):.1f})"
        )
    print(f"certified smallest principal moment: {population.lambda_min:.2f} kg m^2")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), dpi=110)
    for ax, (i, j) in zip(axes, ((0, 1), (1, 2)), strict=True):
        for name, color in (("widened 1.5x", "0.75"), ("population", "C0")):
            moments = results[name][0]
            ax.scatter(moments[:, i], moments[:, j], s=2, color=color, alpha=0.4, linewidths=0)
            ax.scatter([], [], s=20, color=color, label=name)  # the legend's marker
        ax.scatter(
            table2[i],
            table2[j],
            marker="*",
            s=180,
            color="C3",
            edgecolors="black",
            label="Table 2",
            zorder=3,
        )
        ax.set_xlabel(f"principal moment {i + 1} (smallest first), kg m$^2$")
        ax.set_ylabel(f"principal moment {j + 1}, kg m$^2$")
        ax.grid(True, alpha=0.3)
    axes[0].axvline(
        population.lambda_min,
        color="C1",
        lw=1,
        ls="--",
        label=f"certified smallest moment {population.lambda_min:.1f}",
    )
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"SAFER on a suited astronaut: {args.draws} crew members (seed 0)", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
