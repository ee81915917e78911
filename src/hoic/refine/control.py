"""The one control step of refinement, shared by the offline and the streaming refiner.

A `ControlLoop` runs an imitation env (`hoic.envs.HOImitationEnv`, no references of its own) on
a reference that the caller builds frame by frame (`hoic.envs.reference.ReferenceBuilder`):
`start` puts the simulation on the reference's first frame, and each `advance` applies the
policy's deterministic action (the mean), steps the simulator one policy step and returns the
refined frame. When the simulation loses the reference (the env's termination thresholds, or a
simulator failure) the loop puts it back on the reference at that frame and marks the frame, as
the authors' online system did.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from hoic.constants import JOINT_LOWER, JOINT_UPPER
from hoic.envs import EnvConfig, HOImitationEnv
from hoic.envs.reference import Reference
from hoic.errors import ConfigError
from hoic.policy import Policy
from hoic.policy.inference import normalize
from hoic.rotations import quat_normalize
from hoic.scene.build import Scene
from hoic.scene.state import HandObjectState, read_state

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
Actor = Callable[[NDArray[np.float32]], NDArray]
"""Maps an observation (O,) to an action in [−1, 1]."""


@dataclass(frozen=True)
class RefinedFrame:
    """One frame of a refined motion.

    Attributes:
        index: The frame's number in the sequence.
        state: Hand and object pose (the sequence format's fields).
        compensation: Compensation force (N) and torque (N·m) applied over the step that ended
            on this frame, world frame, about the object's centre of mass (6,).
        residual: The part of the object's required wrench the contact model does not explain
            at this frame, same frame and units (6,).
        contact: The simulated contacts' total force and torque on the object (hand and
            table) at the step's last substep, same frame and units (6,).
        num_contacts: Hand–object contacts.
        reset: The simulation lost the input here and was put back on it (the pose is then
            the input's, as the simulation restarts from it: with `EnvConfig.push_out_start`,
            its sunk fingers pushed out and, with `EnvConfig.close_start`, its lifted ones
            closed onto the object).
        bridged: How the input of this frame was found (`hoic.envs.bridge`): 0 the tracker's,
            1 a lost frame interpolated towards the next valid one, 2 a lost frame holding the
            last valid one.
    """

    index: int
    state: HandObjectState
    compensation: FloatArray
    residual: FloatArray
    contact: FloatArray
    num_contacts: int
    reset: bool
    bridged: int = 0


def check_stand_in(policy: Policy, object_name: str, as_object: str | None) -> str | None:
    """Checks an explicit request to refine an object with the policy of another: a scan or a
    copy of the policy's object under its own name (``as_object``, ``--as-object``).

    The object's own geometry (its mesh, mass and convex parts) is simulated; only the policy
    is the other object's.

    Args:
        policy: The policy.
        object_name: The refined object (the sequence's or the stream's).
        as_object: The object the policy is used as, which must be the policy's; None for none.

    Returns:
        ``as_object`` when the object is not the policy's and is refined with its policy; None
        when the object is the policy's (``as_object`` then changes nothing) or none is given.

    Raises:
        ConfigError: ``as_object`` is not the policy's object.
    """
    if as_object is None:
        return None
    if as_object != policy.object_name:
        raise ConfigError(
            f"as_object = {as_object!r}: the policy was trained for {policy.object_name!r}; "
            f"name the policy's object (--as-object {policy.object_name}) or use a policy of "
            f"{as_object!r}"
        )
    return None if object_name == policy.object_name else as_object


def stand_in_fix(object_name: str, policy_object: str) -> str:
    """The fix for an object that is not the policy's: its own policy, or the explicit stand-in."""
    return (
        f"use a policy of {object_name!r} (hoic policy info shows a policy's object), or, if "
        f"{object_name!r} is a scan or copy of {policy_object!r}, refine it with this policy "
        f"explicitly: --as-object {policy_object} (as_object={policy_object!r})"
    )


def warn_stand_in(object_name: str, policy_object: str) -> None:
    """Logs that an object is refined with the policy of another."""
    logger.warning(
        "refining %r with the policy trained for %r: its own geometry is simulated with a "
        "policy that never saw it; compare the result with its input (hoic evaluate)",
        object_name,
        policy_object,
    )


def policy_actor(policy: Policy) -> Actor:
    """The policy's deterministic action (its mean), through `hoic.policy.inference.NumpyMLP`."""
    mean = policy.mean_network.copy()
    mu = policy.normalizer_mean.astype(np.float32)
    sigma = policy.normalizer_std.astype(np.float32)
    clip = float(policy.meta["observation_clip"])

    def act(observation: NDArray[np.float32]) -> NDArray[np.float32]:
        return mean(normalize(observation[None], mu, sigma, clip))[0]

    return act


