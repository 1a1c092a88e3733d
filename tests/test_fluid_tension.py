"""A fluid kind's surface tension (``FluidKind.tension``, Akinci et al. 2013), checked against the
issue's independent numbers: a square blob in zero gravity relaxes towards a circle (circularity
4πA/P² ≥ 0.95 within 2 s, no particle lost), momentum is conserved to rounding and the centre of
mass of a free blob moves as a free body, a drop on a floor beads for a high tension while a
low one spreads like water, and σ measured from one drop's capillary oscillation (Rayleigh's 2D
mode 2) predicts another radius's frequency by ω ∝ R^(−3/2).

Circularity is measured on the blob's outline: the contour where the colour field
c(x) = Σ_j V W_poly6(x − x_j) (1 inside the fluid at rest density, 0 outside) crosses ½, traced by
marching squares on a 1 px grid. A disc scores ≈ 1 (the contour's segments cut its arc: 0.99+),
a square π/4 = 0.785 (its corners, rounded by the kernel, lift it to 0.82); second moments could
not tell the two apart (both are isotropic).
"""

import math

import numpy as np
import pymunk
import pytest
from pymunk.autogeometry import march_soft

from liquidplay.fluid import Fluid, FluidDef, FluidKind
from liquidplay.fluid.kernels import poly6_r2
from liquidplay.fluid.tension import MAX_STIFFNESS, tension_forces, tension_forces_loop
from tests.conftest import BACKENDS, needs_numba, assert_unused_kind_runs_no_pass, oil_and_heavy_inverse_masses

FRAME = 1 / 60
TENSE = FluidKind("mercury", tension=1e6)
CASES = [pytest.param("pbf", "numpy", id="pbf-numpy"),
         pytest.param("pbf", "numba", id="pbf-numba", marks=needs_numba),
         pytest.param("sph", "numba", id="sph-numba", marks=needs_numba)]


def outline(fluid: Fluid, cell: float = 1.0) -> tuple[float, float, int]:
    """(area px², perimeter px, closed loops) of the colour field's ½ contour."""
    p = fluid.positions
    h = fluid.h
    volume = fluid.mass / fluid.definition.rest_density
    x0, y0 = p.min(axis=0) - h
    x1, y1 = p.max(axis=0) + h
    nx, ny = int((x1 - x0) / cell) + 1, int((y1 - y0) / cell) + 1
    gx, gy = np.meshgrid(x0 + cell * np.arange(nx), y0 + cell * np.arange(ny))
    c = np.zeros_like(gx)
    for k in range(0, len(p), 64):
        q = p[k:k + 64]
        c += volume * poly6_r2((gx[..., None] - q[:, 0]) ** 2 + (gy[..., None] - q[:, 1]) ** 2, h).sum(axis=-1)

    def sample(point):
        ix = min(max(int(round((point[0] - x0) / cell)), 0), nx - 1)
        iy = min(max(int(round((point[1] - y0) / cell)), 0), ny - 1)
        return float(c[iy, ix])

    lines = march_soft(pymunk.BB(x0, y0, x0 + cell * (nx - 1), y0 + cell * (ny - 1)), nx, ny, 0.5, sample)
    area = perimeter = 0.0
    loops = 0
    for line in lines:
        pts = np.array([(v.x, v.y) for v in line])
        if len(pts) < 3:
            continue
        loops += 1
        d = np.diff(pts, axis=0)
        perimeter += float(np.hypot(d[:, 0], d[:, 1]).sum())
        area += abs(0.5 * float(np.sum(pts[:-1, 0] * pts[1:, 1] - pts[1:, 0] * pts[:-1, 1])))
    return area, perimeter, loops


def circularity(fluid: Fluid) -> tuple[float, int]:
    area, perimeter, loops = outline(fluid)
    return 4 * np.pi * area / perimeter**2, loops


def _blob(kind: FluidKind, solver: str, backend: str) -> Fluid:
    """A 120 × 120 px square of 400 particles in zero gravity, far from the bounds."""
    fluid = Fluid(pymunk.Space(), FluidDef(kinds=(kind,), solver=solver, backend=backend), bounds=(0, 0, 1000, 1000))
    fluid.add_box((440, 440, 560, 560))
    return fluid


