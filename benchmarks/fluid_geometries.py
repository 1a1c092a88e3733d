"""The fluid's validation targets at other spacings, frame rates and tank shapes.

``benchmarks/fluid_targets.py`` measures every target at one geometry: 6 px spacing, 1/60 s
frames, its own tank sizes. This script reruns the target families through the same scene
functions (``fluid_targets.geometry`` sets the spacing and the frame; the scenes' own parameters
set the tank) at:

- spacing 4 and 9 px at 1/60 s (``--spacings`` names others), the scene's lengths kept in px
  where the scene is measured in px (slosh 180 px deep in 360 px, dam-break column a = 120 px,
  free-flight disc r = 60 px) and in spacings where it is built from them (tank 40 × 45
  particles, slot tank, pools, bodies);
- frames of 1/30 and 1/120 s at 6 px (PBF's ``substeps`` count per 1/60 s, so its substep
  stays 1/240 s and these rows differ from the 1/60 s ones only by what happens once a frame:
  drains, the contact report, the bodies' pymunk step; SPH and DFSPH pick theirs from the CFL
  bound);
- the slosh at depth/length 0.3 and 0.8, the dam break at a = 60 and 240 px, the tank 90 deep,
  and a ball (r = 3 spacings) beside the box (8 × 4 spacings), both of 2 ρ0;

and the 6 px / 1/60 s scene itself on the same run, as the reference row. Each row gives the
figure, the theory or experiment it is compared with and the bound of ``fluid_targets``:
slosh period within 3 % of linear theory ω² = g k tanh(k d), amplitude kept ≥ 0.85 a period;
jet ≥ 0.92 √(2gh) (Cd 0.55–0.67); still tank mean compression ≤ 1 %, max ≤ 5 %, side-wall
pressure slope 1 ± 0.05 ρ0·g, floor force 1 ± 0.05 of the weight; dam-break front within 10 %
of Martin & Moyce (1952); free flight: kinetic energy never rises in a frame, momentum drift
≤ 1e-9; corner joints no faster than twice the water around; a 2 ρ0 body within one spacing of
the floor.

Run ``python benchmarks/fluid_geometries.py [--only FAMILY] [--solver pbf|sph|dfsph|all]
[--backend numba|numpy] [--set FIELD=VALUE] [--spacings 3,4,9]`` (``--set`` as in
``fluid_targets``, e.g. ``--set substeps=8``: PBF's substep is what its figures depend on;
``--spacings`` replaces 4 and 9 px); families: slosh,
torricelli, tank, dambreak, freeflight, corners, body, still (a still tank's speeds: water that
does not settle). PBF runs every row; SPH and DFSPH the cheap ones (``CHEAP``). The whole table
takes 10–20 minutes of one core with numba.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fluid_targets as ft  # noqa: E402
from fluid_targets import MARTIN_MOYCE_T, MARTIN_MOYCE_Z, Row  # noqa: E402

REFERENCE = ("6 px, 1/60 s", 6.0, 1 / 60)
SPACINGS = (("4 px", 4.0, 1 / 60), ("9 px", 9.0, 1 / 60))
FRAMES = (("1/30 s", 6.0, 1 / 30), ("1/120 s", 6.0, 1 / 120))
GEOMETRIES = (REFERENCE, *SPACINGS, *FRAMES)
"""(name, spacing px, frame s) of every family's rows."""


def _verdict_pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


# -- slosh ------------------------------------------------------------------------------------------
def slosh_rows(solver: str, backend: str) -> list[Row]:
    """Mode-1 slosh, A = 5 % of the depth: 180 px deep in 360 px at every spacing and frame, and
    30 spacings deep at depth/length 0.3 and 0.8; run for 9 s or 4 theory periods if longer."""
    rows = []
    cases = [(name, s, dt, 0.5) for name, s, dt in GEOMETRIES]
    cases += [("6 px, 1/60 s, h/L 0.3", 6.0, 1 / 60, 0.3), ("6 px, 1/60 s, h/L 0.8", 6.0, 1 / 60, 0.8)]
    if solver != "pbf":
        cases = [c for c in cases if c[1] == 6.0]
    for name, s, dt, aspect in cases:
        depth_rows = int(round(180.0 / s))
        k = math.pi * aspect / (depth_rows * s)
        period = 2 * math.pi / math.sqrt(ft.G * k * math.tanh(k * depth_rows * s))
        with ft.geometry(s, dt):
            m = ft.slosh(solver, backend, depth_rows=depth_rows, aspect=aspect, seconds=max(9.0, 4 * period))
        err = m["period"] / m["theory"] - 1
        scene = f"{name}: slosh h/L {aspect}, d = {depth_rows * s:.0f} px, L = {depth_rows * s / aspect:.0f} px"
        rows += [Row(scene, f"period vs linear theory {m['theory']:.3f} s", "within 3 %",
                     f"{m['period']:.3f} s ({_verdict_pct(err)})", bool(abs(err) <= 0.03)),
                 Row(scene, "amplitude kept per period", "≥ 0.85", f"{m['kept']:.3f} ({m['extrema']} extrema)",
                     bool(m["kept"] >= 0.85))]
    return rows


