"""mechgen generate MODEL.py [...] [--out generated]: generate models of your own.

A model file `NAME.py` defines `build()`, which returns a `MechanicalSystem`
named NAME (see the repository's modelgen/models/ for examples). For each
file this writes `OUT/NAME/{NAME.c, NAME.h, manifest.json}`, deterministic
for the same sources and CasADi version, which `cube_gen::ModelBuild`
compiles from a crate's build.rs. The manifest's `source_hash` covers the
model file and the other Python files of the folder above its own (a
crate's `models/NAME.py`: the crate), the way
`ModelBuild::modelgen_sources` recomputes it to tell a stale model.
"""

import argparse
import importlib.util
import os
import sys

from . import FunctionSet, ModelError, add_stage_functions, manifest_extra, source_hash

GENERATOR = "mechgen generate"


def load(path):
    """The model module of the file at `path`, imported under its own name."""
    name = os.path.splitext(os.path.basename(path))[0]
    spec = importlib.util.spec_from_file_location(f"mechgen_user_model_{name}", path)
    if spec is None or spec.loader is None:
        raise ModelError(f"{path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return name, module


def generate(path, out_root):
    path = os.path.abspath(path)
    if not os.path.isfile(path):
        raise ModelError(f"{path}: no such model file")
    name, module = load(path)
    models_dir = os.path.dirname(path)
    root = os.path.dirname(models_dir)
    model_file = os.path.relpath(path, root).replace(os.sep, "/")
    if not hasattr(module, "build"):
        raise ModelError(f"{model_file}: has no build() function returning a MechanicalSystem")
    system = module.build()
    if system.name != name:
        raise ModelError(f"{model_file}: the model is named {system.name!r}; it must be named after its file, {name!r}")
    system.validate(model_file)
    fs = FunctionSet(system.name)
    add_stage_functions(fs, system)
    out = os.path.join(out_root, name)
    # The hash walks the folder above the model's as the repository's walks
    # modelgen/: the model file, the other models' excluded, tests excluded.
    fs.generate(out, manifest_extra(system, GENERATOR, model_file, source_hash(root, name)))
    print(f"wrote {len(fs.entries)} functions (+ derivatives) of {system.name} to {out}")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="mechgen", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write C and a manifest for each model file")
    gen.add_argument("models", nargs="+", help="model files NAME.py (each with a build() function)")
    gen.add_argument("--out", default="generated", help="output root: OUT/NAME/ per model (default: generated)")
    args = parser.parse_args(argv)
    try:
        for path in args.models:
            generate(path, args.out)
    except ModelError as e:
        print(f"mechgen: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