@pytest.mark.parametrize("solver, backend", CASES)
def test_a_square_blob_in_zero_gravity_relaxes_into_a_circle_within_two_seconds(solver, backend):
    fluid = _blob(TENSE, solver, backend)
    n = fluid.count
    start, _ = circularity(fluid)
    assert start < 0.85  # a square
    scores = []
    for frame in range(1, 121):
        fluid.step(FRAME)
        if frame % 30 == 0:
            scores.append(circularity(fluid))
    assert max(s for s, _ in scores) >= 0.95, scores
    assert scores[-1][0] >= 0.95 and scores[-1][1] == 1, scores  # still round and in one piece at 2 s
    assert fluid.count == n
    r = np.hypot(*(fluid.positions - fluid.positions.mean(axis=0)).T)
    assert r.max() < 1.2 * 120 / np.sqrt(np.pi)  # no particle has left the disc of equal area


def test_without_tension_the_square_keeps_its_corners():
    fluid = _blob(FluidKind(), "pbf", "numpy")
    for _ in range(120):
        fluid.step(FRAME)
    assert circularity(fluid)[0] < 0.85


@pytest.mark.parametrize("solver, backend", CASES)
def test_tension_conserves_momentum_and_the_centre_of_mass_flies_free(solver, backend):
    """A square blob thrown at (30, −20) px/s in zero gravity, far from every wall: its shape
    changes under tension, its momentum and the motion of its centre do not."""
    fluid = _blob(TENSE, solver, backend)
    fluid.add_velocity(np.tile((30.0, -20.0), (fluid.count, 1)))
    p0, c0 = fluid.momentum(), fluid.positions.mean(axis=0)
    scale = fluid.mass * fluid.count * 36.0  # Σ m |v| at the throw
    for _ in range(60):
        fluid.step(FRAME)
    assert np.abs(fluid.momentum() - p0).max() < 1e-10 * scale
    np.testing.assert_allclose(fluid.positions.mean(axis=0), c0 + np.array([30.0, -20.0]) * fluid.time, atol=1e-7)
    assert np.abs(fluid.velocities - (30.0, -20.0)).max() > 5.0  # the tension did move the particles


def _drop_aspect(gamma: float, backend: str) -> float:
    """Height over width of 90 particles (a 60 × 57 px block) after 3 s on a floor."""
    space = pymunk.Space()
    space.gravity = (0, 980)
    floor = pymunk.Segment(space.static_body, (0, 280), (400, 280), 0)
    floor.friction = 0.5
    space.add(floor)
    fluid = Fluid(space, FluidDef(kinds=(FluidKind("drop", tension=gamma),), backend=backend), bounds=(0, 0, 400, 300))
    fluid.add_box((170, 220, 230, 277))
    for _ in range(180):
        fluid.step(FRAME)
    s = fluid.definition.spacing
    height, width = np.ptp(fluid.positions, axis=0)[::-1] + s
    return float(height / width)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_drop_beads_on_a_floor_with_high_tension_and_spreads_with_low(backend):
    """Capillary length √(γ/g): 55 px at γ = 3·10⁶ (more than the drop's 30 px radius: it beads),
    3 px at 10⁴ (it spreads into a film a particle or two thick, as water does)."""
    water = _drop_aspect(0.0, backend)
    low = _drop_aspect(1e4, backend)
    high = _drop_aspect(3e6, backend)
    assert water < 0.08 and low < 0.08
    assert high > 0.3
    assert high > 4 * low


def _random_pairs(n=300, seed=5):
    rng = np.random.default_rng(seed)
    z = rng.uniform(0, 60, n) + 1j * rng.uniform(0, 60, n)
    i, j = np.triu_indices(n, 1)
    close = np.abs(z[i] - z[j]) < 12.0
    v = rng.normal(0, 50, n) + 1j * rng.normal(0, 50, n)
    rho = rng.uniform(0.5, 1.1, n)
    gamma = np.where(rng.random(n) < 0.7, rng.uniform(1e5, 5e6, n), 0.0)
    return v, z, rho, i[close].astype(np.intp), j[close].astype(np.intp), gamma


