"""Every pass of the fluid's pipeline, run on both backends from the same state, gives the same
result to rounding (the numpy reference against its compiled twin), pass by pass."""

import dataclasses

import numpy as np
import pymunk
import pytest

from liquidplay.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.pipeline import PIPELINES, Substep
from liquidplay.fluid.wall_list import WallList
from tests.conftest import needs_numba

DT = 1 / 60


GOO = FluidKind("goo", tension=1e6, viscosity=500.0)
"""A kind with its own tension and viscosity: the left end of the water, so the kind passes act."""
SAND = FluidKind("sand", grain_friction=0.5)
"""A granular kind: the right end of the water, so the grain contacts act in the density solve."""
OIL = FluidKind("oil", density=0.8, tension=1e6, viscosity=500.0)
HEAVY = FluidKind("heavy", density=1.5, tension=1e6, viscosity=500.0)
HEAVY_SAND = FluidKind("heavy sand", grain_friction=0.5, density=2.0)
"""Kinds of other density (the mass-weighted passes): stripes of oil and a heavy fluid, both with a
tension and a viscosity of their own, in the middle of the water, and sand of density 2."""


WALLS = dict(walls_each_iteration=True, wall_density=True, iterations=6, density_tolerance=0.002, min_iterations=2)
"""The walls' contact list in every iteration, the walls' density and an adaptive iteration count."""


