"""Rendering ``fpg/ImageNav-v0`` scenes with pybullet's TinyRenderer: textures on disk, meshes, the renderer.

The geometry is merged into pybullet bodies subdivided into quads of at most 0.25 m, because TinyRenderer
does not clip triangles at the camera's near plane. Textures are written to a temporary folder
(``fpg_imagenav_tex_*``) shared by the renderers of one process and reference-counted: the last
:meth:`SceneRenderer.close` in that process removes it, so forked vector-env workers, where ``atexit`` never
runs, leave nothing behind. :func:`bench_render` measures frames per second.
"""

from __future__ import annotations

import atexit
import importlib
import math
import multiprocessing.util
import os
import re
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpg_gym.tasks.imagenav.robot import Camera
from fpg_gym.tasks.imagenav.scenes import _ATLAS_TILES, _TILE, Scene, get_scene

__all__ = ["SceneRenderer", "bench_render"]

_SEG = 0.25  # max quad size of the render meshes (m)

# The texture folder of this process: shared by all its renderers and reference-counted by them (a renderer
# acquires a reference when it connects, its close() releases it; the last release removes the folder). The pid
# tells a forked child that the state it inherited belongs to its parent: the child starts its own folder and
# count and never removes the parent's folder.
_TEX_LOCK = threading.Lock()
_TEX_DIR: str | None = None
_TEX_PID: int | None = None
_TEX_REFS = 0
_TEX_HOOKS_PID: int | None = None  # the process whose exit hooks are registered


def _after_fork_in_child() -> None:
    global _TEX_LOCK
    _TEX_LOCK = threading.Lock()  # another thread may have held it at the fork


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def _own_texture_state() -> None:
    """Forget texture state inherited over ``fork`` (the caller holds ``_TEX_LOCK``)."""
    global _TEX_DIR, _TEX_PID, _TEX_REFS
    if _TEX_PID != os.getpid():
        _TEX_DIR, _TEX_PID, _TEX_REFS = None, os.getpid(), 0


def _remove_texture_dir_at_exit() -> None:
    """Exit fallback for renderers never closed; only the folder this process created."""
    if _TEX_DIR is not None and _TEX_PID == os.getpid():
        shutil.rmtree(_TEX_DIR, ignore_errors=True)


def _texture_dir() -> str:
    global _TEX_DIR, _TEX_HOOKS_PID
    with _TEX_LOCK:
        _own_texture_state()
        if _TEX_DIR is None or not os.path.isdir(_TEX_DIR):
            _TEX_DIR = tempfile.mkdtemp(prefix="fpg_imagenav_tex_")
        if _TEX_HOOKS_PID != os.getpid():
            # atexit runs in a main process; multiprocessing children exit with os._exit (no atexit) after
            # running multiprocessing's own finalizers.
            atexit.register(_remove_texture_dir_at_exit)
            multiprocessing.util.Finalize(None, _remove_texture_dir_at_exit, exitpriority=0)
            _TEX_HOOKS_PID = os.getpid()
        return _TEX_DIR


def _acquire_textures() -> int:
    """Add a reference to this process's texture folder; returns the pid that holds it."""
    global _TEX_REFS
    with _TEX_LOCK:
        _own_texture_state()
        _TEX_REFS += 1
        return os.getpid()


def _release_textures(pid: int) -> None:
    """Drop a reference taken by :func:`_acquire_textures` in process ``pid``; the last removes the folder."""
    global _TEX_DIR, _TEX_REFS
    with _TEX_LOCK:
        if pid != os.getpid() or _TEX_PID != pid:  # taken by the parent before a fork: not ours to release
            return
        _TEX_REFS = max(0, _TEX_REFS - 1)
        if _TEX_REFS == 0 and _TEX_DIR is not None:
            shutil.rmtree(_TEX_DIR, ignore_errors=True)
            _TEX_DIR = None


_PYBULLET_BANNER = re.compile(rb"^pybullet build time: [^\n]*(?:\n|$)", re.MULTILINE)


def _flush_stdio(c_fflush: Any) -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # pragma: no cover - closed stream
            pass
    if c_fflush is not None:
        c_fflush(None)