@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_tension_forces_are_pairwise_equal_and_opposite(weighted):
    v, z, rho, i, j, gamma = _random_pairs()
    both = (gamma[i] > 0) & (gamma[j] > 0)
    w = oil_and_heavy_inverse_masses(len(v)) if weighted else None
    out = tension_forces(v, z, rho, i[both], j[both], gamma, 12.0, 35.0, 1.0, 1 / 240, w)
    m = 1.0 if w is None else 1.0 / w
    assert abs((m * out).sum() - (m * v).sum()) < 1e-12 * (m * np.abs(v)).sum()
    assert np.abs(out - v).max() > 1.0  # it did act
    lonely = gamma == 0
    np.testing.assert_array_equal(out[lonely], v[lonely])
    if weighted:  # a pair's relative velocity changes as between equal masses
        a, b = i[both][0], j[both][0]
        alone = tension_forces(v, z, rho, i[both][:1], j[both][:1], gamma, 12.0, 35.0, 1.0, 1 / 240, w)
        equal = tension_forces(v, z, rho, i[both][:1], j[both][:1], gamma, 12.0, 35.0, 1.0, 1 / 240)
        assert (alone[a] - alone[b]) == pytest.approx(equal[a] - equal[b], rel=1e-12)
        assert abs(alone[a] - v[a]) / abs(alone[b] - v[b]) == pytest.approx(w[a] / w[b], rel=1e-12)


@needs_numba
@pytest.mark.parametrize("weighted", [False, True], ids=["equal-masses", "oil-and-heavy"])
def test_the_compiled_tension_forces_match_the_numpy_reference(weighted):
    from liquidplay.fluid.backend import compiled_loop
    from liquidplay.fluid.tension import CURVATURE_WEIGHT, cohesion_scale

    v, z, rho, i, j, gamma = _random_pairs()
    both = (gamma[i] > 0) & (gamma[j] > 0)
    i, j = i[both], j[both]
    w = oil_and_heavy_inverse_masses(len(v)) if weighted else None
    loop = compiled_loop(tension_forces_loop)
    np.testing.assert_allclose(loop(v, z, rho, i, j, gamma, 12.0, 35.0, 1.0, 1 / 240, cohesion_scale(12.0),
                                    CURVATURE_WEIGHT, w),
                               tension_forces(v, z, rho, i, j, gamma, 12.0, 35.0, 1.0, 1 / 240, w), rtol=0, atol=1e-9)


def test_a_declared_tension_no_particle_uses_changes_nothing_and_runs_no_pass():
    assert_unused_kind_runs_no_pass((FluidKind(), TENSE), lambda fluid: fluid._tension.present)


def test_a_tension_beyond_the_stable_stiffness_is_held_at_it():
    """At spacing 3 the range's top (5·10⁶) is 8× stiffer than at 6: the pass holds γΔt²/h³ at
    ``MAX_STIFFNESS``, so a small disc at rest stays bounded instead of blowing apart."""
    fluid = Fluid(pymunk.Space(), FluidDef(spacing=3.0, kinds=(FluidKind("t", tension=5e6),), backend="numpy"),
                  bounds=(0, 0, 400, 400))
    fluid.add_circle((200, 200), 20)
    n = fluid.count
    for _ in range(60):
        fluid.step(FRAME)
    r = np.hypot(*(fluid.positions - fluid.positions.mean(axis=0)).T)
    assert fluid.count == n and r.max() < 25.0
    assert MAX_STIFFNESS * fluid.h**3 / (FRAME / 4) ** 2 < 5e6 / 4


def test_bad_tension_values_name_the_field_and_range():
    with pytest.raises(ValueError, match=r"FluidKind\.tension: got -1.*\[0, 5000000\] px³/s²"):
        FluidKind("t", tension=-1.0)
    with pytest.raises(ValueError, match=r"FluidKind\.tension"):
        FluidKind("t", tension=6e6)
    with pytest.raises(ValueError, match=r"FluidKind\.tension"):
        FluidKind("t", tension=float("nan"))


def _rows_level() -> dict:
    import json
    from pathlib import Path

    return json.loads((Path(__file__).parent / "data" / "rows_level.json").read_text("utf-8"))


