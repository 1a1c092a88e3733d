"""Wind and flow primitives (Wejchert & Haumann, "Animation Aerodynamics", SIGGRAPH 1991).

Each primitive is a 2D potential-flow solution (``∇²φ = 0``), so primitives superpose by plain
addition: ``u(x) = Σₖ uₖ(x)``. The flows are prescribed and one-way: they push fluid particles,
agents and pymunk bodies, and nothing pushes back.

Units: lengths in Space units (px), velocities in px/s, time in s, y grows downward. On a y-down
screen a *positive* vortex circulation turns clockwise (it is counter-clockwise in the usual
x-right, y-up maths frame), because the tangential direction is ``(-dy, dx)``.

Primitives (frozen definitions with full defaults):

* :class:`UniformFlow` – constant wind ``U``.
* :class:`SourceFlow` – ``Q/(2πr) r̂`` (``Q < 0`` is a sink). Inside ``core_radius`` the radial speed
  grows linearly, ``Q r/(2π r_c²)``, as in a Rankine core, so it stays finite at the centre.
* :class:`VortexFlow` – ``Γ/(2πr) θ̂``, with the same Rankine core (solid-body rotation inside).
* :class:`FanFlow` – a cone of uniform flow along the fan axis, ``speed · (1 − r/range)^falloff``.

Each may be confined to a :class:`BoxRegion` or :class:`CircleRegion` (zero outside), and a
:class:`Fields` container switches them on and off at run time. Every primitive and region
checks its numbers when made (and when ``Fields.replace`` remakes it): a non-finite number, a
core or range that is not positive, a spread outside (0, π) raise ``ValueError`` naming the field.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, replace
from typing import Union

import numpy as np

__all__ = [
    "BoxRegion",
    "CircleRegion",
    "UniformFlow",
    "SourceFlow",
    "VortexFlow",
    "FanFlow",
    "Flow",
    "Fields",
    "flow_velocity",
    "flow_support",
    "relax_toward_flow",
]


def _finite(*values) -> bool:
    """Whether every value is a real number (not a bool) and finite."""
    return all(isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) for v in values)


def _check_number(what: str, value) -> None:
    if not _finite(value):
        raise ValueError(f"{what}: expected a finite number, got {value!r}")


def _check_point(what: str, value) -> None:
    try:
        ok = len(value) == 2 and _finite(*value)
    except TypeError:
        ok = False
    if not ok:
        raise ValueError(f"{what}: expected two finite numbers (x, y), got {value!r}")


def _check_core(what: str, core) -> None:
    # r = 0 at the centre with a zero core would divide 0 by 0.
    if not (_finite(core) and core > 0):
        raise ValueError(f"{what}.core_radius: expected a finite number > 0 (px), got {core!r}")


def _check_region(what: str, region) -> None:
    if region is not None and not isinstance(region, (BoxRegion, CircleRegion)):
        raise ValueError(f"{what}.region: expected None, a BoxRegion or a CircleRegion, got {region!r}")


@dataclass(frozen=True)
class BoxRegion:
    """Axis-aligned box ``x0 ≤ x ≤ x1, y0 ≤ y ≤ y1`` (px) that confines a flow."""

    x0: float = 0.0  #: left edge, px
    y0: float = 0.0  #: top edge, px (y grows downward)
    x1: float = 100.0  #: right edge, px, > x0
    y1: float = 100.0  #: bottom edge, px, > y0

    def __post_init__(self) -> None:
        if not (_finite(self.x0, self.y0, self.x1, self.y1) and self.x0 <= self.x1 and self.y0 <= self.y1):
            raise ValueError(f"BoxRegion: expected finite edges with x0 <= x1 and y0 <= y1 (px), got "
                             f"{(self.x0, self.y0, self.x1, self.y1)!r}")

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask (n,) of points (n, 2) inside the box (edges included)."""
        x, y = points[:, 0], points[:, 1]
        return (x >= self.x0) & (x <= self.x1) & (y >= self.y0) & (y <= self.y1)


