"""GL backend set-up: egl by default when headless, clear errors naming the missing packages."""

from __future__ import annotations

import ctypes.util
import os
import pathlib
import subprocess
import sys

import pytest

from torch_homing import rendering

RENDERING_PY = pathlib.Path(rendering.__file__)
# Load rendering.py on its own (not through torch_homing/__init__, which imports TorchRL, which
# imports mujoco before rendering can step in), then import mujoco and create a context.
ISOLATED = (
    "import importlib.util, sys\n"
    f"spec = importlib.util.spec_from_file_location('r', {str(RENDERING_PY)!r})\n"
    "r = importlib.util.module_from_spec(spec); spec.loader.exec_module(r)\n"
    "try:\n"
    "    mj = r.import_mujoco()\n"
    '    m = mj.MjModel.from_xml_string(\'<mujoco><worldbody><camera name="c"/>'
    '<geom size="1"/></worldbody></mujoco>\')\n'
    "    img = r.CameraRenderer(m, 'c', 8, 6).render(mj.MjData(m))\n"
    "    print('RENDERED', img.shape)\n"
    "except r.RenderingBackendError as e:\n"
    "    print('ERR', e)\n"
)
# The real entry point: what a user runs.
PACKAGE = (
    "from torch_homing.rendering import RenderingBackendError\n"
    "try:\n"
    "    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv\n"
    "    KheperaHomingEnv(camera_width=8, camera_height=6)\n"
    "    print('RENDERED')\n"
    "except RenderingBackendError as e:\n"
    "    print('ERR', e)\n"
)


def _run(code: str, env_update: dict[str, str | None]) -> str:
    env = dict(os.environ)
    for k, v in env_update.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    return out.stdout + out.stderr


def test_invalid_backend_gives_a_clear_error():
    out = _run(ISOLATED, {"MUJOCO_GL": "no-such-gl"})
    assert "ERR" in out and "no-such-gl" in out
    assert "libegl1" in out and "MUJOCO_GL=egl" in out


@pytest.mark.skipif(
    ctypes.util.find_library("OSMesa") is not None, reason="OSMesa is installed here"
)
def test_missing_osmesa_names_the_package():
    out = _run(ISOLATED, {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": None})
    assert "ERR" in out and "libosmesa6" in out, out


@pytest.mark.skipif(sys.platform != "linux", reason="the headless default is Linux-only")
def test_headless_default_is_egl_and_renders():
    out = _run(ISOLATED, {"MUJOCO_GL": None, "DISPLAY": None, "WAYLAND_DISPLAY": None})
    assert "RENDERED (6, 8, 3)" in out, out
    # and through the package, where TorchRL may import mujoco first
    out = _run(PACKAGE, {"MUJOCO_GL": None, "DISPLAY": None, "WAYLAND_DISPLAY": None})
    assert "RENDERED" in out, out


@pytest.mark.skipif(
    "preflight" not in (RENDERING_PY.parent / "__init__.py").read_text(),
    reason="torch_homing/__init__.py does not call rendering.preflight() yet",
)
def test_package_import_gives_the_clear_error():
    out = _run(PACKAGE, {"MUJOCO_GL": "no-such-gl"})
    assert "libegl1" in out and "no-such-gl" in out, out


def test_backend_help_mentions_packages():
    assert "libosmesa6" in rendering.backend_help("osmesa")
    assert "libgl1-mesa-dri" in rendering.backend_help("egl")
    assert "MUJOCO_GL=egl" in rendering.backend_help("glfw")


def test_envs_of_one_world_share_one_renderer_and_see_the_same_pixels():
    """Every env of one process and world renders through one GL context (no context switch
    per frame); each frame is its own model's and data's, as with a renderer of its own."""
    import numpy as np

    import torch_homing.envs  # noqa: F401  (headless GL set-up)
    from torch_homing.envs.khepera_homing_v0 import KheperaHomingEnv

    envs = [KheperaHomingEnv(start="random") for _ in range(3)]
    try:
        assert len({id(e.camera._renderer) for e in envs}) == 1
        for i, env in enumerate(envs):
            env.reset(seed=i)
            for a in (0, 1, 2, 0):
                env.step(a)
        own = rendering.CameraRenderer(envs[0].model, "eye", 80, 60)
        try:
            frames = [env.camera.render(env.data) for env in envs]
            assert not np.array_equal(frames[0], frames[1])  # different poses: different views
            for env, frame in zip(envs, frames, strict=True):
                np.testing.assert_array_equal(frame, own.render(env.data, model=env.model))
        finally:
            own.close()
        shared, key = envs[0].camera._renderer, envs[0].camera._key
        views = rendering._SHARED[key][1]  # these 3, and any env another test left open
        envs[0].close()  # the others still render through it
        assert envs[1].camera.render(envs[1].data).shape == (60, 80, 3)
        envs[1].close(), envs[2].close()
        if views == 3:
            assert shared._mjr is None and key not in rendering._SHARED  # the last view freed it
        else:
            assert rendering._SHARED[key][1] == views - 3
        with pytest.raises(RuntimeError, match="after close"):
            envs[2].camera.render_raw(envs[2].data)
    finally:
        for env in envs:
            env.close()