def _import_quietly(name: str, banner: re.Pattern[bytes]) -> Any:
    """``importlib.import_module(name)`` with the lines matching ``banner`` removed from the process's stdout/stderr.

    A C extension writes such lines with C stdio while it is initialised, out of reach of ``sys.stdout``: file
    descriptors 1 and 2 are pointed at temporary files for the import only, Python's and C's buffers are flushed
    before the switch and again before the restore, and whatever was written meanwhile (anything but the banner)
    is then written to the real descriptor, so nothing else is lost, only delayed until the import returned.
    """
    if name in sys.modules:
        return sys.modules[name]
    try:
        import ctypes

        c_fflush = ctypes.CDLL(None).fflush
        c_fflush.argtypes = [ctypes.c_void_p]
    except (OSError, AttributeError, TypeError):  # pragma: no cover - no C library handle (Windows)
        c_fflush = None
    _flush_stdio(c_fflush)
    saved: dict[int, tuple[int, Any]] = {}
    try:
        for fd in (1, 2):
            try:
                saved[fd] = (os.dup(fd), tempfile.TemporaryFile())
            except OSError:  # pragma: no cover - descriptor closed: nothing to protect
                continue
        for fd, (_, capture) in saved.items():
            os.dup2(capture.fileno(), fd)
        try:
            return importlib.import_module(name)
        finally:
            _flush_stdio(c_fflush)
            for fd, (original, _) in saved.items():
                os.dup2(original, fd)
    finally:
        for fd, (original, capture) in saved.items():
            try:
                capture.seek(0)
                data = memoryview(banner.sub(b"", capture.read()))
                while data:
                    data = data[os.write(fd, data):]
            finally:
                capture.close()
                os.close(original)


def _import_pybullet() -> Any:
    """``import pybullet`` without its ``pybullet build time: ...`` line (stdout or stderr, by version)."""
    return _import_quietly("pybullet", _PYBULLET_BANNER)


