"""One range per setting: the definitions, the loader, schema.json, docs/levels.md and the docstrings agree."""

from __future__ import annotations

import ast
import copy
import dataclasses
import inspect
import json
import math
import textwrap
from pathlib import Path

import pytest

from liquidplay.flock import AgentKind, FlockDef
from liquidplay.fluid import FluidDef, FluidKind
from liquidplay.fluid.sources import SpoutDef
from liquidplay.level import LevelError, LevelSpout, WorldDef, elements, parse_level, schema
from liquidplay.level.settings import LEVEL_SETTINGS, schema_nodes, sync_schema
from liquidplay.ranges import SPACING, SPOUT_ANGLE, SPOUT_SPREAD, Range, range_of, ranged_fields

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "levels.md"
# A level written with terrain rows, parsed from text (the shipped levels' images need their folder).
EXAMPLE = ROOT / "tests" / "data" / "rows_level.json"

API_DEFS = (FluidDef, FluidKind, SpoutDef, FlockDef, AgentKind)
LEVEL_DEFS = tuple(getattr(elements, n) for n in elements.__all__
                   if dataclasses.is_dataclass(getattr(elements, n, None)))


def _attribute_docstrings(cls) -> dict[str, str]:
    """Field name → the string literal that follows its declaration in the class body."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    out = {}
    for node, after in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            out[node.target.id] = after.value.value
    return out


@pytest.mark.parametrize("cls", API_DEFS + LEVEL_DEFS, ids=lambda c: c.__name__)
def test_docstrings_state_each_fields_range(cls):
    docs = _attribute_docstrings(cls)
    for name, rng in ranged_fields(cls).items():
        assert name in docs, f"{cls.__name__}.{name} has no docstring"
        assert rng.interval() in docs[name], (cls.__name__, name, rng.interval(), docs[name])


@pytest.mark.parametrize("cls", API_DEFS, ids=lambda c: c.__name__)
def test_every_numeric_setting_of_the_api_has_a_range(cls):
    ranged = ranged_fields(cls)
    for f in dataclasses.fields(cls):
        if f.type in ("float", "int", "int | None") and f.name not in ranged:
            pytest.fail(f"{cls.__name__}.{f.name} is numeric but has no Range")
    assert ranged


@pytest.mark.parametrize("make", [
    lambda: FluidDef(spacing=41.0),
    lambda: FluidDef(spacing=1.9),
    lambda: FluidDef(substeps=17),
    lambda: FluidDef(substeps=2.0),
    lambda: FluidDef(iterations=0),
    lambda: FluidDef(omega=0.2),
    lambda: FluidDef(xsph=0.6),
    lambda: FluidDef(restitution=1.5),
    lambda: FluidDef(viscosity=-1.0),
    lambda: FluidDef(max_sph_substeps=0),
    lambda: FluidDef(courant=0.9),
    lambda: FluidDef(friction=math.nan),
    lambda: FluidDef(rest_density=math.inf),
    lambda: FluidDef(bounds=(0, 0, 4, 600)),
    lambda: FluidKind(gravity_scale=3.0),
    lambda: SpoutDef(rate=0.0),
    lambda: SpoutDef(angle=7.0),
    lambda: SpoutDef(count=0),
    lambda: FlockDef(separation_radius=-5.0),
    lambda: FlockDef(view_angle=0.0),
    lambda: FlockDef(cohesion_weight=6.0),
    lambda: FlockDef(min_speed=130.0),
    lambda: FlockDef(seed=-1),
    lambda: FlockDef(bounds=(0, 0, -1, 10)),
    lambda: AgentKind(stranded_time=0.0),
])
def test_definitions_refuse_values_outside_their_range(make):
    with pytest.raises(ValueError):
        make()


def test_the_ends_of_each_range_are_accepted():
    for cls in API_DEFS:
        for name, rng in ranged_fields(cls).items():
            for end, is_open in ((rng.lo, rng.lo_open), (rng.hi, rng.hi_open)):
                if is_open:
                    continue
                value = int(end) if rng.integer else float(end)
                if cls is FlockDef and name in ("min_speed", "max_speed"):
                    continue  # bounded by each other as well
                if cls.__name__ == "FluidDef" and name == "min_iterations":
                    cls(min_iterations=value, iterations=value)  # at most iterations as well
                    continue
                cls(**{name: value})


def test_sph_with_the_smallest_substep_cap_steps():
    import pymunk

    from liquidplay import Fluid

    fluid = Fluid(pymunk.Space(), FluidDef(solver="sph", max_sph_substeps=1, bounds=(0, 0, 200, 200)))
    fluid.add_box((20, 20, 80, 80))
    fluid.step(1 / 60)
    assert fluid.last_substeps == 1


def test_the_level_format_and_the_api_share_their_ranges():
    assert range_of(WorldDef, "spacing") is SPACING is range_of(FluidDef, "spacing")
    assert range_of(LevelSpout, "angle") == SPOUT_ANGLE.in_degrees() == Range(-360, 360, "degrees")
    assert range_of(LevelSpout, "spread") == SPOUT_SPREAD.in_degrees()
    for name in ("rate", "speed", "count"):
        assert range_of(LevelSpout, name) is range_of(SpoutDef, name)
    assert range_of(elements.FluidKindDef, "gravity_scale") is range_of(FluidKind, "gravity_scale")


def test_a_level_spout_makes_the_fluids_spout_in_radians():
    spout = LevelSpout(angle=90.0, spread=10.0, rate=8.0, tap_to_release=True).spout_def(2)
    assert spout.angle == pytest.approx(math.pi / 2) and spout.spread == pytest.approx(math.radians(10))
    assert spout.kind == 2 and spout.rate == 8.0 and not spout.enabled


def test_shipped_schema_states_every_level_range():
    checked = 0
    for where, node, rng in schema_nodes(schema()):
        wanted = rng.json_schema()
        got = {k: node.get(k) for k in ("type", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")
               if k in node or k in wanted}
        assert got == wanted, (where, got, wanted)
        checked += 1
    assert checked == len(LEVEL_SETTINGS) >= 40


def test_sync_schema_changes_nothing_in_the_shipped_schema():
    shipped = schema()
    assert sync_schema(copy.deepcopy(shipped)) == shipped


def _doc_sections() -> dict[str, list[str]]:
    sections: dict[str, list[str]] = {}
    current = None
    for line in DOC.read_text("utf-8").splitlines():
        if line.startswith("## "):
            current = line[3:].replace("`", "").split(" ")[0]
            sections[current] = []
        elif current:
            sections[current].append(line)
    return sections


def test_docs_tables_state_every_level_range():
    sections = _doc_sections()
    for where, cls, name in LEVEL_SETTINGS:
        section = "bodies" if where[:3] == ("gates", "[]", "body") else where[0]
        key = f"`{where[-1]}`"
        interval = range_of(cls, name).interval()
        lines = sections[section]
        rows = [line for line in lines if line.startswith(f"| {key} |")]
        if not rows:  # prose: the line that names the key
            rows = [line for line in lines if key in line]
        assert any(interval in row for row in rows), (where, interval, rows)


@pytest.mark.parametrize("where, inside, outside", [
    (("world", "spacing"), (2, 40), (1.9, 40.5)),
    (("world", "par_time"), (0.5, 3600), (0, 3601)),
    (("spouts", 0, "rate"), (0.5, 2000), (0, 2001)),
    (("spouts", 0, "angle"), (-360, 360), (-361, 361)),
    (("bodies", 0, "density"), (0.01, 100), (0.009, 101)),
])
def test_loader_checks_the_same_ranges(where, inside, outside):
    base = json.loads(EXAMPLE.read_text("utf-8"))
    base.setdefault("spouts", [{"id": "s", "position": [40, 20], "fluid": "water"}])
    base.setdefault("bodies", [{"id": "b", "type": "dynamic", "shape": {"box": [20, 20]},
                                "position": [60, 40]}])

    def with_value(v):
        data = copy.deepcopy(base)
        target = data
        for step in where[:-1]:
            target = target[step]
        target[where[-1]] = v
        return data

    for v in inside:
        parse_level(with_value(v))
    for v in outside:
        with pytest.raises(LevelError) as info:
            parse_level(with_value(v))
        assert info.value.json_path == "$" + "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in where)
