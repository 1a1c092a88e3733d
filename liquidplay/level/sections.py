"""The level format's sections and elements, each read from JSON into its frozen definition.

One function per section (``world``, ``terrain``, ``pools``, ``spouts``, ``switches``, …) checks
its keys, ranges and cross references with a :class:`~liquidplay.level.reader.Reader` and returns
the definitions of :mod:`liquidplay.level.elements`; :func:`read_level` reads a whole level in the
order the references need (bodies, gates and fields before the switches that name them).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from liquidplay.level.elements import (
    DEFAULT_FLUIDS,
    DEFAULT_REACTIONS,
    MATERIALS,
    BodyDef,
    BodyTrigger,
    DigAction,
    DrainDef,
    DuckDef,
    FieldDef,
    LevelFlock,
    FluidKindDef,
    FluidTrigger,
    GateDef,
    Level,
    PoolDef,
    ReactionDef,
    RulesDef,
    ShapeDef,
    LevelSpout,
    SwitchAction,
    SwitchDef,
    TapAction,
    TerrainDef,
    WorldDef,
)
from liquidplay.fluid.groups import FLAGS as GROUP_FLAGS
from liquidplay.level.reader import ID_RE, Reader, key_path
from liquidplay.ranges import range_of
from liquidplay.level.safe_json import (
    FORMAT_VERSION,
    MAX_AGENTS,
    MAX_DEPTH,
    MAX_POOL_PARTICLES,
    MAX_STRING,
    MISSING,
    LevelError,
    Note,
    decode,
    max_depth_of_value,
    read_capped,
)

__all__ = ["read_level"]


def _setting(r: Reader, path: str, d: dict, key: str, cls, name: Optional[str] = None, hint: str = ""):
    """``d[key]`` checked against the range of ``cls.name`` (default: ``key``), else its default."""
    name = name or key
    if key not in d:
        return _field_defaults(cls)[name]
    return r.setting(f"{path}.{key}", d[key], range_of(cls, name), hint)


@functools.lru_cache(maxsize=None)
def _field_defaults(cls) -> Dict[str, Any]:
    return {f.name: f.default for f in dataclasses.fields(cls)}


def _world(r: Reader, path: str, value: Any) -> WorldDef:
    d = r.obj(path, value, ["size"], ["gravity", "spacing", "seed", "time_limit", "par_time"], "world")
    rs = range_of(WorldDef, "size")
    size = r.vec2(f"{path}.size", d["size"], rs.lo, rs.hi, "2 numbers [width, height] in px")
    default = WorldDef()
    gravity = default.gravity
    if "gravity" in d:
        rg = range_of(WorldDef, "gravity")
        gravity = r.vec2(f"{path}.gravity", d["gravity"], rg.lo, rg.hi, "2 numbers [gx, gy] in px/s²")
    spacing = _setting(r, path, d, "spacing", WorldDef)
    seed = _setting(r, path, d, "seed", WorldDef)
    time_limit = None
    if d.get("time_limit") is not None:
        time_limit = _setting(r, path, d, "time_limit", WorldDef, hint="or null for no limit")
    par_time = _setting(r, path, d, "par_time", WorldDef)
    r.world_size = size
    return WorldDef(size, gravity, spacing, seed, time_limit, par_time)


def _terrain(r: Reader, path: str, value: Any, world: WorldDef) -> TerrainDef:
    # Rows, the PNG image and painted shapes: parsed in their own module.
    from liquidplay.level.terrain_source import parse_terrain

    return parse_terrain(r, path, value, world)


def _fluid_kinds(r: Reader, path: str, value: Any) -> Tuple[FluidKindDef, ...]:
    kinds = {k.name: k for k in DEFAULT_FLUIDS}
    order = [k.name for k in DEFAULT_FLUIDS]
    given = set()
    for i, item in enumerate(r.list(path, value, "fluid kinds", 0, 16)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["name"], ["gravity_scale", "color", "lifetime", "color_mixing", "viscosity", "tension",
                                       "wall", "grain_friction", "density"], "fluid kind")
        name = d["name"]
        if not isinstance(name, str) or not ID_RE.match(name):
            r.fail(f"{ip}.name", name, "a fluid name: a letter or _, then letters, digits, _ or -")
        if name in MATERIALS:
            r.fail(f"{ip}.name", name, "a name that is not a material", "reactions would be ambiguous")
        if name in given:
            r.fail(f"{ip}.name", name, "each fluid name once")
        given.add(name)
        base = kinds.get(name, FluidKindDef(name, 1.0, (128, 128, 128)))
        scale = base.gravity_scale
        if "gravity_scale" in d:
            scale = r.setting(f"{ip}.gravity_scale", d["gravity_scale"], range_of(FluidKindDef, "gravity_scale"))
        color = base.color
        if "color" in d:
            cp = f"{ip}.color"
            if not isinstance(d["color"], list) or len(d["color"]) != 3:
                r.fail(cp, d["color"], "3 integers [r, g, b] in [0, 255]")
            rc = range_of(FluidKindDef, "color")
            color = tuple(r.setting(f"{cp}[{j}]", c, rc) for j, c in enumerate(d["color"]))
        extra = {key: r.setting(f"{ip}.{key}", d[key], range_of(FluidKindDef, key))
                 for key in ("lifetime", "color_mixing", "viscosity", "tension", "grain_friction", "density") if key in d}
        if "wall" in d:
            extra["wall"] = r.boolean(f"{ip}.wall", d["wall"])
        kinds[name] = dataclasses.replace(base, name=name, gravity_scale=scale, color=color, **extra)
        if name not in order:
            order.append(name)
    return tuple(kinds[n] for n in order)


_FLUID_OUTCOMES = ("keep", "destroy")
_MATERIAL_OUTCOMES = ("keep", "destroy", "grow")


def _reactions(r: Reader, path: str, value: Any, use_defaults: bool) -> Tuple[ReactionDef, ...]:
    rules: Dict[Tuple[str, str], ReactionDef] = {}
    order: List[Tuple[str, str]] = []
    if use_defaults:
        for rule in DEFAULT_REACTIONS:
            rules[(rule.a, rule.b)] = rule
            order.append((rule.a, rule.b))
    seen = set()
    fluids = r.fluid_names
    for i, item in enumerate(r.list(path, value, "reaction rules", 0, 64)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["when", "result"], ["chance"], "reaction rule")
        wp = f"{ip}.when"
        when = d["when"]
        if not isinstance(when, list) or len(when) != 2:
            r.fail(wp, when, "2 names [fluid, fluid or material]")
        a = r.fluid(f"{wp}[0]", when[0])
        b = r.choice(f"{wp}[1]", when[1], fluids + MATERIALS, "a fluid or material")
        if (a, b) in seen:
            r.fail(wp, when, "each [a, b] pair once")
        seen.add((a, b))
        b_is_fluid = b in fluids
        b_options = (_FLUID_OUTCOMES + fluids) if b_is_fluid else (_MATERIAL_OUTCOMES + MATERIALS)
        a_options = _FLUID_OUTCOMES + fluids
        rp = f"{ip}.result"
        result = d["result"]
        if isinstance(result, str):
            # Shorthands: "destroy_both" / "destroy_first" / "destroy_second", or a fluid name X:
            # touching turns the touched particle into X (poison + water -> poison).
            shorthands = {"destroy_both": ("destroy", "destroy"),
                          "destroy_first": ("destroy", "keep"),
                          "destroy_second": ("keep", "destroy")}
            if result in shorthands:
                a_out, b_out = shorthands[result]
            elif b_is_fluid and result in fluids:
                a_out, b_out = "keep", result
            elif not b_is_fluid and result in fluids:
                a_out, b_out = result, "keep"
            else:
                opts = list(shorthands) + list(fluids)
                r.choice(rp, result, opts, "a reaction result")
        else:
            rd = r.obj(rp, result, [], ["first", "second"], "reaction result")
            if not rd:
                r.fail(rp, result, "a result with 'first' and/or 'second'")
            a_out = r.choice(f"{rp}.first", rd["first"], a_options, "an outcome for the fluid") \
                if "first" in rd else "keep"
            b_out = r.choice(f"{rp}.second", rd["second"], b_options, "an outcome for the second") \
                if "second" in rd else "keep"
        chance = _setting(r, ip, d, "chance", ReactionDef)
        if (a, b) not in rules:
            order.append((a, b))
        rules[(a, b)] = ReactionDef(a, b, a_out, b_out, chance)
    # Default rules may name fluids the level redefined, but every default fluid always exists.
    return tuple(rules[k] for k in order)


def _pools(r: Reader, path: str, value: Any, spacing: float) -> Tuple[PoolDef, ...]:
    out = []
    total = 0.0
    for i, item in enumerate(r.list(path, value, "pools", 0, 64)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["fluid"], ["box", "circle", "group", "stiffness", "damping"], "pool")
        fluid = r.fluid(f"{ip}.fluid", d["fluid"])
        if ("box" in d) == ("circle" in d):
            r.fail(ip, item, "exactly one of 'box' and 'circle'")
        if "box" in d:
            pool = PoolDef(fluid, box=r.box(f"{ip}.box", d["box"]))
        else:
            cp = f"{ip}.circle"
            c = d["circle"]
            if not isinstance(c, list) or len(c) != 3:
                r.fail(cp, c, "3 numbers [cx, cy, r]")
            cx, cy = r.point(cp, c[:2])
            rad = r.number(f"{cp}[2]", c[2], 0, 4096, lo_open=True, what="a radius in px")
            w, h = r.world_size
            if cx - rad < 0 or cy - rad < 0 or cx + rad > w or cy + rad > h:
                r.fail(cp, c, "a disc inside the world")
            pool = PoolDef(fluid, circle=(cx, cy, rad))
        if "group" in d:
            pool = dataclasses.replace(pool, group=r.choice(f"{ip}.group", d["group"], GROUP_FLAGS, "a pool group"))
        for key in ("stiffness", "damping"):
            if key in d:
                if pool.group != "elastic":
                    r.fail(f"{ip}.{key}", d[key], "no stiffness or damping unless \"group\": \"elastic\"")
                pool = dataclasses.replace(pool, **{key: r.setting(f"{ip}.{key}", d[key], range_of(PoolDef, key))})
        total += pool.area / spacing**2
        if total > MAX_POOL_PARTICLES:
            r.fail(ip, item, f"pools of at most {MAX_POOL_PARTICLES} particles in total",
                   f"at spacing {spacing:g} px that is {MAX_POOL_PARTICLES * spacing**2:g} px² of fluid")
        out.append(pool)
    return tuple(out)


def _spouts(r: Reader, path: str, value: Any) -> Tuple[LevelSpout, ...]:
    out = []
    for i, item in enumerate(r.list(path, value, "spouts", 0, 32)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["id", "position", "fluid"],
                  ["rate", "speed", "angle", "spread", "count", "enabled", "tap_to_release"], "spout")
        sid = r.new_id(f"{ip}.id", d["id"], "spout")
        pos = r.point(f"{ip}.position", d["position"])
        fluid = r.fluid(f"{ip}.fluid", d["fluid"])
        s = LevelSpout()
        rate = _setting(r, ip, d, "rate", LevelSpout)
        speed = _setting(r, ip, d, "speed", LevelSpout)
        angle = _setting(r, ip, d, "angle", LevelSpout)
        spread = _setting(r, ip, d, "spread", LevelSpout)
        count = None
        if d.get("count") is not None:
            count = _setting(r, ip, d, "count", LevelSpout, hint="null means endless")
        enabled = r.boolean(f"{ip}.enabled", d["enabled"]) if "enabled" in d else s.enabled
        tap = r.boolean(f"{ip}.tap_to_release", d["tap_to_release"]) if "tap_to_release" in d else False
        out.append(LevelSpout(sid, pos, fluid, rate, speed, angle, spread, count, enabled, tap))
    return tuple(out)


def _accepts_and_refused(r: Reader, ip: str, d: dict, refused_key: str, default_accepts,
                         default_refused, clash: str):
    """A drain's or duck's ``accepts`` and its refused fluids (``forbidden`` / ``ruined_by``).

    The default refused list leaves out what the element accepts; an explicit one must not
    overlap ``accepts`` (the hint names the first fluid in both).
    """
    accepts = r.fluids(f"{ip}.accepts", d["accepts"]) if "accepts" in d else default_accepts
    if refused_key in d:
        refused = r.fluids(f"{ip}.{refused_key}", d[refused_key], 0)
    else:
        refused = tuple(f for f in default_refused if f not in accepts)
    both = set(accepts) & set(refused)
    if both:
        r.fail(f"{ip}.{refused_key}", d.get(refused_key), "fluids not also in 'accepts'",
               f"{sorted(both)[0]!r} {clash}")
    return accepts, refused


def _drains(r: Reader, path: str, value: Any) -> Tuple[DrainDef, ...]:
    out = []
    for i, item in enumerate(r.list(path, value, "drains", 0, 16)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["id", "box"], ["accepts", "amount", "forbidden"], "drain")
        did = r.new_id(f"{ip}.id", d["id"], "drain")
        box = r.box(f"{ip}.box", d["box"])
        dd = DrainDef()
        accepts, forbidden = _accepts_and_refused(r, ip, d, "forbidden", dd.accepts, dd.forbidden,
                                                  "is both accepted and forbidden")
        amount = _setting(r, ip, d, "amount", DrainDef)
        out.append(DrainDef(did, box, accepts, amount, forbidden))
    return tuple(out)


def _ducks(r: Reader, path: str, value: Any) -> Tuple[DuckDef, ...]:
    out = []
    for i, item in enumerate(r.list(path, value, "ducks (stars are 0–3)", 0, 3)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["id", "position"], ["radius", "accepts", "amount", "ruined_by"], "duck")
        did = r.new_id(f"{ip}.id", d["id"], "duck")
        pos = r.point(f"{ip}.position", d["position"])
        dd = DuckDef()
        radius = _setting(r, ip, d, "radius", DuckDef)
        accepts, ruined = _accepts_and_refused(r, ip, d, "ruined_by", dd.accepts, dd.ruined_by,
                                               "both fills and ruins the duck")
        amount = _setting(r, ip, d, "amount", DuckDef)
        out.append(DuckDef(did, pos, radius, accepts, amount, ruined))
    return tuple(out)


_SHAPE_KEYS = ("box", "circle", "poly", "segment")

MIN_SHAPE_SIZE = 0.5
"""Smallest extent of a body shape, px: box sides, circle diameter, segment length, a polygon's
bounding box (its area at least MIN_SHAPE_SIZE²). Smaller shapes give pymunk a mass or moment
that rounds to 0 (a circle of radius 1e-300), which it refuses at the first step."""


def _convex(vertices: Sequence[Tuple[float, float]]) -> bool:
    """True when the polygon turns one way only and has non-zero area (either winding)."""
    pts = np.asarray(vertices, dtype=float)
    edges = np.roll(pts, -1, axis=0) - pts
    cross = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    area2 = float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
    if abs(area2) < 1e-9:
        return False
    tol = 1e-9 * float(np.max(np.abs(cross))) if cross.size else 0.0
    return bool(np.all(cross >= -tol) or np.all(cross <= tol))


def _shape(r: Reader, path: str, value: Any) -> ShapeDef:
    if not isinstance(value, dict):
        r.fail(path, value, "a shape: {\"box\": [w, h]}, {\"circle\": r}, {\"poly\": [[x, y], ...]} "
                            "or {\"segment\": [[x, y], [x, y]], \"radius\": r}")
    kinds = [k for k in _SHAPE_KEYS if k in value]
    if len(kinds) != 1:
        r.fail(path, value, "exactly one of 'box', 'circle', 'poly', 'segment'")
    kind = kinds[0]
    d = r.obj(path, value, [kind], ["radius"] if kind == "segment" else [], f"{kind} shape")
    kp = f"{path}.{kind}"
    if kind == "box":
        size = r.vec2(kp, d["box"], 0, 8192, "2 numbers [width, height] in px")
        if min(size) < MIN_SHAPE_SIZE:
            r.fail(kp, d["box"], f"a width and height of at least {MIN_SHAPE_SIZE} px")
        return ShapeDef("box", size=size)
    if kind == "circle":
        return ShapeDef("circle", radius=r.number(kp, d["circle"], 0.5 * MIN_SHAPE_SIZE, 4096,
                                                  what="a radius in px"))
    if kind == "poly":
        items = r.list(kp, d["poly"], "vertices [x, y]", 3, 32)
        verts = tuple(r.vec2(f"{kp}[{i}]", v, -8192, 8192) for i, v in enumerate(items))
        if not _convex(verts):
            r.fail(kp, d["poly"], "a convex polygon with non-zero area", "split a concave shape into bodies")
        pts = np.asarray(verts)
        area = 0.5 * abs(float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1])))
        if min(np.ptp(pts, axis=0)) < MIN_SHAPE_SIZE or area < MIN_SHAPE_SIZE ** 2:
            r.fail(kp, d["poly"], f"a polygon at least {MIN_SHAPE_SIZE} px across with an area of at least "
                                  f"{MIN_SHAPE_SIZE ** 2} px²")
        return ShapeDef("poly", vertices=verts)
    items = r.list(kp, d["segment"], "end points [x, y]", 2, 2)
    verts = tuple(r.vec2(f"{kp}[{i}]", v, -8192, 8192) for i, v in enumerate(items))
    if math.dist(verts[0], verts[1]) < MIN_SHAPE_SIZE:
        r.fail(kp, d["segment"], f"end points at least {MIN_SHAPE_SIZE} px apart")
    radius = r.number(f"{path}.radius", d["radius"], 0, 100, what="a radius in px") if "radius" in d else 0.0
    return ShapeDef("segment", radius=radius, vertices=verts)


def _body(r: Reader, path: str, value: Any) -> BodyDef:
    d = r.obj(path, value, ["id", "shape", "position"],
              ["type", "angle", "density", "friction", "elasticity", "pinned", "motor_rate"], "body")
    bid = r.new_id(f"{path}.id", d["id"], "body")
    b = BodyDef()
    btype = r.choice(f"{path}.type", d["type"], ("static", "dynamic", "kinematic"), "a body type") \
        if "type" in d else b.type
    shape = _shape(r, f"{path}.shape", d["shape"])
    pos = r.point(f"{path}.position", d["position"])
    angle = _setting(r, path, d, "angle", BodyDef)
    density = _setting(r, path, d, "density", BodyDef)
    friction = _setting(r, path, d, "friction", BodyDef)
    elasticity = _setting(r, path, d, "elasticity", BodyDef)
    pinned = r.boolean(f"{path}.pinned", d["pinned"]) if "pinned" in d else False
    if pinned and btype != "dynamic":
        r.fail(f"{path}.pinned", True, "pinned only for dynamic bodies", "set \"type\": \"dynamic\"")
    motor = None
    if d.get("motor_rate") is not None:
        motor = _setting(r, path, d, "motor_rate", BodyDef)
        if not pinned:
            r.fail(f"{path}.motor_rate", d["motor_rate"], "a motor only on a pinned body",
                   "add \"pinned\": true")
    return BodyDef(bid, btype, shape, pos, angle, density, friction, elasticity, pinned, motor)


def _gates(r: Reader, path: str, value: Any) -> Tuple[GateDef, ...]:
    out = []
    for i, item in enumerate(r.list(path, value, "gates", 0, 32)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["id", "body", "path"], ["speed", "open"], "gate")
        gid = r.new_id(f"{ip}.id", d["id"], "gate")
        bp = f"{ip}.body"
        bd = r.obj(bp, d["body"], ["shape"], ["angle", "friction", "elasticity"], "gate body")
        pts = r.list(f"{ip}.path", d["path"], "points [x, y]", 2, 64)
        path_pts = tuple(r.point(f"{ip}.path[{j}]", p) for j, p in enumerate(pts))
        shape = _shape(r, f"{bp}.shape", bd["shape"])
        b = BodyDef()
        angle = _setting(r, bp, bd, "angle", BodyDef)
        friction = _setting(r, bp, bd, "friction", BodyDef)
        elasticity = _setting(r, bp, bd, "elasticity", BodyDef)
        body = BodyDef(gid, "kinematic", shape, path_pts[0], angle, b.density, friction, elasticity)
        speed = _setting(r, ip, d, "speed", GateDef)
        is_open = r.boolean(f"{ip}.open", d["open"]) if "open" in d else False
        out.append(GateDef(gid, body, path_pts, speed, is_open))
    return tuple(out)


def _flocks(r: Reader, path: str, value: Any) -> Tuple[LevelFlock, ...]:
    out = []
    total = 0
    for i, item in enumerate(r.list(path, value, "flocks", 0, 16)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["id", "kind", "count", "region"], ["goal", "must_survive"], "flock")
        fid = r.new_id(f"{ip}.id", d["id"], "flock")
        kind = r.choice(f"{ip}.kind", d["kind"], ("fish", "bird"), "a flock kind")
        count = r.setting(f"{ip}.count", d["count"], range_of(LevelFlock, "count"))
        total += count
        if total > MAX_AGENTS:
            r.fail(f"{ip}.count", count, f"at most {MAX_AGENTS} agents in all flocks together")
        region = r.box(f"{ip}.region", d["region"])
        goal = r.box(f"{ip}.goal", d["goal"]) if d.get("goal") is not None else None
        survive = r.boolean(f"{ip}.must_survive", d["must_survive"]) if "must_survive" in d else False
        out.append(LevelFlock(fid, kind, count, region, goal, survive))
    return tuple(out)


_FIELD_KEYS = {
    "uniform": (["speed", "direction", "region", "enabled"], False),
    "source": (["strength", "position", "core_radius", "region", "enabled"], True),
    "sink": (["strength", "position", "core_radius", "region", "enabled"], True),
    "vortex": (["strength", "position", "core_radius", "region", "enabled"], True),
    "fan": (["speed", "position", "direction", "spread", "range", "falloff", "region", "enabled"], True),
}


def _fields(r: Reader, path: str, value: Any) -> Tuple[FieldDef, ...]:
    out = []
    for i, item in enumerate(r.list(path, value, "fields", 0, 32)):
        ip = f"{path}[{i}]"
        if not isinstance(item, dict):
            r.fail(ip, item, "an object (field)")
        ftype = r.choice(f"{ip}.type", item.get("type", MISSING), tuple(_FIELD_KEYS), "a field type")
        keys, needs_position = _FIELD_KEYS[ftype]
        required = ["id", "type"] + (["position"] if needs_position else [])
        d = r.obj(ip, item, required, [k for k in keys if k not in required], f"{ftype} field")
        fid = r.new_id(f"{ip}.id", d["id"], "field")
        f = FieldDef()

        speed = _setting(r, ip, d, "speed", FieldDef)
        strength = _setting(r, ip, d, "strength", FieldDef)
        if ftype != "vortex" and strength < 0:
            r.fail(f"{ip}.strength", d.get("strength"), "px²/s in [0, 1e7]",
                   "a sink pulls in with a positive strength; only a vortex turns either way")
        position = r.point(f"{ip}.position", d["position"]) if "position" in d else None
        direction = _setting(r, ip, d, "direction", FieldDef)
        core = _setting(r, ip, d, "core_radius", FieldDef)
        spread = _setting(r, ip, d, "spread", FieldDef)
        reach = _setting(r, ip, d, "range", FieldDef)
        falloff = _setting(r, ip, d, "falloff", FieldDef)
        region = r.box(f"{ip}.region", d["region"]) if d.get("region") is not None else None
        enabled = r.boolean(f"{ip}.enabled", d["enabled"]) if "enabled" in d else True
        out.append(FieldDef(fid, ftype, speed, strength, position, direction, core, spread, reach,
                            falloff, region, enabled))
    return tuple(out)


_ACTION_TARGETS = {
    "open_gate": ("gate",),
    "close_gate": ("gate",),
    "toggle_gate": ("gate",),
    "toggle_spout": ("spout",),
    "toggle_field": ("field",),
}


def _switches(r: Reader, path: str, value: Any) -> Tuple[SwitchDef, ...]:
    out = []
    for i, item in enumerate(r.list(path, value, "switches", 0, 32)):
        ip = f"{path}[{i}]"
        d = r.obj(ip, item, ["id", "trigger", "actions"], ["mode"], "switch")
        sid = r.new_id(f"{ip}.id", d["id"], "switch")
        tp = f"{ip}.trigger"
        t = d["trigger"]
        r.obj(tp, t, [], ["fluid", "body"], "trigger")
        if len(t) != 1:
            r.fail(tp, t, "an object with one key: 'fluid' or 'body'")
        if "fluid" in t:
            fp = f"{tp}.fluid"
            fd = r.obj(fp, t["fluid"], [], ["region", "shape", "fluids", "amount"], "fluid trigger")
            if ("region" in fd) == ("shape" in fd):
                r.fail(fp, t["fluid"], "exactly one of 'region' and 'shape'")
            region = r.box(f"{fp}.region", fd["region"]) if "region" in fd else None
            shape = r.ref(f"{fp}.shape", fd["shape"], ("body", "gate"), "body or gate") \
                if "shape" in fd else None
            fluids = r.fluids(f"{fp}.fluids", fd["fluids"]) if "fluids" in fd else ("water",)
            amount = _setting(r, fp, fd, "amount", FluidTrigger)
            trigger: Union[FluidTrigger, BodyTrigger] = FluidTrigger(region, shape, fluids, amount)
        else:
            bp = f"{tp}.body"
            bd = r.obj(bp, t["body"], ["region", "body"], [], "body trigger")
            trigger = BodyTrigger(r.box(f"{bp}.region", bd["region"]),
                                  r.ref(f"{bp}.body", bd["body"], ("body",), "body"))
        mode = r.choice(f"{ip}.mode", d["mode"], ("latching", "momentary"), "a switch mode") \
            if "mode" in d else "latching"
        actions = []
        ap = f"{ip}.actions"
        for j, a in enumerate(r.list(ap, d["actions"], "actions", 1, 16)):
            jp = f"{ap}[{j}]"
            r.obj(jp, a, [], list(_ACTION_TARGETS), "action")
            if len(a) != 1:
                r.fail(jp, a, "an object with one key: " + ", ".join(_ACTION_TARGETS))
            kind = next(iter(a))
            kinds = _ACTION_TARGETS[kind]
            actions.append(SwitchAction(kind, r.ref(key_path(jp, kind), a[kind], kinds, kinds[0])))
        out.append(SwitchDef(sid, trigger, mode, tuple(actions)))
    return tuple(out)


def _rules(r: Reader, path: str, value: Any, n_ducks: int) -> RulesDef:
    d = r.obj(path, value, [], ["win_requires", "min_ducks", "wins_without_input", "allow_digging"], "rules")
    win = r.choice(f"{path}.win_requires", d["win_requires"], ("all_goals", "any_drain"), "a win rule") \
        if "win_requires" in d else "all_goals"
    min_ducks = r.integer(f"{path}.min_ducks", d["min_ducks"], 0, n_ducks,
                          f"the level has {n_ducks} ducks") if "min_ducks" in d else 0
    wins = r.boolean(f"{path}.wins_without_input", d["wins_without_input"]) \
        if "wins_without_input" in d else False
    dig = r.boolean(f"{path}.allow_digging", d["allow_digging"]) if "allow_digging" in d else True
    return RulesDef(win, min_ducks, wins, dig)


def _solution(r: Reader, path: str, value: Any) -> Tuple[Union[DigAction, TapAction], ...]:
    out: List[Union[DigAction, TapAction]] = []
    last = 0
    for i, item in enumerate(r.list(path, value, "solution actions", 0, 10000)):
        ip = f"{path}[{i}]"
        if not isinstance(item, dict):
            r.fail(ip, item, "an action {\"frame\": n, \"dig\": {...}} or {\"frame\": n, \"tap\": [x, y]}")
        kind = "tap" if "tap" in item and "dig" not in item else "dig"
        d = r.obj(ip, item, ["frame", kind], [], f"{kind} action")
        frame = r.setting(f"{ip}.frame", d["frame"], range_of(DigAction, "frame"))
        if frame < last:
            r.fail(f"{ip}.frame", frame, f"a frame ≥ {last}", "actions are listed in frame order")
        last = frame
        if kind == "tap":
            out.append(TapAction(frame, r.point(f"{ip}.tap", d["tap"])))
        else:
            dp = f"{ip}.dig"
            dd = r.obj(dp, d["dig"], ["points"], ["radius"], "dig stroke")
            pts = r.list(f"{dp}.points", dd["points"], "points [x, y]", 1, 256)
            points = tuple(r.point(f"{dp}.points[{j}]", p) for j, p in enumerate(pts))
            radius = _setting(r, dp, dd, "radius", DigAction)
            out.append(DigAction(frame, points, radius))
    return tuple(out)


def _solution_from_file(r: Reader, path: str, name: Any) -> Tuple[Union[DigAction, TapAction], ...]:
    if not isinstance(name, str) or not name or len(name) > 255 or "\x00" in name:
        r.fail(path, name, "a file name beside the level, e.g. \"01_first_dig.solution.json\"")
    if r.base_dir is None:
        r.fail(path, name, "an inline \"solution\"", "solution_file works only with load_level(path)")
    try:
        base = r.base_dir.resolve()
        target = (base / name).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop: RuntimeError before Python 3.13
        r.fail(path, name, "an existing file beside the level", f"it cannot be resolved ({exc})")
    if os.path.isabs(name) or (target != base and base not in target.parents):
        r.fail(path, name, "a path inside the level's folder", "no absolute paths and no '..'")
    if not target.is_file():
        r.fail(path, name, "an existing file beside the level")
    file = str(Path(r.file).parent / name) if r.file != "<string>" else str(target)
    data = decode(read_capped(target, file), file)
    if max_depth_of_value(data, MAX_DEPTH) > MAX_DEPTH:
        raise LevelError(file, "$", Note("<deep>"), f"nesting depth at most {MAX_DEPTH}")
    sub = Reader(file, None)
    sub.world_size = r.world_size
    if isinstance(data, dict):
        d = sub.obj("$", data, ["solution"], ["format", "level"], "solution file")
        if "format" in d and d["format"] != FORMAT_VERSION:
            sub.fail("$.format", d["format"], f"format {FORMAT_VERSION}")
        if "level" in d:
            sub.string("$.level", d["level"], 255)
        return _solution(sub, "$.solution", d["solution"])
    return _solution(sub, "$", data)


_TOP_REQUIRED = ["format", "world", "terrain"]
_TOP_OPTIONAL = ["name", "description", "fluids", "reactions", "default_reactions", "pools", "spouts",
                 "drains", "ducks", "switches", "gates", "bodies", "flocks", "fields", "rules",
                 "solution", "solution_file"]


def read_level(r: Reader, value: Any) -> Level:
    d = r.obj("$", value, _TOP_REQUIRED, _TOP_OPTIONAL, "level")
    fmt = d["format"]
    if isinstance(fmt, bool) or fmt != FORMAT_VERSION:
        r.fail("$.format", fmt, f"the format version {FORMAT_VERSION}",
               "this liquidplay reads format 1 only")
    name = r.string("$.name", d["name"], 80) if "name" in d else ""
    description = r.string("$.description", d["description"], MAX_STRING) if "description" in d else ""
    world = _world(r, "$.world", d["world"])
    terrain = _terrain(r, "$.terrain", d["terrain"], world)
    fluids = _fluid_kinds(r, "$.fluids", d["fluids"]) if "fluids" in d else tuple(DEFAULT_FLUIDS)
    r.fluid_names = tuple(k.name for k in fluids)
    use_defaults = r.boolean("$.default_reactions", d["default_reactions"]) if "default_reactions" in d else True
    reactions = _reactions(r, "$.reactions", d.get("reactions", []), use_defaults)
    pools = _pools(r, "$.pools", d.get("pools", []), world.spacing)
    spouts = _spouts(r, "$.spouts", d.get("spouts", []))
    drains = _drains(r, "$.drains", d.get("drains", []))
    ducks = _ducks(r, "$.ducks", d.get("ducks", []))
    # Bodies and gates before switches and fields before switches: switches refer to them.
    bodies = tuple(_body(r, f"$.bodies[{i}]", b)
                   for i, b in enumerate(r.list("$.bodies", d.get("bodies", []), "bodies", 0, 256)))
    gates = _gates(r, "$.gates", d.get("gates", []))
    flocks = _flocks(r, "$.flocks", d.get("flocks", []))
    fields = _fields(r, "$.fields", d.get("fields", []))
    switches = _switches(r, "$.switches", d.get("switches", []))
    rules = _rules(r, "$.rules", d.get("rules", {}), len(ducks))
    if not drains and not any(f.goal is not None for f in flocks):
        r.fail("$.drains", d.get("drains", MISSING), "at least one drain (or a flock with a goal)",
               "a level needs a goal to win")
    if not pools and not spouts and drains:
        r.fail("$.pools", d.get("pools", MISSING), "at least one pool or spout",
               "the drains need fluid to fill them")
    if "solution" in d and "solution_file" in d:
        r.fail("$.solution_file", d["solution_file"], "either 'solution' or 'solution_file', not both")
    if "solution_file" in d:
        solution = _solution_from_file(r, "$.solution_file", d["solution_file"])
    else:
        solution = _solution(r, "$.solution", d.get("solution", []))
    return Level(FORMAT_VERSION, name, description, world, terrain, fluids, reactions, pools, spouts,
                 drains, ducks, switches, gates, bodies, flocks, fields, rules, solution, r.file)


