"""liquidplay: a 2D game-physics layer on pymunk with a numpy particle fluid.

Units, once for the whole package: lengths are pymunk Space units (pixels at zoom 1), **y grows
downward** as on a pygame screen (so gravity is ``(0, +g)``), time is in seconds, masses follow
pymunk's convention (shape density × area), and densities are mass per Space unit².
"""

from liquidplay.fluid import Fluid, FluidDef, FluidKind

__all__ = ["Fluid", "FluidDef", "FluidKind"]
__version__ = "0.1.0"
