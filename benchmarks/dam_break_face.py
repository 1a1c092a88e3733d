"""How a dam-break column's face starts to move, against incompressible potential flow.

Run ``python benchmarks/dam_break_face.py [--solver pbf|sph|dfsph] [--backend numpy|numba]
[--frames F0 F1] [--set FIELD=VALUE ...]``. It builds ``fluid_targets``' dam break (a column
a = 120 px wide and H = 2a high against the box's left bound, 6 px spacing, 1/60 s frames) and
prints, for the particles of the column's face (its rightmost column, by height y above the
floor), the horizontal acceleration between frames F0 and F1 (default 0 and 1: the first frame)
over g, beside the acceleration of an ideal incompressible fluid at t = 0. With p = 0 on the top
and the face, ∂p/∂y = −ρg on the floor and ∂p/∂x = 0 on the back wall, the pressure is
ρg(H − y) less Σ_n (2ρg/(H k_n²)) cos(k_n y) cosh(k_n(x + a))/cosh(k_n a), k_n = (n + ½)π/H, so
the face (x = 0) starts at

    a_x(y) = Σ_n (2g/(H k_n)) tanh(k_n a) cos(k_n y)

(Stoker's (2g/π)·ln cot(πy/4H) of a reservoir without a back wall when a → ∞; singular at the
toe). Then it follows the front to T = t·√(2g/a) = 1.25 and prints which particles lead it: where
each started, where it is, its velocity.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import fluid_targets as ft


def potential_flow_face(y: np.ndarray, a: float, height: float, modes: int = 4000) -> np.ndarray:
    """a_x/g at t = 0 on the face of a column ``a`` wide and ``height`` high (y above the floor)."""
    k = (np.arange(modes) + 0.5) * math.pi / height
    return (2.0 / (height * k) * np.tanh(k * a) * np.cos(np.outer(y, k))).sum(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=("pbf", "sph", "dfsph"), default="dfsph")
    parser.add_argument("--backend", choices=("numpy", "numba"), default="numba")
    parser.add_argument("--frames", type=int, nargs=2, default=(0, 1), metavar=("F0", "F1"))
    parser.add_argument("--set", type=ft._override, action="append", default=[], metavar="FIELD=VALUE")
    args = parser.parse_args()
    ft.OVERRIDES.update(dict(args.set))
    f0, f1 = args.frames
    if not 0 <= f0 < f1:
        parser.error("--frames needs 0 <= F0 < F1")
    a = 120.0
    height, floor = 2 * a, 2.5 * a
    fluid = ft.make_fluid(args.solver, args.backend, (0.0, 0.0, 16 * a, floor))
    fluid.add_box((0.0, floor - height, a, floor))
    start = {int(i): p for i, p in zip(fluid.ids, fluid.positions.copy())}
    x = fluid.positions[:, 0]
    face = np.flatnonzero(x > x.max() - 1e-6)
    ids = fluid.ids[face]
    y = floor - fluid.positions[face, 1]

    def face_vx() -> np.ndarray:
        order = np.argsort(fluid.ids)
        return fluid.velocities[order[np.searchsorted(fluid.ids[order], ids)], 0]

    v = {0: np.zeros(len(ids))}
    scale = math.sqrt(2 * ft.G / a)
    frame = 0
    while frame < f1 or fluid.time * scale < 1.25:
        fluid.step(ft.DT)
        frame += 1
        if frame in (f0, f1):
            v[frame] = face_vx()
    measured = (v[f1] - v[f0]) / ((f1 - f0) * ft.DT) / ft.G
    theory = potential_flow_face(y, a, height)
    print(f"{args.solver} {dict(args.set)}: face acceleration a_x/g, frames {f0}-{f1}, against potential flow at t = 0")
    print("| y above the floor, px | measured | potential flow |")
    print("|---|---|---|")
    for k in np.argsort(y)[::4]:
        print(f"| {y[k]:.0f} | {measured[k]:.2f} | {theory[k]:.2f} |")
    print(f"| mean over the face | {measured.mean():.3f} | {theory.mean():.3f} |")
    T = fluid.time * scale
    pos = fluid.positions
    print(f"\nthe front's leaders at T = {T:.2f} (Z = (x + r)/a = {(pos[:, 0].max() + fluid.radius) / a:.2f}):")
    for k in np.argsort(pos[:, 0])[::-1][:5]:
        s = start[int(fluid.ids[k])]
        vel = fluid.velocities[k]
        print(f"  started {s[0]:.0f} px, {floor - s[1]:.0f} px above the floor; now {pos[k, 0]:.1f} px, "
              f"{floor - pos[k, 1]:.1f} above; v = ({vel[0]:.0f}, {-vel[1]:.0f}) px/s")


if __name__ == "__main__":
    main()
