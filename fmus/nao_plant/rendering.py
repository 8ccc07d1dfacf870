"""Headless frames of the plant (MuJoCo's OpenGL renderer on EGL) and a GIF of a run.

    recorder = VideoRecorder(scene_xml, "run.gif", fps=25)
    recorder.capture_due(plant.time, plant.data)    # after every step: the frames that are due
    recorder.write()                                # at the end

The frames are rendered in a child process (`render_worker`): it renders on the other core
while the simulation goes on (the parent sends it only qpos per frame), and the OpenGL
context and Mesa's threads stay out of the host, which may be any FMI importer. (It was
also a necessity: pythonfmu 0.7's export library wrote into freed memory at exit, and
after Mesa had rendered in the process the exit aborted, "corrupted double-linked list".
The status shim now shuts pythonfmu down before that, see fmus/fmu_build/status_shim.c: a
process that loads two of these FMUs and renders in itself exited cleanly 60 times of 60,
and aborted 4 times of 20 with FMUs built before that fix.)

The worker ends with its parent, however the parent ends (SIGKILL too), at once: it
watches a pipe only the parent holds open (the lifeline) and exits when that closes. The
end of stdin would come too late: the frames still queued in the pipe are rendered first,
seconds of them. It runs in a session of its own, so a terminal's Ctrl-C reaches only the
host, which then ends it. (Not PR_SET_PDEATHSIG: that fires when the *thread* that started
the worker exits, and libcosim and ecos call FMUs from pool threads.)

`FrameRenderer` makes its EGL context itself rather than through `mujoco.Renderer`, which
picks its GL backend from MUJOCO_GL when mujoco is first imported. MUJOCO_GL=osmesa
selects OSMesa; anything else uses EGL.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

DEFAULT_CAMERA = "side"          # scene.xml: from the robot's right, ball path in view


def _gl_context(width: int, height: int):
    if os.environ.get("MUJOCO_GL", "").lower() == "osmesa":
        from mujoco.osmesa import GLContext
    else:
        from mujoco.egl import GLContext
    return GLContext(width, height)


class FrameRenderer:
    """RGB frames (height x width x 3, uint8) of a model's data from one camera, in this process
    (VideoRecorder uses it in the render worker)."""

    def __init__(self, model: mujoco.MjModel, width: int = 320, height: int = 240,
                 camera: str = DEFAULT_CAMERA) -> None:
        check_size(model, width, height)
        try:
            camera_id = model.camera(camera).id
        except KeyError:
            raise ValueError(f"nao_plant: the scene has no camera {camera!r}") from None
        self.model = model
        self._gl = None
        try:
            self._gl = _gl_context(width, height)
        except Exception as error:        # no EGL/OSMesa library, no device
            raise RuntimeError(f"nao_plant: cannot create a headless OpenGL context ({type(error).__name__}: "
                               f"{error}); install Mesa's EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)") \
                from error
        self._gl.make_current()
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = camera_id
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._gl.make_current()
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        return np.flipud(self._pixels).copy()          # OpenGL's rows run bottom-up

    def close(self) -> None:
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None


def check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    buffer = model.vis.global_
    if not (16 <= width <= buffer.offwidth and 16 <= height <= buffer.offheight):
        raise ValueError(f"nao_plant: parameters video.width x video.height = {width} x {height} must be at "
                         f"least 16 x 16 and fit the offscreen buffer {buffer.offwidth} x {buffer.offheight}")


class GifFrames:
    """Frames as palette images (one palette for the run: stable colours, small file)."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.frames: list = []
        self._palette = None

    def add(self, rgb: np.ndarray, count: int = 1) -> None:
        from PIL import Image

        image = Image.fromarray(rgb, "RGB")
        if self._palette is None:
            self._palette = image = image.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        else:
            image = image.quantize(palette=self._palette, dither=Image.Dither.NONE)
        self.frames += [image] * count

    def write(self, path: Path) -> None:
        if not self.frames:
            raise ValueError(f"nao_plant: no frames recorded for {str(path)!r}")
        # GIF delays are whole centiseconds: 25 fps plays exactly, 30 fps as 33.3
        self.frames[0].save(path, save_all=True, append_images=self.frames[1:],
                            duration=max(10, round(1000.0 / self.fps)), loop=0)


