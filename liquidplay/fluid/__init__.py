"""The particle fluid: parallel numpy arrays, SPH kernels, neighbour search and solvers."""

from liquidplay.fluid.fluid import Fluid, FluidDef, FluidKind

__all__ = ["Fluid", "FluidDef", "FluidKind"]
