"""The headless OpenGL context: Mesa's EGL (llvmpipe when there is no GPU).

A context belongs to the thread and the process that made it: OpenGL state does not survive a fork, so a
child process must make its own (Renderer checks both before every frame)."""
from __future__ import annotations

import moderngl

EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"


class RenderContextError(RuntimeError):
    """No usable OpenGL 3.3 context; the message is one line and names what to install."""


def create_context() -> moderngl.Context:
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as exc:  # moderngl/glcontext raise plain Exceptions for a missing libEGL or driver
        lines = str(exc).strip().splitlines()
        detail = lines[0] if lines else exc.__class__.__name__
        raise RenderContextError(f"no headless OpenGL 3.3 context through EGL ({detail}); "
                                 f"install Mesa's EGL: apt-get install {EGL_PACKAGES}") from None


def gl_version(ctx: moderngl.Context) -> str:
    """What produced the pixels, e.g. '4.5 (Core Profile) Mesa 22.3.6': golden images depend on it."""
    return ctx.info["GL_VERSION"]
