"""Choose the OpenGL backend before MuJoCo is imported, and report which one is active.

``import fiasco_sim.gl`` must come before the first ``import mujoco`` / ``dm_control``
(MuJoCo reads ``MUJOCO_GL`` once, at import). The rules:

- a user's ``MUJOCO_GL`` is respected as given, if MuJoCo knows it (``egl``, ``osmesa``,
  ``glfw`` or one of MuJoCo's synonyms); any other value is a one-line :class:`ConfigError`;
- otherwise ``egl`` is used if an EGL context can actually be created, else ``osmesa``. The
  probe makes plain ``ctypes`` calls into ``libEGL`` in a short-lived child process, so a
  failing (or crashing) driver never takes this process down, and no GL library is loaded
  here before MuJoCo loads its own (``$FIASCO_EGL_LIBRARY`` names another ``libEGL``);
- with a software (Mesa llvmpipe) backend ahead, ``triton`` (PyTorch's compiler, which
  bundles its own LLVM) is imported first if it is installed: once Mesa's LLVM is in the
  process, a later ``import torchvision`` (which imports triton) segfaults;
- ``PYOPENGL_PLATFORM`` follows ``MUJOCO_GL`` (unless the user set it), so PyOpenGL calls
  (``glGetString``) talk to the same context MuJoCo renders into;
- ``LP_NUM_THREADS`` (llvmpipe's rasteriser threads) is set from
  :func:`fiasco_sim.settings.default_threads` when unset.

:func:`gl_info` reports the backend and the GL vendor/renderer/version strings.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib.util
import inspect
import os
import subprocess
import sys
import warnings

from fiasco_sim.errors import ConfigError
from fiasco_sim.settings import default_threads

_BACKENDS = ("egl", "osmesa", "glfw")
"""The backends a user may name in ``MUJOCO_GL`` (besides MuJoCo's own synonyms below)."""

_MUJOCO_SYNONYMS = (
    "glx",
    "enable",
    "enabled",
    "on",
    "true",
    "1",
    "disable",
    "disabled",
    "off",
    "false",
    "0",
)
"""Other values MuJoCo accepts on Linux (GLFW / GLX, or rendering off); passed on as given."""


def _egl_device_display(egl: ctypes.CDLL) -> int | None:
    """The EGL display of the first device (what MuJoCo's EGL backend uses headless)."""
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_ptr = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
    platform_ptr = egl.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
    if not query_ptr or not platform_ptr:
        return None
    query_devices = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_ptr)
    get_platform_display = ctypes.CFUNCTYPE(
        ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p
    )(platform_ptr)
    devices = (ctypes.c_void_p * 8)()
    n_devices = ctypes.c_int()
    if not query_devices(8, devices, ctypes.byref(n_devices)) or n_devices.value < 1:
        return None
    EGL_PLATFORM_DEVICE_EXT = 0x313F
    return get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[0], None) or None


def _egl_context_works(library: str | None = None) -> bool:
    """True when libEGL can initialise a display and create an OpenGL context on it."""
    name = library or ctypes.util.find_library("EGL") or "libEGL.so.1"
    try:
        egl = ctypes.CDLL(name)
    except OSError:
        return False
    try:
        egl.eglGetDisplay.restype = ctypes.c_void_p
        egl.eglGetDisplay.argtypes = [ctypes.c_void_p]
        egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        egl.eglChooseConfig.argtypes = [
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.POINTER(ctypes.c_int),
        ]
        egl.eglBindAPI.argtypes = [ctypes.c_uint]
        egl.eglCreateContext.restype = ctypes.c_void_p
        egl.eglCreateContext.argtypes = [
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
        ]
        egl.eglDestroyContext.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        egl.eglTerminate.argtypes = [ctypes.c_void_p]
        display = _egl_device_display(egl) or egl.eglGetDisplay(None)
        if not display:
            return False
        major, minor = ctypes.c_int(), ctypes.c_int()
        if not egl.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
            return False
        try:
            EGL_SURFACE_TYPE, EGL_PBUFFER_BIT = 0x3033, 0x0001
            EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE = 0x3040, 0x0008, 0x3038
            attribs = (ctypes.c_int * 5)(
                EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE
            )
            config = ctypes.c_void_p()
            n_configs = ctypes.c_int()
            if not egl.eglChooseConfig(
                display, attribs, ctypes.byref(config), 1, ctypes.byref(n_configs)
            ):
                return False
            if n_configs.value < 1:
                return False
            EGL_OPENGL_API = 0x30A2
            if not egl.eglBindAPI(EGL_OPENGL_API):
                return False
            context = egl.eglCreateContext(display, config, None, None)
            if not context:
                return False
            egl.eglDestroyContext(display, context)
            return True
        finally:
            egl.eglTerminate(display)
    except (AttributeError, OSError, ctypes.ArgumentError):
        return False


