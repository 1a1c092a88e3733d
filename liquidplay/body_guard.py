"""Dynamic bodies never end inside terrain, however hard the water pushes.

The terrain's collision geometry is a set of zero-thickness pymunk segments. A light body hit by a
fast jet can get, in one frame, a velocity that carries it more than its own half-height: pymunk
then finds it deeper than it is wide in the segment and resolves the contact along the shorter
way out, which is through the rock (measured: a 40×20 raft of density 0.3 under a 1500 px/s jet
passed a 20 px rock floor within 3 frames).

``TerrainGuard`` watches the dynamic bodies across a frame. ``remember()`` notes every pose before
the frame; ``enforce()`` after it

* pushes out, along the contact normal toward the empty side, a body that overlaps a terrain
  segment by more than ``DEPTH`` of its smaller half-extent (the water pushes it in faster than
  pymunk's contact bias pushes it out), and drops its velocity into the terrain;
* puts back, with its velocity zeroed, a body whose centre of gravity is then in a solid cell or
  got where it is through a terrain segment (it tunnelled through a thin wall).

Both keep the guarantee by induction: a body that started the frame outside the rock ends it
outside. Digging only empties cells, so an old pose stays valid. The cost is one segment query
and one shape query per dynamic body per frame (a few µs each).
"""

from __future__ import annotations

import pymunk

__all__ = ["TerrainGuard"]

DEPTH = 0.25
"""Largest overlap with a terrain segment, as a fraction of the body's smaller half-extent (its
bounding box's) and at most ``MAX_DEPTH``, before the body is pushed out (to half that). Resting
contacts overlap by pymunk's ``collision_slop`` (0.1 px): far below."""

MAX_DEPTH = 2.0
"""Cap on the allowed overlap, px: a heavy body under a jet otherwise sinks visibly (measured:
a 30 px box of density 5 sank 7 px into a floor in 80 frames before pymunk held it)."""


class TerrainGuard:
    """Puts back or pushes out dynamic bodies that a frame pushed through or into terrain.

    ``terrain``: a :class:`liquidplay.terrain.Terrain` attached to the bodies' Space (its
    ``shape_material`` tells terrain segments from other shapes). ``bodies``: the bodies to watch
    (non-dynamic ones are skipped). ``restored`` counts the fixes so far.
    """

    def __init__(self, terrain, bodies) -> None:
        self.terrain = terrain
        self.bodies = [b for b in bodies if b.body_type == pymunk.Body.DYNAMIC]
        self.restored = 0
        self._poses: list[tuple] = []
        self._allowed = [min(MAX_DEPTH, DEPTH * _half_extent(b)) for b in self.bodies]

    def remember(self) -> None:
        """Note every watched body's pose (call before the frame's steps)."""
        self._poses = [(b.position, b.angle, b.local_to_world(b.center_of_gravity)) for b in self.bodies]

    def enforce(self) -> int:
        """Fix the bodies the frame pushed into or through terrain; returns how many."""
        if not self._poses:
            return 0
        space = self.terrain.space
        count = 0
        for body, (position, angle, cog_before), allowed in zip(self.bodies, self._poses, self._allowed):
            if body.space is None or space is None:
                continue
            fixed = False
            if not self._inside(space, cog_before, body):
                fixed = self._push_out(space, body, allowed)
            if self._inside(space, cog_before, body):
                body.position = position
                body.angle = angle
                body.velocity = (0.0, 0.0)
                body.angular_velocity = 0.0
                cog = body.local_to_world(body.center_of_gravity)
                if self._solid(cog):  # the old pose is inside too (a reaction made rock there)
                    body.position += pymunk.Vec2d(*self.terrain.push_out([tuple(cog)])[0]) - cog
                fixed = True
            if fixed:
                space.reindex_shapes_for_body(body)
                count += 1
        self.restored += count
        return count

    def _solid(self, point) -> bool:
        return bool(self.terrain.solid_at([tuple(point)])[0])

    def _inside(self, space, cog_before, body) -> bool:
        """The body's centre of gravity is in a solid cell, or got there from ``cog_before``
        through a terrain segment."""
        cog = body.local_to_world(body.center_of_gravity)
        if self._solid(cog):
            return True
        if (cog - cog_before).length < 1e-9:
            return False
        material = self.terrain.shape_material
        return any(material(hit.shape) is not None
                   for hit in space.segment_query(cog_before, cog, 0.0, pymunk.ShapeFilter()))

    def _push_out(self, space, body, allowed: float) -> bool:
        """Move ``body`` out of the deepest terrain overlap beyond ``allowed`` px (to half of it)
        and drop its velocity into the terrain; False when none is that deep."""
        material = self.terrain.shape_material
        worst, push = allowed, None
        for shape in body.shapes:
            if shape.sensor:
                continue
            for info in space.shape_query(shape):
                if material(info.shape) is None:
                    continue
                n = info.contact_point_set.normal
                for p in info.contact_point_set.points:
                    # shape_query reports only overlapping pairs; the signs of the depth and of
                    # the normal depend on which shape pymunk took first. Out is the side of the
                    # segment that is empty.
                    depth = abs(p.distance)
                    if depth > worst:
                        mid = 0.5 * (p.point_a + p.point_b)
                        out = -n if self._solid(mid + n) else n
                        worst, push = depth, out
        if push is None:
            return False
        body.position += push * (worst - 0.5 * allowed)
        v = body.velocity
        vn = v.dot(push)
        if vn < 0:
            body.velocity = v - push * vn
        return True


def _half_extent(body: pymunk.Body) -> float:
    """Half the smaller side of the body's thickest shape (its bounding box in the body's own
    frame), px."""
    side = 0.0
    for shape in body.shapes:
        if isinstance(shape, (pymunk.Circle, pymunk.Segment)):
            side = max(side, 2 * shape.radius)
        elif isinstance(shape, pymunk.Poly):
            vs = shape.get_vertices()
            w = max(v.x for v in vs) - min(v.x for v in vs)
            h = max(v.y for v in vs) - min(v.y for v in vs)
            side = max(side, min(w, h) + 2 * shape.radius)
    return 0.5 * side
