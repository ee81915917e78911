"""Keypoints → hoic's hand: the root pose and the 20 finger angles, by inverse kinematics on the
MuJoCo hand (mink), frame by frame with warm starts.

The IK model is the hand alone at the sequence's hand scale with a free joint at the palm (the
simulation's hand roots on three slides and three hinges, which are singular where the fingers
point straight up or down; the pose is stored as a position and a quaternion either way). Each
frame solves ``min Σ_k w_k ‖x_k(q) − p_k‖²`` over the keypoints k present (`KeypointTask`)
plus a small pull towards the previous frame's pose (mink's `PostureTask`, which keeps fingers
without keypoints where they were), within the joint limits (mink's `ConfigurationLimit`), by
damped Gauss–Newton steps solved as QPs with DAQP. The first frame, and any frame after a
frame that could not be fitted, starts with straight fingers from the palm pose that best
aligns the palm's rigid points (Kabsch), or, where fewer than three of them are given (wrist
and fingertips only), from the best of eight palm turns about the keypoints' principal axis.

`FingerFitter` fits the fingers alone, the palm placed at a given pose (a second pass of the
import, after the palm's orientation has been smoothed over time: `hoic.retarget.palm`).

`KeypointTask` is hoic's own mink task: one task for all keypoints, with one Jacobian call per
site, because 21 of mink's `FrameTask` (a full SE(3) error and Jacobian each) cost about
3× as much per iteration (`benchmarks/bench_retarget.py` prints both).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic import constants as C
from hoic.assets.hand import build_hand_spec
from hoic.config import HandConfig
from hoic.errors import ConfigError
from hoic.retarget.layouts import KeypointLayout
from hoic.rotations import matrix_to_quat, quat_normalize

FloatArray = NDArray[np.float64]

PALM_RIGID_POINTS: tuple[str, ...] = (
    "wrist",
    "palm_centre",
    *(f"{f}_metacarpal" for f in C.FINGERS[:4]),
    *(f"{f}_mcp" for f in C.FINGERS[:4]),
    "thumb_cmc",
)
"""The hand points fixed in the palm frame (the Kabsch start uses those a layout has)."""


@dataclass(frozen=True)
class IKConfig:
    """Settings of the per-frame inverse kinematics.

    Attributes:
        iterations: The most Gauss–Newton steps per frame.
        start_iterations: The most steps on a frame that starts from the palm alignment
            (straight fingers: far from the pose).
        refit_iterations: The most steps of a refit of the fingers after the palm moved by
            a degree or two (`FingerFitter`): one step, from the first fit's angles, fits the
            fingertips as well as ten.
        step_tolerance: Stop once a step moves no joint by more than this (rad or m).
        fit_tolerance: Stop a warm-started frame once a step brings the keypoints closer by
            less than this (m, mean distance): with noisy keypoints the weakly observed joints
            (a DIP whose tip is 1–2 cm away) creep on for many steps that change the fit by
            micrometres.
        damping: Levenberg–Marquardt damping of each step (mink's ``damping``); small against
            the finger joints' curvature (lever² ≈ 3e-4 m²/rad² for a DIP joint), which a
            larger damping slows to linear convergence.
        posture_cost: Weight of the pull towards the previous frame's pose, per rad (the
            keypoints weigh 1 per m).
        min_confidence: Keypoints with a confidence below this count as missing.
        solver: The QP solver (a `qpsolvers` name).
    """

    iterations: int = 10
    start_iterations: int = 50
    refit_iterations: int = 1
    step_tolerance: float = 1e-4
    fit_tolerance: float = 1e-5
    damping: float = 1e-6
    posture_cost: float = 1e-3
    min_confidence: float = 0.3
    solver: str = "daqp"

    def __post_init__(self) -> None:
        for name in ("iterations", "start_iterations", "refit_iterations"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} = {getattr(self, name)}; fix: use at least 1")
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ConfigError(f"min_confidence = {self.min_confidence}; fix: use 0–1")


class KeypointTask(mink.Task):
    """Positions of hand sites at target points: error x_k(q) − p_k stacked (3K,), weighted
    per keypoint (0 for a missing one)."""

    def __init__(self, model: mujoco.MjModel, sites: tuple[str, ...]) -> None:
        self._sites = np.array([model.site(name).id for name in sites], dtype=np.int64)
        k = len(sites)
        super().__init__(cost=np.ones(3 * k))
        self.targets = np.zeros((k, 3))
        self._jacobian = np.zeros((3 * k, model.nv))

    def set_targets(self, points: FloatArray, weights: FloatArray) -> None:
        """Sets the target points (K, 3), m, and their weights (K,) (0: missing)."""
        self.targets[:] = np.where(np.isfinite(points), points, 0.0)
        self.cost = np.repeat(weights, 3)

    def compute_error(self, configuration: mink.Configuration) -> FloatArray:
        return (configuration.data.site_xpos[self._sites] - self.targets).reshape(-1)

    def compute_jacobian(self, configuration: mink.Configuration) -> FloatArray:
        model, data = configuration.model, configuration.data
        for row, site in enumerate(self._sites):
            mujoco.mj_jacSite(model, data, self._jacobian[3 * row : 3 * row + 3], None, site)
        return self._jacobian


def ik_model(hand_scale: float) -> mujoco.MjModel:
    """The hand alone at `hand_scale`, its palm on a free joint, without actuators."""
    spec = build_hand_spec(HandConfig(scale=hand_scale))
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    for name in C.ROOT_JOINTS:
        spec.delete(spec.joint(name))
    spec.body(C.PALM_BODY).add_freejoint(name="palm_free")
    return spec.compile()


def finger_model(hand_scale: float) -> mujoco.MjModel:
    """The hand alone at `hand_scale` without root joints or actuators: the palm is fixed in
    the world where ``model.body_pos`` / ``body_quat`` of the palm put it, the 20 finger
    angles are the model's ``qpos``."""
    spec = build_hand_spec(HandConfig(scale=hand_scale))
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    for name in C.ROOT_JOINTS:
        spec.delete(spec.joint(name))
    return spec.compile()


