"""Imported once by the fork server that local workers are forked from (workers.py): what every sweep or
study task needs, so that a forked worker starts its first task at once.

numba fills its typing and target registries the first time it loads a function from its cache: 0.1 s of
imports and registrations that each worker would otherwise pay. gc.freeze() at the end keeps the workers'
garbage collector off the inherited objects, so that collecting does not copy the server's pages into every
worker. Nothing here starts a thread, makes an EGL context or runs a kernel: none of those survive a fork."""
import gc

import numba  # noqa: F401
import numpy  # noqa: F401
from numba.core.registry import cpu_target

import pipeline.experiments.study.task  # noqa: F401
import pipeline.experiments.sweep.report  # noqa: F401  (the measurements of a finished log)
import pipeline.experiments.sweep.task  # noqa: F401  (the solver, the log writer, moderngl and the shaders)
from pipeline.stages.render_options import render_parser

cpu_target.target_context.refresh()
render_parser()  # argparse takes some 50 ms the first time
gc.freeze()
