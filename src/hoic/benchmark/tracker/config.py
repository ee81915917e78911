"""The tracker model's configuration: one frozen dataclass per artefact, the presets, the names.

Every dataclass checks its values on construction and raises `ConfigError` with a fix.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hoic import constants as C
from hoic.config_io import with_overrides
from hoic.errors import ConfigError
from hoic.io_utils import json_safe

PRESETS: tuple[str, ...] = ("light", "default", "heavy")
"""Names accepted by `TrackerConfig.preset`."""

CHANNELS: tuple[str, ...] = (
    "root_position",
    "root_rotation",
    "fingers",
    "object_position",
    "object_rotation",
)
"""Noise channels, in the order their random draws are made."""


# ----------------------------------------------------------------------------------------------
# Validation


def _fail(owner: str, name: str, value: Any, expected: str) -> ConfigError:
    return ConfigError(f"{owner}.{name} = {value!r}: expected {expected}. Fix: set {name} so.")


def _is_number(value: Any) -> bool:
    real = isinstance(value, int | float | np.integer | np.floating)
    return real and not isinstance(value, bool) and bool(np.isfinite(value))


def _check_non_negative(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not _is_number(value) or value < 0.0:
            raise _fail(owner, name, value, "a finite number ≥ 0")


def _check_probability(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not _is_number(value) or not 0.0 <= value <= 1.0:
            raise _fail(owner, name, value, "a probability in [0, 1]")


def _check_count(owner: str, **values: int) -> None:
    for name, value in values.items():
        if not _is_number(value) or not float(value).is_integer() or value < 1:
            raise _fail(owner, name, value, "a whole number of frames ≥ 1")


def _check_range(owner: str, integer: bool = False, **values: tuple[float, float]) -> None:
    for name, value in values.items():
        ok = isinstance(value, tuple | list) and len(value) == 2
        ok = ok and all(_is_number(v) and v >= (1 if integer else 0) for v in value)
        ok = ok and value[0] <= value[1]
        if integer:
            ok = ok and all(float(v).is_integer() for v in value)
        if not ok:
            kind = "integers with 1" if integer else "numbers with 0"
            raise _fail(owner, name, value, f"(low, high) {kind} ≤ low ≤ high")


@dataclass(frozen=True)
class ChannelStd:
    """One standard deviation per noise channel.

    Attributes:
        root_position: Hand root position, per world axis (m).
        root_rotation: Hand root rotation, per component of the world rotation vector (rad).
        fingers: Each of the 20 finger angles (rad).
        object_position: Object position, per world axis (m).
        object_rotation: Object rotation, per component of the world rotation vector (rad).
    """

    root_position: float = 0.0
    root_rotation: float = 0.0
    fingers: float = 0.0
    object_position: float = 0.0
    object_rotation: float = 0.0

    def __post_init__(self) -> None:
        _check_non_negative("ChannelStd", **dataclasses.asdict(self))

    def scaled(self, factor: float) -> ChannelStd:
        """Returns every standard deviation multiplied by `factor`."""
        return ChannelStd(**{k: v * factor for k, v in dataclasses.asdict(self).items()})


@dataclass(frozen=True)
class PushInConfig:
    """Fingers pushed into the object while they touch it in the ground truth.

    For every interval of frames in which a finger touches the object with one of `phalanges`, a
    depth is drawn from `depth` (uniform); the finger's flexion joints then move its contact
    points that far along the contact normals into the object, ramped in and out linearly over
    `ramp_frames` at the interval's ends. Frames without ground-truth contact are never changed.

    Attributes:
        enabled: Whether the artefact is applied.
        depth: (low, high) push depth (m).
        probability: Chance that a contact interval is pushed at all.
        ramp_frames: Frames over which the depth ramps in and out (≥ 1; 1 = a step).
        phalanges: Segments whose contacts are pushed (names from `constants.SEGMENTS`).
    """

    enabled: bool = True
    depth: tuple[float, float] = (0.001, 0.004)
    probability: float = 0.8
    ramp_frames: int = 3
    phalanges: tuple[str, ...] = ("middle", "distal")

    def __post_init__(self) -> None:
        _check_range("PushInConfig", depth=self.depth)
        _check_probability("PushInConfig", probability=self.probability)
        _check_count("PushInConfig", ramp_frames=self.ramp_frames)
        unknown = [p for p in self.phalanges if p not in C.SEGMENTS]
        if unknown:
            raise _fail("PushInConfig", "phalanges", self.phalanges, f"names from {C.SEGMENTS}")


@dataclass(frozen=True)
class LiftConfig:
    """Contacts lost: fingers lifted off the object for short intervals.

    While a finger touches the object (any phalanx), lifts start at `rate` per second of contact
    (a renewal process: exponential gaps, then a lift of `duration` frames, cut at the end of the
    contact). A lift moves all the finger's contact points `height` (uniform per lift) out of the
    object along their normals, ramped over `ramp_frames`.

    Attributes:
        enabled: Whether the artefact is applied.
        rate: Lifts per second of contact, per finger (1/s).
        height: (low, high) lift height (m).
        duration: (low, high) length of a lift (frames).
        ramp_frames: Frames over which the height ramps in and out (≥ 1).
    """

    enabled: bool = True
    rate: float = 0.25
    height: tuple[float, float] = (0.002, 0.008)
    duration: tuple[int, int] = (5, 20)
    ramp_frames: int = 2

    def __post_init__(self) -> None:
        _check_non_negative("LiftConfig", rate=self.rate)
        _check_range("LiftConfig", height=self.height)
        _check_range("LiftConfig", integer=True, duration=self.duration)
        _check_count("LiftConfig", ramp_frames=self.ramp_frames)


@dataclass(frozen=True)
class SlidingConfig:
    """The object sliding along the hand although the ground truth holds it.

    Slides start at `rate` per second at frames with ground-truth contact. A slide moves the
    object, in the hand-root frame, by `distance` along a random direction tangential to the
    grasp (perpendicular to the dominant contact-normal axis) and turns it by `angle` about a
    random axis through its origin: it ramps in over `ramp_frames` (smoothstep), holds for
    `hold_frames` and returns over `return_frames`; a slow return looks like a tracker that
    recovers late. Overlapping offsets add up.

    Attributes:
        enabled: Whether the artefact is applied.
        rate: Slides per second (1/s).
        distance: (low, high) tangential displacement (m).
        angle: (low, high) rotation (rad).
        ramp_frames: (low, high) frames to slide out.
        hold_frames: (low, high) frames the offset holds.
        return_frames: (low, high) frames to slide back.
    """

    enabled: bool = True
    rate: float = 0.1
    distance: tuple[float, float] = (0.005, 0.015)
    angle: tuple[float, float] = (0.02, 0.08)
    ramp_frames: tuple[int, int] = (5, 15)
    hold_frames: tuple[int, int] = (10, 45)
    return_frames: tuple[int, int] = (5, 60)

    def __post_init__(self) -> None:
        _check_non_negative("SlidingConfig", rate=self.rate)
        _check_range("SlidingConfig", distance=self.distance, angle=self.angle)
        _check_range(
            "SlidingConfig",
            integer=True,
            ramp_frames=self.ramp_frames,
            hold_frames=self.hold_frames,
            return_frames=self.return_frames,
        )


@dataclass(frozen=True)
class DriftConfig:
    """Slowly varying errors: a stationary AR(1) process per channel component.

    e_t = a·e_{t−1} + sqrt(1 − a²)·σ·n_t with white n_t ~ N(0, 1) and e_0 ~ N(0, σ²), so every
    frame's error has standard deviation σ and consecutive frames correlate with a. The errors
    of the object can partly follow those of the hand: the fraction `object_follows_hand` of the
    root's error moves the object rigidly with the hand (about the root), so that a coupled
    error changes the world pose without changing the hand–object relation.

    Attributes:
        enabled: Whether the artefact is applied.
        coefficient: a, the lag-1 autocorrelation per frame (in [0, 1)).
        std: Stationary standard deviation σ per channel.
        object_follows_hand: Fraction (0–1) of the root's error applied to the object too.
    """

    enabled: bool = True
    coefficient: float = 0.95
    std: ChannelStd = field(
        default_factory=lambda: ChannelStd(
            root_position=0.0015,
            root_rotation=0.012,
            fingers=0.012,
            object_position=0.0008,
            object_rotation=0.01,
        )
    )
    object_follows_hand: float = 0.8

    def __post_init__(self) -> None:
        if not _is_number(self.coefficient) or not 0.0 <= self.coefficient < 1.0:
            raise _fail("DriftConfig", "coefficient", self.coefficient, "a number in [0, 1)")
        _check_probability("DriftConfig", object_follows_hand=self.object_follows_hand)


@dataclass(frozen=True)
class JitterConfig:
    """White Gaussian errors, independent per frame and channel component.

    Attributes:
        enabled: Whether the artefact is applied.
        std: Standard deviation per channel.
        object_follows_hand: Fraction (0–1) of the root's error applied to the object too (see
            `DriftConfig`).
    """

    enabled: bool = True
    std: ChannelStd = field(
        default_factory=lambda: ChannelStd(
            root_position=0.0008,
            root_rotation=0.004,
            fingers=0.005,
            object_position=0.0008,
            object_rotation=0.008,
        )
    )
    object_follows_hand: float = 0.5

    def __post_init__(self) -> None:
        _check_probability("JitterConfig", object_follows_hand=self.object_follows_hand)


@dataclass(frozen=True)
class LagConfig:
    """A tracker's temporal smoothing: the output trails fast motion.

    A causal first-order low-pass y_t = y_{t−1} + α (x_t − y_{t−1}), α = 1 − exp(−Δt/τ), on the
    root and object positions and (component-wise on sign-continuous quaternions, renormalised)
    rotations; y_0 = x_0. At constant velocity v the error settles at v·τ, so it is small where
    the motion is slow. Finger angles are not filtered.

    Attributes:
        enabled: Whether the artefact is applied.
        time_constant: τ (s); 0 switches the lag off.
    """

    enabled: bool = True
    time_constant: float = 0.04

    def __post_init__(self) -> None:
        _check_non_negative("LagConfig", time_constant=self.time_constant)


@dataclass(frozen=True)
class DropoutConfig:
    """Short runs of frames the tracker lost: ``valid = False`` there.

    Runs start at `rate` per second (a renewal process; runs never touch, and never include the
    first frame). Each run is, with probability `freeze_probability`, frozen at the last reported
    frame before it; otherwise every frame of it gets extra white noise of `perturb_std`.

    Attributes:
        enabled: Whether the artefact is applied.
        rate: Runs per second (1/s).
        length: (low, high) run length (frames).
        freeze_probability: Chance that a run is frozen rather than perturbed.
        perturb_std: Standard deviation per channel of the noise of perturbed runs.
    """

    enabled: bool = True
    rate: float = 0.1
    length: tuple[int, int] = (2, 10)
    freeze_probability: float = 0.5
    perturb_std: ChannelStd = field(
        default_factory=lambda: ChannelStd(
            root_position=0.01,
            root_rotation=0.05,
            fingers=0.1,
            object_position=0.01,
            object_rotation=0.1,
        )
    )

    def __post_init__(self) -> None:
        _check_non_negative("DropoutConfig", rate=self.rate)
        _check_range("DropoutConfig", integer=True, length=self.length)
        _check_probability("DropoutConfig", freeze_probability=self.freeze_probability)


@dataclass(frozen=True)
class HandSizeConfig:
    """The tracker's estimate of the hand's size, reported as ``meta["hand_scale"]``.

    A tracker fits the shape of its hand model along with the pose; the report is the true
    size (`Sequence.hand_scale` of the ground truth) times 1 + ε, ε ~ N(0, `std`²) clipped to
    ±3 `std`. The pose fields keep the true joint angles, so the size error moves the
    fingertips, by up to 3 `std` of the finger's length. Switched off, the true size is
    reported.

    Attributes:
        enabled: Whether the artefact is applied.
        std: Relative error of the reported size (-).
    """

    enabled: bool = True
    std: float = 0.01

    def __post_init__(self) -> None:
        _check_non_negative("HandSizeConfig", std=self.std)


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker model: one sub-configuration per artefact, in the order of application.

    ``TrackerConfig()`` is the ``default`` preset; `preset` gives the others, `without` switches
    artefacts off and `with_values` changes single magnitudes by dotted name.

    Attributes:
        push_in: Fingers pushed into the object during contact.
        lift: Fingers lifted off the object for short intervals during contact.
        sliding: The object sliding along the hand.
        drift: AR(1) errors per channel.
        jitter: White errors per channel.
        lag: Low-pass on root and object poses.
        dropout: Lost frames.
        hand_size: The reported hand size (last: its random stream was added after the
            others', whose draws it leaves unchanged; it touches no pose field).
    """

    push_in: PushInConfig = field(default_factory=PushInConfig)
    lift: LiftConfig = field(default_factory=LiftConfig)
    sliding: SlidingConfig = field(default_factory=SlidingConfig)
    drift: DriftConfig = field(default_factory=DriftConfig)
    jitter: JitterConfig = field(default_factory=JitterConfig)
    lag: LagConfig = field(default_factory=LagConfig)
    dropout: DropoutConfig = field(default_factory=DropoutConfig)
    hand_size: HandSizeConfig = field(default_factory=HandSizeConfig)

    @classmethod
    def preset(cls, name: str) -> TrackerConfig:
        """Returns a named preset: ``"light"``, ``"default"`` or ``"heavy"`` (see `PRESETS`).

        Raises:
            ConfigError: The name is not a preset.
        """
        if name not in PRESETS:
            raise ConfigError(
                f"tracker preset = {name!r} is unknown. Fix: use one of {', '.join(PRESETS)}."
            )
        return cls().with_values(_PRESET_CHANGES[name])

    def without(self, *artefacts: str) -> TrackerConfig:
        """Returns a copy with the named artefacts (field names, see `ARTEFACTS`) switched off.

        Raises:
            ConfigError: A name is not an artefact.
        """
        for name in artefacts:
            _check_artefact(name)
        return self.with_values({f"{name}.enabled": False for name in artefacts})

    def only(self, *artefacts: str) -> TrackerConfig:
        """Returns a copy with every artefact but the named ones switched off.

        Raises:
            ConfigError: A name is not an artefact.
        """
        for name in artefacts:
            _check_artefact(name)
        return self.without(*(name for name in ARTEFACTS if name not in artefacts))

    def with_values(self, changes: Mapping[str, Any]) -> TrackerConfig:
        """Returns a copy with values replaced by dotted name (``{"jitter.std.fingers": 0.02}``).

        A mapping given for a sub-configuration changes only the fields it names.

        Raises:
            ConfigError: A name does not exist, or a value is invalid.
        """
        return with_overrides(self, changes)

    @property
    def enabled(self) -> tuple[str, ...]:
        """Names of the artefacts that are switched on, in the order of application."""
        return tuple(name for name in ARTEFACTS if getattr(self, name).enabled)

    def to_dict(self) -> dict[str, Any]:
        """Returns the settings as a JSON-ready nested dict (tuples become lists)."""
        return json_safe(dataclasses.asdict(self))