def _probe_egl() -> bool:
    """Run :func:`_egl_context_works` in a child interpreter; any failure means no EGL."""
    source = "\n".join(
        [
            "import ctypes, ctypes.util",
            inspect.getsource(_egl_device_display),
            inspect.getsource(_egl_context_works),
            f"print(int(_egl_context_works({os.environ.get('FIASCO_EGL_LIBRARY') or None!r})))",
        ]
    )
    try:
        done = subprocess.run(
            [sys.executable, "-S", "-c", source],
            capture_output=True,
            text=True,
            timeout=30,
            env={**os.environ, "PYTHONNOUSERSITE": "1"},
        )
    except (OSError, subprocess.SubprocessError):
        return False
    return done.returncode == 0 and done.stdout.strip() == "1"


def _preload_triton() -> None:
    """Import triton (if installed) before Mesa's LLVM can be loaded (see the module doc)."""
    if "triton" in sys.modules or importlib.util.find_spec("triton") is None:
        return
    try:
        import triton  # noqa: F401
    except Exception:  # a broken triton is torch's problem, not the renderer's
        pass


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` / ``LP_NUM_THREADS`` and return the backend."""
    os.environ.setdefault("LP_NUM_THREADS", str(default_threads()))
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if backend and backend not in _BACKENDS + _MUJOCO_SYNONYMS:
        # MuJoCo would raise a RuntimeError at import, deep in a traceback; say it in one line.
        raise ConfigError(
            f"MUJOCO_GL={os.environ['MUJOCO_GL']!r} is not an OpenGL backend; set it to one of "
            f"{', '.join(_BACKENDS)}, or unset it to choose egl or osmesa automatically"
        )
    if not backend:
        if "mujoco" in sys.modules:
            # Too late to choose: MuJoCo already picked its default (GLFW, needs a display).
            warnings.warn(
                "mujoco was imported before fiasco_sim.gl: MUJOCO_GL could not be chosen "
                "(import fiasco_sim.gl first, or set MUJOCO_GL=egl)",
                RuntimeWarning,
                stacklevel=2,
            )
            backend = "glfw"
        else:
            backend = "egl" if _probe_egl() else "osmesa"
            os.environ["MUJOCO_GL"] = backend
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
        _preload_triton()
    return backend


BACKEND = choose_backend()


def gl_info() -> dict[str, str | None]:
    """The active backend and the GL vendor / renderer / version of an offscreen context.

    Creates a tiny ``mujoco.GLContext``, reads the strings with PyOpenGL, and frees it. Any
    failure is reported in the ``error`` entry rather than raised, so ``fiasco-sim info``
    always prints.
    """
    info: dict[str, str | None] = {
        "backend": os.environ.get("MUJOCO_GL", BACKEND),
        "pyopengl_platform": os.environ.get("PYOPENGL_PLATFORM"),
        "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
        "vendor": None,
        "renderer": None,
        "version": None,
    }
    try:
        import mujoco
        from OpenGL import GL

        context = mujoco.GLContext(16, 16)
        try:
            context.make_current()
            for key, enum in (
                ("vendor", GL.GL_VENDOR),
                ("renderer", GL.GL_RENDERER),
                ("version", GL.GL_VERSION),
            ):
                raw = GL.glGetString(enum)
                info[key] = raw.decode() if isinstance(raw, bytes) else raw
        finally:
            context.free()
    except Exception as exc:  # report, never crash `info`
        info["error"] = f"{type(exc).__name__}: {exc}"
    return info
