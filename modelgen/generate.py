"""Regenerate models' C code and manifests.

    python modelgen/generate.py --all [--out-root generated]
    python modelgen/generate.py --model cube2d [--out generated/cube2d]

Use `modelgen/regenerate.sh`, which creates the pinned virtual environment
first. Every model is a file `models/NAME.py` whose `build()` returns a
`MechanicalSystem`. The output is deterministic: the same sources and CasADi
version give byte-identical files.
"""

import argparse
import importlib
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mechgen import FunctionSet, ModelError, add_stage_functions, manifest_extra, source_hash  # noqa: E402

GENERATOR = "modelgen/generate.py (mechgen)"


def models():
    return sorted(f[:-3] for f in os.listdir(os.path.join(HERE, "models"))
                  if f.endswith(".py") and not f.startswith("_"))


def generate(name, out):
    model_file = f"modelgen/models/{name}.py"
    module = importlib.import_module(f"models.{name}")
    if not hasattr(module, "build"):
        raise ModelError(f"{model_file}: has no build() function returning a MechanicalSystem")
    system = module.build()
    if system.name != name:
        raise ModelError(f"{model_file}: the model is named {system.name!r}; it must be named after its file, {name!r}")
    system.validate(model_file)
    fs = FunctionSet(system.name)
    add_stage_functions(fs, system)
    fs.generate(out, manifest_extra(system, GENERATOR, model_file, source_hash(HERE, system.name)))
    print(f"wrote {len(fs.entries)} functions (+ derivatives) of {system.name} to {out}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--model", help="one model (a file models/MODEL.py)")
    which.add_argument("--all", action="store_true", help="every model (the default)")
    parser.add_argument("--out", default=None, help="output folder of --model (default: generated/MODEL)")
    parser.add_argument("--out-root", default=None, help="output root of --all (default: generated)")
    args = parser.parse_args()
    root = args.out_root or os.path.join(os.path.dirname(HERE), "generated")
    try:
        if args.model:
            if args.model not in models():
                raise ModelError(f"no model {args.model!r}: models/ has {', '.join(models())}")
            generate(args.model, args.out or os.path.join(root, args.model))
        else:
            if args.out:
                parser.error("--out needs --model; use --out-root with --all")
            for name in models():
                generate(name, os.path.join(root, name))
    except ModelError as e:
        print(f"modelgen: error: {e}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