# -- Torricelli -------------------------------------------------------------------------------------
def torricelli_rows(solver: str, backend: str) -> list[Row]:
    """The slot tank (50 × 60 spacings, slot 6 spacings tall) at every spacing and frame."""
    rows = []
    for name, s, dt in GEOMETRIES:
        with ft.geometry(s, dt):
            m = ft.torricelli(solver, backend)
        scene = f"{name}: Torricelli, slot {6 * s:.0f} px"
        rows += [Row(scene, "jet speed / √(2gh), a–2a past the slot", "≥ 0.92",
                     f"{m['speed']:.3f} (head {m['head'][0]:.0f}→{m['head'][1]:.0f} px)", bool(m["speed"] >= 0.92)),
                 Row(scene, "discharge coefficient Cd", "0.55–0.67", f"{m['cd']:.3f}",
                     bool(0.55 <= m["cd"] <= 0.67))]
    return rows


# -- still tank -------------------------------------------------------------------------------------
def tank_rows(solver: str, backend: str) -> list[Row]:
    """The still tank 40 particles wide, 45 deep, walls on the bounds, at every spacing and
    frame; 90 deep at 9 px and at 1/120 s."""
    rows = []
    cases = [(name, s, dt, 45) for name, s, dt in GEOMETRIES]
    cases += [("9 px", 9.0, 1 / 60, 90), ("1/120 s", 6.0, 1 / 120, 90)]
    for name, s, dt, deep in cases:
        with ft.geometry(s, dt):
            m = ft.tank_scene(solver, backend, deep, inside=False)
        scene = f"{name}: tank {deep} deep ({deep * s:.0f} px), walls on bounds"
        rows += [
            Row(scene, "mean compression", "≤ 1 %", ft._pct(m["mean"]), bool(m["mean"] <= 0.01)),
            Row(scene, "max compression", "≤ 5 %", ft._pct(m["max"]), bool(m["max"] <= 0.05)),
            Row(scene, "side-wall pressure slope / ρ0·g", "1 ± 0.05",
                "{:.3f} ({:.3f}–{:.3f})".format(m["wall_slope"], *m["placement_slopes"]),
                bool(abs(m["wall_slope"] - 1) <= 0.05)),
            Row(scene, "floor force / weight N·m·g", "1 ± 0.05", f"{m['floor']:.3f}", bool(abs(m["floor"] - 1) <= 0.05)),
        ]
    return rows


# -- dam break --------------------------------------------------------------------------------------
def front_error(samples: np.ndarray) -> tuple[float, float]:
    """Largest relative error of the front Z against Martin & Moyce's table, and its T."""
    z = np.interp(MARTIN_MOYCE_T, samples[:, 0], samples[:, 1])
    err = np.abs(z / MARTIN_MOYCE_Z - 1)
    worst = int(np.argmax(err))
    return float(err[worst]), float(MARTIN_MOYCE_T[worst])


