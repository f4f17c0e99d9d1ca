"""OpenGL backend set-up for MuJoCo's offscreen rendering, and a lean camera renderer.

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and a
wrong or unusable backend fails deep inside PyOpenGL with messages that do not say what to
install.  So this module (imported by :mod:`torch_homing.envs` before ``mujoco``):

* sets ``MUJOCO_GL=egl`` on a headless Linux machine (no ``DISPLAY``/``WAYLAND_DISPLAY``) unless the
  user set it; EGL works with Mesa on CPU and with the NVIDIA driver;
* sets ``LP_NUM_THREADS=0`` unless set (single-threaded Mesa llvmpipe, faster for small images);
* turns import and context-creation failures into :class:`RenderingBackendError`, whose message
  names the backend, the system packages that provide it and how to switch backend.

:class:`CameraRenderer` renders one fixed camera into a reused buffer: it keeps a single GL
context, scene and camera for its lifetime and skips ``mujoco.Renderer``'s per-call bookkeeping,
which matters when the render is most of an env step.
"""

from __future__ import annotations

import importlib
import importlib.abc
import os
import platform
import sys
import threading
from types import ModuleType
from typing import Any

import numpy as np

__all__ = [
    "RenderingBackendError",
    "CameraRenderer",
    "SharedCamera",
    "shared_camera",
    "configure_gl_backend",
    "import_mujoco",
    "backend_help",
    "preflight",
    "preflight_before_torchrl",
]

_HELP = {
    "egl": (
        "EGL needs libEGL and a Mesa or NVIDIA OpenGL driver. On Debian/Ubuntu: "
        "`sudo apt-get install libegl1 libgl1-mesa-dri` (CPU/Intel/AMD via Mesa; with an NVIDIA "
        "GPU the driver provides libEGL_nvidia). Or render in software with OSMesa: "
        "`sudo apt-get install libosmesa6` and `export MUJOCO_GL=osmesa`."
    ),
    "osmesa": (
        "OSMesa (software rendering) needs libOSMesa. On Debian/Ubuntu: "
        "`sudo apt-get install libosmesa6`. Or use EGL: `sudo apt-get install libegl1 "
        "libgl1-mesa-dri` and `export MUJOCO_GL=egl`."
    ),
    "glfw": (
        "GLFW needs a display (an X11/Wayland session) and libGL: on Debian/Ubuntu "
        "`sudo apt-get install libgl1 libglfw3`. On a headless machine use EGL instead: "
        "`sudo apt-get install libegl1 libgl1-mesa-dri` and `export MUJOCO_GL=egl`."
    ),
}


class RenderingBackendError(RuntimeError):
    """No usable OpenGL backend for MuJoCo; the message says which packages to install."""


def _is_headless_linux() -> bool:
    return platform.system() == "Linux" and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )


def configure_gl_backend() -> str:
    """Set ``MUJOCO_GL=egl`` on headless Linux unless the user chose a backend; return the backend.

    MuJoCo reads the variable when ``mujoco`` is imported, and other libraries (TorchRL) may
    import it first; if so, and no backend was chosen, MuJoCo's backend module is reloaded so the
    choice still takes effect (harmless: no GLFW context can exist on a headless machine).
    """
    # Mesa's software rasterizer (llvmpipe) spreads each frame over worker threads; for the
    # env's tiny camera images the hand-offs cost more than they save (about 15% here).  Only
    # Mesa reads this, only if unset, and only before the first context is created.
    os.environ.setdefault("LP_NUM_THREADS", "0")
    if "MUJOCO_GL" not in os.environ and _is_headless_linux():
        os.environ["MUJOCO_GL"] = "egl"
        if "mujoco.rendering.classic.gl_context" in sys.modules:
            try:
                importlib.reload(sys.modules["mujoco.rendering.classic.gl_context"])
                if "mujoco.gl_context" in sys.modules:
                    importlib.reload(sys.modules["mujoco.gl_context"])
            except (ImportError, RuntimeError, AttributeError, OSError) as err:
                raise _error("egl", "load its OpenGL backend", err) from err
    return os.environ.get("MUJOCO_GL", "glfw").strip().lower() or "glfw"


def backend_help(backend: str | None = None) -> str:
    """The fix for a failing backend: which system packages provide it, and the alternatives."""
    backend = (backend or os.environ.get("MUJOCO_GL", "glfw")).strip().lower() or "glfw"
    if backend in _HELP:
        return _HELP[backend]
    return (
        f"MUJOCO_GL={backend!r} is not a backend MuJoCo knows. On Linux use "
        "`export MUJOCO_GL=egl` (headless; Debian/Ubuntu: `sudo apt-get install libegl1 "
        "libgl1-mesa-dri`), `export MUJOCO_GL=osmesa` (software; `sudo apt-get install "
        "libosmesa6`) or `export MUJOCO_GL=glfw` (needs a display)."
    )


