"""Reaction rules as data: what happens when a fluid particle touches another fluid or a material.

A rule ``(a, b, a_becomes, b_becomes, chance)`` fires for every contact between a particle of
fluid ``a`` and a particle of fluid ``b`` (or a terrain cell of material ``b``) with probability
``chance`` per frame. Outcomes are ``keep``, ``destroy``, a fluid name (the particle turns into
it) and, for cells, a material name or ``grow`` (the material spreads into a neighbouring empty
cell). Each particle and each cell reacts at most once per frame, rules in their listed order,
so the result does not depend on how many neighbours a particle has.

Everything is vectorised over contacts; the solver knows nothing of reactions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from liquidplay.terrain import Material

__all__ = ["CompiledRule", "ReactionEngine", "ReactionResult", "kinds_meet", "kinds_meet_loop"]

_MATERIALS = {m.name.lower(): int(m) for m in Material}


@dataclass(frozen=True)
class CompiledRule:
    """A rule with names resolved to indices: kinds for fluids, codes for materials."""

    a: int  # fluid kind index
    b: int  # fluid kind index, or material code when ``b_is_material``
    b_is_material: bool
    a_out: tuple[str, int]  # ("keep" | "destroy" | "kind", kind index)
    b_out: tuple[str, int]  # ("keep" | "destroy" | "kind" | "material" | "grow", index or code)
    chance: float


@dataclass
class ReactionResult:
    """What the reactions did in one frame."""

    destroyed: np.ndarray  # per kind: particles removed by reactions
    converted: int  # particles that changed kind
    cells_changed: int


def kinds_meet(pos: np.ndarray, kinds: np.ndarray, a: int, b: int, touch: float) -> bool:
    """Whether some particle of kind ``a`` and some of kind ``b`` (``pos`` (n, 2) px) lie in the
    same or neighbouring cells of a grid of side a hair over ``touch`` px: two particles closer
    than ``touch`` always do, so False means no pair of them touches. The numpy reference of
    ``kinds_meet_loop``; True when the grid would be too large (points far apart)."""
    inv = 1.0 / (touch * (1.0 + 1e-9))  # the hair: rounding cannot put touching points two cells apart
    both = np.flatnonzero((kinds == a) | (kinds == b))
    k = kinds.take(both)
    x, y = pos[:, 0].take(both), pos[:, 1].take(both)
    x0, y0 = x.min(), y.min()
    sx, sy = (x.max() - x0) * inv + 3.0, (y.max() - y0) * inv + 3.0  # cells per axis, with an empty ring
    if not (math.isfinite(sx) and math.isfinite(sy) and sx * sy <= _MAX_MEET_CELLS):
        return True
    width = int(sx)
    key = (((y - y0) * inv).astype(np.intp) + 1) * width + ((x - x0) * inv).astype(np.intp) + 1
    occupied = np.zeros(int(sy) * width, dtype=bool)
    occupied[key[k == a]] = True
    kb = key[k == b]
    return any(occupied.take(kb + d).any() for d in (0, -1, 1, -width, width, -width - 1, -width + 1,
                                                      width - 1, width + 1))


_MAX_MEET_CELLS = 1 << 20
"""Largest grid ``kinds_meet`` builds (1 MB); beyond it the pair search decides."""


def kinds_meet_loop(x, y, kinds, a, b, touch, max_cells):
    """``kinds_meet`` for numba, on the coordinates ``x``, ``y`` (px): one pass for the box of
    the two kinds, one to mark the cells of ``a``, one to look around those of ``b``."""
    inv = 1.0 / (touch * (1.0 + 1e-9))
    n = x.shape[0]
    lox = np.inf
    loy = np.inf
    hix = -np.inf
    hiy = -np.inf
    for k in range(n):
        if kinds[k] == a or kinds[k] == b:
            if not (math.isfinite(x[k]) and math.isfinite(y[k])):
                return True
            lox = min(lox, x[k])
            loy = min(loy, y[k])
            hix = max(hix, x[k])
            hiy = max(hiy, y[k])
    sx = (hix - lox) * inv + 3.0
    sy = (hiy - loy) * inv + 3.0
    if not (math.isfinite(sx) and math.isfinite(sy) and sx * sy <= max_cells):
        return True
    width = int(sx)
    occupied = np.zeros(int(sy) * width, dtype=np.bool_)
    for k in range(n):
        if kinds[k] == a:
            occupied[(int((y[k] - loy) * inv) + 1) * width + int((x[k] - lox) * inv) + 1] = True
    for k in range(n):
        if kinds[k] == b:
            c = (int((y[k] - loy) * inv) + 1) * width + int((x[k] - lox) * inv) + 1
            for dr in (-width, 0, width):
                if occupied[c + dr - 1] or occupied[c + dr] or occupied[c + dr + 1]:
                    return True
    return False


def _outcome(text: str, kinds: dict[str, int], material_ok: bool) -> tuple[str, int]:
    if text == "keep":
        return ("keep", -1)
    if text == "destroy":
        return ("destroy", -1)
    if text in kinds:
        return ("kind", kinds[text])
    if material_ok and text == "grow":
        return ("grow", -1)
    if material_ok and text in _MATERIALS:
        return ("material", _MATERIALS[text])
    raise ValueError(f"unknown reaction outcome {text!r}")


class ReactionEngine:
    """Applies a level's reaction rules to a fluid (and a terrain) once per frame."""

    def __init__(self, rules, kind_names: list[str], touch_distance: float, seed: int = 0) -> None:
        kinds = {name: k for k, name in enumerate(kind_names)}
        self.kind_names = list(kind_names)
        self.touch = float(touch_distance)
        self.rng = np.random.default_rng(seed)
        compiled = []
        for rule in rules:
            if rule.a not in kinds:
                continue  # a fluid this level does not use
            if rule.b in kinds:
                compiled.append(CompiledRule(kinds[rule.a], kinds[rule.b], False,
                                             _outcome(rule.a_becomes, kinds, False),
                                             _outcome(rule.b_becomes, kinds, False), rule.chance))
            elif rule.b in _MATERIALS:
                compiled.append(CompiledRule(kinds[rule.a], _MATERIALS[rule.b], True,
                                             _outcome(rule.a_becomes, kinds, False),
                                             _outcome(rule.b_becomes, kinds, True), rule.chance))
        self.rules = tuple(compiled)
        self.fluid_rules = tuple(r for r in self.rules if not r.b_is_material)
        self.material_rules = tuple(r for r in self.rules if r.b_is_material)

    def converts_to(self, targets: set[int]) -> set[int]:
        """Kinds that are, or can become through some chain of rules, one of ``targets``."""
        reach = set(targets)
        changed = True
        while changed:
            changed = False
            for r in self.rules:
                for src, out in ((r.a, r.a_out), (None if r.b_is_material else r.b, r.b_out)):
                    if src is not None and out[0] == "kind" and out[1] in reach and src not in reach:
                        reach.add(src)
                        changed = True
        return reach

    def step(self, fluid, terrain=None) -> ReactionResult:
        """Apply every rule once; changes ``fluid`` (kinds, removals) and ``terrain`` cells."""
        n_kinds = len(self.kind_names)
        destroyed = np.zeros(n_kinds, dtype=np.int64)
        result = ReactionResult(destroyed, 0, 0)
        if fluid.count == 0 or not self.rules:
            return result
        kinds = fluid.kinds.copy()
        busy = np.zeros(fluid.count, dtype=bool)
        new_kind = kinds.copy()
        remove = np.zeros(fluid.count, dtype=bool)

        count = np.bincount(kinds, minlength=n_kinds)
        if self.fluid_rules:
            wanted = [r for r in self.fluid_rules if count[r.a] and count[r.b]]
            if wanted:
                # A rule whose two fluids are nowhere within the touch distance finds no pair (and
                # so draws no random numbers): most frames two fluids lie apart, and the pair
                # search is most of the step.
                pos = fluid.positions
                meet = fluid.backend.kernel(kinds_meet_loop)
                if meet is None:
                    wanted = [r for r in wanted if kinds_meet(pos, kinds, r.a, r.b, self.touch)]
                else:
                    x, y = pos[:, 0], pos[:, 1]
                    wanted = [r for r in wanted if meet(x, y, kinds, r.a, r.b, self.touch, _MAX_MEET_CELLS)]
            if wanted:
                i, j = fluid.pairs_within(self.touch)
                ki, kj = kinds.take(i), kinds.take(j)
                for r in wanted:
                    fwd = (ki == r.a) & (kj == r.b)
                    rev = (ki == r.b) & (kj == r.a)
                    pa = np.concatenate((i[fwd], j[rev]))
                    pb = np.concatenate((j[fwd], i[rev]))
                    ok = ~busy[pa] & ~busy[pb] & (pa != pb)
                    pa, pb = pa[ok], pb[ok]
                    if r.chance < 1.0 and len(pa):
                        lucky = self.rng.random(len(pa)) < r.chance
                        pa, pb = pa[lucky], pb[lucky]
                    # One reaction per particle per frame: keep each particle's first contact.
                    pa, first = np.unique(pa, return_index=True)
                    pb = pb[first]
                    pb, first = np.unique(pb, return_index=True)
                    pa = pa[first]
                    self._apply(r.a_out, pa, new_kind, remove)
                    self._apply(r.b_out, pb, new_kind, remove)
                    busy[pa] = True
                    busy[pb] = True

        if terrain is not None and self.material_rules:
            pos = fluid.positions
            reach = self.touch * 0.5 + 1e-6
            near = {}  # material -> which particles may touch it: one lookup for all its rules
            for r in self.material_rules:
                if not count[r.a] or terrain.count(r.b) == 0:
                    continue  # no particle of the fluid, or no cell of the material
                hit = terrain.points_touching(pos, reach, r.b, (kinds == r.a) & ~busy, near)
                if len(hit) == 0:
                    continue
                if r.chance < 1.0:
                    hit = hit[self.rng.random(len(hit)) < r.chance]
                    if len(hit) == 0:
                        continue
                self._apply(r.a_out, hit, new_kind, remove)
                busy[hit] = True
                if r.b_out[0] in ("material", "destroy", "grow"):
                    cells, _ = terrain.cells_touching(pos[hit], reach, Material(r.b))
                    result.cells_changed += self._change_cells(terrain, cells, r)

        changed = np.flatnonzero((new_kind != kinds) & ~remove)
        for k in np.unique(new_kind[changed]).tolist():
            fluid.set_kinds(changed[new_kind[changed] == k], k)
        result.converted = len(changed)
        gone = np.flatnonzero(remove)
        if len(gone):
            destroyed += np.bincount(kinds[gone], minlength=n_kinds)
            fluid.remove(gone)
        return result

    @staticmethod
    def _apply(outcome, idx, new_kind, remove) -> None:
        what, value = outcome
        if what == "destroy":
            remove[idx] = True
        elif what == "kind":
            new_kind[idx] = value

    @staticmethod
    def _change_cells(terrain, cells: np.ndarray, rule: CompiledRule) -> int:
        what, value = rule.b_out
        if len(cells) == 0:
            return 0
        if what in ("material", "destroy"):
            code = value if what == "material" else int(Material.EMPTY)
            return terrain.set_cells(cells, code)
        # grow: each touched cell claims one empty 4-neighbour (up, right, down, left first).
        rows, cols = terrain.rows, terrain.cols
        r, c = np.divmod(cells, cols)
        grid = terrain.grid
        targets = np.full(len(cells), -1, dtype=np.intp)
        for dr, dc in ((-1, 0), (0, 1), (1, 0), (0, -1)):
            rr, cc = r + dr, c + dc
            ok = (targets < 0) & (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
            idx = np.flatnonzero(ok)
            empty = grid[rr[idx], cc[idx]] == Material.EMPTY
            targets[idx[empty]] = rr[idx[empty]] * cols + cc[idx[empty]]
        targets = np.unique(targets[targets >= 0])
        if len(targets) == 0:
            return 0
        return terrain.set_cells(targets, rule.b)
