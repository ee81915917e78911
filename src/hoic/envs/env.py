"""`HOImitationEnv`: a Gymnasium environment in which a policy imitates kinematic hand–object
reference sequences in MuJoCo (HOIC, SIGGRAPH 2024). See docs/env.md."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from collections.abc import Sequence as SequenceOf
from dataclasses import replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.data.sequence import Sequence
from hoic.envs import kernels
from hoic.envs.action import action_size, lead_gains, pd_scales, wrench_scales
from hoic.envs.config import EnvConfig, RewardConfig
from hoic.envs.grip import GripProbe
from hoic.envs.kernel_inputs import (
    ActionSettings,
    ContactArrays,
    ModelArrays,
    QpWorkspace,
    SimArrays,
    StepBuffers,
    StepSettings,
    entry_point,
    type_key,
)
from hoic.envs.observation import observation_size
from hoic.envs.reference import Reference, build_reference
from hoic.envs.reward import pack_reward, physics_value, reward_values
from hoic.envs.termination import TERMINATION_REASONS, pack_termination
from hoic.errors import AssetError, ConfigError, SequenceError
from hoic.physics.audit import characteristic_length
from hoic.physics.contact_forces import TOTALS_SIZE
from hoic.physics.contacts import geom_roles
from hoic.physics.dual_problem import POINTS_PER_CONTACT
from hoic.physics.qp import DualSolver
from hoic.physics.surface_contact import NUM_EDGES, ContactModel
from hoic.scene.build import Scene, build_scene

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

_NAN_WARNINGS = np.array(
    [
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQACC,
    ],
    dtype=np.int64,
)
"""MuJoCo's own checks for NaN or exploding state (it resets the data when they fire)."""

_RESET_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
"""What a reset restores: time, positions, velocities, actuators, warm start and inputs."""

PROFILE_STAGES = ("contacts", "qp", "reward", "observation")
"""The stages of the compiled post-step (`kernels.post_step`), in order."""

_HOLD_STEPS = 5
"""Policy steps of a start's hold check (`EnvConfig.fit_object_start`)."""

_NO_RESIDUAL = ("residual_force", "residual_torque", "residual_score")
"""Record entries left out of `info` without compensation (there is no physics reward)."""


