"""The tracker model of the synthetic benchmark: a documented, seeded corruption of ground truth.

`corrupt` turns a ground-truth `Sequence` (its pose fields are the truth) into what a kinematic
hand–object tracker such as that of Zhang et al. (2021) would report: the pose fields carry the
artefacts below, ``gt`` holds the untouched ground truth and ``valid`` marks the frames the tracker
lost. `strip_ground_truth` removes the ground truth for training files.

The artefacts, in the order they are applied (the fields of `TrackerConfig`):

1. ``push_in``: fingers pushed 1–4 mm into the object while they touch it (ground-truth contacts).
2. ``lift``: fingers lifted 2–8 mm off the object for short intervals while they touch it.
3. ``sliding``: the object slides along the hand (its pose in the hand-root frame drifts) while
   the ground truth holds it.
4. ``drift``: slowly varying AR(1) errors on every channel.
5. ``jitter``: white Gaussian errors on every channel.
6. ``lag``: a first-order low-pass on root and object poses; errors grow with speed.
7. ``dropout``: short runs of lost frames (``valid = False``), frozen or perturbed.

Contact-dependent artefacts come first because they need the ground-truth contacts; lag acts on
the noisy track like a tracker's temporal smoothing; dropouts come last, so a frozen frame repeats
the last reported pose. The channels are the root position (m), the root rotation (rad), the 20
finger angles (rad), the object position (m) and the object rotation (rad). Rotation errors are
rotation vectors r turned into quaternions and multiplied on the left, q' = exp(r) ⊗ q: r is in
the world frame.

Seeding: every artefact draws from its own stream, child k of ``numpy.random.SeedSequence(seed)``
for the k-th name of `ARTEFACTS`, so switching one artefact off, or changing its magnitudes,
leaves the random draws of every other artefact unchanged, and the same seed, ground truth and
configuration give identical arrays. Contact-dependent artefacts read the ground-truth contacts
once per frame from MuJoCo (`hoic.physics.contacts.hand_object_contacts` at the kinematic pose).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from hoic import constants as C
from hoic.data.sequence import GT_HAND_SCALE_KEY, HAND_SCALE_KEY, POSE_FIELDS, Sequence
from hoic.errors import ConfigError, SequenceError
from hoic.rotations import quat_from_axis_angle, quat_multiply, quat_to_matrix

if TYPE_CHECKING:
    from hoic.physics.contacts import Contacts
    from hoic.scene.build import Scene

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MODEL = "hoic.tracker/1"
"""Name and version of the corruption model, recorded in the output's ``meta``."""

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

_CHANNEL_WIDTHS = {name: 3 for name in CHANNELS} | {"fingers": C.NUM_FINGER_JOINTS}
_LOWER = np.array([C.HAND_JOINT_RANGES[j][0] for j in C.HAND_JOINTS])
_UPPER = np.array([C.HAND_JOINT_RANGES[j][1] for j in C.HAND_JOINTS])
_JOINTS_PER_FINGER = 4
_DAMPING = 0.005
"""Damping λ (m/rad) of the least-squares joint step; directions the finger cannot move along
(singular values of the Jacobian well below λ) are left alone."""