def point_offsets(model: mujoco.MjModel, points: tuple[str, ...]) -> FloatArray:
    """Where hand points sit in the palm frame at the zero pose (P, 3), m."""
    data = mujoco.MjData(model)
    data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
    mujoco.mj_kinematics(model, data)
    return np.array([data.site(C.HAND_POINT_SITES[p]).xpos for p in points])


def kabsch(model_points: FloatArray, measured: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The rotation R (3, 3) and translation t (3,) that best map `model_points` onto
    `measured` (both (P, 3), P ≥ 3): measured ≈ R · model + t."""
    mean_a, mean_b = model_points.mean(axis=0), measured.mean(axis=0)
    h = (model_points - mean_a).T @ (measured - mean_b)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rotation, mean_b - rotation @ mean_a


@dataclass(frozen=True)
class FrameFit:
    """One frame's fit.

    Attributes:
        qpos: The IK model's joint positions (27,): palm position (m), palm quaternion (wxyz),
            20 finger angles (rad, `constants.HAND_JOINTS` order).
        residual: The mean distance of the fitted keypoints from their targets (m), NaN when
            no keypoint was present.
        iterations: The Gauss–Newton steps taken.
    """

    qpos: FloatArray
    residual: float
    iterations: int


class HandFitter:
    """Fits hoic's hand to one sequence's keypoints, frame by frame (warm-started).

    Args:
        layout: The keypoints' layout.
        hand_scale: The hand's size (`hoic.config.HandConfig.scale`).
        config: The IK settings.
    """

    def __init__(
        self, layout: KeypointLayout, hand_scale: float, config: IKConfig | None = None
    ) -> None:
        self.layout = layout
        self.config = config or IKConfig()
        self.model = ik_model(hand_scale)
        self.configuration = mink.Configuration(self.model)
        self._sites = np.array([self.model.site(name).id for name in layout.sites], dtype=np.int64)
        self._targets = np.zeros((layout.size, 3))
        self._task = KeypointTask(self.model, layout.sites)
        self._posture = mink.PostureTask(self.model, cost=self.config.posture_cost)
        self._limits = [mink.ConfigurationLimit(self.model)]
        self._palm_points = [p for p in PALM_RIGID_POINTS if p in layout.points]
        self._palm_keys = np.array([layout.points.index(p) for p in self._palm_points], int)
        self._palm_offsets = point_offsets(self.model, tuple(self._palm_points))
        self._started = False

    def reset(self) -> None:
        """Forgets the warm start: the next frame starts from the palm alignment."""
        self._started = False

    def fit(self, keypoints: FloatArray, confidence: FloatArray | None = None) -> FrameFit:
        """Fits one frame.

        Args:
            keypoints: (K, 3), m, world frame; NaN where missing.
            confidence: (K,) in [0, 1], or None (all 1).

        Returns:
            The fit; its residual is NaN (and the warm start dropped) when too few keypoints
            are present to place the hand.
        """
        present = np.isfinite(keypoints).all(axis=1)
        if confidence is not None:
            present &= np.asarray(confidence) >= self.config.min_confidence
        configuration = self.configuration
        if present.sum() < 3:
            self._started = False
            return FrameFit(configuration.q.copy(), float("nan"), 0)
        self._targets[:] = np.where(present[:, None], keypoints, 0.0)
        if self._started:
            self._posture.set_target(configuration.q)
            residual, steps = self._solve(present, [self._posture], self.config.iterations)
            return FrameFit(configuration.q.copy(), residual, steps)
        best: FrameFit | None = None
        for start in self._starts(keypoints, present):
            configuration.update(start)
            residual, steps = self._solve(present, [], self.config.start_iterations)
            if best is None or residual < best.residual:
                best = FrameFit(configuration.q.copy(), residual, steps)
        assert best is not None
        configuration.update(best.qpos)
        self._started = True
        return best

    def _solve(
        self, present: NDArray[np.bool_], others: list[mink.Task], limit: int
    ) -> tuple[float, int]:
        """Damped Gauss–Newton steps towards `_targets` from the current configuration;
        returns the mean keypoint distance (m) and the steps taken. A warm start (with the
        posture task among `others`) also stops once the fit stops improving; a start may
        crawl out of a bad pose and stops on its step size alone."""
        return gauss_newton(
            self.configuration,
            [*self._keypoint_tasks(present), *others],
            self._limits,
            self.config,
            limit,
            lambda: self._mean_error(present),
            stall=bool(others),
        )

    def _keypoint_tasks(self, present: NDArray[np.bool_]) -> list[mink.Task]:
        """The tasks that pull the sites to `_targets` (weight 0 where not `present`)."""
        self._task.set_targets(self._targets, present.astype(np.float64))
        return [self._task]

    def _mean_error(self, present: NDArray[np.bool_]) -> float:
        """The mean distance (m) of the present keypoints from their targets."""
        sites = self.configuration.data.site_xpos[self._sites]
        return float(np.linalg.norm((sites - self._targets)[present], axis=1).mean())

    def _starts(self, keypoints: FloatArray, present: NDArray[np.bool_]) -> list[FloatArray]:
        """Where a cold fit starts, fingers straight: the palm pose that aligns the palm's
        rigid keypoints (three or more present); else, the palm along the keypoints'
        principal axis, turned about it in `ROUGH_TURNS` steps (the best fit is kept)."""
        usable = present[self._palm_keys] if len(self._palm_keys) else np.zeros(0, bool)
        if usable.sum() >= 3:
            rotations = [kabsch(self._palm_offsets[usable], keypoints[self._palm_keys[usable]])]
        else:
            rotation, origin = _rough_palm(keypoints[present])
            turns = np.linspace(0.0, 2.0 * np.pi, ROUGH_TURNS, endpoint=False)
            rotations = [(rotation @ _turn_about_y(angle), origin) for angle in turns]
        starts = []
        for rotation, translation in rotations:
            q = self.model.qpos0.copy()
            q[:3] = translation
            q[3:7] = quat_normalize(matrix_to_quat(rotation))
            starts.append(q)
        return starts


class FingerFitter:
    """Fits the 20 finger angles to one frame's keypoints with the palm at a given pose
    (`finger_model`): the same keypoint and posture tasks and limits as `HandFitter`,
    warm-started from given angles.

    Args:
        layout: The keypoints' layout.
        hand_scale: The hand's size (`hoic.config.HandConfig.scale`).
        config: The IK settings (`refit_iterations` bounds the steps per frame).
    """

    def __init__(
        self, layout: KeypointLayout, hand_scale: float, config: IKConfig | None = None
    ) -> None:
        self.config = config or IKConfig()
        self.model = finger_model(hand_scale)
        self.configuration = mink.Configuration(self.model)
        self._palm = self.model.body(C.PALM_BODY).id
        self._sites = np.array([self.model.site(name).id for name in layout.sites], dtype=np.int64)
        self._targets = np.zeros((layout.size, 3))
        self._task = KeypointTask(self.model, layout.sites)
        self._posture = mink.PostureTask(self.model, cost=self.config.posture_cost)
        self._limits = [mink.ConfigurationLimit(self.model)]

    def fit(
        self,
        keypoints: FloatArray,
        palm_pos: FloatArray,
        palm_quat: FloatArray,
        start: FloatArray,
        confidence: FloatArray | None = None,
    ) -> FrameFit:
        """Fits one frame's fingers.

        Args:
            keypoints: (K, 3), m, world frame; NaN where missing.
            palm_pos: The palm's position (3,), m, world frame.
            palm_quat: The palm's orientation (4,), wxyz, world frame.
            start: The finger angles to start from and to stay near (20,), rad
                (`constants.HAND_JOINTS` order).
            confidence: (K,) in [0, 1], or None (all 1).

        Returns:
            The fit (its qpos: the palm pose given, then the fitted angles); residual NaN
            and `start` kept where fewer than three keypoints are present.
        """
        present = np.isfinite(keypoints).all(axis=1)
        if confidence is not None:
            present &= np.asarray(confidence) >= self.config.min_confidence
        self.model.body_pos[self._palm] = palm_pos
        self.model.body_quat[self._palm] = palm_quat
        self.configuration.update(start)
        residual, steps = float("nan"), 0
        if present.sum() >= 3:
            self._targets[:] = np.where(present[:, None], keypoints, 0.0)
            self._task.set_targets(self._targets, present.astype(np.float64))
            self._posture.set_target(start)
            residual, steps = gauss_newton(
                self.configuration,
                [self._task, self._posture],
                self._limits,
                self.config,
                self.config.refit_iterations,
                lambda: self._mean_error(present),
                stall=True,
            )
        qpos = np.concatenate([palm_pos, palm_quat, self.configuration.q])
        return FrameFit(qpos, residual, steps)

    def _mean_error(self, present: NDArray[np.bool_]) -> float:
        sites = self.configuration.data.site_xpos[self._sites]
        return float(np.linalg.norm((sites - self._targets)[present], axis=1).mean())


def gauss_newton(
    configuration: mink.Configuration,
    tasks: list[mink.Task],
    limits: list[mink.ConfigurationLimit],
    config: IKConfig,
    limit: int,
    error: Callable[[], float],
    stall: bool,
) -> tuple[float, int]:
    """Damped Gauss–Newton steps (mink QPs) on `configuration` until a step moves no joint by
    more than `config.step_tolerance`, at most `limit` steps, and with `stall` also once a step
    improves `error` (the mean keypoint distance, m) by less than `config.fit_tolerance`.
    Returns the final `error` and the steps taken."""
    steps, before = 0, error()
    after = before
    while steps < limit:
        steps += 1
        velocity = mink.solve_ik(
            configuration, tasks, 1.0, config.solver, damping=config.damping, limits=limits
        )
        configuration.integrate_inplace(velocity, 1.0)
        after = error()
        if np.abs(velocity).max() < config.step_tolerance:
            break
        if stall and before - after < config.fit_tolerance:
            break
        before = after
    return after, steps


ROUGH_TURNS = 8
"""Palm orientations tried about the fingers' axis when no three palm points pin the palm."""


def _turn_about_y(angle: float) -> FloatArray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rough_palm(points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A palm pose from keypoints without three palm points: the fingers (+y) along the points'
    principal axis, away from their first point (the wrist in every built-in layout)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre)
    y = vt[0] if vt[0] @ (centre - points[0]) >= 0 else -vt[0]
    x = vt[1] - (vt[1] @ y) * y
    x /= np.linalg.norm(x)
    rotation = np.stack([x, y, np.cross(x, y)], axis=1)
    return rotation, points[0]