ARTEFACTS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TrackerConfig))
"""The artefact names, in the order of application and of their random streams."""

_PRESET_CHANGES: dict[str, dict[str, Any]] = {
    "light": {
        "push_in.depth": (0.0005, 0.002),
        "lift.rate": 0.1,
        "lift.height": (0.001, 0.004),
        "lift.duration": (3, 10),
        "sliding.rate": 0.05,
        "sliding.distance": (0.002, 0.006),
        "sliding.angle": (0.01, 0.03),
        "drift.std": DriftConfig().std.scaled(0.5),
        "jitter.std": JitterConfig().std.scaled(0.5),
        "lag.time_constant": 0.02,
        "dropout.rate": 0.03,
        "dropout.length": (2, 5),
        "hand_size.std": 0.005,
    },
    "default": {},
    "heavy": {
        "push_in.depth": (0.002, 0.006),
        "push_in.probability": 0.9,
        "lift.rate": 0.5,
        "lift.height": (0.003, 0.012),
        "lift.duration": (5, 30),
        "sliding.rate": 0.2,
        "sliding.distance": (0.01, 0.025),
        "sliding.angle": (0.05, 0.15),
        "drift.std": DriftConfig().std.scaled(2.0),
        "jitter.std": JitterConfig().std.scaled(2.0),
        "lag.time_constant": 0.07,
        "dropout.rate": 0.3,
        "dropout.length": (3, 15),
        "hand_size.std": 0.02,
    },
}
"""Each preset as changes to `TrackerConfig()` (the ``default`` preset's values are the field
defaults). Retune a preset here; docs/benchmark.md lists the resulting numbers."""


def _check_artefact(name: str) -> None:
    if name not in ARTEFACTS:
        raise ConfigError(
            f"tracker artefact = {name!r} is unknown. Fix: use one of {', '.join(ARTEFACTS)}."
        )
