"""Offscreen rendering of scene states, side by side panels, and video / PNG writing.

Uses ``mujoco.Renderer``, which needs an OpenGL context. On a machine without a display set
``MUJOCO_GL=egl`` (GPU or Mesa EGL, e.g. Debian's ``libegl1``) or ``MUJOCO_GL=osmesa`` (software,
``libosmesa6``) in the environment before Python starts: MuJoCo picks the GL backend when it is
first imported, so repho cannot choose it for you.

Typical use (``repho replay``; the recovery's "input vs result" videos do the same)::

    frames = render_side_by_side(scene.model, [ref_qpos, sim_qpos], ["reference", "simulation"],
                                 lookat=ref_root_pos, cfg=RenderConfig())
    write_video(frames, out / "replay.mp4", fps=30)
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import mujoco
import numpy as np

from repho.errors import RephoError
from repho.sim.config import RenderConfig
from repho.utils.atomic import atomic_path

GL_HINT = (
    "set MUJOCO_GL=egl (or MUJOCO_GL=osmesa with libosmesa6 installed) in the environment "
    "before starting repho"
)
"""What to tell a user whose machine has no usable OpenGL context."""


class PanelRenderer:
    """Renders single qpos vectors of one model into (H, W, 3) uint8 images."""

    def __init__(self, model: mujoco.MjModel, cfg: RenderConfig) -> None:
        offw, offh = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        if cfg.width > offw or cfg.height > offh:
            raise RephoError(
                f"render: size: {cfg.width}x{cfg.height} exceeds the model's offscreen buffer {offw}x{offh}"
            )
        model = copy.deepcopy(model)
        model.vis.quality.offsamples = cfg.multisamples
        try:
            self._renderer = mujoco.Renderer(model, height=cfg.height, width=cfg.width)
        except Exception as exc:  # the GL backends raise several unrelated types
            raise RephoError(f"render: no OpenGL context ({type(exc).__name__}: {exc}); {GL_HINT}") from None
        self.model = model
        self.cfg = cfg
        self._data = mujoco.MjData(model)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.distance = cfg.distance
        self._camera.azimuth = cfg.azimuth
        self._camera.elevation = cfg.elevation

    def render(self, qpos: np.ndarray, lookat: np.ndarray) -> np.ndarray:
        """(nq,) qpos seen from the configured camera aimed at ``lookat`` (3,) -> (H, W, 3) uint8.

        A non-finite qpos (a diverged simulation) renders as a black image.
        """
        if not np.all(np.isfinite(qpos)):
            return np.zeros((self.cfg.height, self.cfg.width, 3), dtype=np.uint8)
        self._data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self._data)
        mujoco.mj_camlight(self.model, self._data)
        self._camera.lookat[:] = lookat
        self._renderer.update_scene(self._data, camera=self._camera)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.cfg.shadows
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.cfg.reflections
        return self._renderer.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        self._renderer.close()


def check_rendering(model: mujoco.MjModel, cfg: RenderConfig) -> None:
    """Raise :class:`RephoError` now (with :data:`GL_HINT`) if ``model`` cannot be rendered here,
    so a command fails before its long work rather than after it."""
    PanelRenderer(model, cfg).close()


def label_image(image: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``image`` (H, W, 3) uint8 with ``text`` in white on a dark box, top left."""
    from PIL import Image, ImageDraw

    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    box = draw.textbbox((6, 4), text)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(20, 20, 20))
    draw.text((6, 4), text, fill=(255, 255, 255))
    return np.asarray(pil)


def render_side_by_side(
    model: mujoco.MjModel,
    qpos_panels: Sequence[np.ndarray],
    labels: Sequence[str],
    lookat: np.ndarray,
    cfg: RenderConfig,
) -> Iterator[np.ndarray]:
    """Yield one (H, k W, 3) uint8 image per frame: panel i shows ``qpos_panels[i][t]``.

    Args:
        model: the scene model (all panels use it).
        qpos_panels: k arrays (T, nq), e.g. reference and simulation.
        labels: k panel labels.
        lookat: (T, 3) camera target per frame (its z is replaced by ``cfg.lookat_height``), the
            same for every panel so that differences between panels show.
        cfg: image size and camera.
    """
    if len(qpos_panels) != len(labels):
        raise ValueError("one label per panel")
    frames = min(len(q) for q in qpos_panels)
    renderer = PanelRenderer(model, cfg)
    try:
        for t in range(frames):
            target = np.array([lookat[t][0], lookat[t][1], cfg.lookat_height])
            images = [renderer.render(q[t], target) for q in qpos_panels]
            if cfg.label_panels:
                images = [label_image(im, lab) for im, lab in zip(images, labels)]
            yield np.concatenate(images, axis=1)
    finally:
        renderer.close()


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float) -> Path:
    """Encode (H, W, 3) uint8 frames as H.264 mp4 at ``fps``, written atomically. Returns the path."""
    import imageio.v2 as imageio

    path = Path(path)
    with atomic_path(path) as tmp:
        writer = imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=8, quality=7,
                                    ffmpeg_log_level="error")
        try:
            for image in frames:
                writer.append_data(image)
        finally:
            writer.close()
    return path


def write_png(image: np.ndarray, path: str | Path) -> Path:
    """Write one (H, W, 3) uint8 image as PNG, atomically. Returns the path."""
    import imageio.v2 as imageio

    path = Path(path)
    with atomic_path(path) as tmp:
        imageio.imwrite(tmp, image, format="png")
    return path
