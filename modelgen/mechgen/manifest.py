"""The manifest's model-level fields, shared by the repository's generator and `mechgen generate`."""

import math


def bound(value):
    """JSON has no infinities: an unbounded side is written as null."""
    return None if math.isinf(value) else value


def manifest_extra(system, generator, model_file, source_hash):
    """The manifest's model-level fields: what the Rust side reads besides
    the functions (dimensions, names, parameters, drawing)."""
    contacts = [c.name for c in system.contacts]
    _, drawing = system.shape_values()
    extra = {
        "generator": generator,
        "model_file": model_file,
        "source_hash": source_hash,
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
            "angles": [q for q in system.coordinate_names if q in system.angles],
            "x": system.state_names(),
            "u": list(system.input_names),
            "contacts": contacts,
            "forces": system.force_names(),
            "slacks": system.slack_names(),
        },
        "params": [
            {
                "name": prm.name,
                "default": prm.default,
                "doc": prm.doc,
                "lower": bound(prm.lower),
                "lower_inclusive": prm.lower_inclusive,
                "upper": bound(prm.upper),
            }
            for prm in system.params
        ],
        "friction_param": system.friction_param(),
        "drawing": drawing,
    }
    if system.brakes:
        extra["brakes"] = [{"input": b.input, "capacity_param": b.capacity} for b in system.brakes]
    return extra
