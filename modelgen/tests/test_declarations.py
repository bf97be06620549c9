"""Every rule of a model declaration is checked where the model is built,
with a message naming the model file and the declaration; what passes
writes a manifest that is valid JSON.

    modelgen/.venv/bin/python -m unittest discover -s modelgen/tests
"""

import json
import math
import os
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import casadi as ca  # noqa: E402

from mechgen import FunctionSet, MechanicalSystem, ModelError, Param, add_stage_functions, manifest_extra  # noqa: E402
from mechgen import cli, source_hash  # noqa: E402

SOURCE = "modelgen/models/point.py"


def point_mass(params=None, name="point", friction="mu", coordinates=("x", "y"), inputs=("fx",),
               contact=None, damping=True, actuate=True):
    """A point mass on the ground, with one contact: the smallest model."""
    params = params if params is not None else [Param("m", 1.0, "mass"), Param("mu", 0.5, "friction")]
    sys_ = MechanicalSystem(name=name, coordinate_names=list(coordinates), input_names=list(inputs), params=params)
    x, y = sys_.q[0], sys_.q[1]
    xd, yd = sys_.v[0], sys_.v[1]
    m = sys_.param("m") if any(p.name == "m" for p in params) else 1.0
    sys_.set_energies(kinetic=0.5 * m * (xd**2 + yd**2), potential=9.81 * m * y)
    if damping:
        sys_.add_rayleigh_dissipation(0.5 * 0.1 * xd**2)
    if actuate:
        sys_.actuate(inputs[0], x)
    sys_.add_contact("P", contact if contact is not None else ca.vertcat(x, y))
    if friction:
        sys_.set_friction(friction)
    return sys_


def generate(system):
    system.validate(SOURCE)
    out = tempfile.mkdtemp()
    fs = FunctionSet(system.name)
    add_stage_functions(fs, system)
    fs.generate(out, manifest_extra(system, "test", SOURCE, "sha256:test"))
    with open(os.path.join(out, "manifest.json")) as fh:
        text = fh.read()
    # Strict JSON: no NaN or Infinity literals.
    return json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"not JSON: {c}"))), out


class Rules(unittest.TestCase):
    def refused(self, system, *needles):
        with self.assertRaises(ModelError) as ctx:
            system.validate(SOURCE)
        message = str(ctx.exception)
        self.assertIn(SOURCE, message)
        for n in needles:
            self.assertIn(n, message)
        return message

    def test_names_are_identifiers_and_not_keywords(self):
        self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("type", 1.0, "")]),
                     "parameter name 'type'", "keyword")
        self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("int", 1.0, "")]), "'int'")
        self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("2x", 1.0, "")]),
                     "not an identifier")
        self.refused(point_mass(coordinates=("x", "fn")), "coordinate name 'fn'")
        self.refused(point_mass(inputs=("self",)), "input name 'self'")
        self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("m", 2.0, "")]),
                     "unique", "m")

    def test_angles_are_declared_coordinates_and_reach_the_manifest(self):
        system = point_mass(coordinates=("x", "y"))
        system.angles = ["theta"]
        self.refused(system, "angle 'theta' is not a coordinate", "x, y")
        system.angles = ["x", "x"]
        self.refused(system, "angles must be unique", "x")
        system.angles = ["y"]
        manifest, _ = generate(system)
        self.assertEqual(manifest["names"]["angles"], ["y"])
        manifest, _ = generate(point_mass())
        self.assertEqual(manifest["names"]["angles"], [], "no declaration: no angles")

    def test_csv_columns_do_not_collide(self):
        # Coordinate "x" has the velocity column "xd": an input named "xd" collides.
        self.refused(point_mass(inputs=("xd",)), "xd", "CSV")

    def test_defaults_are_finite_and_within_bounds(self):
        for bad, needle in [(Param("k", float("nan"), ""), "not a number"), (Param("k", float("inf"), ""), "not finite"),
                            (Param("k", -1.0, ""), "outside its range"), (Param("k", 5.0, "", upper=2.0), "outside"),
                            (Param("k", 0.0, ""), "outside")]:
            self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), bad]), "parameter 'k'", needle)

    def test_bounds_are_numbers_with_lower_below_upper(self):
        self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("k", 1.0, "", lower=3.0, upper=2.0)]),
                     "above the upper bound")
        self.refused(point_mass(params=[Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("k", 1.0, "", lower="0")]),
                     "lower = '0' is not a number")

    def test_a_contact_point_depends_only_on_q(self):
        probe = point_mass()
        self.refused(point_mass(contact=ca.vertcat(probe.q[0], ca.SX.sym("stray"))), "contact 'P'")
        system = point_mass()
        system.contacts[0].position = ca.vertcat(system.q[0], system.v[1])
        self.refused(system, "contact 'P'", "depend on q")

    def test_the_friction_coefficient_is_a_declared_parameter(self):
        self.refused(point_mass(friction=None), "no friction coefficient")
        system = point_mass()
        system.friction_coefficient = 0.5 * system.param("mu")
        self.refused(system, "one declared parameter")
        with self.assertRaises(ModelError) as ctx:
            point_mass(friction="friction")
        self.assertIn("no parameter named 'friction'", str(ctx.exception))

    def test_every_input_acts_on_a_coordinate(self):
        self.refused(point_mass(actuate=False), "input 'fx' acts on no coordinate")
        system = point_mass(actuate=False)
        system.actuate("fx", system.v[0])
        self.refused(system, "depend on q only")


