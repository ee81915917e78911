"""`HOImitationEnv`: a Gymnasium environment in which a policy imitates kinematic hand–object
reference sequences in MuJoCo (HOIC, SIGGRAPH 2024). See docs/env.md."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence as SequenceOf
from dataclasses import replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.data.sequence import Sequence
from hoic.envs import kernels
from hoic.envs.action import action_size, pd_scales, wrench_scales
from hoic.envs.config import EnvConfig, RewardConfig
from hoic.envs.observation import observation_size
from hoic.envs.reference import Reference, build_reference
from hoic.envs.reward import physics_term, reward_terms
from hoic.envs.termination import check_termination
from hoic.errors import AssetError, ConfigError, SequenceError
from hoic.physics.contacts import Contacts, geom_roles
from hoic.physics.qp import DualSolver
from hoic.physics.surface_contact import TargetWrench
from hoic.scene.build import Scene, build_scene

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_NAN_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
"""MuJoCo's own checks for NaN or exploding state (it resets the data when they fire)."""

PROFILE_PHASES = ("simulation", "contacts", "qp", "observation", "reward")
"""Phases timed into `HOImitationEnv.profile` when it is a dict."""


def _check_sequences(object_name: str, sequences: SequenceOf[Sequence], config: EnvConfig) -> float:
    """Validates the references and returns their common hand scale."""
    if isinstance(sequences, Sequence):
        sequences = [sequences]
    if len(sequences) == 0:
        raise SequenceError("sequences", "none given", "pass at least one reference sequence")
    scales = []
    for k, seq in enumerate(sequences):
        if not isinstance(seq, Sequence):
            raise SequenceError(
                f"sequences[{k}]",
                f"is a {type(seq).__name__}",
                "pass hoic.data.Sequence objects (hoic.data.load_sequence)",
            )
        if seq.has_ground_truth:
            raise SequenceError(
                f"sequences[{k}].gt",
                f"carries ground truth ({', '.join(sorted(seq.gt))})",
                "train on kinematic tracking only: drop the gt_* fields (dataclasses.replace(seq, "
                "gt={})), or build a reference from them deliberately",
            )
        if seq.object != object_name:
            raise SequenceError(
                f"sequences[{k}].object",
                f"is {seq.object!r}, the env's object is {object_name!r}",
                "build one env per object",
            )
        if abs(seq.fps - config.policy_frequency) > 1e-6 * config.policy_frequency:
            raise SequenceError(
                f"sequences[{k}].fps",
                f"is {seq.fps} Hz, the policy runs at {config.policy_frequency} Hz",
                "resample the sequence or set EnvConfig.policy_frequency to its rate",
            )
        scales.append(seq.hand_scale)
    if max(scales) - min(scales) > 1e-9:
        raise SequenceError(
            "meta.hand_scale",
            f"differs between the references ({min(scales)} to {max(scales)})",
            "give one env references of one hand size (one env per tracked hand)",
        )
    return scales[0]


