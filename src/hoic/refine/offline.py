"""Refinement of a whole sequence (offline), and the physics-only baseline on the same loop."""

from __future__ import annotations

from collections.abc import Sequence as SequenceOf
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from hoic.data.sequence import GT_HAND_SCALE_KEY, Sequence
from hoic.envs import EnvConfig
from hoic.envs.config import TerminationConfig
from hoic.envs.reference import build_reference
from hoic.errors import SequenceError
from hoic.policy import Policy
from hoic.refine.control import (
    Actor,
    ControlLoop,
    RefinedFrame,
    check_stand_in,
    policy_actor,
    stand_in_fix,
    warn_stand_in,
)


@dataclass(frozen=True)
class RefinedSequence:
    """A refined motion.

    Attributes:
        sequence: The `hoic.sequence/1` output: the simulated poses, the input's camera, and
            the per-frame extras (`hoic.data.sequence.EXTRA_WIDTHS`).
        reset_frames: Frames where the simulation lost the input and was put back on it.
    """

    sequence: Sequence
    reset_frames: NDArray[np.int64]

    @property
    def num_resets(self) -> int:
        """How often the simulation was put back on the input."""
        return int(self.reset_frames.shape[0])


def check_policy_input(
    policy: Policy, sequence: Sequence, as_object: str | None = None
) -> str | None:
    """Raises unless the policy can refine the sequence (object, rate).

    Args:
        policy: The policy.
        sequence: The kinematic input.
        as_object: Refine a sequence of another object (a scan of the policy's object under its
            own name) with the policy anyway; must name the policy's object.

    Returns:
        ``as_object`` where it takes effect (`hoic.refine.control.check_stand_in`), else None.

    Raises:
        SequenceError: The sequence is of another object (without ``as_object``) or rate.
        ConfigError: ``as_object`` is not the policy's object.
    """
    stand_in = check_stand_in(policy, sequence.object, as_object)
    if stand_in is None and sequence.object != policy.object_name:
        raise SequenceError(
            "object",
            f"is {sequence.object!r}, the policy was trained for {policy.object_name!r}",
            stand_in_fix(sequence.object, policy.object_name),
        )
    rate = policy.env_config.policy_frequency
    if abs(sequence.fps - rate) > 1e-6 * rate:
        raise SequenceError(
            "fps", f"is {sequence.fps} Hz, the policy runs at {rate} Hz", "resample the input"
        )
    return stand_in


def assemble_output(
    frames: SequenceOf[RefinedFrame], source: Sequence, method: dict[str, Any]
) -> RefinedSequence:
    """Builds the output file of refined frames (in order, one per input frame).

    Args:
        frames: The refined frames.
        source: The input (its rate, object, validity, camera and meta are carried over; its
            ground truth is not).
        method: What produced the frames, recorded in ``meta["refinement"]``.
    """
    states = [f.state for f in frames]
    # MuJoCo's joint limits are soft: the simulated fingers pass them by up to ~0.02 rad, which
    # the file format's ranges do not allow
    resets = np.array([f.reset for f in frames], dtype=bool)
    wrenches = np.array([f.compensation for f in frames]).reshape(-1, 6)
    residuals = np.array([f.residual for f in frames]).reshape(-1, 6)
    contacts = np.array([f.contact for f in frames]).reshape(-1, 6)
    meta = {k: v for k, v in source.meta.items() if k != GT_HAND_SCALE_KEY}
    meta["refinement"] = {
        **method,
        "resets": int(resets.sum()),
        "reset_frames": np.flatnonzero(resets).tolist(),
        "bridged": sum(f.bridged != 0 for f in frames),
    }
    sequence = Sequence(
        fps=source.fps,
        object=source.object,
        hand_root_pos=np.array([s.hand_root_pos for s in states]),
        hand_root_quat=np.array([s.hand_root_quat for s in states]),
        hand_joints=np.array([s.hand_joints for s in states]),
        obj_pos=np.array([s.obj_pos for s in states]),
        obj_quat=np.array([s.obj_quat for s in states]),
        valid=source.valid,
        camera_K=source.camera_K,
        camera_T_cw=source.camera_T_cw,
        image_size=source.image_size,
        meta=meta,
        extras={
            "compensation_force": wrenches[:, :3],
            "compensation_torque": wrenches[:, 3:],
            "residual_force": residuals[:, :3],
            "residual_torque": residuals[:, 3:],
            "contact_force": contacts[:, :3],
            "contact_torque": contacts[:, 3:],
            "num_contacts": np.array([f.num_contacts for f in frames], dtype=np.int64),
            "reset": resets.astype(np.int64),
            "bridged": np.array([f.bridged for f in frames], dtype=np.int64),
        },
    )
    return RefinedSequence(sequence, np.flatnonzero(resets).astype(np.int64))


