"""Where a Torricelli jet gains and loses its speed, along its streamlines.

Run ``python benchmarks/jet_profile.py [--solver pbf|sph|dfsph] [--backend numpy|numba]
[--set FIELD=VALUE ...]``. It runs ``fluid_targets``' slot tank (``SLOT_TANK``: 6 px spacing,
1/60 s frames, a 36 px slot 48 px above the floor, the head falling from ~275 to ~220 px) and
prints, over 0.5–1.5 s, each particle's speed against Bernoulli's √(2g(y − surface)) (its own
height y, the gauge's surface of the same frame; inside the tank the pressure takes the rest, so
there it is a profile, not a target):

- along the centreline (|y − slot centre| < 3 px), in 6 px bins of x past the wall's middle,
  beside the centreline speed of Kirchhoff's ideal jet from a sharp slot at the same x
  (x(u) = −L (1/u + ln((1 − u)/(1 + u))) for u = speed/V on the symmetry line; L = 2δ/π,
  δ = π b/(π + 2), b the slot's half-width: ``fluid_targets.kirchhoff_jet``'s centreline);
- along the paths of the particles that reach the vena contracta (one to two slot widths past
  the wall's outer face), in 6 px bins of their distance from the slot's centre (negative inside
  the tank), by where they were 0.3 s before: the row against the wall above the slot, the row
  against the wall below it or the floor (centres within a spacing of the face), or the
  interior; with each group's share of the particles.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

import fluid_targets as ft

G = ft.G


def kirchhoff_centreline(x: np.ndarray, half_width: float) -> np.ndarray:
    """Speed / V on the symmetry line of Kirchhoff's jet at x (px past the slot's plane)."""
    delta = math.pi * half_width / (math.pi + 2)
    scale = 2 * delta / math.pi
    u = np.linspace(1e-3, 1 - 1e-9, 20000)
    xu = -scale * (1 / u + np.log((1 - u) / (1 + u)))
    return np.interp(x, xu, u)


def profile(solver: str, backend: str, start: float = 0.5, stop: float = 1.5, back_s: float = 0.3) -> dict:
    """The centreline bins and the per-origin path bins (dicts of bin → list of ratios)."""
    g = ft.SLOT_TANK
    width, floor, slot, centre, rw = (g[k] for k in ("width", "floor", "slot", "centre", "rw"))
    fluid = ft.slot_tank(solver, backend)
    frames = []
    for _ in range(int(round(stop / ft.DT))):
        fluid.step(ft.DT)
        pos = np.array(fluid.positions)
        frames.append((fluid.time, np.array(fluid.ids), pos, np.array(fluid.velocities), ft.gauge_surface(pos)))
    back = int(round(back_s / ft.DT))
    line: dict[int, list] = {}
    paths: dict[str, dict[int, list]] = {"wall above": {}, "wall below, floor": {}, "interior": {}}
    share = {name: 0 for name in paths}
    for k, (t, ids, pos, vel, surface) in enumerate(frames):
        if t < start - 1e-9:
            continue
        ratio = np.hypot(*vel.T) / np.sqrt(2 * G * np.maximum(pos[:, 1] - surface, 1.0))
        on = np.flatnonzero(np.abs(pos[:, 1] - centre) < 3.0)
        for b, r in zip(np.floor((pos[on, 0] - width) / ft.S).astype(int), ratio.take(on)):
            line.setdefault(int(b), []).append(float(r))
        jet = np.flatnonzero((pos[:, 0] > width + rw + slot) & (pos[:, 0] < width + rw + 2 * slot)
                             & (np.abs(pos[:, 1] - centre) < slot))
        ids0, pos0 = frames[k - back][1], frames[k - back][2]
        order = np.argsort(ids0)
        then = pos0[order[np.searchsorted(ids0, ids.take(jet), sorter=order)]]
        at_wall = then[:, 0] > width - rw - ft.S
        origin = np.where(at_wall & (then[:, 1] < centre), 0,
                          np.where(at_wall | (then[:, 1] > floor - rw - ft.S), 1, 2))
        names = list(paths)
        for m in range(3):
            share[names[m]] += int((origin == m).sum())
            mine = set(ids.take(jet[origin == m]).tolist())
            # The whole path of these particles from 0.3 s before to now.
            for kk in range(k - back, k + 1):
                _, idk, pk, vk, sk = frames[kk]
                sel = np.flatnonzero(np.isin(idk, list(mine)))
                d = np.hypot(pk[sel, 0] - width, pk[sel, 1] - centre) * np.where(pk[sel, 0] > width, 1, -1)
                r = np.hypot(*vk[sel].T) / np.sqrt(2 * G * np.maximum(pk[sel, 1] - sk, 1.0))
                for b, rr in zip(np.floor(d / ft.S).astype(int), r):
                    paths[names[m]].setdefault(int(b), []).append(float(rr))
    total = max(1, sum(share.values()))
    return {"line": line, "paths": paths, "share": {k: v / total for k, v in share.items()}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=("pbf", "sph", "dfsph"), default="pbf")
    parser.add_argument("--backend", choices=("numpy", "numba"), default="numba")
    parser.add_argument("--set", type=ft._override, action="append", default=[], metavar="FIELD=VALUE")
    args = parser.parse_args(argv)
    ft.OVERRIDES.update(dict(args.set))
    m = profile(args.solver, args.backend)
    s = ft.S
    half = 0.5 * ft.SLOT_TANK["slot"]
    print(f"{args.solver} ({args.backend}{', ' if args.set else ''}{', '.join(f'{k}={v}' for k, v in args.set)}): "
          "median |v| / sqrt(2g(y - surface)), 0.5-1.5 s")
    print("centreline, x past the wall's middle (px):")
    print("  x      " + " ".join(f"{s * b:5.0f}" for b in range(-8, 10)))
    print("  here   " + " ".join(f"{np.median(m['line'][b]):5.2f}" if len(m["line"].get(b, [])) > 20 else "    ."
                               for b in range(-8, 10)))
    print("  ideal  " + " ".join(f"{float(kirchhoff_centreline(np.array([s * (b + 0.5)]), half)[0]):5.2f}"
                               for b in range(-8, 10)))
    print("paths of the particles at the vena contracta, by their distance from the slot's centre (px, < 0 inside):")
    print("  d                  " + " ".join(f"{s * b:5.0f}" for b in range(-8, 12)))
    for name, bins in m["paths"].items():
        print(f"  {name:17s}  " + " ".join(f"{np.median(bins[b]):5.2f}" if len(bins.get(b, [])) > 20 else "    ."
                                           for b in range(-8, 12)) + f"   share {m['share'][name]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
