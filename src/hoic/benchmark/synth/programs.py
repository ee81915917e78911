"""Manipulation programs: servo-target trajectories chained at random into a sequence.

Each program turns the current targets (root pose, finger grip) into per-simulation-step targets
for a short stretch of time. Programs only move the servo targets of the hand; the object goes
wherever the contacts take it. A program that cannot be built within its limits (a rotation that
would tilt the finger axis beyond `ProgramConfig.max_finger_elevation`, say) returns ``None`` and
another one is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.assets.hand import finger_axis_elevation
from hoic.benchmark.synth.config import PROGRAMS, ProgramConfig
from hoic.benchmark.synth.grasp import PALM, Grasp
from hoic.rotations import quat_from_axis_angle, quat_multiply, quat_to_matrix

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ProgramStart:
    """Where a program starts from.

    Attributes:
        root_pos: Root position target, world (m), (3,).
        root_quat: Root orientation target, wxyz, (4,).
        fingers: Finger targets (rad), (20,).
        object_centre: The object's centre of mass, world (m), (3,).
        grasp: The grasp being held.
        dt: Simulation step (s).
        steps_per_frame: Simulation steps per recorded frame; program lengths are multiples.
    """

    root_pos: FloatArray
    root_quat: FloatArray
    fingers: FloatArray
    object_centre: FloatArray
    grasp: Grasp
    dt: float
    steps_per_frame: int


@dataclass(frozen=True)
class Segment:
    """Servo targets for every simulation step of one program.

    Attributes:
        name: Program name (one of `PROGRAMS`).
        root_pos: Root position targets (N, 3), m.
        root_quat: Root orientation targets (N, 4), wxyz.
        fingers: Finger targets (N, 20), rad.
        max_slip: Largest allowed movement of the object relative to the palm (m).
        settle_steps: Steps of stillness at the end.
        max_settle_slip: Largest allowed movement relative to the palm during them (m).
    """

    name: str
    root_pos: FloatArray
    root_quat: FloatArray
    fingers: FloatArray
    max_slip: float
    settle_steps: int = 0
    max_settle_slip: float = float("inf")

    @property
    def steps(self) -> int:
        """Number of simulation steps N."""
        return int(self.root_pos.shape[0])


def min_jerk(phase: FloatArray) -> FloatArray:
    """Minimum-jerk profile 10s³ − 15s⁴ + 6s⁵ of a phase in [0, 1] (peak slope 1.875)."""
    s = np.clip(phase, 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def _steps(start: ProgramStart, seconds: float) -> int:
    frames = max(1, math.ceil(seconds / (start.dt * start.steps_per_frame)))
    return frames * start.steps_per_frame


def _phase(steps: int) -> FloatArray:
    return np.arange(1, steps + 1, dtype=np.float64) / steps


def _constant(start: ProgramStart, steps: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    return (
        np.repeat(start.root_pos[None], steps, axis=0),
        np.repeat(start.root_quat[None], steps, axis=0),
        np.repeat(start.fingers[None], steps, axis=0),
    )


def _random_axis(rng: np.random.Generator) -> FloatArray:
    axis = rng.normal(size=3)
    return axis / np.linalg.norm(axis)


def _rotate_about(
    start: ProgramStart, axis: FloatArray, angles: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Root targets for world rotations by `angles` (N,) about `axis` through the object."""
    turns = quat_from_axis_angle(np.broadcast_to(axis, (angles.size, 3)), angles)
    quats = quat_multiply(turns, np.broadcast_to(start.root_quat, (angles.size, 4)))
    arm = start.root_pos - start.object_centre
    positions = start.object_centre + np.einsum("nij,j->ni", quat_to_matrix(turns), arm)
    return positions, quats


def _within_elevation(quats: FloatArray, config: ProgramConfig) -> bool:
    return bool(np.all(np.abs(finger_axis_elevation(quats)) <= config.max_finger_elevation))