def _check_sequences(
    object_name: str,
    sequences: SequenceOf[Sequence],
    config: EnvConfig,
    hand_scale: float | None,
) -> float:
    """Validates the references and returns their common hand scale."""
    if isinstance(sequences, Sequence):
        sequences = [sequences]
    if len(sequences) == 0:
        if hand_scale is None:
            raise SequenceError(
                "sequences",
                "none given",
                "pass at least one reference sequence (or hand_scale for an env driven by follow)",
            )
        return float(hand_scale)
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
    if hand_scale is not None and abs(hand_scale - scales[0]) > 1e-9:
        raise SequenceError(
            "meta.hand_scale",
            f"is {scales[0]}, the env was given hand_scale = {hand_scale}",
            "leave hand_scale out when passing sequences",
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
        model: The scene model of another env of this object and config to share
            (`build_scene`'s `model`); envs stepped in turn in one process run faster on one.
        hand_scale: The hand's size for an env without `sequences`, which then runs only on
            references given to `follow` (refinement).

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
        *,
        model: mujoco.MjModel | None = None,
        hand_scale: float | None = None,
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
        hand_scale = _check_sequences(object_name, sequences, config, hand_scale)
        scene_config = replace(
            config.scene,
            timestep=config.timestep,
            hand=replace(config.scene.hand, scale=hand_scale),
        )
        self.scene: Scene = build_scene(object_name, scene_config, model)
        index = self.scene.index
        if not (
            np.array_equal(index.hand_qpos, np.arange(26))
            and np.array_equal(index.hand_dofs, np.arange(26))
            and np.array_equal(index.actuators, np.arange(26))
        ):
            raise AssetError("hand joints and actuators must come first; build with build_scene")
        self.references: tuple[Reference, ...] = tuple(
            build_reference(
                self.scene,
                seq,
                config.smoothing_window,
                config.smoothing_order,
                config.finger_smoothing_window,
                config.bridge_frames,
            )
            for seq in sequences
        )
        self._starts = np.cumsum([ref.num_frames - 1 for ref in self.references])
        model = self.scene.model
        weight = float(model.body_mass[index.object_body] * np.linalg.norm(model.opt.gravity))
        self._full_wrench_scale = wrench_scales(
            config.action, weight, characteristic_length(self.scene)
        )
        self._action = ActionSettings(
            target_offset=1 if config.action.lead_targets else 0,
            lead=lead_gains(config.action, config.scene.hand),
            grip=float(config.action.grip),
            pd_scale=pd_scales(config.action),
            wrench_scale=self._full_wrench_scale.copy(),
        )
        self._compensation_factor = 1.0
        self._obj = int(index.object_body)
        self._obj_qvel = slice(int(index.object_dofs[0]), int(index.object_dofs[0]) + 6)
        self._push_out = GripProbe(model, index) if config.push_out_start else None
        self._solver = DualSolver()
        self._workspace = QpWorkspace(*self._solver.workspace(0))
        if not config.action.compensation:
            self._physics_mode = kernels.PHYSICS_OFF
        elif config.contact_model is ContactModel.NONE:
            self._physics_mode = kernels.PHYSICS_COMPENSATION
        elif config.physics.uses_normal_force:
            self._physics_mode = kernels.PHYSICS_GROUNDED
        else:
            self._physics_mode = kernels.PHYSICS_QP
        self._settings = StepSettings(
            future=int(config.future_frames),
            bound=float(config.observation_bound),
            fps=float(config.policy_frequency),
            physics_mode=self._physics_mode,
            qp=self._solver.params(config.physics),
            reward=pack_reward(config.reward),
            thresholds=pack_termination(config.termination),
        )
        self._reward_config: RewardConfig = config.reward
        self.profile: dict[str, float] | None = None
        self._profile_turn = 0

        n_obs = observation_size(config.future_frames)
        bound = np.float32(config.observation_bound)
        self.observation_space = gym.spaces.Box(-bound, bound, shape=(n_obs,), dtype=np.float32)
        self.action_space = gym.spaces.Box(
            -1.0, 1.0, shape=(action_size(config.action),), dtype=np.float32
        )
        self._out = StepBuffers(
            obs=np.zeros(n_obs, dtype=np.float32),
            record=np.zeros(kernels.RECORD_SIZE),
            velocity_state=np.zeros(6),
            wrench=np.zeros(6),
            residual=np.zeros(6),
            contact_totals=np.zeros(TOTALS_SIZE),
            qp_wrench=np.zeros(6),
        )
        self._ref: Reference | None = self.references[0] if self.references else None
        self._sequence = 0
        self._t = 0
        self._done = True
        self.sim_failures: dict[str, int] = {"nan": 0, "warning": 0}
        self._bind_views()

    def _bind_views(self) -> None:
        """Caches the numpy views of the model and data arrays that every step reads (each
        attribute access of MuJoCo's bindings costs about a microsecond after a step)."""
        model, data, index = self.scene.model, self.scene.data, self.scene.index
        self._model_arrays = ModelArrays(
            roles=geom_roles(self.scene),
            geom_bodyid=model.geom_bodyid,
            body_rootid=model.body_rootid,
            bodies=np.concatenate([[index.palm_body], index.hand_bodies[1:]]).astype(np.int64),
            sites=index.fingertip_sites.astype(np.int64),
            obj_body=self._obj,
            obj_dof=self._obj_qvel.start,
            mass=float(model.body_mass[self._obj]),
            principal=np.array(model.body_inertia[self._obj]),
            gravity=np.array(model.opt.gravity),
            pyramidal=bool(model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL),
        )
        self._sim = SimArrays(
            data.qpos,
            data.qvel,
            data.xpos,
            data.xquat,
            data.xmat,
            data.xipos,
            data.ximat,
            data.site_xpos,
            data.cvel,
            data.subtree_com,
            data.warning.number,
            _NAN_WARNINGS,
        )
        self._kernels: tuple[Callable[..., Any], Callable[..., int]] | None = None
        self._reference_kind: tuple[Any, ...] | None = None
        self._ctrl = data.ctrl
        self._xfrc_row = data.xfrc_applied[self._obj]
        self._warnings = data.warning.number
        fresh = mujoco.MjData(model)
        self._reset_state = np.empty(mujoco.mj_stateSize(model, _RESET_STATE))
        mujoco.mj_getState(model, fresh, self._reset_state, _RESET_STATE)

    @property
    def reward_config(self) -> RewardConfig:
        """The reward constants in force (`set_curriculum_iteration` changes them)."""
        return self._reward_config

    @reward_config.setter
    def reward_config(self, config: RewardConfig) -> None:
        self._reward_config = config
        self._settings = self._settings._replace(reward=pack_reward(config))

    # ------------------------------------------------------------------ curriculum

    def set_curriculum_iteration(self, iteration: int, *, training: bool = True) -> RewardConfig:
        """Applies the curriculum (`EnvConfig.curriculum`: reward constants, the compensation
        wrench's scale and, in training, the termination thresholds) at training iteration
        `iteration` (≥ 0) and returns the reward constants now in force.

        The trainer calls it at the start of every update, on every env (e.g.
        ``vector_env.call("set_curriculum_iteration", i)``); until the first call the base
        `EnvConfig.reward` applies. Refinement passes ``training=False``: the termination then
        keeps its base thresholds (`EnvConfig.termination`).
        """
        config = self.config
        curriculum = config.curriculum
        self.reward_config = curriculum.reward_config(config.reward, iteration)
        self._compensation_factor = curriculum.compensation_factor(iteration)
        self._action = self._action._replace(
            wrench_scale=self._compensation_factor * self._full_wrench_scale
        )
        termination = config.termination
        if training:
            termination = curriculum.termination_config(termination, iteration)
        self._settings = self._settings._replace(thresholds=pack_termination(termination))
        return self.reward_config

    @property
    def compensation_factor(self) -> float:
        """The compensation curriculum's factor on the wrench scales now in force (0–1)."""
        return self._compensation_factor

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
        if not self.references:
            raise ConfigError("this env has no references of its own; start it with follow()")
        k, s = self._draw_start(options)
        return self._begin(self.references[k], k, s)

    def follow(
        self, reference: Reference, frame: int = 0
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Starts an episode at `frame` of a reference that is not one of `references` (the
        refiner's: `ReferenceBuilder.reference()` on this env's scene).

        Returns:
            The observation and ``{"sequence": -1, "frame": frame}``.

        Raises:
            ConfigError: `frame` is not a frame of `reference` before its last.
        """
        if not 0 <= frame <= reference.num_frames - 2:
            raise ConfigError(
                f"follow frame = {frame} is out of range; use 0..{reference.num_frames - 2}"
            )
        return self._begin(reference, -1, frame)

    def extend_reference(self, reference: Reference) -> None:
        """Continues the running episode on a longer version of its reference: the same frames
        so far and new ones after them (streaming refinement)."""
        if self._ref is not None and reference.num_frames < self._ref.num_frames:
            raise ConfigError(
                f"the new reference has {reference.num_frames} frames, fewer than the "
                f"{self._ref.num_frames} of the one it extends"
            )
        self._follow(reference)

    def _follow(self, reference: Reference) -> None:
        """Makes `reference` the one the kernels read, and resolves the kernels for its arrays'
        types where they differ from the last reference's (resolving costs about 1.4 ms, and a
        streamed reference is extended every push)."""
        self._ref = reference
        kind = type_key(reference)
        if self._kernels is not None and kind == self._reference_kind:
            return
        self._reference_kind = kind
        apply_action = entry_point(
            kernels.apply_action,
            np.zeros(self.action_space.shape),
            reference,
            0,
            self._action,
            self._ctrl,
            self._xfrc_row,
            self._out.wrench,
        )
        post_step = entry_point(
            kernels.post_step,
            self._out,
            self._sim,
            self._contacts(),
            self._model_arrays,
            reference,
            self._settings,
            self._workspace,
            0,
            kernels.ALL_STAGES,
        )
        self._kernels = apply_action, post_step

    @property
    def compensation_wrench(self) -> FloatArray:
        """The compensation force (N) and torque (N·m) of the last step, world frame, about the
        object's centre of mass (6,); zeros without compensation."""
        return self._out.wrench.copy()

    @property
    def residual_wrench(self) -> FloatArray:
        """The residual force (N) and torque (N·m) of the last step, world frame, about the
        object's centre of mass (6,): the part of the object's required wrench the contact
        model does not explain (the compensation itself with `ContactModel.NONE`; zeros without
        compensation, where no physics reward is computed)."""
        return self._out.residual.copy()

    @property
    def contact_wrench(self) -> FloatArray:
        """The simulated contacts' total force (N) and torque (N·m) on the object at the last
        substep (hand and table), world frame, about the centre of mass (6,)."""
        return self._out.contact_totals[:6].copy()

    def _begin(self, ref: Reference, k: int, s: int) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Puts hand and object on frame `s` of `ref` and observes."""
        if ref is not self._ref or self._kernels is None:
            self._follow(ref)
        out = self._out
        self._sequence, self._t, self._done = k, s, False
        out.wrench[:] = 0.0
        out.residual[:] = 0.0
        out.contact_totals[:] = 0.0
        model, data, index = self.scene.model, self.scene.data, self.scene.index
        # mj_resetData's effect on everything stepping reads, without clearing its whole arena
        mujoco.mj_setState(model, data, self._reset_state, _RESET_STATE)
        self._warnings[:] = 0
        data.qpos[:26] = ref.hand_qpos[s]
        data.qpos[index.object_qpos[:3]] = ref.obj_pos[s]
        data.qpos[index.object_qpos[3:]] = ref.obj_quat[s]
        data.qvel[:26] = ref.hand_qvel[s]
        data.qvel[self._obj_qvel] = ref.obj_qvel[s]
        mujoco.mj_kinematics(model, data)  # poses for the observation; mj_step does the rest
        if self._push_out is not None:
            config = self.config
            self._push_out.start(
                data,
                index.finger_qpos,
                close=config.close_start,
                fit_object=config.fit_object_start,
                nstep=_HOLD_STEPS * config.substeps,
            )
        data.ctrl[:26] = data.qpos[:26]
        body = self._obj
        out.velocity_state[:3], out.velocity_state[3:] = kernels.object_com_velocity(
            data.qvel[self._obj_qvel], data.xmat[body], data.xpos[body], data.xipos[body]
        )
        settings = self._settings
        kernels.observe(
            out.obs, self._sim, self._model_arrays, self._ref, s, settings.future,
            settings.bound,
        )  # fmt: skip
        return out.obs.copy(), {"sequence": k, "frame": s}

    def _contacts(self) -> ContactArrays:
        """The current contacts as the kernels read them."""
        data = self.scene.data
        contact = data.contact
        return ContactArrays(
            contact.geom,
            contact.frame,
            contact.pos,
            contact.dist,
            contact.efc_address,
            contact.dim,
            contact.friction,
            data.efc_force,
        )

    def _post_step(self, stages: int = kernels.ALL_STAGES) -> int:
        """Runs `kernels.post_step` on the current state against reference frame `_t`."""
        return self._kernels[1](
            self._out,
            self._sim,
            self._contacts(),
            self._model_arrays,
            self._ref,
            self._settings,
            self._workspace,
            self._t,
            stages,
        )

    def _finish_with_daqp(self) -> None:
        """Solves the dual that the compiled solver gave up on with DAQP and rewrites the
        residual and the reward terms of the record (rare: a degenerate active set). If DAQP
        fails too, the record keeps the kernel's answer: the required wrench is unexplained."""
        out, settings = self._out, self._settings
        record = out.record
        per_contact = int(settings.qp[POINTS_PER_CONTACT])
        rows = int(record[kernels.NUM_CONTACTS]) * per_contact * NUM_EDGES
        solved = self._solver.solve_assembled(out.qp_wrench, rows, settings.qp)
        if solved is None:
            return
        residual = solved[4]
        out.residual[:] = residual
        f_res, t_res = float(np.linalg.norm(residual[:3])), float(np.linalg.norm(residual[3:]))
        score = f_res + self._reward_config.w_torque * t_res
        record[kernels.RESIDUAL_FORCE] = f_res
        record[kernels.RESIDUAL_TORQUE] = t_res
        record[kernels.RESIDUAL_SCORE] = score
        record[kernels.QP_CODE] = kernels.QP_OPTIMAL
        errors = record[: kernels.NUM_ERRORS]
        r_phys = physics_value(score, settings.reward)
        reward_values(errors, r_phys, settings.reward, record, kernels.TERMS_AT)

    def _profiled_post_step(self) -> int:
        """`_post_step` with its stages timed into `profile`: before every step's real call
        (timed as ``post_step``), one stage-limited call (stages 1, 2, 3, 4 in turn, on a copy of
        the velocity state) runs on the caches the simulator left (``stages_s`` seconds and
        ``stages_s_calls`` calls; see `PROFILE_STAGES`)."""
        profile = self.profile
        assert profile is not None
        stages = self._profile_turn % kernels.ALL_STAGES + 1
        self._profile_turn += 1
        saved = self._out.velocity_state.copy()
        tic = time.perf_counter()
        self._post_step(stages)
        key = f"stages_{stages}"
        profile[key] = profile.get(key, 0.0) + time.perf_counter() - tic
        profile[key + "_calls"] = profile.get(key + "_calls", 0.0) + 1.0
        self._out.velocity_state[:] = saved
        tic = time.perf_counter()
        code = self._post_step()
        profile["post_step"] = profile.get("post_step", 0.0) + time.perf_counter() - tic
        return code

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
        obs, reward, terminated, truncated, reason, record = self.step_record(action)
        info: dict[str, Any] = {"sequence": self._sequence, "frame": self._t}
        if record is None:
            info.update(dict.fromkeys(("r_phys", "reward"), 0.0))
            info.update(sim_failure=reason, termination=reason)
            info["sim_failures"] = dict(self.sim_failures)
            return obs, reward, terminated, truncated, info
        info.update(zip(kernels.RECORD_NAMES, record.tolist(), strict=True))
        del info["termination_code"]
        qp_code = int(info.pop("qp_code"))
        if self._physics_mode != kernels.PHYSICS_OFF:
            info["qp_status"] = kernels.QP_OUTCOMES[qp_code]
        else:
            for name in _NO_RESIDUAL:
                del info[name]
        info["num_contacts"] = int(info["num_contacts"])
        info["compensation_factor"] = self._compensation_factor
        info.update(sim_failure=None, termination=reason, sim_failures=dict(self.sim_failures))
        return obs, reward, terminated, truncated, info

    @property
    def record_names(self) -> tuple[str, ...]:
        """The layout of `step_record`'s record (`kernels.RECORD_NAMES`; without compensation
        its residual entries are 0, and `step` leaves them out of `info`)."""
        return kernels.RECORD_NAMES

    def step_record(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float32], float, bool, bool, str | None, FloatArray | None]:
        """`step` without building its `info` dict, for loops that step many envs.

        Args:
            action: As for `step`.

        Returns:
            observation, reward, terminated, truncated, the termination reason (None, a name of
            `TERMINATION_REASONS`, or ``nan`` / ``warning`` for a simulation failure), and the
            step's record (`kernels.RECORD_NAMES`; a view that the next step overwrites; None
            after a simulation failure).

        Raises:
            ConfigError: The action has the wrong shape, or the episode is over (call reset).
        """
        if self._done:
            raise ConfigError("step() called on a finished episode; call reset() first")
        a = np.ascontiguousarray(action, dtype=np.float64).reshape(-1)  # the kernel reads C order
        if a.shape != self.action_space.shape:
            raise ConfigError(
                f"action has shape {a.shape}; the action space is {self.action_space.shape}"
            )
        model, data = self.scene.model, self.scene.data
        self._kernels[0](
            a, self._ref, self._t, self._action, self._ctrl, self._xfrc_row, self._out.wrench
        )
        profile = self.profile
        if profile is not None:
            tic = time.perf_counter()
        mujoco.mj_step(model, data, nstep=self.config.substeps)
        if profile is not None:
            profile["simulation"] = profile.get("simulation", 0.0) + time.perf_counter() - tic
        mujoco.mj_kinematics(model, data)
        self._t = t = self._t + 1
        code = self._post_step() if profile is None else self._profiled_post_step()
        while code == kernels.STEP_GROW:
            per_contact = int(self._settings.qp[POINTS_PER_CONTACT])
            self._workspace = QpWorkspace(
                *self._solver.workspace(int(data.ncon) * per_contact * NUM_EDGES)
            )
            code = self._post_step()
        if code in (kernels.STEP_NAN, kernels.STEP_WARNING):
            failure = "nan" if code == kernels.STEP_NAN else "warning"
            self.sim_failures[failure] += 1
            self._done = True
            logger.debug("simulation failure (%s) at frame %d", failure, t)
            return self._out.obs.copy(), 0.0, True, False, failure, None
        if code == kernels.STEP_DAQP:
            self._finish_with_daqp()
        record = self._out.record
        reason_index = int(record[kernels.TERMINATION_CODE])
        reason = TERMINATION_REASONS[reason_index] if reason_index >= 0 else None
        truncated = reason is None and t >= self._ref.num_frames - 1
        self._done = reason is not None or truncated
        return (
            self._out.obs.copy(),
            float(record[kernels.REWARD]),
            reason is not None,
            truncated,
            reason,
            record,
        )


__all__ = ["PROFILE_STAGES", "HOImitationEnv"]
