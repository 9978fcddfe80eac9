"""Offscreen MP4 recording of simulated runs (``--video``).

Rendering runs on the CPU through EGL (``MUJOCO_GL=egl``) with shadows off; a frame costs about
60 ms, so a video slows a run down a lot. Frames are streamed to the encoder, never kept.
The encoder comes from the ``video`` extra (``imageio`` + ``imageio-ffmpeg``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import mujoco

from tactile_skills.errors import ConfigError


class VideoRecorder:
    """Writes frames of every robot it is attached to into one MP4.

    Args:
        path: the MP4 file to write.
        fps: frames per simulated second.
        width, height: frame size (pixels).
        camera: name of the scene camera to film from.
    """

    def __init__(self, path: str | Path, fps: int = 30, width: int = 640, height: int = 480,
                 camera: str = "overview") -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise ConfigError("--video needs the video extra: pip install 'tactile-skills[video]'") from None
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.width = width
        self.height = height
        self.camera = camera
        self.frames = 0
        try:
            self._writer: Any = imageio.get_writer(self.path, fps=fps, codec="libx264", macro_block_size=8)
        except Exception as err:  # missing ffmpeg backend
            raise ConfigError(f"cannot open a video encoder ({err}); install the video extra") from None
        self._renderers: dict[int, mujoco.Renderer] = {}

    def attach(self, robot: Any) -> None:
        """Film ``robot`` (a :class:`~tactile_skills.sim.mujoco_robot.MujocoRobot`) from now on."""
        robot.add_mechanism(_Camera(self, robot.model))

    def renderer(self, model: mujoco.MjModel) -> mujoco.Renderer:
        key = id(model)
        if key not in self._renderers:
            r = mujoco.Renderer(model, height=self.height, width=self.width)
            r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            self._renderers[key] = r
        return self._renderers[key]

    def add_frame(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        r = self.renderer(model)
        cam = self.camera if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera) >= 0 else -1
        r.update_scene(data, camera=cam)
        self._writer.append_data(r.render())
        self.frames += 1

    def close(self) -> None:
        self._writer.close()
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


class _Camera:
    """A mechanism that hands a frame to the recorder every ``1/fps`` simulated seconds."""

    def __init__(self, recorder: VideoRecorder, model: mujoco.MjModel) -> None:
        self.recorder = recorder
        self.every = max(round(1.0 / (recorder.fps * model.opt.timestep)), 1)
        self.k = 0

    def before_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to do before the step."""

    def after_step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        if self.k % self.every == 0:
            self.recorder.add_frame(model, data)
        self.k += 1
