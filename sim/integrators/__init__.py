"""Integrators: every one has `step(state_in, state_out, dt)` over the same Model, so they swap freely."""
from sim.integrators.verlet import VerletIntegrator

INTEGRATORS = {"verlet": VerletIntegrator}


def make_integrator(name: str, model, **options):
    try:
        cls = INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator {name!r} (choose from {', '.join(INTEGRATORS)})") from None
    return cls(model, **options)