def _write_png(arr: np.ndarray, name: str, cache: dict | None = None) -> str:
    """Write RGB ``arr`` as ``name`` into the texture folder (once per folder); returns its path.

    The encoded PNG is kept in ``cache`` (a scene's ``_cache``) so that a folder created again after the last
    renderer closed is refilled without encoding again.
    """
    path = os.path.join(_texture_dir(), name)
    if not os.path.exists(path):
        data = None if cache is None else cache.get(f"png:{name}")
        if data is None:
            import cv2

            ok, buf = cv2.imencode(".png", np.ascontiguousarray(arr[..., ::-1]))
            if not ok:  # pragma: no cover - cv2 failure
                raise RuntimeError(f"could not encode texture {name}")
            data = buf.tobytes()
            if cache is not None:
                cache[f"png:{name}"] = data
        tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.tmp"
        with open(tmp, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    return path


def _obstacle_mesh(scene: Scene) -> tuple[list, list, list, list]:
    verts: list[list[float]] = []
    uvs: list[list[float]] = []
    normals: list[list[float]] = []
    idx: list[int] = []
    n = _ATLAS_TILES
    eps = 0.5 / (n * _TILE)

    def face(p0: np.ndarray, p1: np.ndarray, height: float, normal: Sequence[float], tile: int) -> None:
        """Vertical face from floor point p0 to p1 (seen from the normal side, p0 on the left)."""
        length = float(np.hypot(*(p1 - p0)))
        k = max(1, int(math.ceil(length / _SEG - 1e-9)))
        tr, tc = divmod(int(tile), n)
        u0, v0 = tc / n + eps, tr / n + eps
        du, dv = 1.0 / n - 2 * eps, 1.0 / n - 2 * eps
        for i in range(k):
            a, b = i * length / k, (i + 1) * length / k
            m = math.floor(a + 1e-9)
            ua, ub = a - m, min(b - m, 1.0)
            qa = p0 + (p1 - p0) * (a / length)
            qb = p0 + (p1 - p0) * (b / length)
            base = len(verts)
            verts.extend([[qa[0], qa[1], 0.0], [qb[0], qb[1], 0.0], [qb[0], qb[1], height], [qa[0], qa[1], height]])
            uvs.extend([[u0 + du * ua, v0 + dv], [u0 + du * ub, v0 + dv], [u0 + du * ub, v0], [u0 + du * ua, v0]])
            normals.extend([list(normal)] * 4)
            idx.extend([base, base + 1, base + 2, base, base + 2, base + 3])

    for (x0, y0, x1, y1, hz), tiles in zip(scene.boxes, scene.box_tiles, strict=True):
        face(np.array([x0, y1]), np.array([x0, y0]), hz, (-1, 0, 0), tiles[0])
        face(np.array([x1, y0]), np.array([x1, y1]), hz, (1, 0, 0), tiles[1])
        face(np.array([x0, y0]), np.array([x1, y0]), hz, (0, -1, 0), tiles[2])
        face(np.array([x1, y1]), np.array([x0, y1]), hz, (0, 1, 0), tiles[3])
    for (x, y, r, hz), tile in zip(scene.cylinders, scene.cylinder_tiles, strict=True):
        sides = 8
        for i in range(sides):
            a0, a1 = 2 * math.pi * i / sides, 2 * math.pi * (i + 1) / sides
            p0 = np.array([x + r * math.cos(a0), y + r * math.sin(a0)])
            p1 = np.array([x + r * math.cos(a1), y + r * math.sin(a1)])
            am = (a0 + a1) / 2
            face(p1, p0, hz, (math.cos(am), math.sin(am), 0.0), tile)
    return verts, idx, uvs, normals


def _floor_mesh(scene: Scene) -> tuple[list, list, list, list]:
    h = scene.half
    k = int(math.ceil(scene.size / _SEG))
    g = np.linspace(-h, h, k + 1)
    xx, yy = np.meshgrid(g, g)
    verts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    uvs = np.stack([(verts[:, 0] + h) / scene.size, (h - verts[:, 1]) / scene.size], axis=1)
    uvs = 1e-4 + uvs * (1 - 2e-4)
    idx = []
    w = k + 1
    for r in range(k):
        for c in range(k):
            a = r * w + c
            idx.extend([a, a + 1, a + w + 1, a, a + w + 1, a + w])
    normals = [[0.0, 0.0, 1.0]] * len(verts)
    return verts.tolist(), idx, uvs.tolist(), normals


_SKY = np.array([178, 204, 235], dtype=np.uint8)


class SceneRenderer:
    """A pybullet ``DIRECT`` client that renders a :class:`Scene` with TinyRenderer.

    ``load(scene)`` builds the scene's two bodies (floor, obstacles), ``render(pose)`` returns
    ``(rgb uint8 (H, W, 3), depth float32 (H, W))`` for a robot pose ``(x, y, yaw)``, ``close()`` disconnects
    (idempotent) and releases this renderer's reference to the process's texture folder (the last renderer to
    close removes it). The client connects lazily on the first ``load``.
    """

    def __init__(self, camera: Camera | None = None) -> None:
        self.camera = camera or Camera()
        self._p: Any = None
        self._client: int = -1
        self._textures_pid: int | None = None  # the process in which this renderer holds a texture reference
        self._scene_key: str | None = None
        cam = self.camera
        self._proj: Any = None
        self._kw = dict(shadow=0, lightDirection=[-0.6, -0.4, 1.0], lightAmbientCoeff=0.55, lightDiffuseCoeff=0.5,
                        lightSpecularCoeff=0.0)
        self._shape = (cam.height, cam.width)

    @property
    def client(self) -> int:
        """The pybullet client id, ``-1`` while not connected."""
        return self._client

    def _connect(self) -> None:
        if self._client >= 0:
            return
        pybullet = _import_pybullet()

        self._p = pybullet
        self._client = pybullet.connect(pybullet.DIRECT)
        if self._client < 0:  # pragma: no cover - pybullet ran out of clients
            raise RuntimeError("pybullet.connect(DIRECT) failed")
        if self._textures_pid != os.getpid():
            self._textures_pid = _acquire_textures()
        cam = self.camera
        self._proj = pybullet.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near, cam.far)

    def load(self, scene: Scene) -> None:
        """Build ``scene`` in the client (a no-op if it is already loaded)."""
        self._connect()
        key = f"{scene.scene_id}-{scene.fingerprint()}"
        if key == self._scene_key:
            return
        p, c = self._p, self._client
        p.resetSimulation(physicsClientId=c)
        atlas_tex = p.loadTexture(_write_png(scene.atlas, f"{key}-atlas.png", scene._cache), physicsClientId=c)
        floor_tex = p.loadTexture(_write_png(scene.floor_image, f"{key}-floor.png", scene._cache),
                                  physicsClientId=c)
        meshes = scene._cache.get("meshes")
        if meshes is None:
            meshes = scene._cache["meshes"] = (_floor_mesh(scene), _obstacle_mesh(scene))
        for (verts, idx, uvs, normals), tex in zip(meshes, (floor_tex, atlas_tex), strict=True):
            vs = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, uvs=uvs, normals=normals,
                                     physicsClientId=c)
            body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=vs, basePosition=[0, 0, 0], physicsClientId=c)
            p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=c)
        self._scene_key = key
        floor = scene.floor_image.reshape(-1, 3).mean(axis=0)
        self._floor_colour = floor.astype(np.uint8)

    def render(self, pose: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        if self._scene_key is None:
            raise RuntimeError("SceneRenderer.render() before load()")
        p, cam = self._p, self.camera
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        eye = [x, y, cam.height_m]
        target = [x + math.cos(yaw), y + math.sin(yaw), cam.height_m]
        view = p.computeViewMatrix(eye, target, [0, 0, 1])
        _, _, rgba, zbuf, _ = p.getCameraImage(cam.width, cam.height, view, self._proj, renderer=p.ER_TINY_RENDERER,
                                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self._client,
                                               **self._kw)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[..., :3].copy()
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(cam.height, cam.width)
        empty = zbuf >= 1.0 - 1e-7
        if empty.any():  # sky above the horizon, floor colour below (never seen in practice)
            rows = np.arange(cam.height)[:, None] < cam.height / 2.0
            rgb[empty & rows] = _SKY
            rgb[empty & ~rows] = self._floor_colour
        depth = cam.depth_from_zbuffer(zbuf)
        depth[empty] = cam.far
        return rgb, depth

    def close(self) -> None:
        if self._client >= 0 and self._p is not None:
            try:
                if self._p.isConnected(self._client):
                    self._p.disconnect(physicsClientId=self._client)
            except Exception:  # pragma: no cover - interpreter shutdown
                pass
        self._client = -1
        self._scene_key = None
        pid, self._textures_pid = self._textures_pid, None
        if pid is not None:
            try:
                _release_textures(pid)
            except Exception:  # pragma: no cover - interpreter shutdown
                pass

    def __del__(self) -> None:  # pragma: no cover - best effort
        self.close()


def bench_render(frames: int = 300, scene_id: str = "indoor-0", seed: int = 0) -> dict[str, Any]:
    """Frames per second of the egocentric renderer (single process) at random free poses of ``scene_id``.

    Returns ``{"frames", "seconds", "fps", "width", "height", "scene_id", "renderer"}``.
    """
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    scene = get_scene(scene_id)
    renderer = SceneRenderer()
    try:
        renderer.load(scene)
        rng = np.random.default_rng(seed)
        free = np.argwhere(scene.free_mask())
        cells = free[rng.integers(len(free), size=frames)]
        poses = np.concatenate([scene.cell_to_world(cells), rng.uniform(-math.pi, math.pi, (frames, 1))], axis=1)
        renderer.render(poses[0])
        t0 = time.perf_counter()
        for pose in poses:
            renderer.render(pose)
        seconds = time.perf_counter() - t0
    finally:
        renderer.close()
    cam = renderer.camera
    return {"frames": frames, "seconds": seconds, "fps": frames / seconds, "width": cam.width, "height": cam.height,
            "scene_id": scene_id, "renderer": "pybullet ER_TINY_RENDERER (DIRECT)"}


# ================================================================================================ routes
