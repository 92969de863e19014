"""Rendering ``fpg/ImageNav-v0`` scenes with pybullet's TinyRenderer: textures on disk, meshes, the renderer.

The geometry is merged into pybullet bodies subdivided into quads of at most 0.25 m, because TinyRenderer
does not clip triangles at the camera's near plane. Textures are written once per process to a temporary
folder. :func:`bench_render` measures frames per second.
"""

from __future__ import annotations

import atexit
import math
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpg_gym.tasks.imagenav.robot import Camera
from fpg_gym.tasks.imagenav.scenes import _ATLAS_TILES, _TILE, Scene, get_scene

__all__ = ["SceneRenderer", "bench_render"]

_SEG = 0.25  # max quad size of the render meshes (m)
_TEX_DIR: str | None = None


def _texture_dir() -> str:
    global _TEX_DIR
    if _TEX_DIR is None or not os.path.isdir(_TEX_DIR):
        _TEX_DIR = tempfile.mkdtemp(prefix="fpg_imagenav_tex_")
        atexit.register(shutil.rmtree, _TEX_DIR, True)
    return _TEX_DIR


def _write_png(arr: np.ndarray, name: str) -> str:
    import cv2

    path = os.path.join(_texture_dir(), name)
    if not os.path.exists(path):
        tmp = f"{path}.{os.getpid()}.tmp.png"
        cv2.imwrite(tmp, np.ascontiguousarray(arr[..., ::-1]))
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
    (idempotent). The client connects lazily on the first ``load``.
    """

    def __init__(self, camera: Camera | None = None) -> None:
        self.camera = camera or Camera()
        self._p: Any = None
        self._client: int = -1
        self._scene_key: str | None = None
        cam = self.camera
        self._proj: Any = None
        self._kw = dict(shadow=0, lightDirection=[-0.6, -0.4, 1.0], lightAmbientCoeff=0.55, lightDiffuseCoeff=0.5,
                        lightSpecularCoeff=0.0)
        self._shape = (cam.height, cam.width)

    def _connect(self) -> None:
        if self._client >= 0:
            return
        import pybullet

        self._p = pybullet
        self._client = pybullet.connect(pybullet.DIRECT)
        if self._client < 0:  # pragma: no cover - pybullet ran out of clients
            raise RuntimeError("pybullet.connect(DIRECT) failed")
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
        atlas_tex = p.loadTexture(_write_png(scene.atlas, f"{key}-atlas.png"), physicsClientId=c)
        floor_tex = p.loadTexture(_write_png(scene.floor_image, f"{key}-floor.png"), physicsClientId=c)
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
