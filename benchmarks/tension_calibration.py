"""Surface tension σ of a kind per ``FluidKind.tension``, measured from a drop's capillary oscillation.

Run ``python benchmarks/tension_calibration.py [--backend numba|numpy] [--tensions 1e5,3e5,...]
[--radii 30,45,60]``. For each ``tension`` γ and drop radius R it kicks a free drop (no gravity)
into its mode-2 oscillation and fits the deformation with a damped cosine
(``tests/test_fluid_tension.py``'s ``drop_oscillation``); Rayleigh's law for a 2D drop,
ω² = (n³ − n) σ/(ρ R³) at n = 2, gives σ/ρ0 = ω0² R³/6 (px³/s²; σ itself in mass/s², force per
length, is that times ``FluidDef.rest_density``). It prints σ/ρ0, its ratio to γ (the factor to
pick a ``tension`` for a wanted σ: γ = σ/(ρ0·ratio)), the damping rate β and the fit's R², then
how well σ measured at the middle radius predicts the other radii's frequencies by the capillary
scaling ω ∝ R^(−3/2). Numbers, never assertions (``tests/test_fluid_tension.py`` asserts the
scaling at two radii).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.test_fluid_tension import drop_oscillation  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="numba", choices=("numba", "numpy"))
    parser.add_argument("--tensions", default="1e5,3e5,1e6,2e6,3e6,5e6")
    parser.add_argument("--radii", default="30,45,60")
    args = parser.parse_args(argv)
    radii = [float(r) for r in args.radii.split(",")]
    middle = radii[len(radii) // 2]
    print(f"mode-2 oscillation of a free drop, PBF defaults, 1/60 s frames, {args.backend}")
    print("| tension γ px³/s² | R px | ω0 rad/s | β 1/s | fit R² | σ/ρ0 px³/s² | σ/(ρ0 γ) |")
    print("|---|---|---|---|---|---|---|")
    scaling = []
    for gamma in (float(g) for g in args.tensions.split(",")):
        runs = {r: drop_oscillation(gamma, r, args.backend) for r in radii}
        for r, m in runs.items():
            print(f"| {gamma:.0e} | {m['radius']:.1f} | {m['omega']:.3f} | {m['beta']:.2f} | {m['quality']:.3f} | "
                  f"{m['sigma']:.3g} | {m['sigma'] / gamma:.3f} |", flush=True)
        ref = runs[middle]
        for r, m in runs.items():
            if r != middle:
                predicted = math.sqrt(6.0 * ref["sigma"] / m["radius"] ** 3)
                scaling.append((gamma, m["radius"], ref["radius"], m["omega"] / predicted - 1.0))
    print(f"\nω predicted from σ at R = {middle:g} px by ω ∝ R^(−3/2), against the measured:")
    for gamma, r, r_ref, err in scaling:
        print(f"γ {gamma:.0e}: R {r:.1f} (from {r_ref:.1f}): measured/predicted − 1 = {100 * err:+.1f} %")


if __name__ == "__main__":
    main()