def dambreak_rows(solver: str, backend: str) -> list[Row]:
    """The front against Martin & Moyce, a = 120 px at every spacing and frame and a = 60 and
    240 px at 6 px; the columns standing on the walls of the 4a box (no climbing) at 4 and 9 px."""
    rows = []
    cases = [(name, s, dt, 120.0) for name, s, dt in GEOMETRIES]
    cases += [("6 px, 1/60 s", 6.0, 1 / 60, 60.0), ("6 px, 1/60 s", 6.0, 1 / 60, 240.0)]
    if solver != "pbf":
        cases = [c for c in cases if c[2] == 1 / 60]
    for name, s, dt, a in cases:
        with ft.geometry(s, dt):
            samples = ft.dam_break_front(solver, backend, a=a)
        err, at = front_error(samples)
        scene = f"{name}: dam break a = {a:.0f} px ({a / s:.0f} particles wide)"
        rows.append(Row(scene, "max relative error of Z vs Martin & Moyce, T 0.83–9.24", "≤ 10 %",
                        f"{100 * err:.2f} % at T = {at}", bool(err <= 0.10)))
        each = np.interp(MARTIN_MOYCE_T, samples[:, 0], samples[:, 1]) / MARTIN_MOYCE_Z - 1
        rows.append(Row(scene, "error of Z at each T, %", "", " ".join(f"{100 * e:+.0f}" for e in each)))
    if solver == "pbf":
        for name, s, dt in (REFERENCE, *SPACINGS):
            with ft.geometry(s, dt):
                columns, most = ft.wall_columns(solver, backend)
            rows.append(Row(f"{name}: dam break, 4a box (a = 120 px)",
                            "particles standing in one-wide columns on the side walls, 3–8 s: mean (most)",
                            "mean ≤ 1", f"{columns:.1f} ({most})", bool(columns <= 1.0)))
    return rows


# -- free flight ------------------------------------------------------------------------------------
def freeflight_rows(solver: str, backend: str) -> list[Row]:
    """The squeezed disc (r = 60 px, v = −100 r/R px/s) and the spinning disc at every spacing
    and frame."""
    rows = []
    for name, s, dt in GEOMETRIES:
        with ft.geometry(s, dt):
            rise, rebound, total_rise = ft.squeeze(solver, backend)
            drift, kept, touched = ft.spin(solver, backend)
        note = " (touched a wall!)" if touched else ""
        rows.append(Row(f"{name}: squeezed disc", "max one-frame KE rise / E0", "≤ 0", f"{rise:+.2e}",
                        bool(rise <= 1e-12)))
        if total_rise is not None:
            rows.append(Row(f"{name}: squeezed disc", "SPH: max one-frame rise of kinetic + internal energy / E",
                            "≤ 0", f"{total_rise:+.2e}", bool(total_rise <= 1e-12)))
        rows += [Row(f"{name}: spinning disc, 10 s", "momentum drift / Σ m·speed0", "≤ 1e-9", f"{drift:.1e}{note}",
                     bool(drift <= 1e-9 and not touched)),
                 Row(f"{name}: spinning disc, 10 s", "angular momentum kept L(10 s)/L(0)", "≥ 0.98",
                     f"{kept:.3f}{note}", bool(kept >= 0.98 and not touched))]
    return rows


# -- corners ----------------------------------------------------------------------------------------
def corner_rows(solver: str, backend: str) -> list[Row]:
    """The pool over a V floor (walls 40 spacings apart, V 10 spacings deep) at every spacing and
    frame."""
    rows = []
    for name, s, dt in GEOMETRIES:
        with ft.geometry(s, dt):
            m = ft.corners(solver, backend, vee=10 * s)
        near, ring = m["joint_worst"]
        scene = f"{name}: pool over a V floor"
        rows += [Row(scene, "fastest within 2 s of a joint / fastest 2–6 s from it (max)", "≤ 2",
                     f"{m['joint_ratio']:.2f} ({near:.1f} / {ring:.1f} px/s)", bool(m["joint_ratio"] <= 2)),
                 Row(scene, "flow around: 95th pct speed 2–6 s from a joint, px/s (median)", "",
                     f"{m['around']:.1f}")]
    return rows


# -- body -------------------------------------------------------------------------------------------
def body_rows(solver: str, backend: str) -> list[Row]:
    """A 2 ρ0 box (8 × 4 spacings) and ball (r = 3 spacings) in water 20 spacings deep, at every
    spacing and frame: the gap to the floor over the last second, in spacings."""
    rows = []
    for name, s, dt in GEOMETRIES:
        for shape in ("box", "ball"):
            with ft.geometry(s, dt):
                m = ft.body_gap(solver, backend, shape=shape)
            lo, hi = m["range"]
            size = f"box {8 * s:.0f} × {4 * s:.0f} px" if shape == "box" else f"ball r = {3 * s:.0f} px"
            tilt = f"; tilt {m['tilt']:.1f}°" if shape == "box" else ""
            rows.append(Row(f"{name}: {size}, 2 ρ0", "rest gap above the floor, spacings", "−0.5 … 1",
                            f"{m['gap']:.2f} (last 1 s: {lo:.2f}–{hi:.2f}{tilt})", ft._rests(m["gap"])))
    return rows