# ----------------------------------------------------------------------------------------------
# Configuration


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
    probability: float = 0.5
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
    """

    push_in: PushInConfig = field(default_factory=PushInConfig)
    lift: LiftConfig = field(default_factory=LiftConfig)
    sliding: SlidingConfig = field(default_factory=SlidingConfig)
    drift: DriftConfig = field(default_factory=DriftConfig)
    jitter: JitterConfig = field(default_factory=JitterConfig)
    lag: LagConfig = field(default_factory=LagConfig)
    dropout: DropoutConfig = field(default_factory=DropoutConfig)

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
        config: Any = self
        for path, value in changes.items():
            config = _replace_path(config, path.split("."), value, path)
        return config

    @property
    def enabled(self) -> tuple[str, ...]:
        """Names of the artefacts that are switched on, in the order of application."""
        return tuple(name for name in ARTEFACTS if getattr(self, name).enabled)

    def to_dict(self) -> dict[str, Any]:
        """Returns the settings as a JSON-ready nested dict (tuples become lists)."""
        return _jsonable(dataclasses.asdict(self))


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
    },
    "default": {},
    "heavy": {
        "push_in.depth": (0.002, 0.006),
        "push_in.probability": 0.8,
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
    },
}
"""Each preset as changes to `TrackerConfig()` (the ``default`` preset's values are the field
defaults). Retune a preset here; docs/benchmark.md lists the resulting numbers."""


def _check_artefact(name: str) -> None:
    if name not in ARTEFACTS:
        raise ConfigError(
            f"tracker artefact = {name!r} is unknown. Fix: use one of {', '.join(ARTEFACTS)}."
        )


def _replace_path(config: Any, parts: list[str], value: Any, path: str) -> Any:
    names = [f.name for f in dataclasses.fields(config)]
    if parts[0] not in names:
        raise ConfigError(
            f"tracker setting {path!r}: {type(config).__name__} has no field {parts[0]!r}. "
            f"Fix: use one of {', '.join(names)}."
        )
    current = getattr(config, parts[0])
    if len(parts) > 1:
        value = _replace_path(current, parts[1:], value, path)
    elif dataclasses.is_dataclass(current) and isinstance(value, Mapping):
        for name, item in value.items():
            current = _replace_path(current, [name], item, f"{path}.{name}")
        value = current
    return dataclasses.replace(config, **{parts[0]: value})


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


# ----------------------------------------------------------------------------------------------
# What was drawn


@dataclass(frozen=True)
class TrackerEvents:
    """The artefacts `corrupt_with_events` drew, per frame.

    Attributes:
        contact: Ground-truth contact per frame and finger (T, 5), `constants.FINGERS` order;
            all false when no contact-dependent artefact was enabled.
        push_depth: Push-in depth per frame and finger (T, 5), m (0 = none).
        lift_height: Lift height per frame and finger (T, 5), m (0 = none).
        slide_offset: Object offset in the hand-root frame (T, 3), m.
        slide_rotation: Object rotation vector in the hand-root frame (T, 3), rad.
        dropout: Lost frames (T,).
        frozen: Lost frames that repeat the last reported pose (T,); the others are perturbed.
    """

    contact: BoolArray
    push_depth: FloatArray
    lift_height: FloatArray
    slide_offset: FloatArray
    slide_rotation: FloatArray
    dropout: BoolArray
    frozen: BoolArray

    def summary(self) -> dict[str, int]:
        """Returns event counts: pushed and lifted finger intervals, slides, dropout runs."""
        return {
            "push_in_intervals": _count_runs(self.push_depth > 0),
            "lifts": _count_runs(self.lift_height > 0),
            "slides": _count_runs(np.any(self.slide_offset != 0.0, axis=1)),
            "dropout_runs": _count_runs(self.dropout),
            "dropout_frames": int(np.count_nonzero(self.dropout)),
        }


def _count_runs(mask: NDArray[np.bool_]) -> int:
    mask = mask.reshape(mask.shape[0], -1)
    starts = mask & ~np.vstack([np.zeros((1, mask.shape[1]), dtype=bool), mask[:-1]])
    return int(np.count_nonzero(starts))


# ----------------------------------------------------------------------------------------------
# Public functions


def corrupt(
    ground_truth: Sequence, config: TrackerConfig, seed: int, scene: Scene | None = None
) -> Sequence:
    """Returns what the tracker model reports for a ground-truth sequence.

    Args:
        ground_truth: The truth: its pose fields are taken as ground truth; it must have no
            ``gt`` of its own.
        config: The tracker model (e.g. ``TrackerConfig.preset("default")``).
        seed: Seed of the random draws (a non-negative integer).
        scene: A scene of the sequence's object, used (and its state overwritten) to read the
            ground-truth contacts; built with the default `SceneConfig` when None and a
            contact-dependent artefact is enabled (with the hand scale of
            ``meta["hand_scale"]`` when the ground truth records one). Contacts depend only on
            geometry, so the scene that generated the ground truth, or any scene with the same
            hand scale and object, gives the same result.

    Returns:
        The tracked sequence: corrupted pose fields with unit quaternions and finger angles
        inside their ranges, ``gt`` = the ground-truth pose fields, ``valid`` = false in dropped
        frames (and wherever the ground truth was invalid), camera fields kept, ``extras``
        dropped, and ``meta`` = the ground truth's plus ``"tracker"`` (model, preset name when
        the configuration equals one, enabled artefacts, settings, seed, event counts).

    Raises:
        SequenceError: The ground truth already carries ``gt`` fields.
        ConfigError: The configuration, the seed or the scene does not fit.
    """
    return corrupt_with_events(ground_truth, config, seed, scene)[0]


def corrupt_with_events(
    ground_truth: Sequence, config: TrackerConfig, seed: int, scene: Scene | None = None
) -> tuple[Sequence, TrackerEvents]:
    """Like `corrupt`, and also returns what was drawn (for tests and calibration)."""
    if not isinstance(config, TrackerConfig):
        raise ConfigError(
            f"config = {config!r}: expected a TrackerConfig. Fix: pass "
            'TrackerConfig.preset("default") or another TrackerConfig.'
        )
    if ground_truth.gt:
        raise SequenceError(
            "gt",
            f"the ground truth already has {', '.join('gt_' + k for k in ground_truth.gt)}",
            "pass the ground-truth sequence itself (pose fields = truth, no gt_* fields)",
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"seed = {seed!r}: expected an integer ≥ 0. Fix: pass e.g. seed=0.")
    children = np.random.SeedSequence(int(seed)).spawn(len(ARTEFACTS))
    streams = {
        name: np.random.default_rng(child) for name, child in zip(ARTEFACTS, children, strict=True)
    }
    gt = {name: np.array(getattr(ground_truth, name), dtype=np.float64) for name in POSE_FIELDS}
    num_frames, fps = ground_truth.num_frames, float(ground_truth.fps)
    pose = {name: value.copy() for name, value in gt.items()}
    events = _no_events(num_frames)

    needs_contacts = config.push_in.enabled or config.lift.enabled or config.sliding.enabled
    if needs_contacts:
        scene = _scene_for(ground_truth, scene)
        qpos = _frame_qpos(scene, gt)
        contacts = _ground_truth_contacts(scene, qpos)
        finger_any = _finger_contact(contacts, scene, C.SEGMENTS)
        events = dataclasses.replace(events, contact=finger_any)
        if config.push_in.enabled:
            finger_push = _finger_contact(contacts, scene, config.push_in.phalanges)
            push = _push_schedule(streams["push_in"], config.push_in, finger_push)
            events = dataclasses.replace(events, push_depth=push)
        if config.lift.enabled:
            lift = _lift_schedule(streams["lift"], config.lift, finger_any, fps)
            events = dataclasses.replace(events, lift_height=lift)
        if config.push_in.enabled or config.lift.enabled:
            pose["hand_joints"] = _move_fingers(
                scene, gt, qpos, contacts, events, config.push_in.phalanges
            )
        if config.sliding.enabled:
            offset, rotation = _slide_schedule(
                streams["sliding"], config.sliding, contacts, gt["hand_root_quat"], fps
            )
            events = dataclasses.replace(events, slide_offset=offset, slide_rotation=rotation)
            _apply_slides(pose, offset, rotation)
    if config.drift.enabled:
        errors = _ar1_errors(streams["drift"], config.drift, num_frames)
        _apply_errors(pose, errors, config.drift.object_follows_hand)
    if config.jitter.enabled:
        errors = _white_errors(streams["jitter"], config.jitter.std, num_frames)
        _apply_errors(pose, errors, config.jitter.object_follows_hand)
    if config.lag.enabled and config.lag.time_constant > 0.0:
        _apply_lag(pose, config.lag.time_constant, fps)
    if config.dropout.enabled:
        dropout, frozen = _dropout_schedule(streams["dropout"], config.dropout, num_frames, fps)
        events = dataclasses.replace(events, dropout=dropout, frozen=frozen)
        _apply_dropouts(streams["dropout"], config.dropout, pose, dropout, frozen)

    pose["hand_joints"] = np.clip(pose["hand_joints"], _LOWER, _UPPER)
    for name in ("hand_root_quat", "obj_quat"):
        # Renormalise where products have drifted; untouched rows keep their exact values.
        norms = np.linalg.norm(pose[name], axis=1, keepdims=True)
        pose[name] = np.where(np.abs(norms - 1.0) > 1e-12, pose[name] / norms, pose[name])
    valid = ground_truth.valid_mask & ~events.dropout
    meta = dict(ground_truth.meta)
    # The tracker fits hoic's own hand: the reported poses are for scale 1, the truth keeps its own.
    meta[GT_HAND_SCALE_KEY] = ground_truth.hand_scale
    meta.pop(HAND_SCALE_KEY, None)
    meta["tracker"] = {
        "model": MODEL,
        "preset": next((n for n in PRESETS if TrackerConfig.preset(n) == config), None),
        "enabled": list(config.enabled),
        "order": list(ARTEFACTS),
        "seed": int(seed),
        "settings": config.to_dict(),
        "events": events.summary(),
    }
    for value in (*pose.values(), *gt.values(), valid):
        value.flags.writeable = False
    tracked = dataclasses.replace(ground_truth, **pose, valid=valid, gt=gt, meta=meta, extras={})
    logger.debug("tracker: %d frames, events %s", num_frames, meta["tracker"]["events"])
    return tracked, events


def strip_ground_truth(sequence: Sequence) -> Sequence:
    """Returns the sequence without ``gt`` (for training files); ``meta`` notes the removal."""
    meta = dict(sequence.meta)
    if sequence.gt:
        meta["ground_truth_stripped"] = True
    return dataclasses.replace(sequence, gt={}, meta=meta)


def move_contact_points(
    scene: Scene,
    finger: str,
    bodies: ArrayLike,
    points_w: ArrayLike,
    displacements_w: ArrayLike,
    *,
    normal_only: bool = True,
    iterations: int = 1,
) -> FloatArray:
    """Returns the finger-angle change that moves points of a finger by given displacements.

    Damped Gauss–Newton on the translational Jacobians (`mujoco.mj_jac`) of the body-fixed
    points with respect to the finger's flexion hinges (all its hinges but the first, the
    abduction), with the angles kept inside their ranges. With `normal_only`, only the component
    of each point's motion along its displacement is matched (one row per point), so that the
    point may slide sideways: that is what sets a contact's depth, and a finger with several
    contacts can then meet all of them. The scene's kinematics must be current (after
    `mj_forward`, or `mj_kinematics` and `mj_comPos`); its ``qpos`` and kinematics are the same on
    return.

    Args:
        scene: The scene, posed.
        finger: A name from `constants.FINGERS`.
        bodies: Body id of each point's phalanx (K,).
        points_w: Points on those bodies (K, 3), world frame, m.
        displacements_w: Wanted displacement of each point (K, 3), world frame, m; e.g. a depth
            times the contact normal.
        normal_only: Match only the displacements' own directions (else all 3 components).
        iterations: Gauss–Newton steps. One step misses the wanted normal displacement by 5 %
            (median; mean 10 %) for 4–8 mm on a held banana, two by 3 % (mean 4 %); each
            further step re-evaluates the kinematics.

    Returns:
        Changes of the 20 finger angles (20,), rad, `constants.HAND_JOINTS` order; zero outside
        `finger`'s flexion hinges.

    Raises:
        ConfigError: The finger name is unknown.
    """
    if finger not in C.FINGERS:
        raise ConfigError(f"finger = {finger!r} is unknown. Fix: use one of {C.FINGERS}.")
    model, data, index = scene.model, scene.data, scene.index
    bodies = np.asarray(bodies, dtype=np.int64).reshape(-1)
    points_w = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
    wanted = np.asarray(displacements_w, dtype=np.float64).reshape(-1, 3)
    length = np.linalg.norm(wanted, axis=1)
    directions = wanted / np.maximum(length, 1e-300)[:, None]
    first = C.FINGERS.index(finger) * _JOINTS_PER_FINGER
    joints = np.arange(first + 1, first + _JOINTS_PER_FINGER)
    qpos_adr = index.finger_qpos[joints]
    dof_adr = index.hand_dofs[len(C.ROOT_JOINTS) + joints]
    start = data.qpos[qpos_adr].copy()
    if iterations > 1:
        rot = data.xmat[bodies].reshape(-1, 3, 3)
        local = np.einsum("kji,kj->ki", rot, points_w - data.xpos[bodies])
    jacp = np.zeros((3, model.nv))
    jac = np.zeros((len(bodies), 3, len(joints)))
    low, high = _LOWER[joints], _UPPER[joints]
    angles, current = start.copy(), points_w
    for iteration in range(iterations):
        for k, (body, point) in enumerate(zip(bodies, current, strict=True)):
            mujoco.mj_jac(model, data, jacp, None, point, int(body))
            jac[k] = jacp[:, dof_adr]
        moved = current - points_w
        if normal_only:
            rows = np.einsum("ki,kij->kj", directions, jac)
            residual = length - np.einsum("ki,ki->k", directions, moved)
        else:
            rows = jac.reshape(-1, len(joints))
            residual = (wanted - moved).reshape(-1)
        normal = rows.T @ rows + _DAMPING**2 * np.eye(len(joints))
        angles = np.clip(angles + np.linalg.solve(normal, rows.T @ residual), low, high)
        if iteration + 1 < iterations:
            data.qpos[qpos_adr] = angles
            _forward_kinematics(model, data)
            rot = data.xmat[bodies].reshape(-1, 3, 3)
            current = data.xpos[bodies] + np.einsum("kij,kj->ki", rot, local)
    if iterations > 1:
        data.qpos[qpos_adr] = start
        _forward_kinematics(model, data)
    delta = np.zeros(C.NUM_FINGER_JOINTS)
    delta[joints] = angles - start
    return delta


# ----------------------------------------------------------------------------------------------
# Ground-truth contacts


def _no_events(num_frames: int) -> TrackerEvents:
    fingers = len(C.FINGERS)
    return TrackerEvents(
        contact=np.zeros((num_frames, fingers), dtype=bool),
        push_depth=np.zeros((num_frames, fingers)),
        lift_height=np.zeros((num_frames, fingers)),
        slide_offset=np.zeros((num_frames, 3)),
        slide_rotation=np.zeros((num_frames, 3)),
        dropout=np.zeros(num_frames, dtype=bool),
        frozen=np.zeros(num_frames, dtype=bool),
    )


def _scene_for(ground_truth: Sequence, scene: Scene | None) -> Scene:
    """The given scene after checks, or one built for the ground truth's object and hand size."""
    scale = ground_truth.hand_scale
    if scene is None:
        from hoic.config import HandConfig, SceneConfig
        from hoic.scene.build import build_scene

        return build_scene(ground_truth.object, SceneConfig(hand=HandConfig(scale=scale)))
    if scene.object.name != ground_truth.object:
        raise ConfigError(
            f"scene object = {scene.object.name!r} but the sequence's object is "
            f"{ground_truth.object!r}. Fix: pass build_scene({ground_truth.object!r}, ...) "
            "or scene=None."
        )
    if abs(scene.config.hand.scale - scale) > 1e-9:
        raise ConfigError(
            f"scene hand scale = {scene.config.hand.scale:g} but the ground truth's "
            f"meta[{HAND_SCALE_KEY!r}] = {scale:g}. Fix: build the scene with "
            f"HandConfig(scale={scale:g}), or pass scene=None."
        )
    return scene


