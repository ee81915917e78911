"""Configuration of the imitation environment: simulation rates, action, reward, termination and
the reward curriculum. Every class is a frozen dataclass; units are in the field docstrings."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

from hoic.config import SceneConfig
from hoic.errors import ConfigError
from hoic.physics.surface_contact import ContactModel, SurfaceContactConfig


def _require(ok: bool, owner: str, name: str, value: object, fix: str) -> None:
    if not ok:
        raise ConfigError(f"{owner}.{name} = {value!r} is invalid; {fix}")


class RewardForm(enum.Enum):
    """How the reward terms combine.

    Attributes:
        PAPER: r = r_hand · r_object · r_phys (paper Eq. 4–5), r_object from the object pose and
            velocity terms (Eq. 11).
        AUTHORS: r = r_hand · r_object with the physics reward an additive member of the object
            reward, r_object = (w_opos r_opos + w_orot r_orot + w_ovel r_ovel + w_phys r_phys) / Σw
            (the authors' code).
    """

    PAPER = "paper"
    AUTHORS = "authors"


@dataclass(frozen=True)
class ActionConfig:
    """The action: residual PD targets around the reference, and a compensation wrench.

    Attributes:
        root_position_scale: Root position residual per action unit (m).
        root_rotation_scale: Root hinge residual per action unit (rad).
        finger_range_factor: Finger residual per action unit as a multiple of half the joint's
            range (-); 1.2 as the authors.
        compensation: Whether the action carries a compensation force and torque (paper
            Fig. 5 ablation: off gives 26 action dimensions and r_phys ≡ 1).
        force_scale: Compensation force per action unit (N), world frame.
        torque_scale: Compensation torque per action unit (N·m), world frame.
        weight_units: Read `force_scale` in units of the object's weight m‖g‖ and
            `torque_scale` in units of m‖g‖·L (L: half the diagonal of its bounding box)
            instead of N and N·m. The authors' 2.5 N is 12 × the box's weight, so the
            exploration noise alone (σ = 0.1 unit) pushes the box with 1.9 × its weight
            (docs/physics_experiment.md).
        lead_targets: Put the PD targets around the next reference frame plus the damping lead
            (kd/kp)·q̇_ref instead of around the current frame. The servos' law
            kp(q̂ − q) − kd·q̇ trails a moving target by kd/kp · velocity (0.1 s with the
            authors' gains) and the current frame adds one more frame; with the lead, a zero
            residual tracks the reference. PD tracking of the first 10 s of the bundled box
            sequence trails the input's palm by 6.5 mm (mean) without the lead and 2.3 mm
            with it (docs/env.md). Off reproduces the authors' targets.
        grip: The grip prior (rad): each finger the reference puts on the object gets this
            much of its press-in joint direction added to its PD targets
            (`hoic.envs.grip`), so that a zero residual squeezes where the input shows
            contact. 0 is the authors' targets.
    """

    root_position_scale: float = 0.1
    root_rotation_scale: float = 0.3
    finger_range_factor: float = 1.2
    compensation: bool = True
    force_scale: float = 2.5
    torque_scale: float = 0.125
    weight_units: bool = False
    lead_targets: bool = False
    grip: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "grip",
            "root_position_scale",
            "root_rotation_scale",
            "finger_range_factor",
            "force_scale",
            "torque_scale",
        ):
            value = getattr(self, name)
            _require(math.isfinite(value) and value >= 0.0, "ActionConfig", name, value, "use ≥ 0")


@dataclass(frozen=True)
class RewardConfig:
    """Reward kernels exp(−k·error) and weights. Errors are means over components, as in the
    authors' code, so that their constants carry over (see docs/env.md).

    Attributes:
        form: How the terms combine.
        k_pose: Finger angles, per rad of mean absolute error.
        k_joint: Hand points (16 bodies, 5 fingertips), per m of mean distance.
        k_orient: Hand bodies, per rad of mean rotation angle (the authors' 3 on the half-angle
            distance).
        k_vel: Hand joint velocities, per unit of mean absolute error (m/s, rad/s).
        k_opos: Object position, per m.
        k_orot: Object rotation, per rad (the authors' 1 on the half-angle distance).
        k_ovel: Object linear and angular velocity (world frame), per unit of mean absolute error.
        k_phys: Physics reward, per N of ‖f_res‖ + w_torque ‖τ_res‖.
        w_torque: Weight of the residual torque in the physics reward (1/m).
        w_pose: Weight of the finger-angle term in r_hand.
        w_joint: Weight of the hand-point term.
        w_orient: Weight of the body-orientation term.
        w_vel: Weight of the velocity term.
        w_opose: Weight of the object pose term in the paper's r_object.
        w_ovel: Weight of the object velocity term (both forms).
        w_opos: Weight of the object position term (authors' form).
        w_orot: Weight of the object rotation term (authors' form).
        w_phys: Weight of the physics term inside r_object (authors' form).
        k_orel_pos: Object position in the palm frame, per m (hoic's term, both forms).
        k_orel_rot: Object rotation in the palm frame, per rad.
        w_orel: Weight of the object-in-hand term in r_object (0: the paper's and the
            authors' reward).
    """

    form: RewardForm = RewardForm.PAPER
    k_pose: float = 3.0
    k_joint: float = 6.0
    k_orient: float = 1.5
    k_vel: float = 0.05
    k_opos: float = 10.0
    k_orot: float = 0.5
    k_ovel: float = 0.05
    k_phys: float = 1.0
    w_torque: float = 100.0
    w_pose: float = 0.25
    w_joint: float = 0.45
    w_orient: float = 0.2
    w_vel: float = 0.1
    w_opose: float = 0.6
    w_ovel: float = 0.1
    w_opos: float = 0.2
    w_orot: float = 0.4
    w_phys: float = 0.5
    k_orel_pos: float = 100.0
    k_orel_rot: float = 3.0
    w_orel: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.form, RewardForm):
            raise ConfigError(f"RewardConfig.form = {self.form!r}; use a RewardForm member")
        for name, value in vars(self).items():
            if name == "form":
                continue
            _require(math.isfinite(value) and value >= 0.0, "RewardConfig", name, value, "use ≥ 0")
        hand = self.w_pose + self.w_joint + self.w_orient + self.w_vel
        _require(hand > 0.0, "RewardConfig", "w_pose + w_joint + w_orient + w_vel", hand, "> 0")
        obj = self.w_opose + self.w_ovel
        _require(obj > 0.0, "RewardConfig", "w_opose + w_ovel", obj, "use a positive sum")


@dataclass(frozen=True)
class Curriculum:
    """The authors' reward schedule over training iterations i (PPO updates), capped at `horizon`:

    - w_phys(i) = w_phys0 · exp(phys_rate · min(i, horizon)), k_phys likewise from k_phys0;
    - k_pose, k_joint, k_orient(i) = k0 · exp(−hand_rate · min(i, horizon)).

    The compensation curriculum scales the compensation wrench per action unit by a factor that
    is 1 up to iteration `compensation_start`, falls linearly to `compensation_floor` at
    `compensation_end` and stays there (no decay while `compensation_end` ≤
    `compensation_start`, the default). It works with either physics model.

    The termination schedule tightens the early-termination thresholds of training: each is
    multiplied by termination_factor^(min(i, termination_end) / termination_end), from 1 at
    i = 0 to `termination_factor` at `termination_end` (off while `termination_end` is 0, the
    default). A loose start lets the first policies see whole episodes; a tight end stops
    episodes that drift, so that late training is spent near the reference. Refinement keeps
    the base thresholds (`EnvConfig.termination`): there a termination puts the motion back on
    the input, and the policy should only be stopped when it has lost it.

    The trainer drives it with `HOImitationEnv.set_curriculum_iteration(i)`.

    Attributes:
        horizon: Iteration after which the reward values stay constant.
        phys_rate: Growth rate of the physics weight and sharpness (1/iteration).
        hand_rate: Decay rate of the hand kernels (1/iteration).
        w_phys0: Physics weight at i = 0 (authors' form only).
        k_phys0: Physics sharpness at i = 0 (1/N).
        k_pose0: Finger-angle kernel at i = 0 (1/rad).
        k_joint0: Hand-point kernel at i = 0 (1/m).
        k_orient0: Orientation kernel at i = 0 (1/rad; the authors' 3 on the half-angle distance).
        compensation_start: Iteration at which the compensation starts to decay.
        compensation_end: Iteration at which it reaches the floor.
        compensation_floor: Final factor on the compensation scales (0–1; 0 removes it).
        termination_end: Iteration at which the termination thresholds reach
            `termination_factor` (0: no termination schedule).
        termination_factor: Final factor on every termination threshold (0–1].
    """

    horizon: int = 3000
    phys_rate: float = 8e-4
    hand_rate: float = 5e-4
    w_phys0: float = 0.05
    k_phys0: float = 0.1
    k_pose0: float = 6.0
    k_joint0: float = 12.0
    k_orient0: float = 1.5
    compensation_start: int = 0
    compensation_end: int = 0
    compensation_floor: float = 1.0
    termination_end: int = 0
    termination_factor: float = 1.0

    def __post_init__(self) -> None:
        _require(self.horizon >= 0, "Curriculum", "horizon", self.horizon, "use ≥ 0")
        factor = self.termination_factor
        _require(
            math.isfinite(factor) and 0.0 < factor <= 1.0,
            "Curriculum",
            "termination_factor",
            factor,
            "use a factor in (0, 1]",
        )
        for name in ("compensation_start", "compensation_end", "termination_end"):
            value = getattr(self, name)
            _require(value >= 0, "Curriculum", name, value, "use an iteration ≥ 0")
        floor = self.compensation_floor
        _require(
            math.isfinite(floor) and 0.0 <= floor <= 1.0,
            "Curriculum",
            "compensation_floor",
            floor,
            "use a factor in [0, 1]",
        )

    def compensation_factor(self, iteration: int) -> float:
        """The factor (0–1) on the compensation wrench's scales at iteration `iteration`."""
        start, end = self.compensation_start, self.compensation_end
        if end <= start or iteration <= start:
            return 1.0
        progress = min(1.0, (iteration - start) / (end - start))
        return 1.0 + progress * (self.compensation_floor - 1.0)

    def termination_config(self, base: TerminationConfig, iteration: int) -> TerminationConfig:
        """Returns `base` with its thresholds scaled for training iteration `iteration`."""
        if self.termination_end <= 0:
            return base
        progress = min(1.0, max(0, iteration) / self.termination_end)
        factor = self.termination_factor**progress
        return replace(base, **{name: getattr(base, name) * factor for name in TERMINATION_CHECKS})

    def reward_config(self, base: RewardConfig, iteration: int) -> RewardConfig:
        """Returns `base` with the scheduled values of iteration `iteration` (≥ 0)."""
        if iteration < 0:
            raise ConfigError(f"curriculum iteration = {iteration} is invalid; use ≥ 0")
        i = min(int(iteration), self.horizon)
        grow, shrink = math.exp(self.phys_rate * i), math.exp(-self.hand_rate * i)
        return replace(
            base,
            w_phys=self.w_phys0 * grow,
            k_phys=self.k_phys0 * grow,
            k_pose=self.k_pose0 * shrink,
            k_joint=self.k_joint0 * shrink,
            k_orient=self.k_orient0 * shrink,
        )


@dataclass(frozen=True)
class TerminationConfig:
    """Early termination thresholds, checked against the reference after every step.

    Attributes:
        palm_position: Palm position error (m).
        palm_rotation: Palm rotation error (rad).
        hand_points: Mean error of the 21 hand points (m).
        object_position: Object position error (m).
        object_rotation: Object rotation error (rad).
        enabled: False turns early termination off (NaN and MuJoCo warnings still terminate).
    """

    palm_position: float = 0.1
    palm_rotation: float = 1.0
    hand_points: float = 0.1
    object_position: float = 0.1
    object_rotation: float = 1.0
    enabled: bool = True


TERMINATION_CHECKS = (
    "palm_position",
    "palm_rotation",
    "hand_points",
    "object_position",
    "object_rotation",
)
"""The `TerminationConfig` thresholds, in the order the env checks them."""


@dataclass(frozen=True)
class EnvConfig:
    """The imitation environment.

    Attributes:
        policy_frequency: Policy (and reference) rate (Hz); sequences must have this fps.
        substeps: Simulator steps per policy step; the timestep is 1/(policy_frequency·substeps).
        future_frames: N, the number of future reference frames in the observation.
        action: The action's scales and the compensation switch.
        reward: Reward constants (the base of the curriculum).
        curriculum: The reward schedule that `set_curriculum_iteration` applies.
        termination: Early termination thresholds.
        physics: The surface-contact model of the physics reward; its `model` is the contact
            ablation switch (surface, point, none).
        scene: The scene; its timestep and hand scale are replaced by the env.
        observation_bound: Observations are clipped to ± this (finite float32 always).
        push_out_start: Where an episode starts (or refinement puts the motion back on the
            input), first lift the fingers that the reference sinks deeper than a held
            grasp's into the object (`hoic.envs.grip.GripProbe.push_out`); off starts on the
            reference pose as it is, as the authors did.
        close_start: With `push_out_start` (alone it does nothing), also close the fingers
            that the reference puts near the object but off it onto its surface
            (`GripProbe.push_out`, ``close``): where the tracker lifted the fingers of a grasp,
            a start on its pose leaves the object in the air, and each restart drops it again
            within a few frames (docs/fidelity.md). On by default, so policies trained before
            it existed refine with it.
        fit_object_start: With `push_out_start`, where the start pose still drops the object
            (it moves ≥ 2 cm while the hand holds the pose for 5 policy steps, checked on a
            copy of the state: 1.3 ms per check), try the object translated onto the hand
            (≤ 12 mm, `GripProbe.start`) and keep it if it drops less: the tracker's object
            pose, not its hand, is what fails such starts (docs/fidelity.md). Starts that hold
            are unchanged. On by default, like `close_start`.
        smoothing_window: The reference is the input smoothed by a Savitzky–Golay filter over
            this many frames (odd; 1: the input as it is, the authors'), centred on each frame:
            the look-ahead takes out the tracker's jitter (`hoic.envs.reference`). A stream
            then waits `smoothing_window` // 2 more frames.
        smoothing_order: The filter's polynomial degree (< `smoothing_window`).
        finger_smoothing_window: The window of the finger angles alone (odd; None: the same
            as `smoothing_window`). A tracker's finger errors, not its root's, move the object
            in a grasp: each jitter or short lift of a finger shifts the object, which then
            stays where it was pushed (docs/fidelity.md). A stream waits half the larger
            window.
        bridge_frames: Frames the tracker lost (``valid`` false) are unknown: the reference
            holds the last valid frame over them and, over the last `bridge_frames` frames
            before the next valid one, moves on to it (linear in position and angle, along the
            shorter arc in rotation; `hoic.envs.bridge`); a simulation that loses the
            reference there is put back on the bridge. A stream waits this many more frames
            (the next valid frame must have arrived); 0 holds the last valid frame over every
            gap, None uses lost frames as they are (the authors').
    """

    policy_frequency: float = 30.0
    substeps: int = 15
    future_frames: int = 5
    action: ActionConfig = field(default_factory=ActionConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    curriculum: Curriculum = field(default_factory=Curriculum)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    physics: SurfaceContactConfig = field(default_factory=SurfaceContactConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    observation_bound: float = 1e4
    push_out_start: bool = False
    close_start: bool = True
    fit_object_start: bool = True
    smoothing_window: int = 1
    smoothing_order: int = 2
    finger_smoothing_window: int | None = None
    bridge_frames: int | None = 10

    def __post_init__(self) -> None:
        _require(
            math.isfinite(self.policy_frequency) and self.policy_frequency > 0,
            "EnvConfig",
            "policy_frequency",
            self.policy_frequency,
            "use a positive rate in Hz",
        )
        _require(self.substeps >= 1, "EnvConfig", "substeps", self.substeps, "use ≥ 1")
        _require(
            self.future_frames >= 1, "EnvConfig", "future_frames", self.future_frames, "use ≥ 1"
        )
        for name in ("smoothing_window", "finger_smoothing_window"):
            window = getattr(self, name)
            _require(
                window is None or (window >= 1 and window % 2 == 1),
                "EnvConfig",
                name,
                window,
                "use an odd number of frames (1: no smoothing)",
            )
        order, window = self.smoothing_order, min(self.smoothing_window, self.finger_window)
        _require(
            order >= 0 and (window == 1 or order < window),
            "EnvConfig",
            "smoothing_order",
            order,
            f"use a degree below the smoothing window = {window}",
        )
        _require(
            self.bridge_frames is None or self.bridge_frames >= 0,
            "EnvConfig",
            "bridge_frames",
            self.bridge_frames,
            "use ≥ 0 frames (0: hold the last valid frame; None: use lost frames as they are)",
        )
        _require(
            self.observation_bound > 0,
            "EnvConfig",
            "observation_bound",
            self.observation_bound,
            "use > 0",
        )

    @property
    def contact_model(self) -> ContactModel:
        """The contact ablation switch (`physics.model`)."""
        return self.physics.model

    @property
    def finger_window(self) -> int:
        """The smoothing window of the finger angles (frames)."""
        window = self.finger_smoothing_window
        return self.smoothing_window if window is None else window

    @property
    def smoothing_delay(self) -> int:
        """Frames after which a reference frame's smoothed pose is final (0 without smoothing)."""
        return max(self.smoothing_window, self.finger_window) // 2

    @property
    def input_delay(self) -> int:
        """Frames after which a reference frame is final: the smoothing's delay plus the
        frames a lost frame's bridge looks ahead."""
        return self.smoothing_delay + (self.bridge_frames or 0)

    @property
    def timestep(self) -> float:
        """Simulator timestep (s)."""
        return 1.0 / (self.policy_frequency * self.substeps)
