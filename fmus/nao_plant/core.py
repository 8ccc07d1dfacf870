"""The NAO plant: MuJoCo physics, rate-limited position servos, NAO sensors, ground truth.

Plain Python on MuJoCo, no FMI (the wrapper is `fmu.py`). Core protocol (CONTRIBUTING.md):

    plant = NaoPlant(PlantConfig(initial_pose="kick-ready", ball=True, seed=0))
    plant.outputs()                      # {contract output name: value}
    plant.step({"q_ref.HeadYaw": 0.0, ...})   # all 23 q_ref.<Joint> (push.force.x|y: 0 N if absent); 10 ms
    plant.time, plant.model, plant.data

`step_vector(q_ref, duration, push)` is the array fast path that `step()` and the FMU use:
q_ref in `INPUT_NAMES` order, duration a multiple of the physics timestep, push the
external force (x, y) in N on the torso's CoM. After each
communication step `values` (a list in `OUTPUT_NAMES` order) holds the outputs.
Definitions, units and the physics choices are in README.md.
"""

from __future__ import annotations

import copy
import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from ..nao_description import aldebaran as A
from ..nao_description import robot
from ..fmu_runtime.state_fields import StateReader, copied, plain
from ..nao_description import signal_ranges as ranges
from ..nao_description.poses import KEYFRAMES

STEP = 0.01                                  # s, communication step of the core protocol
ENCODER_RESOLUTION = math.radians(0.1)       # thesis 2.1.1: 0.1 deg
ACC_RANGE = 2.0 * A.G                        # thesis 2.1.1: accelerometer up to 2 g
GYRO_RANGE = math.radians(500.0)             # thesis 2.1.1: gyroscopes up to 500 deg/s
FALLEN_TILT = math.radians(45.0)             # torso z axis further than this from vertical
FEET = ("LFoot", "RFoot")
SIDES = ("L", "R")

# [min, max] of each number of PlantConfig (the FMU declares the same): physical sensors and
# conditions, and what bounds the sensors' outputs (nao_description.signal_ranges)
PARAMETER_RANGES: dict[str, tuple[float, float]] = {
    "physics_timestep": (1e-5, STEP),
    "settle_time": (0.0, 10.0),
    "encoder_resolution": (0.0, 0.1),
    "acc_range": (1e-3, ranges.ACC_RANGE_MAX),
    "gyro_range": (1e-3, ranges.GYRO_RANGE_MAX),
    "fsr_offset": (-ranges.FSR_OFFSET_LIMIT, ranges.FSR_OFFSET_LIMIT),
    "fsr_gain_error": (0.0, 0.99),
    "fsr_noise": (0.0, ranges.FSR_NOISE_MAX),
    "fsr_dropout_rate": (0.0, 100.0),                  # 1/s
    "fsr_dropout_duration": (0.0, 10.0),               # s
    "acc_offset": (-2.0 * A.G, 2.0 * A.G),             # each axis
    "acc_noise": (0.0, A.G),
    "gyro_noise": (0.0, 1.0),
    "ball_position": (-10.0, 10.0),                    # m, each of x and y
}

INPUT_NAMES: tuple[str, ...] = tuple(f"q_ref.{j}" for j in robot.COMMANDED_JOINTS)
# An external push, world frame, at the torso's CoM (MuJoCo's xfrc_applied): 0 unless connected.
PUSH_NAMES: tuple[str, ...] = ("push.force.x", "push.force.y")
# N, each axis: four times the robot's weight (5.08 kg), 2 N.s within one 10 ms step, more than
# any push the robot survives here (README.md)
PUSH_FORCE_LIMIT = 200.0
NO_PUSH = (0.0, 0.0)
OUTPUT_NAMES: tuple[str, ...] = (
    *(f"q.{j}" for j in robot.JOINT_NAMES),
    "acc.x", "acc.y", "acc.z", "gyro.x", "gyro.y", "gyro.z",
    *(f"fsr.{s}.{f}" for s in SIDES for f in A.FSR_ORDER),
    "truth.com.x", "truth.com.y", "truth.com.z", "truth.zmp.x", "truth.zmp.y",
    "truth.ankle_moment.y", "truth.fz.L", "truth.fz.R", "fallen",
    "ball.x", "ball.y", "ball.vx", "ball.vy",
)
_INDEX = {name: i for i, name in enumerate(OUTPUT_NAMES)}
_Q = slice(_INDEX["q.HeadYaw"], _INDEX["q.HeadYaw"] + len(robot.JOINT_NAMES))
_ACC = slice(_INDEX["acc.x"], _INDEX["acc.x"] + 3)
_GYRO = slice(_INDEX["gyro.x"], _INDEX["gyro.x"] + 3)
_FSR = slice(_INDEX["fsr.L.FL"], _INDEX["fsr.L.FL"] + 8)
_COM = slice(_INDEX["truth.com.x"], _INDEX["truth.com.x"] + 3)
_ZMP = slice(_INDEX["truth.zmp.x"], _INDEX["truth.zmp.x"] + 2)
_MOMENT = _INDEX["truth.ankle_moment.y"]
_FZ = slice(_INDEX["truth.fz.L"], _INDEX["truth.fz.L"] + 2)
_FALLEN = _INDEX["fallen"]
_BALL = slice(_INDEX["ball.x"], _INDEX["ball.x"] + 4)

