"""C code and manifest emission for a set of SX functions with exact derivatives.

Every differentiable function has exactly one (vector or matrix) output `y`
and a list of inputs `wrt` it is differentiated by, w = vertcat(wrt):
  NAME_jac(inputs...)          -> dy/dw               (sparse, CCS)
  NAME_hess(inputs..., weights) -> tril(d^2 (weights . y) / dw^2)
Both come from CasADi's SX algorithmic differentiation, never from finite
differences, and every function is built with common-subexpression
elimination.
"""

import hashlib
import json
import os
import re
import shutil
import tempfile
from dataclasses import dataclass, field

import casadi as ca

MANIFEST_FORMAT = 2

# Explicit so that a CasADi upgrade cannot silently change the ABI the Rust
# bindings assume.
CODEGEN_OPTIONS = {
    "with_header": True,
    "casadi_int": "long long int",
    "casadi_real": "double",
    "with_mem": False,
    "with_export": True,
    "include_math": True,
    "mex": False,
    "cpp": False,
    "main": False,
    "verbose": False,
    "indent": 2,
}


def sparsity_json(sp):
    return {
        "nrow": sp.size1(),
        "ncol": sp.size2(),
        "colind": [int(k) for k in sp.colind()],
        "row": [int(k) for k in sp.row()],
    }


@dataclass
class Entry:
    role: str
    inputs: list
    output: tuple
    doc: str
    wrt: list = None
    hessian: bool = False
    derivative_of: tuple = None
    functions: list = field(default_factory=list)


class FunctionSet:
    def __init__(self, prefix):
        self.prefix = prefix
        self.entries = []

    def add(self, role, inputs, output, doc, wrt=None, hessian=False, derivative_of=None):
        if hessian and not wrt:
            raise ValueError(f"{role}: a Hessian needs `wrt`")
        names = [n for n, _ in inputs]
        for w in wrt or []:
            if w not in names:
                raise ValueError(f"{role}: wrt {w} is not an input")
        self.entries.append(Entry(role, inputs, output, doc, wrt, hessian, derivative_of))

    def _build(self):
        """(casadi Function, manifest dict) pairs, in a fixed order."""
        out = []
        for e in self.entries:
            in_syms = [s for _, s in e.inputs]
            in_names = [n for n, _ in e.inputs]
            out_name, y = e.output
            base = f"{self.prefix}_{e.role}"
            f = ca.Function(base, in_syms, [y], in_names, [out_name], {"cse": True})
            info = {"role": e.role, "kind": "value", "doc": e.doc}
            if e.derivative_of is not None:
                of_role, of_wrt = e.derivative_of
                info["kind"] = "jacobian"
                info["of"] = f"{self.prefix}_{of_role}"
                info["wrt"] = list(of_wrt)
            out.append((f, info))
            if not e.wrt:
                continue
            by_name = dict(e.inputs)
            w = ca.vertcat(*[by_name[n] for n in e.wrt])
            jac = ca.jacobian(y, w)
            fj = ca.Function(f"{base}_jac", in_syms, [jac], in_names, [f"d{out_name}"], {"cse": True})
            out.append((fj, {"role": f"{e.role}_jac", "kind": "jacobian", "of": base,
                             "wrt": list(e.wrt),
                             "doc": f"Jacobian of {base} w.r.t. ({', '.join(e.wrt)})."}))
            if e.hessian:
                weights = ca.SX.sym("weights", y.numel())
                hess = ca.tril(ca.hessian(ca.dot(weights, ca.vec(y)), w)[0])
                fh = ca.Function(f"{base}_hess", in_syms + [weights], [hess],
                                 in_names + ["weights"], [f"d2{out_name}"], {"cse": True})
                out.append((fh, {"role": f"{e.role}_hess", "kind": "hessian", "of": base,
                                 "wrt": list(e.wrt),
                                 "doc": f"Lower triangle of the Hessian of weights . {base} "
                                        f"w.r.t. ({', '.join(e.wrt)})."}))
        return out

    def generate(self, out_dir, manifest_extra):
        """Write PREFIX.c, PREFIX.h and manifest.json into out_dir.

        Written to a scratch folder first and moved into place, so a failed
        run never leaves a half-updated set of files."""
        built = self._build()
        os.makedirs(out_dir, exist_ok=True)
        with tempfile.TemporaryDirectory() as scratch:
            cg = ca.CodeGenerator(f"{self.prefix}.c", CODEGEN_OPTIONS)
            for f, _ in built:
                cg.add(f)
            cg.generate(scratch + os.sep)
            c_work = _work_sizes_from_header(os.path.join(scratch, f"{self.prefix}.h"))
            functions = []
            for f, info in built:
                functions.append({
                    "name": f.name(),
                    **info,
                    "inputs": [{"name": f.name_in(i), **sparsity_json(f.sparsity_in(i))}
                               for i in range(f.n_in())],
                    "outputs": [{"name": f.name_out(i), **sparsity_json(f.sparsity_out(i))}
                                for i in range(f.n_out())],
                    # The C code's own sizes, not the SX virtual machine's
                    # (generated code keeps its scalars on the stack).
                    "work": c_work[f.name()],
                })
            manifest = {
                "format": MANIFEST_FORMAT,
                "model": self.prefix,
                "casadi_version": ca.__version__,
                **manifest_extra,
                "c_source": f"{self.prefix}.c",
                "c_header": f"{self.prefix}.h",
                "codegen_options": CODEGEN_OPTIONS,
                "functions": functions,
            }
            with open(os.path.join(scratch, "manifest.json"), "w", newline="\n") as fh:
                json.dump(manifest, fh, indent=1)
                fh.write("\n")
            for name in (f"{self.prefix}.c", f"{self.prefix}.h", "manifest.json"):
                shutil.move(os.path.join(scratch, name), os.path.join(out_dir, name))