def _scene(solver: str, densities: bool = False, **fields):
    """Water sloshing in a walled tank on a bounds floor, with a box and a ball sinking in it (dense,
    so both press on the water when the pass outputs are compared); its left end is of a kind with a
    tension and a viscosity of its own, and (PBF) its right end is sand; with ``densities`` its middle is oil and heavy fluid in
    stripes and the sand is heavy (``FluidKind.density``: the mass-weighted passes and the bounds' rows).
    ``fields``: more FluidDef fields."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    walls = [pymunk.Segment(space.static_body, (20, 0), (20, 300), 1.0),
             pymunk.Segment(space.static_body, (300, 0), (300, 300), 1.0),
             pymunk.Segment(space.static_body, (20, 300), (300, 300), 0.0)]
    for w in walls:
        w.friction = 0.5
    space.add(*walls)
    for pos, shape in (((100, 185), "box"), ((220, 185), "ball")):
        body = pymunk.Body()
        body.position = pos
        s = pymunk.Poly.create_box(body, (40, 20)) if shape == "box" else pymunk.Circle(body, 12)
        s.density = 3.0
        s.friction = 0.8
        space.add(body, s)
    # The compression projections on (off by default; PBF's and SPH's), PBF's vorticity confinement and
    # XSPH (off by default too), so they act; with ``densities`` XSPH gives the surface a share of its own (``xsph_surface``).
    kinds = (FluidKind(), GOO) if solver != "pbf" else (FluidKind(), GOO, HEAVY_SAND if densities else SAND)
    kinds += (OIL, HEAVY) if densities else ()
    fluid = Fluid(space, FluidDef(spacing=6, solver=solver, backend="numpy", kinds=kinds, velocity_iterations=1,
                                  sph_velocity_iterations=10, vorticity=20.0, xsph=0.05,
                                  xsph_surface=0.5 if densities else 1.0, **fields),
                  bounds=(0, 0, 320, 300))
    fluid.add_box((24, 180, 200, 296), velocity=(120, 0))
    fluid.set_kinds(np.flatnonzero(fluid.positions[:, 0] < 70), 1)
    if solver == "pbf":
        fluid.set_kinds(np.flatnonzero(fluid.positions[:, 0] > 150), 2)
    if densities:
        x, y = fluid.positions.T
        middle = (x > 70) & (x <= 150)
        fluid.set_kinds(np.flatnonzero(middle & (y // 18 % 2 == 0)), len(kinds) - 2)
        fluid.set_kinds(np.flatnonzero(middle & (y // 18 % 2 == 1)), len(kinds) - 1)
    for _ in range(12):
        fluid.step(DT)
        space.step(DT)
    return fluid


def _arrays(fluid: Fluid, s: Substep) -> dict:
    """What a pass may have written: the substep state, the particle arrays, the impulses."""
    out = {f"fluid.{k}": getattr(fluid, k) for k in ("_z", "_v", "_rho", "_touching", "_wall_impulse")}
    cp = fluid._coupling
    out.update({"coupling.impulses": cp.impulses, "coupling._j": cp._j, "coupling._tau": cp._tau})
    for f in dataclasses.fields(s):
        value = getattr(s, f.name)
        if isinstance(value, tuple):  # contacts (normal, mu, vw, owner)
            for k, part in enumerate(value):
                out[f"s.{f.name}[{k}]"] = part
        elif isinstance(value, np.ndarray):
            out[f"s.{f.name}"] = value
        elif isinstance(value, WallList):
            out.update({f"s.{f.name}.{g.name}": getattr(value, g.name) for g in dataclasses.fields(value)})
    return {k: np.array(v) for k, v in out.items() if v is not None}


@needs_numba
@pytest.mark.parametrize("solver, densities, fields", [(s, False, {}) for s in sorted(PIPELINES)]
                         + [("pbf", True, {}), ("sph", True, {}), ("pbf", False, WALLS), ("pbf", True, WALLS),
                            ("pbf", False, {"pbf_kernel": "spiky"}), ("pbf", True, {**WALLS, "pbf_kernel": "spiky"}),
                            ("pbf", False, {"pbf_kernel": "poly6", "wall_density": False}),
                            ("pbf", True, {**WALLS, "pbf_kernel": "poly6"}),
                            ("pbf", False, {"wall_density": False}),
                            ("pbf", False, {"scorr_k": 0.01}), ("pbf", False, {"pbf_kernel": "poly6", "scorr_k": 0.01})],
                         ids=["dfsph", "pbf", "sph", "pbf-densities", "sph-densities", "pbf-walls", "pbf-densities-walls",
                              "pbf-spiky", "pbf-spiky-densities-walls", "pbf-poly6", "pbf-poly6-densities-walls",
                              "pbf-no-wall-density", "pbf-scorr", "pbf-poly6-scorr"])
def test_every_pass_agrees_between_the_numpy_reference_and_its_compiled_twin(solver, densities, fields):
    fluids = {name: _scene(solver, densities, **fields) for name in ("numpy", "numba")}
    assert fluids["numpy"]._z.tobytes() == fluids["numba"]._z.tobytes()  # deterministic start
    states = {}
    for name, fluid in fluids.items():
        fluid.use_backend(name)
        walls, _ = fluid._begin_step()
        fluid._coupling.begin_step(DT / 4)
        states[name] = Substep(DT / 4, walls, fluid._coupling.count > 0)
    assert states["numpy"].coupled
    checked = []
    for run in PIPELINES[solver]:
        got = {}
        velocity = "v" if run.__name__ in ("predicted_tension", "sph_compression") else "v_new"
        before = getattr(states["numpy"], velocity)
        for name, fluid in fluids.items():
            run(fluid, states[name])
            got[name] = _arrays(fluid, states[name])
        if run.__name__ in ("predicted_tension", "kind_tension", "kind_viscosity", "project_compression", "viscosity",
                            "confine_vorticity", "sph_compression"):
            assert np.abs(getattr(states["numpy"], velocity) - before).max() > 1e-3, run.__name__  # it acted
        if run.__name__ == "solve_density" and solver == "pbf":
            assert states["numpy"].grains is not None and len(states["numpy"].grains.gi) > 100  # grains took part
        if run.__name__ == "list_walls" and fluids["numpy"].definition.wall_density:
            near = states["numpy"].near_walls
            assert len(near.pi) > 10 and len(near.tp) > 50 and len(near.near) > 50  # walls and bounds listed
        ref, twin = got["numpy"], got["numba"]
        assert ref.keys() == twin.keys(), run.__name__
        for key in ref:
            a, b = ref[key], twin[key]
            if key in ("s.i", "s.j"):
                continue  # compared as a set of pairs below
            assert a.shape == b.shape, (run.__name__, key)
            if a.size and not np.isfinite(a).all():  # the walls' cover of the bounds: ±inf where none
                np.testing.assert_array_equal(b, a, err_msg=f"{run.__name__}: {key}")
                continue
            scale = max(1.0, float(np.abs(a).max())) if a.size else 1.0
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * scale, err_msg=f"{run.__name__}: {key}")
        if "s.i" in ref:
            pairs = [set(zip(g["s.i"].tolist(), g["s.j"].tolist())) for g in (ref, twin)]
            assert pairs[0] == pairs[1], run.__name__
        checked.append(run.__name__)
    assert (states["numpy"].inv_mass is not None) == densities  # the mass-weighted arithmetic ran
    touched = states["numpy"].last[3]
    n_walls = fluids["numpy"]._n_walls
    assert (touched >= n_walls).any() and ((touched >= 0) & (touched < n_walls)).any()  # bodies and walls
    assert checked == list(fluids["numpy"].passes)


def test_each_solver_names_its_passes_in_order():
    assert Fluid(pymunk.Space(), FluidDef(solver="pbf")).passes == (
        "predict", "move_bodies", "collide_predicted", "sort_by_prediction", "find_neighbours",
        "predicted_tension", "list_walls", "settle_placed", "solve_density", "respond_to_contacts", "project_compression", "viscosity",
        "confine_vorticity", "hold_wall_particles",
        "kind_viscosity", "credit_bounds", "commit", "share_with_bodies")
    assert Fluid(pymunk.Space(), FluidDef(solver="sph")).passes == (
        "sort", "find_neighbours", "settle_placed", "sph_forces", "integrate", "sph_compression", "move_bodies", "collide",
        "respond_to_pushes", "kind_tension", "hold_wall_particles", "kind_viscosity", "commit", "share_with_bodies")
    assert Fluid(pymunk.Space(), FluidDef(solver="dfsph")).passes == (
        "sort_with_stiffness", "find_neighbours", "settle_placed", "dfsph_pressure", "move_bodies", "collide", "respond_to_pushes",
        "report_held", "kind_tension", "hold_wall_particles", "kind_viscosity", "commit", "share_with_bodies")


@needs_numba
def test_the_compiled_prediction_equals_the_numpy_reference_bit_for_bit_at_and_below_the_speed_cap():
    from liquidplay.fluid import FluidKind
    from liquidplay.fluid.pipeline import predict

    space = pymunk.Space()
    space.gravity = (35.0, 980.0)
    fluid = Fluid(space, FluidDef(kinds=(FluidKind(), FluidKind("steam", gravity_scale=-0.3)), backend="numpy"),
                  bounds=(0, 0, 400, 400))
    fluid.add_box((20, 20, 200, 200))
    fluid.add_box((220, 20, 380, 200), kind=1)
    rng = np.random.default_rng(4)
    vmax = fluid._max_travel(DT / 4) / (DT / 4)
    speed = np.where(rng.random(fluid.count) < 0.2, rng.uniform(0.9, 3.0, fluid.count) * vmax, 50.0)
    v = speed * np.exp(1j * rng.uniform(0, 2 * np.pi, fluid.count))
    fluid.add_velocity(np.stack((v.real, v.imag), axis=1))
    got = {}
    for name in ("numpy", "numba"):
        fluid.use_backend(name)
        s = Substep(DT / 4, None, False)
        predict(fluid, s)
        got[name] = (s.v, s.p)
    assert (np.abs(got["numpy"][0]) < vmax * (1 + 1e-12)).all() and (np.abs(v) > vmax).any()  # the cap acted
    for a, b in zip(got["numpy"], got["numba"]):
        assert a.tobytes() == b.tobytes()