# MuJoCo warnings that mean the step's result is not physics (state blown up, buffers full)
_FATAL_WARNINGS = np.array([int(w) for w in (      # in the order mj_step checks them
    mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CONTACTFULL, mujoco.mjtWarning.mjWARN_CNSTRFULL, mujoco.mjtWarning.mjWARN_BADQACC)])
# the full state mj_step depends on: time, qpos, qvel, act, ctrl, applied forces, warmstart, ...
_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


class PhysicsError(RuntimeError):
    """The physics step went unstable (MuJoCo warning or a non-finite state)."""


class PlantParameterError(ValueError):
    """A refused PlantConfig field: `name` (the field), `value`, and `why` (a phrase that names no
    other field), so that the FMU can name its own parameter instead."""

    def __init__(self, name: str, value: Any, why: str) -> None:
        super().__init__(f"nao_plant: parameter {name} = {value!r} {why}")
        self.name, self.value, self.why = name, value, why


@dataclass(frozen=True)
class PlantConfig:
    """Parameters of the plant; imperfections default to off (README.md, "Parameters")."""

    initial_pose: str = "stand"                   # keyframe of nao.xml: "stand" | "kick-ready"
    ball: bool = False                            # SPL ball in the scene (scene_ball.xml)
    ball_position: tuple[float, float] | None = None   # m, world x, y; None: scene_ball.xml's
    seed: int = 0                                 # all randomness (gain errors, noise, dropouts)
    physics_timestep: float = 0.001               # s; STEP must be a whole multiple of it
    settle_time: float = 2.0                      # s of physics before t = 0 (start at rest)
    encoder_resolution: float = ENCODER_RESOLUTION   # rad; 0: no quantisation
    acc_range: float = ACC_RANGE                  # m/s2, saturation of each accelerometer axis
    gyro_range: float = GYRO_RANGE                # rad/s, saturation of each gyro axis
    fsr_offset: float = 0.0                       # kg, added to every FSR reading
    fsr_gain_error: float = 0.0                   # max relative gain error; gain per sensor U(1-e, 1+e)
    fsr_noise: float = 0.0                        # kg, std of white noise per FSR reading
    fsr_dropout_rate: float = 0.0                 # 1/s, dropout starts per sensor (Poisson)
    fsr_dropout_duration: float = 0.0             # s, a dropout reads 0 kg for this long
    acc_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)   # m/s2, torso frame
    acc_noise: float = 0.0                        # m/s2, std of white noise per axis
    gyro_noise: float = 0.0                       # rad/s, std of white noise per axis

    def __post_init__(self) -> None:
        bad = PlantParameterError

        poses = list(KEYFRAMES)
        if self.initial_pose not in poses:
            raise bad("initial_pose", self.initial_pose, f"is not one of {poses}")
        if not isinstance(self.ball, (bool, np.bool_)):
            raise bad("ball", self.ball, "must be a bool")
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise bad("seed", self.seed, "must be an integer >= 0")
        if self.ball_position is not None and len(self.ball_position) != 2:
            raise bad("ball_position", self.ball_position, "must be two numbers (m) or None")
        if len(self.acc_offset) != 3:
            raise bad("acc_offset", self.acc_offset, "must be three numbers (m/s2)")
        for name, (low, high) in PARAMETER_RANGES.items():
            value = getattr(self, name)
            for number in (() if value is None else value if isinstance(value, tuple) else (value,)):
                if isinstance(number, bool) or not isinstance(number, (int, float, np.integer, np.floating)):
                    raise bad(name, value, "must be a number")
                if not (math.isfinite(number) and low <= number <= high):
                    raise bad(name, value, f"is outside [{low!r}, {high!r}]")
        dt = self.physics_timestep
        if abs(STEP / dt - round(STEP / dt)) > 1e-9:
            raise bad("physics_timestep", dt, f"must divide the {STEP} s communication step")
        if self.fsr_dropout_rate > 0.0 and self.fsr_dropout_duration <= 0.0:
            raise bad("fsr_dropout_duration", self.fsr_dropout_duration,
                      "must be > 0 when the dropout rate is > 0")