def _work_sizes_from_header(header):
    sizes = {}
    pattern = re.compile(r"^#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$")
    with open(header) as fh:
        for line in fh:
            m = pattern.match(line.strip())
            if m:
                sizes.setdefault(m.group(1), {})["sz_" + m.group(2).lower()] = int(m.group(3))
    return {
        name: {k: d[k] for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")} for name, d in sizes.items()
    }


def source_files(modelgen_root, model):
    """The generator sources that make up `model`: requirements.txt and every
    *.py below modelgen/ except other models' files and the tests, as
    (relative POSIX path, full path), sorted by the path's bytes."""
    files = []
    for dirpath, dirnames, filenames in os.walk(modelgen_root):
        # Hidden folders (a virtual environment), caches and a crate's build
        # output are not sources.
        dirnames[:] = [d for d in dirnames if not d.startswith(".") and d not in ("__pycache__", "target")]
        for fn in filenames:
            full = os.path.join(dirpath, fn)
            rel = os.path.relpath(full, modelgen_root).replace(os.sep, "/")
            if fn == "requirements.txt" and rel == "requirements.txt":
                pass
            elif not fn.endswith(".py") or rel.startswith("tests/"):
                continue
            elif rel.startswith("models/") and rel not in ("models/__init__.py", f"models/{model}.py"):
                continue
            files.append((rel.encode(), full))
    files.sort()
    return files


def source_hash(modelgen_root, model):
    """sha256 over the sources of one model; the Rust build computes the same.

    Each file contributes `path\\n<len>\\n<bytes>`, in source_files' order,
    so editing one model's file marks only that model stale."""
    digest = hashlib.sha256()
    for rel, full in source_files(modelgen_root, model):
        with open(full, "rb") as fh:
            data = fh.read()
        digest.update(rel + b"\n" + str(len(data)).encode() + b"\n" + data)
    return "sha256:" + digest.hexdigest()