def test_a_level_gives_its_kinds_tension_and_wall_particles_that_hold_still():
    from liquidplay.build import build_scene
    from liquidplay.level import parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "mercury", "color": [190, 190, 200], "tension": 3000000},
                      {"name": "glass", "color": [200, 220, 230], "wall": True}]
    data["pools"] = [{"fluid": "glass", "box": [20, 40, 80, 58]}]
    fluid = build_scene(parse_level(data), backend="numpy").fluid
    kinds = {k.name: k for k in fluid.definition.kinds}
    assert kinds["mercury"].tension == 3e6 and not kinds["mercury"].wall
    assert kinds["glass"].wall and kinds["glass"].tension == 0
    assert kinds["water"].tension == 0 and not kinds["water"].wall
    glass = fluid.kinds == fluid.kind_index("glass")
    assert glass.sum() > 0
    start = np.sort(fluid.positions[glass], axis=0)
    for _ in range(30):
        fluid.step(FRAME)
    np.testing.assert_array_equal(np.sort(fluid.positions[fluid.kinds == fluid.kind_index("glass")], axis=0), start)


@pytest.mark.parametrize("key, value, expected", [
    ("tension", -1, r"fluids\[1\]\.tension.*px³/s² in \[0, 5000000\]"),
    ("tension", 5000001, r"fluids\[1\]\.tension.*px³/s² in \[0, 5000000\]"),
    ("tension", "strong", r"fluids\[1\]\.tension.*\[0, 5000000\]"),
    ("tension", True, r"fluids\[1\]\.tension.*\[0, 5000000\]"),
    ("wall", 1, r"fluids\[1\]\.wall.*true or false"),
    ("wall", "yes", r"fluids\[1\]\.wall.*true or false"),
])
def test_a_level_with_a_bad_tension_or_wall_is_refused_with_its_path(key, value, expected):
    from liquidplay.level import LevelError, parse_level

    data = _rows_level()
    data["fluids"] = [{"name": "water"}, {"name": "mercury", key: value}]
    with pytest.raises(LevelError, match=expected):
        parse_level(data)


KICK = 0.12
"""The mode-2 kick's rim speed, a fraction of R ω_γ (ω_γ = √(6γ/R³), the frequency if σ/ρ0 were
γ): the drop then stretches to an aspect of about 1.4, far above its own noise (rms 11 px/s at
γ = 10⁶), which at a third of this kick leaves the fit unreadable."""


def drop_oscillation(gamma: float, radius: float, backend: str, kick: float = KICK) -> dict:
    """A free drop's mode-2 capillary oscillation (zero gravity, 1/60 s frames): a disc of
    ``radius`` px of a kind of ``tension`` γ settles for 1 s, is kicked with the mode's own
    potential flow v = (x, −y)·U/R (U = ``kick``·R·ω_γ), and its deformation
    D = (I_xx − I_yy)/(I_xx + I_yy) of the second moments is fitted with a damped cosine
    e^(−βt)(a cos ωt + b sin ωt) + c over nine periods of ω_γ. Returns R (√(2⟨r²⟩) at the kick,
    px), ω0 = √(ω² + β²) (the undamped frequency, rad/s), β (1/s), the fit's R², and σ/ρ0 =
    ω0² R³ / 6 (px³/s²) from Rayleigh's 2D law ω² = (n³ − n) σ/(ρ R³) at n = 2."""
    fluid = Fluid(pymunk.Space(), FluidDef(kinds=(FluidKind("tense", tension=gamma),), backend=backend),
                  bounds=(0, 0, 2000, 2000))
    fluid.add_circle((1000, 1000), radius)
    for _ in range(60):
        fluid.step(FRAME)
    d = fluid.positions - fluid.positions.mean(axis=0)
    r = math.sqrt(2.0 * float((d ** 2).sum(axis=1).mean()))
    nominal = math.sqrt(6.0 * gamma / r**3)
    kick_v = np.stack((d[:, 0], -d[:, 1]), axis=1) * (kick * nominal)
    fluid.add_velocity(kick_v - fluid.velocities)
    frames = int(math.ceil(9 * 2 * math.pi / nominal / FRAME))
    t = FRAME * np.arange(1, frames + 1)
    shape = np.empty(frames)
    for k in range(frames):
        fluid.step(FRAME)
        d = fluid.positions - fluid.positions.mean(axis=0)
        ixx, iyy = float((d[:, 0] ** 2).sum()), float((d[:, 1] ** 2).sum())
        shape[k] = (ixx - iyy) / (ixx + iyy)
    omega, beta, quality = _fit_damped_cosine(t, shape, nominal)
    omega0 = math.hypot(omega, beta)
    return {"radius": r, "omega": omega0, "beta": beta, "quality": quality, "sigma": omega0**2 * r**3 / 6.0}


