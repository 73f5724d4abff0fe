"""Imported once by the fork server that local workers are forked from (pipeline/executors.py): what every
sweep or study task needs, so that a forked worker starts its first task at once.

numba fills its typing and target registries the first time it loads a function from its cache: 0.1 s of
imports and registrations that each worker would otherwise pay. gc.freeze() at the end keeps the workers'
garbage collector off the inherited objects, so that collecting does not copy the server's pages into every
worker. Nothing here starts a thread, makes an EGL context or runs a kernel: none of those survive a fork."""
import gc

import numba  # noqa: F401
import numpy  # noqa: F401
from numba.core.registry import cpu_target

import pipeline.render  # noqa: F401  (moderngl and the shaders' code)
import pipeline.simulate  # noqa: F401  (the solver and the log writer)
import pipeline.sweep_report  # noqa: F401  (the measurements of a finished log)
import pipeline.sweep_worker
import pipeline.study  # noqa: F401

cpu_target.target_context.refresh()
pipeline.sweep_worker.render_parser()
gc.freeze()