class HOImitationEnv(gym.Env):
    """Imitation of kinematic hand–object sequences by a PD-controlled hand and a compensation
    wrench on the object.

    An episode starts at a random frame of a random reference (every start frame of every
    reference equally likely, so longer references are drawn more often) with the hand and the
    object on the reference pose and finite-difference velocities, and runs to the end of that
    reference (truncation) unless the motion leaves it (termination). One step is
    `EnvConfig.substeps` simulator steps.

    Args:
        object_name: Built-in or imported object.
        sequences: Kinematic references (`hoic.sequence/1`, no ground truth) of that object, at
            `policy_frequency` fps, all with one hand scale.
        config: The env configuration; `EnvConfig()` if None.
        render_mode: Only None is supported (use `hoic.render` on `scene`).

    Attributes:
        scene: The simulated scene.
        references: The precomputed reference of each sequence.
        reward_config: The reward constants in force (the curriculum changes them).
        profile: None, or a dict that each step adds its phases' seconds to
            (`PROFILE_PHASES`); for benchmarks.

    Raises:
        SequenceError: A reference is invalid, carries ground truth, or the hand scales differ.
        ConfigError: Unsupported render mode.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
        object_name: str,
        sequences: SequenceOf[Sequence],
        config: EnvConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__()
        if render_mode is not None:
            raise ConfigError(
                f"render_mode = {render_mode!r} is not supported; use None and render "
                "env.unwrapped.scene with hoic.render"
            )
        self.config = config = config or EnvConfig()
        if isinstance(sequences, Sequence):
            sequences = [sequences]
        hand_scale = _check_sequences(object_name, sequences, config)
        scene_config = replace(
            config.scene,
            timestep=config.timestep,
            hand=replace(config.scene.hand, scale=hand_scale),
        )
        self.scene: Scene = build_scene(object_name, scene_config)
        index = self.scene.index
        if not (
            np.array_equal(index.hand_qpos, np.arange(26))
            and np.array_equal(index.hand_dofs, np.arange(26))
            and np.array_equal(index.actuators, np.arange(26))
        ):
            raise AssetError("hand joints and actuators must come first; build with build_scene")
        self.references: tuple[Reference, ...] = tuple(
            build_reference(self.scene, seq) for seq in sequences
        )
        self._starts = np.cumsum([ref.num_frames - 1 for ref in self.references])
        self.reward_config: RewardConfig = config.reward
        self.profile: dict[str, float] | None = None

        self._compensation = config.action.compensation
        self._pd_scale = pd_scales(config.action)
        self._wrench_scale = wrench_scales(config.action)
        self._bodies = np.concatenate([[index.palm_body], index.hand_bodies[1:]]).astype(np.int64)
        self._sites = index.fingertip_sites.astype(np.int64)
        self._obj = int(index.object_body)
        self._obj_qvel = slice(int(index.object_dofs[0]), int(index.object_dofs[0]) + 6)
        self._roles = geom_roles(self.scene)
        self._solver = DualSolver()
        self._fps = config.policy_frequency
        self._gravity = np.array(self.scene.model.opt.gravity)
        self._mass = float(self.scene.model.body_mass[self._obj])
        self._principal = np.array(self.scene.model.body_inertia[self._obj])

        n_obs = observation_size(config.future_frames)
        bound = np.float32(config.observation_bound)
        self.observation_space = gym.spaces.Box(-bound, bound, shape=(n_obs,), dtype=np.float32)
        self.action_space = gym.spaces.Box(
            -1.0, 1.0, shape=(action_size(config.action),), dtype=np.float32
        )
        self._obs = np.zeros(n_obs, dtype=np.float32)
        self._errors = np.zeros(kernels.NUM_ERRORS)
        self._ref: Reference = self.references[0]
        self._sequence = 0
        self._t = 0
        self._done = True
        self._com_vel = np.zeros(3)
        self._omega = np.zeros(3)
        self.sim_failures: dict[str, int] = {"nan": 0, "warning": 0}

    # ------------------------------------------------------------------ curriculum

    def set_curriculum_iteration(self, iteration: int) -> RewardConfig:
        """Applies the reward curriculum (`EnvConfig.curriculum`) at training iteration
        `iteration` (≥ 0) and returns the reward constants now in force.

        The trainer calls it at the start of every update, on every env (e.g.
        ``vector_env.call("set_curriculum_iteration", i)``); until the first call the base
        `EnvConfig.reward` applies.
        """
        self.reward_config = self.config.curriculum.reward_config(self.config.reward, iteration)
        return self.reward_config

    # ------------------------------------------------------------------ episodes

    def _draw_start(self, options: dict[str, Any] | None) -> tuple[int, int]:
        options = options or {}
        if "sequence" in options or "frame" in options:
            k = int(options.get("sequence", 0))
            if not 0 <= k < len(self.references):
                raise ConfigError(
                    f"reset option sequence = {k} is out of range; "
                    f"use 0..{len(self.references) - 1}"
                )
            last = self.references[k].num_frames - 2
            s = int(options.get("frame", 0))
            if not 0 <= s <= last:
                raise ConfigError(f"reset option frame = {s} is out of range; use 0..{last}")
            return k, s
        draw = int(self.np_random.integers(self._starts[-1]))
        k = int(np.searchsorted(self._starts, draw, side="right"))
        return k, draw - (int(self._starts[k - 1]) if k else 0)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Starts an episode.

        Args:
            seed: Seeds the env's random generator.
            options: Optional ``{"sequence": k, "frame": s}`` to start at frame s of reference k
                instead of a random start.

        Returns:
            The observation and ``{"sequence", "frame"}``.
        """
        super().reset(seed=seed)
        k, s = self._draw_start(options)
        ref = self._ref = self.references[k]
        self._sequence, self._t, self._done = k, s, False
        model, data, index = self.scene.model, self.scene.data, self.scene.index
        mujoco.mj_resetData(model, data)
        data.qpos[:26] = ref.hand_qpos[s]
        data.qpos[index.object_qpos[:3]] = ref.obj_pos[s]
        data.qpos[index.object_qpos[3:]] = ref.obj_quat[s]
        data.qvel[:26] = ref.hand_qvel[s]
        data.qvel[self._obj_qvel] = ref.object_qvel(s)
        data.ctrl[:26] = ref.hand_qpos[s]
        mujoco.mj_forward(model, data)
        self._com_vel, self._omega = self._object_velocity()
        self._observe()
        return self._obs.copy(), {"sequence": k, "frame": s}

    def _observe(self) -> None:
        ref, data = self._ref, self.scene.data
        kernels.observe(
            self._obs,
            data.qpos,
            data.qvel,
            data.xpos,
            data.xmat,
            data.site_xpos,
            self._bodies,
            self._sites,
            self._obj,
            data.qvel[self._obj_qvel],
            ref.hand_qpos,
            ref.root_pos,
            ref.root_rot,
            ref.points,
            ref.obj_pos,
            ref.obj_rot,
            self._t,
            self.config.future_frames,
            self.config.observation_bound,
        )

    def _tracking_errors(self) -> None:
        ref, data = self._ref, self.scene.data
        kernels.tracking_errors(
            self._errors,
            data.qpos[:26],
            data.qvel[:26],
            data.xpos,
            data.xquat,
            data.xmat,
            data.site_xpos,
            self._bodies,
            self._sites,
            self._obj,
            data.qvel[self._obj_qvel],
            ref.hand_qpos,
            ref.hand_qvel,
            ref.points,
            ref.body_quat,
            ref.obj_pos,
            ref.obj_quat,
            ref.obj_vel,
            ref.obj_omega,
            self._t,
        )

    def _failure(self) -> str | None:
        data = self.scene.data
        numbers = data.warning.number
        if numbers.any():
            nan = any(numbers[int(w)] for w in _NAN_WARNINGS)
            return "nan" if nan else "warning"
        if not kernels.all_finite(data.qpos, data.qvel):
            return "nan"
        return None

    def _contacts(self) -> Contacts:
        """The last substep's hand–object contacts (`hoic.physics.contacts` semantics)."""
        model, data = self.scene.model, self.scene.data
        ncon = int(data.ncon)
        if ncon == 0:
            return Contacts.empty()
        contact = data.contact
        return Contacts(
            *kernels.hand_object_contacts(
                contact.geom,
                contact.frame,
                contact.pos,
                contact.dist,
                self._roles,
                model.geom_bodyid,
                model.body_rootid,
                data.cvel,
                data.subtree_com,
            )
        )

    def _object_velocity(self) -> tuple[FloatArray, FloatArray]:
        data, body = self.scene.data, self._obj
        return kernels.object_com_velocity(
            data.qvel[self._obj_qvel], data.xmat[body], data.xpos[body], data.xipos[body]
        )

    def _physics(self, contacts: Contacts, wrench: FloatArray) -> tuple[float, dict[str, Any]]:
        """Returns r_phys and its info entries (one QP per step)."""
        vel, omega = self._object_velocity()
        data, body = self.scene.data, self._obj
        mean_omega = 0.5 * (omega + self._omega)
        force, torque = kernels.target_wrench(
            self._mass,
            self._principal,
            data.ximat[body],
            (vel - self._com_vel) * self._fps,
            mean_omega,
            (omega - self._omega) * self._fps,
            self._gravity,
        )
        target = TargetWrench(force, torque, data.xipos[body].copy(), self._mass)
        self._com_vel, self._omega = vel, omega
        result = self._solver.solve(
            contacts,
            target,
            self.config.physics,
            compensation_force=wrench[:3],
            compensation_torque=wrench[3:],
        )
        f_res, t_res = result.residual_force_norm, result.residual_torque_norm
        score = f_res + self.reward_config.w_torque * t_res
        info = {
            "residual_force": f_res,
            "residual_torque": t_res,
            "residual_score": score,
            "qp_status": result.status.value,
        }
        return physics_term(score, self.reward_config), info

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Advances one policy step (`substeps` simulator steps).

        Args:
            action: (32,) or, without compensation, (26,) values in [−1, 1] (clipped).

        Returns:
            observation, reward in [0, 1], terminated, truncated, info (every reward term, the
            tracking errors, the residual wrench, the termination reason and failure counts).

        Raises:
            ConfigError: The action has the wrong shape, or the episode is over (call reset).
        """
        if self._done:
            raise ConfigError("step() called on a finished episode; call reset() first")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ConfigError(
                f"action has shape {a.shape}; the action space is {self.action_space.shape}"
            )
        a = np.clip(a, -1.0, 1.0)
        profile = self.profile
        clock = time.perf_counter
        t0 = clock()
        model, data, ref, t = self.scene.model, self.scene.data, self._ref, self._t
        data.ctrl[:26] = ref.hand_qpos[t] + self._pd_scale * a[:26]
        if self._compensation:
            wrench = a[26:] * self._wrench_scale
            data.xfrc_applied[self._obj] = wrench
        mujoco.mj_step(model, data, nstep=self.config.substeps)
        t1 = clock()
        failure = self._failure()
        contacts = self._contacts()
        t2 = clock()
        mujoco.mj_kinematics(model, data)
        self._t = t = t + 1
        info: dict[str, Any] = {"sequence": self._sequence, "frame": t, "sim_failure": failure}
        if failure is not None:
            self.sim_failures[failure] += 1
            self._done = True
            logger.debug("simulation failure (%s) at frame %d", failure, t)
            info.update(dict.fromkeys(("r_phys", "reward"), 0.0))
            info.update(termination=failure, sim_failures=dict(self.sim_failures))
            return self._obs.copy(), 0.0, True, False, info
        if self._compensation:
            r_phys, phys_info = self._physics(contacts, wrench)
        else:
            r_phys, phys_info = 1.0, {}
        t3 = clock()
        self._tracking_errors()
        terms = reward_terms(self._errors, r_phys, self.reward_config)
        reason = check_termination(self._errors, self.config.termination)
        truncated = reason is None and t >= ref.num_frames - 1
        t4 = clock()
        self._observe()
        t5 = clock()
        if profile is not None:
            for name, dt in zip(
                PROFILE_PHASES, (t1 - t0, t2 - t1, t3 - t2, t5 - t4, t4 - t3), strict=True
            ):
                profile[name] = profile.get(name, 0.0) + dt
        info.update(terms)
        info.update(zip(kernels.ERROR_NAMES, self._errors.tolist(), strict=True))
        info.update(phys_info)
        info.update(
            num_contacts=contacts.count,
            termination=reason,
            sim_failures=dict(self.sim_failures),
        )
        self._done = reason is not None or truncated
        reward = terms["reward"]
        return self._obs.copy(), reward, reason is not None, truncated, info


__all__ = ["PROFILE_PHASES", "HOImitationEnv"]