def _fit_damped_cosine(t: np.ndarray, y: np.ndarray, scale: float) -> tuple[float, float, float]:
    """(ω, β, R²) of the least-squares fit y ≈ e^(−βt)(a cos ωt + b sin ωt) + c: a grid over
    ω ∈ (0.03, 1.5)·``scale`` and β ∈ [0, 0.6]·``scale``, each point solved for a, b, c, then a
    finer grid about the best point."""
    def residuals(omegas, betas):
        w, b = np.meshgrid(omegas, betas, indexing="ij")
        e = np.exp(-b[..., None] * t)
        cols = np.stack((e * np.cos(w[..., None] * t), e * np.sin(w[..., None] * t), np.ones_like(e)), axis=-1)
        normal = np.einsum("...ti,...tj->...ij", cols, cols)
        coef = np.linalg.solve(normal, np.einsum("...ti,t->...i", cols, y)[..., None])[..., 0]
        res = ((np.einsum("...ti,...i->...t", cols, coef) - y) ** 2).sum(axis=-1)
        k = np.unravel_index(int(np.argmin(res)), res.shape)
        return float(w[k]), float(b[k]), float(res[k])

    omega, beta, _ = residuals(np.linspace(0.03, 1.5, 150) * scale, np.linspace(0.0, 0.6, 25) * scale)
    dw, db = 0.01 * scale, 0.025 * scale
    omega, beta, res = residuals(np.linspace(omega - dw, omega + dw, 41), np.linspace(max(beta - db, 0.0), beta + db, 41))
    return omega, beta, 1.0 - res / float(((y - y.mean()) ** 2).sum())


@pytest.mark.parametrize("backend", BACKENDS)
def test_sigma_measured_on_one_drop_predicts_another_drops_capillary_frequency(backend):
    """σ/ρ0 from a drop of R = 45 px's mode-2 oscillation (Rayleigh, 2D: ω² = 6σ/(ρR³)) predicts
    the frequency of a drop of R = 30 px by the capillary scaling ω ∝ R^(−3/2) within 12 %
    (measured: numba +1.7 %, numpy −3.3 %). The tolerance tells the scaling from its neighbours:
    ω ∝ R^(−1) or R^(−2) would miss by about 20 % (measured +18 to +24 % and −17 to −21 %).

    Each drop's ω is the mean of its two opposite kicks (squeezed along x, then along y): the
    drop's own jitter is chaotic (the backends' rounding, 1e-13 px after a frame, reaches 0.5 px
    by the kick), so one kick's ω is one draw of that noise, ±10 % at R = 30 (4.8 to 5.8 rad/s
    across the backends and kicks)."""
    gamma = 1e6
    drops = {r: [drop_oscillation(gamma, r, backend, kick) for kick in (KICK, -KICK)] for r in (45.0, 30.0)}
    assert drops[45.0][0]["quality"] > 0.9 and drops[30.0][0]["quality"] > 0.9  # a clean damped oscillation each
    # The opposite kicks too (the least clean: numpy's at R = 30, 0.889).
    assert all(d["quality"] > 0.85 for d in drops[45.0] + drops[30.0])
    assert all(d["beta"] < 0.5 * d["omega"] for d in drops[45.0])  # underdamped: a period could be read
    big_omega, small_omega = (float(np.mean([d["omega"] for d in drops[r]])) for r in (45.0, 30.0))
    big_radius, small_radius = drops[45.0][0]["radius"], drops[30.0][0]["radius"]
    sigma = big_omega**2 * big_radius**3 / 6.0
    predicted = math.sqrt(6.0 * sigma / small_radius**3)
    assert small_omega == pytest.approx(predicted, rel=0.12)
    ratio = big_radius / small_radius
    for power in (1.0, 2.0):
        assert abs(small_omega / (big_omega * ratio**power) - 1.0) > 0.12
    # What a `tension` means: σ/ρ0 ≈ 0.13 γ here (benchmarks/tension_calibration.py has the table).
    assert 0.08 < sigma / gamma < 0.2
