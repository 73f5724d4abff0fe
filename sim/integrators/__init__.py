"""Integrators: every one has `step(state_in, state_out, dt)` over the same Model, so they swap freely."""
from sim.integrators.implicit import ImplicitIntegrator
from sim.integrators.verlet import VerletIntegrator
from sim.integrators.xpbd import XPBDIntegrator

INTEGRATORS = {"verlet": VerletIntegrator, "xpbd": XPBDIntegrator, "implicit": ImplicitIntegrator}


def make_integrator(name: str, model, **options):
    try:
        cls = INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r} (choose from {', '.join(INTEGRATORS)})") from None
    return cls(model, **options)