class Manifests(unittest.TestCase):
    """Sensible declarations generate manifests that are valid JSON
    (cube-gen/tests/generator.rs reads these same models back)."""

    def test_unbounded_parameters_on_both_sides_are_null(self):
        params = [Param("m", 1.0, ""), Param("mu", 0.5, ""),
                  Param("offset", -0.2, "may be any number", lower=float("-inf")),
                  Param("shift", 0.0, "", lower=float("-inf"), upper=float("inf"), lower_inclusive=True)]
        manifest, _ = generate(point_mass(params=params))
        by_name = {p["name"]: p for p in manifest["params"]}
        self.assertIsNone(by_name["offset"]["lower"])
        self.assertIsNone(by_name["offset"]["upper"])
        self.assertIsNone(by_name["shift"]["lower"])
        self.assertEqual(by_name["m"]["lower"], 0.0)
        self.assertEqual(manifest["friction_param"], "mu")
        self.assertEqual(manifest["model_file"], SOURCE)

    def test_a_parameter_used_only_in_a_contact_point_and_no_damping(self):
        params = [Param("m", 1.0, ""), Param("mu", 0.5, ""), Param("r", 0.1, "radius")]
        probe = point_mass(params=params, damping=False)
        probe.contacts[0].position = ca.vertcat(probe.q[0], probe.q[1] - probe.param("r"))
        manifest, _ = generate(probe)
        self.assertIn("r", [p["name"] for p in manifest["params"]])
        self.assertTrue(math.isfinite(manifest["params"][2]["default"]))


class Brakes(unittest.TestCase):
    def braked(self, capacity="B", inputs=("fx", "fb")):
        params = [Param("m", 1.0, "mass"), Param("mu", 0.5, "friction"), Param("B", 10.0, "capacity", lower_inclusive=True)]
        sys_ = point_mass(params=params, inputs=inputs)
        sys_.add_brake(inputs[-1], sys_.q[0], capacity)
        return sys_

    def test_a_brake_names_a_declared_capacity_and_leaves_a_motor(self):
        with self.assertRaises(ModelError) as ctx:
            self.braked(capacity="C").validate(SOURCE)
        self.assertIn("capacity 'C' is not a declared parameter", str(ctx.exception))
        with self.assertRaises(ModelError) as ctx:
            self.braked(inputs=("fb",)).validate(SOURCE)
        self.assertIn("at least one motor", str(ctx.exception))

    def test_a_braked_model_writes_its_brake_rows_and_manifest_entry(self):
        manifest, _ = generate(self.braked())
        self.assertEqual(manifest["brakes"], [{"input": "fb", "capacity_param": "B"}])
        roles = {f["role"] for f in manifest["functions"]}
        self.assertTrue({"brake_jacobian", "brake_power"} <= roles, roles)
        plain, _ = generate(point_mass())
        self.assertNotIn("brakes", plain)
        self.assertFalse(any(f["role"].startswith("brake") for f in plain["functions"]))


POINT_MODEL = """
import casadi as ca
from mechgen import MechanicalSystem, Param


def build():
    s = MechanicalSystem(name="point", coordinate_names=["x", "y"], input_names=["fx"],
                         params=[Param("m", 1.0, "mass"), Param("mu", 0.5, "friction")])
    x, y = s.q[0], s.q[1]
    xd, yd = s.v[0], s.v[1]
    s.set_energies(kinetic=0.5 * s.param("m") * (xd**2 + yd**2), potential=9.81 * s.param("m") * y)
    s.actuate("fx", x)
    s.add_contact("P", ca.vertcat(x, y))
    s.set_friction("mu")
    s.draw_circle("body", ca.vertcat(x, y), 0.1, 0)
    return s
"""


class GenerateCommand(unittest.TestCase):
    """`mechgen generate` on a model file of a crate of one's own."""

    def crate(self):
        root = tempfile.mkdtemp()
        os.makedirs(os.path.join(root, "models"))
        with open(os.path.join(root, "models", "point.py"), "w") as fh:
            fh.write(POINT_MODEL)
        return root

    def test_a_model_file_anywhere_gives_a_deterministic_folder_with_its_hash(self):
        root = self.crate()
        outs = []
        for k in range(2):
            out = os.path.join(root, f"generated{k}")
            self.assertEqual(cli.main(["generate", os.path.join(root, "models", "point.py"), "--out", out]), 0)
            with open(os.path.join(out, "point", "manifest.json")) as fh:
                outs.append(fh.read())
            for f in ("point.c", "point.h"):
                self.assertTrue(os.path.isfile(os.path.join(out, "point", f)))
        self.assertEqual(outs[0], outs[1], "the same sources give the same bytes")
        manifest = json.loads(outs[0])
        self.assertEqual(manifest["model_file"], "models/point.py")
        self.assertEqual(manifest["generator"], "mechgen generate")
        self.assertEqual(manifest["source_hash"], source_hash(root, "point"))

    def test_a_model_named_other_than_its_file_or_missing_is_refused(self):
        root = self.crate()
        other = os.path.join(root, "models", "dot.py")
        with open(other, "w") as fh:
            fh.write(POINT_MODEL)
        self.assertEqual(cli.main(["generate", other, "--out", os.path.join(root, "g")]), 1)
        self.assertEqual(cli.main(["generate", os.path.join(root, "models", "none.py"), "--out", os.path.join(root, "g")]), 1)


if __name__ == "__main__":
    unittest.main()
