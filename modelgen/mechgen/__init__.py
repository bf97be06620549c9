"""mechgen: planar contact mechanics in CasADi, emitted as C with exact sparse derivatives."""

from .codegen import FunctionSet, source_files, source_hash
from .manifest import manifest_extra
from .mechanics import MechanicalSystem, ModelError, Param
from .stages import add_stage_functions

__all__ = ["FunctionSet", "MechanicalSystem", "ModelError", "Param", "add_stage_functions", "manifest_extra", "source_files",
           "source_hash"]
