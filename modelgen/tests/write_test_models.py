"""Write the manifests of the declaration tests' sensible models into a
folder, for cube-gen to read back (cube-gen/tests/generator.rs).

    modelgen/.venv/bin/python modelgen/tests/write_test_models.py OUT_DIR
"""

import os
import shutil
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import casadi as ca  # noqa: E402

from test_declarations import generate, point_mass  # noqa: E402
from mechgen import Param  # noqa: E402


def models():
    unbounded = point_mass(name="unbounded", params=[
        Param("m", 1.0, ""), Param("mu", 0.5, ""),
        Param("offset", -0.2, "any number", lower=float("-inf")),
        Param("shift", 0.0, "", lower=float("-inf"), upper=float("inf"), lower_inclusive=True)])
    contact_only = point_mass(name="contact_only", damping=False,
                              params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("r", 0.1, "radius")])
    contact_only.contacts[0].position = ca.vertcat(contact_only.q[0], contact_only.q[1] - contact_only.param("r"))
    contact_only.draw_circle("ball", ca.vertcat(contact_only.q[0], contact_only.q[1]), contact_only.param("r"), 0)
    return [unbounded, contact_only]


if __name__ == "__main__":
    out = sys.argv[1]
    for system in models():
        _, folder = generate(system)
        shutil.copytree(folder, os.path.join(out, system.name), dirs_exist_ok=True)
        print(os.path.join(out, system.name))