class ControlLoop:
    """Steps the simulation along a reference with a policy (or with none: PD tracking).

    Args:
        object_name: The object.
        env_config: The env configuration (a policy's `Policy.env_config`).
        hand_scale: The size of the hand of the input.
        actor: The action of an observation; None applies zero actions (the PD targets are the
            reference itself, and no compensation).
        model: A compiled scene model of this object and config to share.
        curriculum_iteration: Puts the env's curriculum (the compensation scale above all) in
            the state of this training iteration (a policy's `Policy.curriculum_iteration`);
            None keeps the configured base values.
    """

    def __init__(
        self,
        object_name: str,
        env_config: EnvConfig,
        hand_scale: float,
        actor: Actor | None,
        model: mujoco.MjModel | None = None,
        curriculum_iteration: int | None = None,
    ) -> None:
        self.env = HOImitationEnv(object_name, (), env_config, model=model, hand_scale=hand_scale)
        if curriculum_iteration is not None:
            self.env.set_curriculum_iteration(curriculum_iteration, training=False)
        self.actor = actor
        self._zero_action = np.zeros(self.env.action_space.shape, dtype=np.float32)
        self._observation: NDArray[np.float32] | None = None
        self._frame = -1
        self.resets = 0

    @property
    def scene(self) -> Scene:
        """The simulated scene."""
        return self.env.scene

    def start(self, reference: Reference) -> RefinedFrame:
        """Puts the simulation on the reference's first frame and returns that frame."""
        self._observation, _ = self.env.follow(reference, 0)
        self._frame = 0
        return self._frame_out(0, reference)

    def advance(self, reference: Reference) -> RefinedFrame:
        """Runs one policy step towards the next frame of `reference` (the reference `start`
        got, or a longer version of it) and returns that frame.

        Raises:
            ConfigError: Not started, or `reference` ends before the next frame.
        """
        if self._observation is None:
            raise ConfigError("advance() before start(); start the loop on a reference first")
        frame = self._frame + 1
        if frame >= reference.num_frames:
            raise ConfigError(
                f"the reference ends at frame {reference.num_frames - 1}; cannot refine "
                f"frame {frame}"
            )
        self.env.extend_reference(reference)
        action = self._zero_action if self.actor is None else self.actor(self._observation)
        observation, _, terminated, _, info = self.env.step(action)
        self._frame = frame
        self._observation = observation
        num_contacts = int(info.get("num_contacts", 0))
        if not terminated:
            return self._frame_out(num_contacts, reference)
        self.resets += 1  # back onto the input (the last frame has nothing left to follow)
        env = self.env
        wrenches = env.compensation_wrench, env.residual_wrench, env.contact_wrench
        if frame <= reference.num_frames - 2:
            self._observation, _ = env.follow(reference, frame)
            state = self._clipped_state()  # the input's pose as the simulation starts from it
        else:
            state = reference_state(reference, frame)
        bridged = int(reference.bridged[frame])
        return RefinedFrame(frame, state, *wrenches, num_contacts, reset=True, bridged=bridged)

    def _clipped_state(self) -> HandObjectState:
        state = read_state(self.env.scene)
        # MuJoCo's soft joint limits let a squeezing finger pass its range by ~0.01 rad; the
        # output, offline or streamed, stays within the ranges that a sequence file allows.
        joints = np.clip(state.hand_joints, JOINT_LOWER, JOINT_UPPER)
        return replace(state, hand_joints=joints)

    def _frame_out(self, num_contacts: int, reference: Reference) -> RefinedFrame:
        env = self.env
        return RefinedFrame(
            index=self._frame,
            state=self._clipped_state(),
            compensation=env.compensation_wrench,
            residual=env.residual_wrench,
            contact=env.contact_wrench,
            num_contacts=num_contacts,
            reset=False,
            bridged=int(reference.bridged[self._frame]),
        )


def reference_state(reference: Reference, frame: int) -> HandObjectState:
    """The reference's pose at `frame` (palm pose as `read_state` reports it)."""
    return HandObjectState(
        hand_root_pos=reference.root_pos[frame].copy(),
        hand_root_quat=quat_normalize(reference.body_quat[frame, 0]),
        hand_joints=reference.hand_qpos[frame, 6:].copy(),
        obj_pos=reference.obj_pos[frame].copy(),
        obj_quat=quat_normalize(reference.obj_quat[frame]),
    )