@dataclass(frozen=True)
class CircleRegion:
    """Disc of ``radius`` (px) around ``center`` (px) that confines a flow."""

    center: tuple[float, float] = (0.0, 0.0)  #: px
    radius: float = 100.0  #: px, > 0

    def __post_init__(self) -> None:
        _check_point("CircleRegion.center", self.center)
        if not (_finite(self.radius) and self.radius > 0):
            raise ValueError(f"CircleRegion.radius: expected a finite number > 0 (px), got {self.radius!r}")

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask (n,) of points (n, 2) inside the disc (edge included)."""
        dx = points[:, 0] - self.center[0]
        dy = points[:, 1] - self.center[1]
        return dx * dx + dy * dy <= self.radius * self.radius


Region = Union[BoxRegion, CircleRegion, None]


@dataclass(frozen=True)
class UniformFlow:
    """Constant wind."""

    velocity: tuple[float, float] = (100.0, 0.0)  #: px/s; breezes 20–200, gales up to ~1000
    region: Region = None  #: confine to this region (None: everywhere)
    enabled: bool = True  #: initial on/off state (switch at run time with Fields.set_enabled)
    name: str = ""  #: key for Fields.set_enabled / replace; empty: use the index

    def __post_init__(self) -> None:
        _check_point("UniformFlow.velocity", self.velocity)
        _check_region("UniformFlow", self.region)


@dataclass(frozen=True)
class SourceFlow:
    """Point source (``strength > 0``) or sink (``strength < 0``): ``Q/(2πr) r̂``."""

    center: tuple[float, float] = (0.0, 0.0)  #: px
    strength: float = 20000.0  #: Q, volume flux per unit depth, px²/s; |Q| ~ 1e3–1e6
    core_radius: float = 10.0  #: px, > 0; inside it the speed falls linearly to 0 (Rankine core)
    region: Region = None  #: confine to this region (None: everywhere)
    enabled: bool = True  #: initial on/off state
    name: str = ""  #: key for Fields.set_enabled / replace

    def __post_init__(self) -> None:
        _check_point("SourceFlow.center", self.center)
        _check_number("SourceFlow.strength", self.strength)
        _check_core("SourceFlow", self.core_radius)
        _check_region("SourceFlow", self.region)


@dataclass(frozen=True)
class VortexFlow:
    """Point vortex ``Γ/(2πr) θ̂`` with a solid-body (Rankine) core."""

    center: tuple[float, float] = (0.0, 0.0)  #: px
    circulation: float = 50000.0  #: Γ, px²/s; > 0 turns clockwise on a y-down screen; |Γ| ~ 1e3–1e6
    core_radius: float = 10.0  #: px, > 0; inside it the flow rotates like a solid body
    region: Region = None  #: confine to this region (None: everywhere)
    enabled: bool = True  #: initial on/off state
    name: str = ""  #: key for Fields.set_enabled / replace

    def __post_init__(self) -> None:
        _check_point("VortexFlow.center", self.center)
        _check_number("VortexFlow.circulation", self.circulation)
        _check_core("VortexFlow", self.core_radius)
        _check_region("VortexFlow", self.region)


@dataclass(frozen=True)
class FanFlow:
    """A fan: uniform flow along ``direction`` inside a cone, fading with distance.

    The same parameters as a level's ``"type": "fan"`` field — ``position``, ``direction`` and
    ``spread`` the full cone — in radians, as every angle of the Python API (files write degrees)."""

    position: tuple[float, float] = (0.0, 0.0)  #: apex of the cone, px
    direction: float = 0.0  #: axis, radians from +x toward +y (y down: π/2 blows down the screen)
    speed: float = 300.0  #: flow speed at the apex, px/s; 50–1000
    spread: float = math.radians(40.0)  #: full opening of the cone, radians, in (0, π)
    range: float = 400.0  #: reach along any ray, px, > 0; zero flow beyond it
    falloff: float = 1.0  #: exponent of (1 − r/range), dimensionless, 0 (none) – 3
    region: Region = None  #: additional confinement (None: the cone alone)
    enabled: bool = True  #: initial on/off state
    name: str = ""  #: key for Fields.set_enabled / replace

    def __post_init__(self) -> None:
        _check_point("FanFlow.position", self.position)
        _check_number("FanFlow.direction", self.direction)
        _check_number("FanFlow.speed", self.speed)
        if not (_finite(self.spread) and 0.0 < self.spread < math.pi):
            raise ValueError(f"FanFlow.spread: expected radians in (0, π), got {self.spread!r}")
        if not (_finite(self.range) and self.range > 0):
            raise ValueError(f"FanFlow.range: expected a finite number > 0 (px), got {self.range!r}")
        if not (_finite(self.falloff) and self.falloff >= 0):
            raise ValueError(f"FanFlow.falloff: expected a finite number >= 0, got {self.falloff!r}")
        _check_region("FanFlow", self.region)


Flow = Union[UniformFlow, SourceFlow, VortexFlow, FanFlow]


def _radial(points: np.ndarray, center: tuple[float, float], core: float):
    dx = points[:, 0] - center[0]
    dy = points[:, 1] - center[1]
    # Rankine core: 1/r outside, linear in r inside; max(r², r_c²) does both in one expression.
    inv = 1.0 / np.maximum(dx * dx + dy * dy, core * core)
    return dx, dy, inv


def _fan_axis(flow: "FanFlow") -> tuple[float, float]:
    """Unit vector of a fan's ``direction`` (radians); ValueError for a bad direction or spread."""
    if not (math.isfinite(flow.direction) and 0.0 < flow.spread < math.pi):
        raise ValueError(f"FanFlow: direction must be finite radians and spread in (0, π) radians, "
                         f"got {flow.direction!r}, {flow.spread!r}")
    return math.cos(flow.direction), math.sin(flow.direction)