def _forward_kinematics(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Positions and the quantities `mj_jac` needs (`cdof`, `subtree_com`)."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def _frame_qpos(scene: Scene, gt: dict[str, FloatArray]) -> FloatArray:
    """The scene's full ``qpos`` in every ground-truth frame (T, nq), as `set_state` sets it."""
    from hoic.assets.hand import root_hinge_angles

    index = scene.index
    qpos = np.tile(scene.data.qpos, (gt["hand_root_pos"].shape[0], 1))
    hinges = root_hinge_angles(gt["hand_root_quat"])
    qpos[:, index.hand_qpos] = np.concatenate(
        [gt["hand_root_pos"], hinges, gt["hand_joints"]], axis=1
    )
    qpos[:, index.object_qpos[:3]] = gt["obj_pos"]
    quats = gt["obj_quat"]
    qpos[:, index.object_qpos[3:]] = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    return qpos


def _pose_frame(scene: Scene, qpos: FloatArray) -> None:
    """Puts the scene in one frame's pose and runs its kinematics (what `set_state`'s
    `mj_forward` computes for positions, without the dynamics)."""
    scene.data.qpos[:] = qpos
    _forward_kinematics(scene.model, scene.data)


def _ground_truth_contacts(scene: Scene, qpos: FloatArray) -> list[Contacts]:
    """The hand–object contacts of every ground-truth frame (one collision pass per frame)."""
    from hoic.physics.contacts import geom_roles, hand_object_contacts

    roles = geom_roles(scene)
    contacts = []
    for row in qpos:
        _pose_frame(scene, row)
        mujoco.mj_collision(scene.model, scene.data)
        contacts.append(hand_object_contacts(scene, velocity=False, roles=roles))
    return contacts


def _geom_segments(scene: Scene) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per geom of the model: finger index and segment index of hand phalanges, else −1."""
    finger = np.full(scene.model.ngeom, -1, dtype=np.int64)
    segment = np.full(scene.model.ngeom, -1, dtype=np.int64)
    phalanges = scene.index.hand_geoms[len(C.PALM_GEOMS) :]
    k = np.arange(len(phalanges))
    finger[phalanges] = k // len(C.SEGMENTS)
    segment[phalanges] = k % len(C.SEGMENTS)
    return finger, segment


def _finger_contact(
    contacts: list[Contacts], scene: Scene, phalanges: tuple[str, ...]
) -> BoolArray:
    """Whether each finger touches the object with one of `phalanges`, (T, 5)."""
    finger, segment = _geom_segments(scene)
    wanted = np.array([s in phalanges for s in C.SEGMENTS])
    out = np.zeros((len(contacts), len(C.FINGERS)), dtype=bool)
    counts = [c.count for c in contacts]
    if sum(counts):
        frames = np.repeat(np.arange(len(contacts)), counts)
        geoms = np.concatenate([c.hand_geom for c in contacts])
        f, s = finger[geoms], segment[geoms]
        keep = (f >= 0) & wanted[np.maximum(s, 0)]
        out[frames[keep], f[keep]] = True
    return out


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """Maximal runs [start, stop) of true values of a 1-D mask."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def _ramp(length: int, ramp_frames: int) -> FloatArray:
    """Trapezoid weights (length,): linear in over `ramp_frames`, 1, linear out."""
    k = np.arange(length)
    return np.clip(np.minimum(k + 1, length - k) / ramp_frames, 0.0, 1.0)


def _renewal(
    rng: np.random.Generator,
    start: int,
    stop: int,
    rate_per_frame: float,
    length: tuple[int, int],
) -> list[tuple[int, int]]:
    """Intervals [a, b) in [start, stop): exponential gaps of mean 1/rate, then a length drawn
    uniformly from `length` (cut at `stop`); consecutive intervals are at least one frame apart."""
    intervals: list[tuple[int, int]] = []
    if rate_per_frame <= 0.0:
        return intervals
    position = float(start)
    while True:
        position += rng.exponential(1.0 / rate_per_frame)
        begin = int(np.ceil(position))
        size = int(rng.integers(length[0], length[1] + 1))
        if begin >= stop:
            return intervals
        intervals.append((begin, min(begin + size, stop)))
        position = begin + size + 1.0


def _push_schedule(rng: np.random.Generator, cfg: PushInConfig, contact: BoolArray) -> FloatArray:
    depth = np.zeros(contact.shape)
    for f in range(contact.shape[1]):
        for start, stop in _runs(contact[:, f]):
            value, pushed = rng.uniform(*cfg.depth), rng.random() < cfg.probability
            if pushed:
                depth[start:stop, f] = value * _ramp(stop - start, cfg.ramp_frames)
    return depth


def _lift_schedule(
    rng: np.random.Generator, cfg: LiftConfig, contact: BoolArray, fps: float
) -> FloatArray:
    height = np.zeros(contact.shape)
    for f in range(contact.shape[1]):
        for start, stop in _runs(contact[:, f]):
            for a, b in _renewal(rng, start, stop, cfg.rate / fps, cfg.duration):
                height[a:b, f] = rng.uniform(*cfg.height) * _ramp(b - a, cfg.ramp_frames)
    return height


def _move_fingers(
    scene: Scene,
    gt: dict[str, FloatArray],
    qpos: FloatArray,
    contacts: list[Contacts],
    events: TrackerEvents,
    phalanges: tuple[str, ...],
) -> FloatArray:
    """Finger angles with push-ins and lifts applied (a lift replaces a push in its frames)."""
    finger_of, segment_of = _geom_segments(scene)
    wanted = np.array([s in phalanges for s in C.SEGMENTS])
    body_of = scene.model.geom_bodyid
    joints = gt["hand_joints"].copy()
    lifted = events.lift_height > 0.0
    signed = np.where(lifted, -events.lift_height, events.push_depth)
    for t in np.flatnonzero(np.any(signed != 0.0, axis=1)):
        _pose_frame(scene, qpos[t])
        c = contacts[t]
        for f in np.flatnonzero(signed[t] != 0.0):
            on_finger = finger_of[c.hand_geom] == f
            if not lifted[t, f]:
                on_finger &= wanted[np.maximum(segment_of[c.hand_geom], 0)]
            if not on_finger.any():
                continue
            joints[t] += move_contact_points(
                scene,
                C.FINGERS[f],
                body_of[c.hand_geom[on_finger]],
                c.pos_w[on_finger],
                signed[t, f] * c.normal_w[on_finger],
            )
    return np.clip(joints, _LOWER, _UPPER)


# ----------------------------------------------------------------------------------------------
# Sliding


def _smoothstep(x: FloatArray) -> FloatArray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _unit(rng: np.random.Generator) -> FloatArray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _slide_schedule(
    rng: np.random.Generator,
    cfg: SlidingConfig,
    contacts: list[Contacts],
    root_quat: FloatArray,
    fps: float,
) -> tuple[FloatArray, FloatArray]:
    num_frames = len(contacts)
    offset, rotation = np.zeros((num_frames, 3)), np.zeros((num_frames, 3))
    held = np.array([c.count > 0 for c in contacts])
    position = 0.0
    rate_per_frame = cfg.rate / fps
    while rate_per_frame > 0.0:
        position += rng.exponential(1.0 / rate_per_frame)
        start = int(np.ceil(position))
        ramp, hold, back = (
            int(rng.integers(r[0], r[1] + 1))
            for r in (cfg.ramp_frames, cfg.hold_frames, cfg.return_frames)
        )
        distance, angle = rng.uniform(*cfg.distance), rng.uniform(*cfg.angle)
        direction, axis = _unit(rng), _unit(rng)
        if start >= num_frames:
            break
        position = start + ramp + hold + back + 1.0
        if not held[start]:
            continue
        # Tangential: perpendicular to the dominant axis of the contact normals (hand frame).
        normals_h = contacts[start].normal_w @ quat_to_matrix(root_quat[start])
        _, vectors = np.linalg.eigh(normals_h.T @ normals_h)
        principal = vectors[:, -1]
        direction = direction - (direction @ principal) * principal
        direction /= max(np.linalg.norm(direction), 1e-12)
        t = np.arange(num_frames) - start
        profile = _smoothstep((t + 1) / ramp) * (1.0 - _smoothstep((t - ramp - hold) / back))
        offset += profile[:, None] * distance * direction
        rotation += profile[:, None] * angle * axis
    return offset, rotation


def _apply_slides(
    pose: dict[str, FloatArray], offset_h: FloatArray, rotation_h: FloatArray
) -> None:
    rot = quat_to_matrix(pose["hand_root_quat"])
    pose["obj_pos"] = pose["obj_pos"] + np.einsum("tij,tj->ti", rot, offset_h)
    rotation_w = np.einsum("tij,tj->ti", rot, rotation_h)
    pose["obj_quat"] = quat_multiply(_quat_from_rotvec(rotation_w), pose["obj_quat"])


# ----------------------------------------------------------------------------------------------
# Drift, jitter, lag, dropouts


def _quat_from_rotvec(rotvec: ArrayLike) -> FloatArray:
    """Returns unit quaternions (..., 4) of rotation vectors (..., 3) (axis × angle, rad)."""
    rotvec = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(rotvec, axis=-1)
    safe = np.where(angle > 0.0, angle, 1.0)[..., None]
    axis = np.where(angle[..., None] > 0.0, rotvec / safe, np.array([1.0, 0.0, 0.0]))
    return quat_from_axis_angle(axis, angle)


def _draw_channels(rng: np.random.Generator, rows: int) -> dict[str, FloatArray]:
    """Standard normal draws for every channel, always all of them (stable streams)."""
    return {name: rng.standard_normal((rows, _CHANNEL_WIDTHS[name])) for name in CHANNELS}


def _white_errors(rng: np.random.Generator, std: ChannelStd, rows: int) -> dict[str, FloatArray]:
    draws = _draw_channels(rng, rows)
    return {name: getattr(std, name) * draws[name] for name in CHANNELS}


def _ar1_errors(rng: np.random.Generator, cfg: DriftConfig, rows: int) -> dict[str, FloatArray]:
    a = cfg.coefficient
    draws = _draw_channels(rng, rows + 1)
    errors = {}
    for name in CHANNELS:
        sigma = getattr(cfg.std, name)
        initial = sigma * draws[name][0]
        innovations = np.sqrt(1.0 - a * a) * sigma * draws[name][1:]
        # e_0 = a·e_{−1} + innovation with e_{−1} ~ N(0, σ²): stationary from the first frame.
        errors[name], _ = lfilter([1.0], [1.0, -a], innovations, axis=0, zi=(a * initial)[None])
    return errors


def _apply_errors(
    pose: dict[str, FloatArray], errors: dict[str, FloatArray], follow: float
) -> None:
    """Adds errors to a pose: positions add, rotations left-multiply (world frame). The object
    first moves rigidly with `follow` × the root's error, about the root position."""
    root = pose["hand_root_pos"]
    if follow > 0.0:
        coupled = _quat_from_rotvec(follow * errors["root_rotation"])
        lever = pose["obj_pos"] - root
        pose["obj_pos"] = (
            root
            + np.einsum("tij,tj->ti", quat_to_matrix(coupled), lever)
            + follow * errors["root_position"]
        )
        pose["obj_quat"] = quat_multiply(coupled, pose["obj_quat"])
    pose["hand_root_pos"] = root + errors["root_position"]
    pose["hand_root_quat"] = quat_multiply(
        _quat_from_rotvec(errors["root_rotation"]), pose["hand_root_quat"]
    )
    pose["hand_joints"] = pose["hand_joints"] + errors["fingers"]
    pose["obj_pos"] = pose["obj_pos"] + errors["object_position"]
    pose["obj_quat"] = quat_multiply(_quat_from_rotvec(errors["object_rotation"]), pose["obj_quat"])


def _low_pass(values: FloatArray, alpha: float) -> FloatArray:
    filtered, _ = lfilter([alpha], [1.0, alpha - 1.0], values, axis=0, zi=(1 - alpha) * values[:1])
    return filtered


def _apply_lag(pose: dict[str, FloatArray], time_constant: float, fps: float) -> None:
    alpha = 1.0 - np.exp(-1.0 / (fps * time_constant))
    for name in ("hand_root_pos", "obj_pos"):
        pose[name] = _low_pass(pose[name], alpha)
    for name in ("hand_root_quat", "obj_quat"):
        quats = pose[name]
        # Sign-continuous track, so that the component-wise average stays near the rotations.
        flips = np.sum(quats[1:] * quats[:-1], axis=1) < 0.0
        sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
        filtered = _low_pass(quats * sign[:, None], alpha) * sign[:, None]
        pose[name] = filtered / np.linalg.norm(filtered, axis=1, keepdims=True)


def _dropout_schedule(
    rng: np.random.Generator, cfg: DropoutConfig, num_frames: int, fps: float
) -> tuple[BoolArray, BoolArray]:
    dropout = np.zeros(num_frames, dtype=bool)
    frozen = np.zeros(num_frames, dtype=bool)
    for start, stop in _renewal(rng, 0, num_frames, cfg.rate / fps, cfg.length):
        freeze = rng.random() < cfg.freeze_probability
        start = max(start, 1)
        dropout[start:stop] = True
        frozen[start:stop] = freeze
    return dropout, frozen


def _apply_dropouts(
    rng: np.random.Generator,
    cfg: DropoutConfig,
    pose: dict[str, FloatArray],
    dropout: BoolArray,
    frozen: BoolArray,
) -> None:
    num_frames = dropout.shape[0]
    errors = _white_errors(rng, cfg.perturb_std, num_frames)
    perturbed = dropout & ~frozen
    masked = {name: np.where(perturbed[:, None], value, 0.0) for name, value in errors.items()}
    _apply_errors(pose, masked, 0.0)
    for start, stop in _runs(frozen):
        for name in POSE_FIELDS:
            pose[name][start:stop] = pose[name][start - 1]