def run_loop(loop: ControlLoop, sequence: Sequence, progress: bool = False) -> list[RefinedFrame]:
    """Runs a control loop over every frame of a sequence (the full reference from the start:
    the loop reads no frame beyond its look-ahead, so this equals streaming)."""
    config = loop.env.config
    reference = build_reference(
        loop.scene,
        sequence,
        config.smoothing_window,
        config.smoothing_order,
        config.finger_smoothing_window,
        config.bridge_frames,
    )  # as a stream builds it
    frames = [loop.start(reference)]
    for _ in tqdm(range(1, sequence.num_frames), disable=not progress, unit="frame"):
        frames.append(loop.advance(reference))
    return frames


def _checked_input(sequence: Sequence) -> Sequence:
    if sequence.num_frames < 2:
        raise SequenceError(
            "frames", f"{sequence.num_frames} frame(s)", "refine a sequence of at least 2 frames"
        )
    return sequence


def refine_sequence(
    policy: Policy,
    sequence: Sequence,
    *,
    progress: bool = False,
    actor: Actor | None = None,
    as_object: str | None = None,
) -> RefinedSequence:
    """Refines a kinematic sequence with a trained policy.

    Args:
        policy: The policy (`hoic.policy.Policy.load`), trained for the sequence's object.
        sequence: The kinematic input (ground truth, if present, is ignored).
        progress: Show a progress bar.
        actor: The action function (default: the policy's deterministic mean).
        as_object: Refine a sequence of another object with this policy anyway: the name of
            the policy's object (e.g. ``"box"`` for a scan of the box imported as
            ``"real_box"``). The sequence's own object is simulated; a warning is logged and
            the output's ``meta["refinement"]["as_object"]`` records it.

    Raises:
        SequenceError: The sequence is of another object (without ``as_object``) or rate, or
            too short.
        ConfigError: ``as_object`` is not the policy's object.
    """
    stand_in = check_policy_input(policy, _checked_input(sequence), as_object)
    if stand_in is not None:
        warn_stand_in(sequence.object, stand_in)
    loop = ControlLoop(
        sequence.object,
        policy.env_config,
        sequence.hand_scale,
        actor or policy_actor(policy),
        curriculum_iteration=policy.curriculum_iteration,
    )
    frames = run_loop(loop, sequence, progress)
    return assemble_output(frames, sequence, refinement_method(policy, stand_in))


def refinement_method(policy: Policy, as_object: str | None = None) -> dict[str, Any]:
    """What a refinement with `policy` records in ``meta["refinement"]`` (with the object it
    stood in for, if any)."""
    method: dict[str, Any] = {"method": "hoic", "policy": policy.meta.get("training", {})}
    if as_object is not None:
        method["as_object"] = as_object
    return method


def pd_tracking(
    sequence: Sequence, config: EnvConfig | None = None, *, progress: bool = False
) -> RefinedSequence:
    """Physics without learning: the hand's PD servos track the input, with no policy and no
    compensation, so the object moves only by its contacts (or falls). No early termination:
    the simulation is put back on the input only when the simulator fails.

    Args:
        sequence: The kinematic input.
        config: The env settings (rates, gains, contact model); compensation and termination
            are turned off.
        progress: Show a progress bar.
    """
    base = config or EnvConfig()
    config = replace(
        base,
        action=replace(base.action, compensation=False),
        termination=TerminationConfig(enabled=False),
    )
    loop = ControlLoop(sequence.object, config, _checked_input(sequence).hand_scale, None)
    frames = run_loop(loop, sequence, progress)
    return assemble_output(frames, sequence, {"method": "pd_only"})
