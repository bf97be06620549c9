"""mechgen: planar contact mechanics in CasADi, emitted as C with exact sparse derivatives."""

from .codegen import FunctionSet, source_hash
from .mechanics import MechanicalSystem, Param
from .stages import add_stage_functions

__all__ = ["FunctionSet", "MechanicalSystem", "Param", "add_stage_functions", "source_hash"]