def _error(backend: str, what: str, err: BaseException) -> RenderingBackendError:
    late = ""
    if backend == "glfw" and _is_headless_linux():
        late = " There is no display here: `export MUJOCO_GL=egl`."
    return RenderingBackendError(
        f"MuJoCo could not {what} with the OpenGL backend MUJOCO_GL={backend!r}: "
        f"{type(err).__name__}: {err}. {backend_help(backend)}{late}"
    )


def import_mujoco() -> ModuleType:
    """Import ``mujoco`` after :func:`configure_gl_backend`, with a clear error if GL is missing.

    ``import mujoco`` itself loads the GL backend, so a missing libOSMesa or a bad ``MUJOCO_GL``
    fails there (as an AttributeError/RuntimeError from PyOpenGL); those become
    :class:`RenderingBackendError`.
    """
    backend = configure_gl_backend()
    try:
        import mujoco
    except (ImportError, RuntimeError, AttributeError, OSError) as err:
        for name in [m for m in sys.modules if m == "mujoco" or m.startswith("mujoco.")]:
            sys.modules.pop(name, None)  # let a corrected environment retry the import
        raise _error(backend, "be imported", err) from err
    return mujoco


def preflight() -> None:
    """Configure the backend and import ``mujoco`` now, so GL problems surface as a clear error.

    TorchRL imports ``mujoco`` when it is installed, and a broken backend then fails inside
    PyOpenGL; :func:`preflight_before_torchrl` runs this first. Without MuJoCo installed this
    does nothing (the learner works without it).
    """
    import importlib.util

    if importlib.util.find_spec("mujoco") is None:
        return
    import_mujoco()


class _PreflightFinder(importlib.abc.MetaPathFinder):
    """Runs :func:`preflight` when ``torchrl`` is first imported, then finds nothing itself."""

    done = False

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
        if name == "torchrl" and not self.done:
            self.done = True  # (stays in sys.meta_path: removing it mid-search skips a finder)
            preflight()
        return None


def preflight_before_torchrl() -> None:
    """Check the GL backend just before TorchRL imports ``mujoco``, not on every import of the
    package: code that never loads TorchRL (``homing-report``) never loads MuJoCo either."""
    if "torchrl" in sys.modules:
        preflight()
    elif not any(isinstance(f, _PreflightFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _PreflightFinder())


def make_gl_context(width: int, height: int) -> Any:
    """Create and make current an offscreen GL context (None when MuJoCo manages no context)."""
    mujoco = import_mujoco()
    backend = configure_gl_backend()
    from mujoco import gl_context

    cls = getattr(gl_context, "GLContext", None)
    if cls is None:
        return None
    try:
        ctx = cls(width, height)
        ctx.make_current()
    except Exception as err:  # backends raise ImportError, RuntimeError, GLError, ...
        raise _error(backend, "create an OpenGL context", err) from err
    del mujoco
    return ctx


def _current_test(ctx: Any):
    """A cheap test that ``ctx`` is this thread's current GL context (EGL; other backends: never
    known, so the renderer makes its context current every time, as before).

    Making an already current EGL context current again costs ~5 µs of wrapper calls per frame;
    asking which context is current costs ~1 µs, and stays right when something else (another
    renderer, ``mujoco.Renderer``) made its own context current in between.
    """
    context = getattr(ctx, "_context", None)
    if context is None or type(ctx).__module__ != "mujoco.egl":
        return lambda: False
    from mujoco.egl import EGL

    address = context.address

    def is_current() -> bool:
        current = EGL.eglGetCurrentContext()
        return bool(current) and current.address == address

    return is_current


class CameraRenderer:
    """Render one fixed camera of a model into uint8 RGB images, reusing every GL resource.

    Args:
        model: the compiled model; its ``visual.global.offwidth/offheight`` must be at least
            ``width``/``height``.
        camera: camera name or id.
        width, height: image size in pixels.
        hide_sites: hide sites (and rangefinder rays), which are for debugging, not vision.
    """

    def __init__(
        self, model: Any, camera: str | int, width: int, height: int, hide_sites: bool = True
    ) -> None:
        mujoco = import_mujoco()
        self._mujoco = mujoco
        self._ctx = None
        self._mjr = None
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"image {width}x{height} exceeds the offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight}"
            )
        self.model = model
        self.width, self.height = int(width), int(height)
        self._ctx = make_gl_context(self.width, self.height)
        self._is_current = _current_test(self._ctx)
        try:
            self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        except mujoco.FatalError as err:  # GLFW fails quietly; MuJoCo then finds no GL at all
            raise _error(configure_gl_backend(), "create an OpenGL context", err) from err
        self._scene = mujoco.MjvScene(model, maxgeom=max(100, 2 * model.ngeom))
        self._opt = mujoco.MjvOption()
        if hide_sites:
            self._opt.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
            self._opt.sitegroup[:] = 0
        self._cam = mujoco.MjvCamera()
        cam_id = (
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if isinstance(camera, str)
            else int(camera)
        )
        if cam_id < 0:
            raise ValueError(f"camera {camera!r} not found in the model")
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = cam_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._raw = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._catmask = mujoco.mjtCatBit.mjCAT_ALL.value

    def render_raw(self, data: Any, model: Any = None) -> np.ndarray:
        """Render and return the internal buffer, bottom row first (OpenGL order), not copied.

        The buffer is overwritten by the next call; colour histograms do not depend on row order,
        which is why the env's hot path uses it. ``model`` (default: the renderer's own) is the
        model ``data`` belongs to: any model with the same assets (:func:`shared_camera`).
        """
        mj = self._mujoco
        if self._mjr is None:
            raise RuntimeError("render called after close()")
        if self._ctx is not None and not self._is_current():
            self._ctx.make_current()
        model = self.model if model is None else model
        mj.mjv_updateScene(model, data, self._opt, None, self._cam, self._catmask, self._scene)
        mj.mjr_render(self._rect, self._scene, self._mjr)
        mj.mjr_readPixels(self._raw, None, self._rect, self._mjr)
        return self._raw

    def render(self, data: Any, out: np.ndarray | None = None, model: Any = None) -> np.ndarray:
        """Render an upright image into ``out`` (a new array if None) and return it."""
        raw = self.render_raw(data, model)
        if out is None:
            out = np.empty_like(raw)
        np.copyto(out, raw[::-1])
        return out

    def close(self) -> None:
        """Free the GL context (idempotent)."""
        if self._mjr is not None:
            if self._ctx is not None:
                self._ctx.make_current()
            self._mjr.free()
            self._mjr = None
        if self._ctx is not None:
            self._ctx.free()
            self._ctx = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