def scene_ball_position(description_dir: Path | None = None) -> tuple[float, float]:
    """Where scene_ball.xml places the ball (world x, y in m)."""
    body = ET.parse(robot.scene_path("ball", description_dir)).find(".//body[@name='ball']")
    x, y, _ = (float(v) for v in body.get("pos").split())
    return x, y


def compiled_scene(path: Path) -> mujoco.MjModel:
    """A copy of the MuJoCo model of the scene file `path`, compiled once per process.

    Compiling per plant costs more than time: MuJoCo's compiler allocates and frees two 15 MiB
    mjData of its own and builds the textures on worker threads, and those blocks landing on
    new heap pages, instance after instance, raised the resident memory in 2 MiB steps
    (issue 11). A copy (mj_copyModel) is the same model, bit for bit; the compiled one is
    recompiled when an MJCF file of its folder changes."""
    files = sorted(Path(path).parent.glob("*.xml"))
    return copy.copy(_compile(str(path), tuple((f.name, f.stat().st_mtime_ns, f.stat().st_size) for f in files)))


@functools.lru_cache(maxsize=2)           # the scenes "floor" and "ball" of the newest folder
def _compile(path: str, version: tuple) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(path)


class NaoPlant:
    """The NAO in MuJoCo, stepped at 10 ms (or any multiple of the physics timestep)."""

    def __init__(self, config: PlantConfig | None = None, description_dir: Path | None = None) -> None:
        """`description_dir`: where nao.xml and the scenes are (default: fmus/nao_description)."""
        self.config = config = config or PlantConfig()
        self.scene_path = robot.scene_path("ball" if config.ball else "floor", description_dir)
        model = compiled_scene(self.scene_path)
        model.opt.timestep = config.physics_timestep
        # a blown-up step must fail loudly, not be reset to the model's rest pose by MuJoCo
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.model = model
        self.data = data = mujoco.MjData(model)
        self._ticks_per_second = round(1.0 / config.physics_timestep)
        self._ticks = 0
        self._failure: str | None = None
        self._state_size = mujoco.mj_stateSize(model, _STATE_SPEC)
        self._step_start = np.empty(self._state_size)
        self._config_data = plain(config)            # in every state: set_state refuses another plant's
        self._index_model()

        mujoco.mj_resetDataKeyframe(model, data, model.key(config.initial_pose).id)
        if config.ball:
            x, y = config.ball_position or scene_ball_position(description_dir)
            data.qpos[self._ball_q:self._ball_q + 2] = (x, y)
        # the keyframe has the soles exactly on the floor, unloaded: let contacts and servos
        # take the weight, so that t = 0 is a robot at rest (FSRs loaded, accelerometer 1 g)
        settle_ticks = round(config.settle_time * self._ticks_per_second)
        if settle_ticks:
            self._physics(data.ctrl.copy(), settle_ticks)
            data.time = 0.0

        # randomness: fixed per-sensor properties and per-sample draws from separate streams,
        # so turning noise on does not change the gain errors of a seed
        fixed = np.random.default_rng([config.seed, 1])
        self._fsr_gain = 1.0 + config.fsr_gain_error * fixed.uniform(-1.0, 1.0, 8)
        self._rng = np.random.default_rng([config.seed, 2])
        self._dropout_left = np.zeros(8, dtype=np.int64)     # physics ticks of dropout still to go
        self._fallen = False

        self._out = np.zeros(len(OUTPUT_NAMES))
        self.values: list[float] = []
        mujoco.mj_forward(model, data)
        self._sample(0)

    # -- set-up -------------------------------------------------------------------------------
    def _index_model(self) -> None:
        m = self.model
        self._q_adr = np.array([m.joint(j).qposadr[0] for j in robot.JOINT_NAMES])
        self._act = np.array([m.actuator(j).id for j in robot.COMMANDED_JOINTS])
        if not np.array_equal(self._act, np.arange(m.nu)):
            raise RuntimeError("nao.xml: actuators must be the commanded joints in COMMANDED_JOINTS order")
        self._lower = np.array([robot.JOINT_LIMITS[j][0] for j in robot.COMMANDED_JOINTS])
        self._upper = np.array([robot.JOINT_LIMITS[j][1] for j in robot.COMMANDED_JOINTS])
        self._max_delta = (np.array([robot.SPEED_LIMITS[j] for j in robot.COMMANDED_JOINTS])
                           * self.config.physics_timestep)
        self._acc_adr = m.sensor("accelerometer").adr[0]
        self._gyro_adr = m.sensor("gyro").adr[0]
        self._fsr_adr = np.array([m.sensor(f"fsr.{s}.{f}").adr[0] for s in SIDES for f in A.FSR_ORDER])
        self._torso = m.body("Torso").id
        self._foot = {s: m.body(b).id for s, b in zip(SIDES, FEET)}
        self._floor = m.geom("floor").id
        # geom -> 0 left foot, 1 right foot, 2 other robot part, -1 not the robot
        root = m.body_rootid[m.geom_bodyid]
        self._geom_part = np.where(root == self._torso, 2, -1)
        self._geom_part[m.geom_bodyid == self._foot["L"]] = 0
        self._geom_part[m.geom_bodyid == self._foot["R"]] = 1
        self._ball_q = self._ball_v = None
        if self.config.ball:
            self._ball_q = m.joint("ball").qposadr[0]
            self._ball_v = m.joint("ball").dofadr[0]
        self._force6 = np.zeros(6)

    # -- core protocol ------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """s since the start, from integer ticks (never accumulated floats)."""
        return self._ticks / self._ticks_per_second

    @property
    def fallen(self) -> bool:
        return self._fallen

    @property
    def output_vector(self) -> np.ndarray:
        """The outputs in OUTPUT_NAMES order as the core's own array (read it, do not change it)."""
        return self._out

    def outputs(self) -> dict[str, Any]:
        out = dict(zip(OUTPUT_NAMES, self.values))
        out["fallen"] = bool(out["fallen"])
        return out

    def step(self, inputs: Mapping[str, float]) -> None:
        """Consume all 23 q_ref.<Joint> (rad) and push.force.x|y (N, 0 if absent); advance 10 ms."""
        missing = [n for n in INPUT_NAMES if n not in inputs]
        unknown = sorted(set(inputs) - set(INPUT_NAMES) - set(PUSH_NAMES))
        if missing or unknown:
            raise ValueError("nao_plant: " + "; ".join(
                ([f"missing inputs {missing}"] if missing else [])
                + ([f"unknown inputs {unknown}"] if unknown else [])))
        self.step_vector(np.fromiter((inputs[n] for n in INPUT_NAMES), float, len(INPUT_NAMES)),
                         push=tuple(inputs.get(n, 0.0) for n in PUSH_NAMES))

    def step_vector(self, q_ref: Sequence[float] | np.ndarray, duration: float = STEP,
                    push: Sequence[float] = NO_PUSH) -> None:
        """Advance `duration` s (a whole number of physics steps) towards q_ref (INPUT_NAMES order),
        pushed by the force `push` = (x, y) N, world frame, at the torso's CoM."""
        if self._failure:
            raise PhysicsError(self._failure + "; restore a saved state or start a new plant")
        q_ref = np.asarray(q_ref, dtype=float)
        if q_ref.shape != (len(INPUT_NAMES),):
            raise ValueError(f"nao_plant: q_ref needs {len(INPUT_NAMES)} values, got shape {q_ref.shape}")
        bad = ~np.isfinite(q_ref) | (q_ref < self._lower) | (q_ref > self._upper)
        if bad.any():
            raise ValueError("nao_plant: " + "; ".join(
                f"input {INPUT_NAMES[i]} = {float(q_ref[i])!r} "
                + ("is not a finite number" if not math.isfinite(q_ref[i]) else
                   f"is outside the joint range [{self._lower[i]!r}, {self._upper[i]!r}] rad")
                for i in np.flatnonzero(bad)))
        for name, force in zip(PUSH_NAMES, push):
            if not (isinstance(force, (int, float, np.floating)) and abs(force) <= PUSH_FORCE_LIMIT):
                raise ValueError(f"nao_plant: input {name} = {force!r} is not a force within "
                                 f"[{-PUSH_FORCE_LIMIT!r}, {PUSH_FORCE_LIMIT!r}] N")
        ticks = duration * self._ticks_per_second
        if not (math.isfinite(ticks) and round(ticks) >= 1 and abs(ticks - round(ticks)) < 1e-6):
            raise ValueError(f"nao_plant: duration {duration!r} s is not a whole multiple of the "
                             f"physics timestep {self.config.physics_timestep} s")
        ticks = round(ticks)
        self.data.xfrc_applied[self._torso, :2] = push      # held over the step (zero-order hold)
        self._physics(q_ref, ticks)
        self._ticks += ticks
        self._sample(ticks)

    # -- physics --------------------------------------------------------------------------------
    def _physics(self, q_ref: np.ndarray, ticks: int) -> None:
        mujoco.mj_getState(self.model, self.data, self._step_start, _STATE_SPEC)
        self._advance(q_ref, ticks)
        mujoco.mj_forward(self.model, self.data)     # sensors and contacts at the new time
        if not self._physics_ok():
            self._diagnose(q_ref, ticks)

    def _advance(self, q_ref: np.ndarray, ticks: int, stop_on_warning: bool = False) -> None:
        m, d = self.model, self.data
        ctrl = d.ctrl
        for done in range(ticks):
            # the servo target moves towards q_ref at no more than the joint's speed limit
            error = q_ref - ctrl
            if not (error.any() or stop_on_warning):
                mujoco.mj_step(m, d, ticks - done)
                return
            reached = np.abs(error) <= self._max_delta
            ctrl[:] = np.where(reached, q_ref, ctrl + np.copysign(self._max_delta, error))
            mujoco.mj_step(m, d)
            if stop_on_warning and not self._physics_ok():
                return

    def _physics_ok(self) -> bool:
        d = self.data
        return not d.warning.number[_FATAL_WARNINGS].any() and bool(
            np.isfinite(d.qacc).all() and np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def _diagnose(self, q_ref: np.ndarray, ticks: int) -> None:
        """Replay the failed step physics step by physics step; raise naming the first failure."""
        d = self.data
        mujoco.mj_setState(self.model, d, self._step_start, _STATE_SPEC)
        d.warning.number[:] = 0
        start = d.time
        self._advance(q_ref, ticks, stop_on_warning=True)
        problems = [self._describe_warning(w) for w in _FATAL_WARNINGS if d.warning[w].number > 0]
        if not problems:
            problems = ["non-finite qpos/qvel/qacc"]
        self._failure = (f"nao_plant: physics unstable at t = {self.time + d.time - start:.3f} s "
                         f"(timestep {self.config.physics_timestep} s): MuJoCo reports " + ", ".join(problems))
        raise PhysicsError(self._failure)

    def _describe_warning(self, warning: int) -> str:
        m, info = self.model, int(self.data.warning[warning].lastinfo)
        kind = mujoco.mjtWarning(int(warning))
        if kind == mujoco.mjtWarning.mjWARN_BADQPOS and 0 <= info < m.nq:
            joint = int(np.searchsorted(m.jnt_qposadr, info, side="right") - 1)
            return f"{kind.name} at qpos[{info}] (joint {m.joint(joint).name})"
        if kind in (mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC) and 0 <= info < m.nv:
            return f"{kind.name} at DOF {info} (joint {m.joint(int(m.dof_jntid[info])).name})"
        return f"{kind.name} ({info})"

    # -- sensors and ground truth ----------------------------------------------------------------
    def _sample(self, ticks: int) -> None:
        """Fill the output vector from the current (forwarded) MuJoCo data."""
        cfg, d, out = self.config, self.data, self._out

        q = d.qpos[self._q_adr]
        if cfg.encoder_resolution > 0.0:
            q = np.round(q / cfg.encoder_resolution) * cfg.encoder_resolution
        out[_Q] = q

        acc = d.sensordata[self._acc_adr:self._acc_adr + 3] + cfg.acc_offset
        gyro = d.sensordata[self._gyro_adr:self._gyro_adr + 3].copy()
        if cfg.acc_noise > 0.0:
            acc = acc + self._rng.normal(0.0, cfg.acc_noise, 3)
        if cfg.gyro_noise > 0.0:
            gyro += self._rng.normal(0.0, cfg.gyro_noise, 3)
        out[_ACC] = np.clip(acc, -cfg.acc_range, cfg.acc_range)
        out[_GYRO] = np.clip(gyro, -cfg.gyro_range, cfg.gyro_range)
        out[_FSR] = self._fsr_readings(ticks)

        self._ground_truth(out)
        out[_FALLEN] = self._fallen
        if self._ball_q is not None:
            out[_BALL] = (*d.qpos[self._ball_q:self._ball_q + 2], *d.qvel[self._ball_v:self._ball_v + 2])
        self.values = out.tolist()

    def _fsr_readings(self, ticks: int) -> np.ndarray:
        """kg as NAOqi reports them: gain error, 0-25 N saturation, offset, noise, dropouts."""
        cfg = self.config
        force = self.data.sensordata[self._fsr_adr] * self._fsr_gain
        kg = np.clip(force, 0.0, A.FSR_RANGE_N) / A.G + cfg.fsr_offset
        if cfg.fsr_noise > 0.0:       # Gaussian, truncated: the readings stay in signal_ranges.fsr_range
            bound = ranges.FSR_NOISE_CLIP * cfg.fsr_noise
            kg += np.clip(self._rng.normal(0.0, cfg.fsr_noise, 8), -bound, bound)
        if cfg.fsr_dropout_rate > 0.0:
            self._dropout_left = np.maximum(self._dropout_left - ticks, 0)
            if ticks:
                p_start = -math.expm1(-cfg.fsr_dropout_rate * ticks / self._ticks_per_second)
                starts = (self._rng.random(8) < p_start) & (self._dropout_left == 0)
                self._dropout_left[starts] = round(cfg.fsr_dropout_duration * self._ticks_per_second)
            kg[self._dropout_left > 0] = 0.0
        return kg

    def _ground_truth(self, out: np.ndarray) -> None:
        """CoM, CoP, ankle moment and normal forces from MuJoCo's contact forces (README.md)."""
        m, d = self.model, self.data
        ankle = d.xpos[self._foot["L"]]
        to_ankle = d.xmat[self._foot["L"]].reshape(3, 3)    # world <- ankle; row vector @ it: ankle frame
        out[_COM] = (d.subtree_com[self._torso] - ankle) @ to_ankle

        contact = d.contact
        geoms = contact.geom
        floor_first = geoms[:, 0] == self._floor
        other = np.where(floor_first, geoms[:, 1], geoms[:, 0])
        part = np.where(floor_first | (geoms[:, 1] == self._floor), self._geom_part[other], -1)
        touching = np.flatnonzero(part >= 0)
        local = np.zeros((len(touching), 6))
        for k, i in enumerate(touching.tolist()):
            mujoco.mj_contactForce(m, d, i, local[k])
        # contact frame rows: normal (geom1 -> geom2), two tangents; the force acts on geom2
        forces = np.einsum("kji,kj->ki", contact.frame[touching].reshape(-1, 3, 3), local[:, :3])
        forces[~floor_first[touching]] *= -1.0
        part = part[touching]
        fz = forces[:, 2]                                    # world z: the floor's normal
        points = (contact.pos[touching] - ankle) @ to_ankle  # ankle frame
        out[_FZ] = (fz[part == 0].sum(), fz[part == 1].sum())
        total = fz.sum()
        # CoP of every floor contact, weighted by the normal force; 0 when nothing touches
        out[_ZMP] = (fz @ points[:, :2]) / total if total > 1e-9 else 0.0
        left = part == 0
        r, f = points[left], forces[left] @ to_ankle
        out[_MOMENT] = (r[:, 2] @ f[:, 0]) - (r[:, 0] @ f[:, 2])   # y of sum(r x f), eq. 5.1 sign

        # latched: torso tilted beyond FALLEN_TILT, or the floor touches more than the feet
        if not self._fallen:
            upright = d.xmat[self._torso][8]                 # torso z axis . world z
            self._fallen = bool(upright < math.cos(FALLEN_TILT) or (part == 2).any())

    # -- undoing a step (the FMU's transactional steps) ---------------------------------------------
    def checkpoint(self) -> tuple:
        """What `rollback` needs to undo the next step: the physics state and what `_sample`
        changes (cheaper than `get_state`: no config, the RNG only when it draws)."""
        physics = np.empty(self._step_start.size)
        mujoco.mj_getState(self.model, self.data, physics, _STATE_SPEC)
        cfg = self.config
        draws = cfg.acc_noise > 0.0 or cfg.gyro_noise > 0.0 or cfg.fsr_noise > 0.0 or cfg.fsr_dropout_rate > 0.0
        return (physics, self._ticks, self._rng.bit_generator.state if draws else None, self._dropout_left,
                self._fallen, self._failure, self._out.copy(), self.values)

    def rollback(self, checkpoint: tuple) -> None:
        """Back to the `checkpoint()` taken before a step, e.g. one whose physics blew up."""
        physics, self._ticks, rng, self._dropout_left, self._fallen, self._failure, out, self.values = checkpoint
        mujoco.mj_setState(self.model, self.data, physics, _STATE_SPEC)
        if rng is not None:
            self._rng.bit_generator.state = rng
        self._out[:] = out
        self.data.warning.number[:] = 0
        mujoco.mj_forward(self.model, self.data)     # contacts and sensors of the restored state

    # -- state (exact rollback) --------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """Everything the next steps depend on, as plain data (CONTRIBUTING.md, the core protocol):
        the full MuJoCo integration state incl. warmstart, the noise generator, dropouts, latches."""
        physics = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, physics, _STATE_SPEC)
        return {
            "config": copied(self._config_data),
            "physics": physics,
            "ticks": self._ticks,
            "rng": self._rng.bit_generator.state,
            "dropout_left": self._dropout_left.copy(),
            "fallen": self._fallen,
            "failure": self._failure,
            "outputs": self._out.copy(),
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a `get_state()` of a plant with the same parameters; every field is checked
        (ValueError naming it) before anything changes."""
        fields = StateReader(state, "nao_plant", _STATE_FIELDS)
        fields.same("config", self._config_data)
        failure = fields.text("failure", optional=True)
        physics = fields.array("physics", (self._state_size,))   # non-finite: the next step fails, saying so
        ticks = fields.integer("ticks", low=0)
        rng = _checked_rng_state(fields, self._rng.bit_generator.state["bit_generator"])
        dropout_left = fields.array("dropout_left", (8,), np.int64)
        if (dropout_left < 0).any():
            raise fields.error(f"state.dropout_left = {dropout_left.tolist()} holds negative tick counts")
        fallen = fields.boolean("fallen")
        outputs = fields.array("outputs", (len(OUTPUT_NAMES),), finite=True)

        mujoco.mj_setState(self.model, self.data, physics, _STATE_SPEC)
        self._ticks = ticks
        self._rng.bit_generator.state = rng
        self._dropout_left = dropout_left
        self._fallen = fallen
        self._failure = failure
        self.data.warning.number[:] = 0       # warnings of a failed step are not part of the state
        self._out = outputs
        self.values = outputs.tolist()
        # derived quantities (contacts, sensors) at the restored state, for others' reads of
        # plant.data; mj_forward leaves the state itself, including the warmstart, untouched
        mujoco.mj_forward(self.model, self.data)


_STATE_FIELDS = ("config", "physics", "ticks", "rng", "dropout_left", "fallen", "failure", "outputs")
_UINT128 = (0, 2 ** 128 - 1)


def _checked_rng_state(fields: StateReader, generator: str) -> dict[str, Any]:
    """numpy's PCG64 state dict, checked so that assigning it cannot fail."""
    rng = fields.section("rng", ("bit_generator", "state", "has_uint32", "uinteger"))
    if rng.text("bit_generator") != generator:
        raise rng.error(f"state.rng.bit_generator = {rng.state['bit_generator']!r} is not {generator!r}")
    inner = rng.section("state", ("state", "inc"))
    return {"bit_generator": generator,
            "state": {"state": inner.integer("state", *_UINT128), "inc": inner.integer("inc", *_UINT128)},
            "has_uint32": rng.integer("has_uint32", 0, 1), "uinteger": rng.integer("uinteger", 0, 2 ** 32 - 1)}