# -- still water ------------------------------------------------------------------------------------
def still_speeds(solver: str, backend: str, columns: int = 40, rows: int = 30, seconds: float = 6.0) -> list[float]:
    """A tank ``columns`` × ``rows`` particles on the world bounds, started on the rest lattice:
    the 95th-percentile particle speed (px/s) at every whole second (water that settles falls to
    a few px/s; one that boils stays at tens)."""
    width, depth = columns * ft.S, rows * ft.S
    fluid = ft.make_fluid(solver, backend, (0.0, 0.0, width, depth + 10 * ft.S))
    fluid.add_box((0.0, 10 * ft.S, width, depth + 10 * ft.S))
    per_second = int(round(1.0 / ft.DT))
    out = []
    for f in range(int(round(seconds / ft.DT))):
        fluid.step(ft.DT)
        if f % per_second == per_second - 1:
            out.append(float(np.percentile(np.hypot(*fluid.velocities.T), 95)))
    return out


def still_rows(solver: str, backend: str) -> list[Row]:
    """The still tank's 95th-percentile speed at 1 … 6 s, at every spacing and frame (reported:
    no target holds it; ``--set substeps=8`` shows PBF's water boil)."""
    rows = []
    for name, s, dt in GEOMETRIES:
        with ft.geometry(s, dt):
            speeds = still_speeds(solver, backend)
        rows.append(Row(f"{name}: still tank 40 × 30 particles on the bounds",
                        "95th-percentile speed at 1 … 6 s, px/s", "", " ".join(f"{v:.0f}" for v in speeds)))
    return rows


FAMILIES = {
    "slosh": slosh_rows,
    "torricelli": torricelli_rows,
    "tank": tank_rows,
    "dambreak": dambreak_rows,
    "freeflight": freeflight_rows,
    "corners": corner_rows,
    "body": body_rows,
    "still": still_rows,
}
"""The target families, in table order."""
CHEAP = {"pbf": set(FAMILIES), "sph": {"slosh", "dambreak", "freeflight", "still"},
         "dfsph": {"dambreak", "freeflight", "still"}}
"""The families each solver runs (SPH's and DFSPH's substeps make the rest slow)."""


def _spacings(text: str) -> tuple[float, ...]:
    """``--spacings``: comma-separated spacings in px, each in [2, 20]."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) and 2.0 <= v <= 20.0 for v in values):
        raise argparse.ArgumentTypeError(f"expected spacings in px between 2 and 20, comma-separated, got {text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", choices=("pbf", "sph", "dfsph", "all"), default="all")
    parser.add_argument("--only", choices=list(FAMILIES), help="run one family")
    parser.add_argument("--backend", choices=("numpy", "numba"), default="numba")
    parser.add_argument("--set", type=ft._override, action="append", default=[], metavar="FIELD=VALUE",
                        help="override a FluidDef field in every scene (repeatable), e.g. --set substeps=8")
    parser.add_argument("--spacings", type=_spacings, metavar="PX[,PX...]",
                        help="the spacings beside the 6 px reference, px (default 4,9)")
    args = parser.parse_args(argv)
    ft.OVERRIDES.update(dict(args.set))
    if args.spacings:
        global SPACINGS, GEOMETRIES
        SPACINGS = tuple((f"{s:g} px", s, 1 / 60) for s in args.spacings)
        GEOMETRIES = (REFERENCE, *SPACINGS, *FRAMES)
    solvers = ("pbf", "sph", "dfsph") if args.solver == "all" else (args.solver,)
    names = [args.only] if args.only else list(FAMILIES)
    rows = []
    for name in names:
        for solver in solvers:
            if name not in CHEAP[solver]:
                continue
            t0 = time.perf_counter()
            rows += [(solver, r) for r in FAMILIES[name](solver, args.backend)]
            print(f"# {name} / {solver}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    print(ft.format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