def _python_executable() -> str:
    """A Python to run the worker: the host may be a C program with libpython loaded."""
    candidates = [sys.executable, getattr(sys, "_base_executable", ""),
                  shutil.which(f"python{sys.version_info[0]}.{sys.version_info[1]}"), shutil.which("python3")]
    for exe in candidates:
        if exe and Path(exe).name.startswith("python") and os.access(exe, os.X_OK):
            return exe
    raise RuntimeError("nao_plant: no Python executable found to run the video renderer")


class VideoRecorder:
    """Frames at `fps` of simulated time, rendered by a child process, written as one GIF."""

    def __init__(self, scene_xml: str | os.PathLike, path: str | os.PathLike, fps: float = 25.0,
                 width: int = 320, height: int = 240, camera: str = DEFAULT_CAMERA) -> None:
        if not (math.isfinite(fps) and 0.0 < fps <= 100.0):
            raise ValueError(f"nao_plant: parameter video.fps = {fps!r} must be in (0, 100] (one frame per 10 ms "
                             "at most)")
        self.path = Path(path).absolute()
        if not self.path.parent.is_dir():
            raise ValueError(f"nao_plant: parameter video.path = {str(path)!r}: directory "
                             f"{str(self.path.parent)!r} does not exist")
        self.fps = fps
        self.frame_count = 0
        scene = Path(scene_xml).resolve()
        # the worker imports this very package: <root>/<package>/nao_description/<scene>
        package_root, package = scene.parent.parent.parent, scene.parent.parent.name
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(package_root), *(p for p in sys.path if p)]))
        self._stderr = tempfile.TemporaryFile()
        # the lifeline: the worker reads its end until ours closes (never written; not inherited)
        lifeline, self._lifeline = os.pipe()
        try:
            self._worker = subprocess.Popen(
                [_python_executable(), "-m", f"{package}.nao_plant.render_worker", "--lifeline", str(lifeline)],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, env=env,
                cwd=str(self.path.parent), pass_fds=(lifeline,), start_new_session=True)
        except BaseException:
            os.close(self._lifeline)
            self._lifeline = None
            raise
        finally:
            os.close(lifeline)
        header = {"scene": str(scene), "width": width, "height": height, "camera": camera, "fps": fps,
                  "path": str(self.path)}
        self._send(json.dumps(header).encode() + b"\n")
        self._expect("ready")

    def capture_due(self, time: float, data: mujoco.MjData) -> int:
        """Send the frames due up to `time` (s); frame k is due at k / fps. Returns how many."""
        due = math.floor(time * self.fps + 1e-9) + 1 - self.frame_count
        if due > 0:                      # a long step repeats the frame it ended on
            self._send(b"F" + struct.pack("<II", due, data.qpos.size) + data.qpos.tobytes())
            self.frame_count += due
        return max(due, 0)

    def truncate(self, frame_count: int) -> None:
        """Forget frames after a rollback to a state that had `frame_count` of them."""
        if frame_count < self.frame_count:
            self._send(b"T" + struct.pack("<I", frame_count))
            self.frame_count = frame_count

    def write(self) -> Path:
        self._send(b"W")
        self._expect("written")
        self.close()
        return self.path

    def close(self) -> None:
        worker, self._worker = getattr(self, "_worker", None), None
        if worker is not None and worker.poll() is None:
            worker.kill()
            worker.wait()
        lifeline, self._lifeline = getattr(self, "_lifeline", None), None
        if lifeline is not None:
            os.close(lifeline)

    def __del__(self) -> None:
        self.close()

    # -- talking to the worker ---------------------------------------------------------------
    def _send(self, message: bytes) -> None:
        try:
            self._worker.stdin.write(message)
            if message[:1] != b"F":
                self._worker.stdin.flush()
        except (BrokenPipeError, OSError, AttributeError):
            raise RuntimeError(self._failure("the video renderer has stopped")) from None

    def _expect(self, word: str) -> None:
        self._worker.stdin.flush()
        line = self._worker.stdout.readline().decode().strip()
        if line != word:
            raise RuntimeError(self._failure(line or "the video renderer stopped without an answer"))

    def _failure(self, what: str) -> str:
        worker = self._worker
        if worker is not None:
            try:
                worker.wait(timeout=5)
            except subprocess.TimeoutExpired:
                worker.kill()
        self._stderr.seek(0)
        details = self._stderr.read().decode(errors="replace").strip()
        self.close()
        return f"nao_plant: video {str(self.path)!r}: {what}" + (f"\n{details[-2000:]}" if details else "")