def _rotation_segment(
    name: str,
    start: ProgramStart,
    axis: FloatArray,
    angle: float,
    speed: float,
    hold_seconds: float,
    back: bool,
    config: ProgramConfig,
) -> Segment | None:
    moving = _steps(start, 1.875 * abs(angle) / speed)
    parts = [angle * min_jerk(_phase(moving))]
    if hold_seconds > 0:
        parts.append(np.full(_steps(start, hold_seconds), angle))
    if back:
        parts.append(angle * (1.0 - min_jerk(_phase(moving))))
    angles = np.concatenate(parts)
    positions, quats = _rotate_about(start, axis, angles)
    if not _within_elevation(quats, config):
        return None
    fingers = np.repeat(start.fingers[None], angles.size, axis=0)
    return Segment(name, positions, quats, fingers, config.max_slip)


def hold(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment:
    """Keeps still for 0.3–1 s."""
    positions, quats, fingers = _constant(start, _steps(start, rng.uniform(0.3, 1.0)))
    return Segment("hold", positions, quats, fingers, config.max_slip)


def translate(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment:
    """Carries the object to a random point of the workspace, peak speed up to `max_speed`."""
    goal = rng.uniform(config.workspace_low, config.workspace_high)
    displacement = goal - start.object_centre
    distance = float(np.linalg.norm(displacement))
    speed = rng.uniform(0.3, 1.0) * config.max_speed
    steps = _steps(start, max(0.4, 1.875 * distance / speed))
    positions = start.root_pos + min_jerk(_phase(steps))[:, None] * displacement
    _, quats, fingers = _constant(start, steps)
    return Segment("translate", positions, quats, fingers, config.max_slip)


def rotate(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment | None:
    """Turns the wrist about a random axis through the object, up to `max_angular_speed`."""
    angle = rng.uniform(0.4, 1.6) * rng.choice((-1.0, 1.0))
    speed = rng.uniform(0.3, 1.0) * config.max_angular_speed
    return _rotation_segment("rotate", start, _random_axis(rng), angle, speed, 0.0, False, config)


def tilt(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment | None:
    """Tips the object about a horizontal axis (pouring), holds it there, and tips it back."""
    heading = rng.uniform(0.0, 2 * np.pi)
    axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    angle = rng.uniform(0.8, 1.6) * rng.choice((-1.0, 1.0))
    speed = rng.uniform(0.3, 0.8) * config.max_angular_speed
    return _rotation_segment("tilt", start, axis, angle, speed, rng.uniform(0.3, 1.0), True, config)


def shake(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment:
    """Shakes along a random axis under a sin² envelope, peak acceleration up to
    `max_shake_accel`."""
    frequency = rng.uniform(*config.shake_frequency)
    peak_accel = rng.uniform(0.5, 1.0) * config.max_shake_accel
    cycles = int(rng.integers(2, 6))
    steps = _steps(start, cycles / frequency)
    t = np.arange(1, steps + 1) * start.dt
    shape = np.sin(np.pi * t / (steps * start.dt)) ** 2 * np.sin(2 * np.pi * frequency * t)
    # Scale the unit-amplitude shape so that its largest acceleration is exactly `peak_accel`.
    shape_accel = np.abs(np.diff(shape, 2)).max() / start.dt**2
    offset = shape * (peak_accel / shape_accel)
    positions = start.root_pos + offset[:, None] * _random_axis(rng)
    _, quats, fingers = _constant(start, steps)
    return Segment("shake", positions, quats, fingers, config.max_slip)


def regrasp(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment | None:
    """Lifts the touching fingers (not the thumb) one at a time and puts each back."""
    thumb = C.FINGERS.index("thumb")
    fingers_touching = [f for f in start.grasp.touching if f not in (thumb, PALM)]
    if not fingers_touching:
        return None
    rng.shuffle(fingers_touching)
    parts = []
    for finger in fingers_touching:
        lift = np.zeros(20)
        joints = slice(4 * finger, 4 * finger + 4)
        lift[joints] = -rng.uniform(*config.regrasp_lift) * start.grasp.flex_direction[joints]
        up, down = _steps(start, 0.15), _steps(start, 0.2)
        profile = np.concatenate(
            [
                min_jerk(_phase(up)),
                np.ones(_steps(start, rng.uniform(0.1, 0.25))),
                1.0 - min_jerk(_phase(down)),
            ]
        )
        parts.append(start.fingers + profile[:, None] * lift)
    fingers = np.concatenate(parts)
    positions, quats, _ = _constant(start, fingers.shape[0])
    return Segment("regrasp", positions, quats, fingers, config.max_slip)


def pivot(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment | None:
    """Loosens the grip while the wrist turns slowly, so the object turns in the hand, then
    tightens it again."""
    loose = start.grasp.grip(rng.uniform(*config.pivot_squeeze))
    release, regrip = _steps(start, 0.2), _steps(start, 0.25)
    loose_steps = _steps(start, rng.uniform(0.3, 0.6))
    settle = _steps(start, 0.2)
    blend = np.concatenate(
        [
            min_jerk(_phase(release)),
            np.ones(loose_steps),
            1.0 - min_jerk(_phase(regrip)),
            np.zeros(settle),
        ]
    )
    fingers = start.fingers + blend[:, None] * (loose - start.fingers)
    heading = rng.uniform(0.0, 2 * np.pi)
    axis = np.array([math.cos(heading), math.sin(heading), 0.0])
    turn = rng.uniform(0.2, 0.5) * rng.choice((-1.0, 1.0))
    angles = turn * min_jerk(np.arange(1, blend.size + 1) / (release + loose_steps))
    positions, quats = _rotate_about(start, axis, angles)
    if not _within_elevation(quats, config):
        return None
    # The object is meant to turn in the hand, which moves its centre relative to the palm.
    return Segment("pivot", positions, quats, fingers, 1.5 * config.max_slip)


def probe_segments(start: ProgramStart, config: ProgramConfig) -> list[Segment]:
    """The grasp probe: tip the object 1 rad about world x, then world y, and back each time."""
    segments = []
    for axis in np.eye(3)[:2]:
        for angle in (1.0, -1.0):
            segment = _rotation_segment("probe", start, axis, angle, 2.0, 0.2, True, config)
            if segment is not None:
                segments.append(segment)
                break
    return segments


ProgramFn = Callable[[ProgramStart, ProgramConfig, np.random.Generator], Segment | None]

PROGRAM_FUNCTIONS: dict[str, ProgramFn] = {
    "hold": hold,
    "translate": translate,
    "rotate": rotate,
    "tilt": tilt,
    "shake": shake,
    "regrasp": regrasp,
    "pivot": pivot,
}
"""The program behind each name of `PROGRAMS`."""


def _with_settle(segment: Segment, start: ProgramStart, config: ProgramConfig) -> Segment:
    """Appends `config.settle_time` of stillness at the segment's final targets."""
    steps = _steps(start, config.settle_time)
    return Segment(
        segment.name,
        np.concatenate([segment.root_pos, np.repeat(segment.root_pos[-1:], steps, axis=0)]),
        np.concatenate([segment.root_quat, np.repeat(segment.root_quat[-1:], steps, axis=0)]),
        np.concatenate([segment.fingers, np.repeat(segment.fingers[-1:], steps, axis=0)]),
        segment.max_slip,
        settle_steps=steps,
        max_settle_slip=config.max_settle_slip,
    )


def draw_segment(start: ProgramStart, config: ProgramConfig, rng: np.random.Generator) -> Segment:
    """Draws programs by `config.weights` until one fits its limits, and returns its targets."""
    weights = np.asarray(config.weights, dtype=np.float64)
    weights = weights / weights.sum()
    while True:
        name = PROGRAMS[int(rng.choice(len(PROGRAMS), p=weights))]
        segment = PROGRAM_FUNCTIONS[name](start, config, rng)
        if segment is not None:
            return _with_settle(segment, start, config)