def flow_support(flow: Flow, points: np.ndarray) -> np.ndarray:
    """Boolean mask (n,) of the points where ``flow`` acts (its cone and its region)."""
    n = len(points)
    if isinstance(flow, FanFlow):
        ax, ay = _fan_axis(flow)
        dx = points[:, 0] - flow.position[0]
        dy = points[:, 1] - flow.position[1]
        r = np.hypot(dx, dy)
        along = dx * ax + dy * ay
        mask = (along >= r * math.cos(0.5 * flow.spread)) & (r < flow.range)
    else:
        mask = np.ones(n, dtype=bool)
    if flow.region is not None:
        mask &= flow.region.contains(points)
    return mask


def flow_velocity(flow: Flow, points: np.ndarray) -> np.ndarray:
    """Velocity (n, 2), px/s, of one primitive at ``points`` (n, 2), px, ignoring ``enabled``."""
    pts = np.asarray(points, dtype=float)
    out = np.zeros_like(pts)
    if isinstance(flow, UniformFlow):
        out[:, 0] = flow.velocity[0]
        out[:, 1] = flow.velocity[1]
    elif isinstance(flow, SourceFlow):
        dx, dy, inv = _radial(pts, flow.center, flow.core_radius)
        k = flow.strength / (2.0 * math.pi) * inv
        out[:, 0] = k * dx
        out[:, 1] = k * dy
    elif isinstance(flow, VortexFlow):
        dx, dy, inv = _radial(pts, flow.center, flow.core_radius)
        k = flow.circulation / (2.0 * math.pi) * inv
        out[:, 0] = -k * dy
        out[:, 1] = k * dx
    elif isinstance(flow, FanFlow):
        ax, ay = _fan_axis(flow)
        r = np.hypot(pts[:, 0] - flow.position[0], pts[:, 1] - flow.position[1])
        s = flow.speed * np.clip(1.0 - r / flow.range, 0.0, 1.0) ** flow.falloff
        out[:, 0] = s * ax
        out[:, 1] = s * ay
    else:
        raise TypeError(f"not a flow primitive: {flow!r}")
    if isinstance(flow, FanFlow) or flow.region is not None:
        out[~flow_support(flow, pts)] = 0.0
    return out


def relax_toward_flow(
    velocities: np.ndarray, flow: np.ndarray, dt: float, relaxation_time: float
) -> np.ndarray:
    """Velocity change (n, 2) that relaxes ``velocities`` toward ``flow`` over ``relaxation_time``.

    Exact solution of ``dv/dt = (u − v)/τ`` over one step with ``u`` frozen:
    ``dv = (u − v)(1 − exp(−dt/τ))``, which is stable for any ``dt`` (never overshoots ``u``).
    """
    if relaxation_time <= 0.0:
        raise ValueError("relaxation_time must be > 0 s")
    return (flow - velocities) * (1.0 - math.exp(-dt / relaxation_time))


