"""The video renderer's child process (started by rendering.VideoRecorder; why: its docstring).

    python -m <package>.nao_plant.render_worker --lifeline FD

stdin: one JSON header line {scene, width, height, camera, fps, path}, then commands:
  F <uint32 count> <uint32 nq> <nq float64 qpos>   render the pose, keep it `count` times
  T <uint32 frame_count>                          drop the frames after a rollback
  W                                               write the GIF, answer "written", exit
stdout: "ready" once the GL context works, "written" after W, or "error: <message>".
FD: the read end of a pipe that the parent holds open and never writes; when it closes (the
parent has ended, however) the worker exits at once, whatever is still queued on stdin.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import threading

import mujoco
import numpy as np

from .rendering import FrameRenderer, GifFrames


def _read(stream, size: int) -> bytes:
    data = stream.read(size)
    if len(data) != size:
        raise EOFError("the plant stopped sending frames")
    return data


def end_with_parent(lifeline: int) -> threading.Thread:
    """A thread that waits for the end of the lifeline and then ends this process at once."""
    def watch() -> None:
        try:
            while os.read(lifeline, 64):
                pass                      # the parent writes nothing; any bytes are ignored
        except OSError:
            pass
        os._exit(0)                       # no cleanup: nobody is left to receive a frame or the GIF

    watcher = threading.Thread(target=watch, name="lifeline", daemon=True)
    watcher.start()
    return watcher


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="render_worker")
    parser.add_argument("--lifeline", type=int, help="fd of the pipe whose end means: the parent is gone")
    lifeline = parser.parse_args(argv).lifeline
    if lifeline is not None:
        end_with_parent(lifeline)
    commands, answers = sys.stdin.buffer, sys.stdout
    try:
        header = json.loads(commands.readline())
        model = mujoco.MjModel.from_xml_path(header["scene"])
        data = mujoco.MjData(model)
        renderer = FrameRenderer(model, header["width"], header["height"], header["camera"])
        frames = GifFrames(header["fps"])
    except Exception as error:  # noqa: BLE001 - reported to the plant, which raises it
        print(f"error: {error}", file=answers, flush=True)
        return 1
    print("ready", file=answers, flush=True)
    try:
        while True:
            command = commands.read(1)
            if command == b"F":
                count, nq = struct.unpack("<II", _read(commands, 8))
                data.qpos[:] = np.frombuffer(_read(commands, 8 * nq), dtype=np.float64)
                mujoco.mj_forward(model, data)
                frames.add(renderer.render(data), count)
            elif command == b"T":
                (count,) = struct.unpack("<I", _read(commands, 4))
                del frames.frames[count:]
            elif command == b"W":
                frames.write(header["path"])
                print("written", file=answers, flush=True)
                return 0
            elif command == b"":
                return 0                  # the plant went away without writing
            else:
                raise ValueError(f"unknown command {command!r}")
    except Exception as error:  # noqa: BLE001
        print(f"error: {error}", file=answers, flush=True)
        return 1
    finally:
        renderer.close()


if __name__ == "__main__":
    raise SystemExit(main())
