"""Regenerate a model's C code and manifest.

    python modelgen/generate.py [--model cube2d] [--out generated/cube2d]

Use `modelgen/regenerate.sh`, which creates the pinned virtual environment
first. The output is deterministic: the same sources and CasADi version give
byte-identical files.
"""

import argparse
import importlib
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from mechgen import FunctionSet, add_stage_functions, source_hash  # noqa: E402


def manifest_extra(system):
    contacts = [c.name for c in system.contacts]
    return {
        "source_hash": source_hash(HERE),
        "dimensions": {
            "nq": system.nq,
            "nx": system.nx,
            "nu": system.nu,
            "n_contacts": len(contacts),
            "n_forces": system.nforce,
            "n_slacks": 3 * len(contacts),
        },
        "names": {
            "q": list(system.coordinate_names),
            "x": list(system.coordinate_names) + [n + "d" for n in system.coordinate_names],
            "u": list(system.input_names),
            "contacts": contacts,
            "forces": [f"{k}_{c}" for c in contacts for k in ("lt", "ln")],
            "slacks": [f"{k}_{c}" for k in ("lp", "lm", "gamma") for c in contacts],
        },
        "params": [
            {
                "name": prm.name,
                "default": prm.default,
                "doc": prm.doc,
                "lower": prm.lower,
                "lower_inclusive": prm.lower_inclusive,
                "upper": None if prm.upper == float("inf") else prm.upper,
            }
            for prm in system.params
        ],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="cube2d")
    parser.add_argument("--out", default=None, help="output folder (default: generated/MODEL)")
    args = parser.parse_args()
    out = args.out or os.path.join(os.path.dirname(HERE), "generated", args.model)
    system = importlib.import_module(f"models.{args.model}").build()
    fs = FunctionSet(system.name)
    add_stage_functions(fs, system)
    fs.generate(out, manifest_extra(system))
    print(f"wrote {len(fs.entries)} functions (+ derivatives) of {system.name} to {out}")


if __name__ == "__main__":
    main()