#: this process's shared renderers: key -> [renderer, number of open views]
_SHARED: dict[tuple, list] = {}


class SharedCamera:
    """One env's view through a :class:`CameraRenderer` that every model with the same assets
    shares in this process (:func:`shared_camera`): ``render``/``render_raw`` of its own model's
    data, and ``close`` frees the GL context once the last view is closed."""

    def __init__(self, model: Any, key: tuple, renderer: CameraRenderer) -> None:
        self.model, self._key, self._renderer = model, key, renderer
        self.width, self.height = renderer.width, renderer.height

    def render_raw(self, data: Any) -> np.ndarray:
        """As :meth:`CameraRenderer.render_raw`; the buffer is shared, so use it before another
        env of this process renders."""
        if self._renderer is None:
            raise RuntimeError("render called after close()")
        return self._renderer.render_raw(data, self.model)

    def render(self, data: Any, out: np.ndarray | None = None) -> np.ndarray:
        if self._renderer is None:
            raise RuntimeError("render called after close()")
        return self._renderer.render(data, out, self.model)

    def close(self) -> None:
        """Let go of the shared renderer (idempotent); the last view frees it."""
        if self._renderer is None:
            return
        self._renderer = None
        entry = _SHARED.get(self._key)
        if entry is not None:
            entry[1] -= 1
            if entry[1] <= 0:
                del _SHARED[self._key]
                entry[0].close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def shared_camera(model: Any, camera: str, width: int, height: int, assets: str) -> SharedCamera:
    """A view of ``camera`` through the one renderer this thread keeps for ``assets``.

    Every env of a vector env in one process builds its own, identical world; with a GL context
    each, llvmpipe switches contexts every frame, which costs ~15 % of a frame. One context, one
    ``MjrContext`` and one scene serve them all: each frame's scene is updated from the env's own
    model and data, so only what ``MjrContext`` uploads (textures, meshes, the offscreen buffer)
    must be the same. ``assets`` names that: a digest of the MJCF and of the compile options the
    caller changed (the pixels are the same as with a renderer per env: tests/test_env.py).
    """
    # per process and thread: a GL context is current in one thread at a time
    key = (os.getpid(), threading.get_ident(), assets, camera, int(width), int(height))
    entry = _SHARED.get(key)
    if entry is None or entry[0]._mjr is None:
        entry = _SHARED[key] = [CameraRenderer(model, camera, width, height), 0]
    entry[1] += 1
    return SharedCamera(model, key, entry[0])