class Fields:
    """A superposition of flow primitives that can be switched on and off at run time.

    >>> import numpy as np
    >>> f = Fields([UniformFlow((10.0, 0.0)), UniformFlow((0.0, 5.0), name="gust")])
    >>> f.velocity_at(np.array([[0.0, 0.0]])).tolist()
    [[10.0, 5.0]]
    >>> f.set_enabled("gust", False)
    >>> f.velocity_at(np.array([[0.0, 0.0]])).tolist()
    [[10.0, 0.0]]
    """

    def __init__(self, flows: list[Flow] | tuple[Flow, ...] = ()):
        self.flows: list[Flow] = []
        self.enabled: list[bool] = []
        for flow in flows:
            self.add(flow)

    def add(self, flow: Flow) -> int:
        """Append a primitive; returns its index (a key for ``set_enabled``)."""
        if not isinstance(flow, (UniformFlow, SourceFlow, VortexFlow, FanFlow)):
            raise TypeError(f"not a flow primitive: {flow!r}")
        self.flows.append(flow)
        self.enabled.append(bool(flow.enabled))
        return len(self.flows) - 1

    def _index(self, key: int | str) -> int:
        if isinstance(key, str):
            for k, flow in enumerate(self.flows):
                if flow.name == key:
                    return k
            raise KeyError(f"no flow named {key!r}")
        return int(key)

    def set_enabled(self, key: int | str, on: bool = True) -> None:
        """Switch the primitive with index or name ``key`` on or off."""
        self.enabled[self._index(key)] = bool(on)

    def replace(self, key: int | str, **changes) -> None:
        """Change fields of a primitive at run time, e.g. ``replace("fan", speed=0.0)``."""
        k = self._index(key)
        self.flows[k] = replace(self.flows[k], **changes)

    def velocity_at(self, points: np.ndarray) -> np.ndarray:
        """Sum of the enabled primitives' velocities (n, 2), px/s, at ``points`` (n, 2), px."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        out = np.zeros_like(pts)
        for flow, on in zip(self.flows, self.enabled):
            if on:
                out += flow_velocity(flow, pts)
        return out

    def support_at(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask (n,) of points where at least one enabled primitive acts."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        mask = np.zeros(len(pts), dtype=bool)
        for flow, on in zip(self.flows, self.enabled):
            if on:
                mask |= flow_support(flow, pts)
        return mask

    def apply_to_particles(
        self,
        positions: np.ndarray,
        velocities: np.ndarray,
        dt: float,
        relaxation_time: float = 0.2,
    ) -> np.ndarray:
        """Velocity change (n, 2), px/s, relaxing particles toward the flow where a field acts.

        ``dv = (u − v)(1 − exp(−dt/τ))`` inside the support of some enabled primitive, 0 elsewhere
        (so a fan does not brake the water outside its cone). ``dt`` and ``relaxation_time`` (τ,
        typically 0.05–1 s) in seconds. The caller applies it, e.g. ``fluid.add_velocity(dv)``.
        """
        pts = np.asarray(positions, dtype=float).reshape(-1, 2)
        vel = np.asarray(velocities, dtype=float).reshape(-1, 2)
        dv = relax_toward_flow(vel, self.velocity_at(pts), dt, relaxation_time)
        dv[~self.support_at(pts)] = 0.0
        return dv

    def apply_to_bodies(
        self,
        space,
        air_density: float = 1e-4,
        normal_coefficient: float = 2.0,
        friction_coefficient: float = 0.02,
        circle_drag_coefficient: float = 1.2,
        center_of_pressure: bool = True,
    ) -> int:
        """Apply aerodynamic forces from the flow to every dynamic body of ``space``.

        Flat-plate model per edge (polygon edges, segment shapes, circle silhouettes), with
        ``u = v_flow − v_body`` at the edge, ``n`` the edge normal and ``L`` its length (px):

        * normal force ``½ ρ C_N (n·u)|n·u| L n`` on windward polygon edges (a closed polygon's
          leeward faces are in its wake) and on both faces of a segment shape;
        * skin friction ``½ ρ C_f |u_t| u_t L`` along the edge;
        * circles: ``½ ρ C_D (2r) |u| u`` at the centre.

        With ``center_of_pressure`` the edge force acts a quarter of the edge from its upwind end
        when the flow runs along the edge, moving to the middle when it hits the edge square on
        (flat-plate centre of pressure), which is what makes a plank turn broadside and flutter;
        at the plain midpoint the normal forces on a rectangle all pass through its centre and
        give no torque in a uniform wind.

        ``air_density`` ρ in mass/px² (pymunk's density convention: 1e-5–1e-3 for light wind
        effects on bodies of density ~1e-3); coefficients dimensionless (C_N ≈ 2, C_f ≈ 0–0.1,
        C_D ≈ 1.2). The forces are applied for the next ``space.step`` to integrate over its own
        step. Returns the number of bodies pushed.
        """
        import pymunk

        pushed = 0
        half_rho = 0.5 * air_density
        for body in space.bodies:
            if body.body_type != pymunk.Body.DYNAMIC:
                continue
            a_list, b_list, two_sided, circles = [], [], [], []
            for shape in body.shapes:
                if isinstance(shape, pymunk.Poly):
                    verts = [body.local_to_world(v) for v in shape.get_vertices()]
                    for k in range(len(verts)):
                        a_list.append(tuple(verts[k]))
                        b_list.append(tuple(verts[(k + 1) % len(verts)]))
                        two_sided.append(False)
                elif isinstance(shape, pymunk.Segment):
                    a_list.append(tuple(body.local_to_world(shape.a)))
                    b_list.append(tuple(body.local_to_world(shape.b)))
                    two_sided.append(True)
                elif isinstance(shape, pymunk.Circle):
                    circles.append((tuple(body.local_to_world(shape.offset)), shape.radius))
            if not a_list and not circles:
                continue
            acted = False
            if a_list:
                a = np.array(a_list)
                b = np.array(b_list)
                edge = b - a
                length = np.hypot(edge[:, 0], edge[:, 1])
                keep = length > 1e-12
                a, edge, length = a[keep], edge[keep], length[keep]
                sided = np.array(two_sided)[keep]
                tangent = edge / length[:, None]
                # pymunk keeps polygon vertices with positive signed area, so (t_y, −t_x) is the
                # outward normal of each edge.
                normal = np.stack((tangent[:, 1], -tangent[:, 0]), axis=1)
                mid = a + 0.5 * edge
                u = self.velocity_at(mid) - _point_velocities(body, mid)
                un = np.einsum("ij,ij->i", u, normal)
                ut = np.einsum("ij,ij->i", u, tangent)
                # Windward: flow into the face (u·n_out < 0). Segments are plates hit on either side.
                wet = sided | (un < 0.0)
                fn = half_rho * normal_coefficient * un * np.abs(un) * length * wet
                ft = half_rho * friction_coefficient * ut * np.abs(ut) * length * wet
                force = fn[:, None] * normal + ft[:, None] * tangent
                if center_of_pressure:
                    speed = np.hypot(u[:, 0], u[:, 1])
                    cos_a = np.abs(ut) / np.maximum(speed, 1e-12)
                    # Offset from the midpoint toward the upwind end: 0.25 L when the flow is
                    # along the edge (cos α = 1), 0 when square on.
                    upwind = -np.sign(ut)[:, None] * tangent
                    point = mid + (0.25 * cos_a * length)[:, None] * upwind
                else:
                    point = mid
                for f, p in zip(force[wet], point[wet]):
                    body.apply_force_at_world_point((float(f[0]), float(f[1])), (float(p[0]), float(p[1])))
                    acted = True
            if circles:
                centers = np.array([c for c, _ in circles])
                radii = np.array([r for _, r in circles])
                u = self.velocity_at(centers) - _point_velocities(body, centers)
                speed = np.hypot(u[:, 0], u[:, 1])
                force = (half_rho * circle_drag_coefficient * 2.0 * radii * speed)[:, None] * u
                for f, p in zip(force, centers):
                    body.apply_force_at_world_point((float(f[0]), float(f[1])), (float(p[0]), float(p[1])))
                    acted = True
            pushed += acted
        return pushed


def _point_velocities(body, points: np.ndarray) -> np.ndarray:
    """Velocities (n, 2) of world points rigidly attached to ``body``: v + ω × (p − c)."""
    # Rigid-body velocities are about the centre of gravity, which may be offset from position.
    cx, cy = body.local_to_world(body.center_of_gravity)
    vx, vy = body.velocity
    w = body.angular_velocity
    out = np.empty_like(points)
    out[:, 0] = vx - w * (points[:, 1] - cy)
    out[:, 1] = vy + w * (points[:, 0] - cx)
    return out
