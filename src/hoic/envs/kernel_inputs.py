"""The named inputs of the env's compiled kernels (`hoic.envs.kernels`).

numba passes a NamedTuple into compiled code as a typed struct whose fields are read by name,
so the kernels take a handful of these instead of sixty positional arguments. The env builds
the ones that hold still once (`ModelArrays`, `SimArrays`, `StepBuffers`), `StepSettings` and
`ActionSettings` when the curriculum changes them, and `ContactArrays` every step (MuJoCo's
contact arrays are views of the current contacts); the reference an episode follows is one
too (`hoic.envs.reference.Reference`).

Typing a NamedTuple costs numba's dispatcher about 2 µs per call (its fast path knows plain
arrays and scalars only), so the env calls the kernels through `entry_point`: the compiled
function for one set of argument types, resolved once and called without dispatch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class ModelArrays(NamedTuple):
    """What the kernels read of the model and the scene's index (fixed per env).

    Attributes:
        roles: Per geom, its role in contacts (`hoic.physics.contacts.geom_roles`), (ngeom,).
        geom_bodyid: MuJoCo's ``model.geom_bodyid`` (ngeom,).
        body_rootid: MuJoCo's ``model.body_rootid`` (nbody,).
        bodies: The 16 hand bodies, palm first (16,).
        sites: The 5 fingertip sites (5,).
        obj_body: The object's body.
        obj_dof: The object's first free-joint DoF.
        mass: The object's mass (kg).
        principal: Its principal moments of inertia (3,), kg·m².
        gravity: The model's gravity (3,), m/s².
        pyramidal: Whether the model's friction cones are pyramidal.
    """

    roles: IntArray
    geom_bodyid: NDArray[np.int32]
    body_rootid: NDArray[np.int32]
    bodies: IntArray
    sites: IntArray
    obj_body: int
    obj_dof: int
    mass: float
    principal: FloatArray
    gravity: FloatArray
    pyramidal: bool


class SimArrays(NamedTuple):
    """Views of MuJoCo's data that the kernels read after a step (fixed per env: the views
    follow the data).

    Attributes:
        qpos, qvel, xpos, xquat, xmat, xipos, ximat, site_xpos, cvel, subtree_com: MuJoCo's
            arrays of the same names.
        warnings: ``data.warning.number`` (mjNWARNING,).
        nan_warnings: The warnings that mean a lost state (MuJoCo resets the data on them).
    """

    qpos: FloatArray
    qvel: FloatArray
    xpos: FloatArray
    xquat: FloatArray
    xmat: FloatArray
    xipos: FloatArray
    ximat: FloatArray
    site_xpos: FloatArray
    cvel: FloatArray
    subtree_com: FloatArray
    warnings: NDArray[np.int32]
    nan_warnings: IntArray


class ContactArrays(NamedTuple):
    """The current contacts (``data.contact`` fields of the same names) and ``data.efc_force``
    (rebuilt every step: their length is the contact count)."""

    geom: NDArray[np.int32]
    frame: FloatArray
    pos: FloatArray
    dist: FloatArray
    efc_address: NDArray[np.int32]
    dim: NDArray[np.int32]
    friction: FloatArray
    efc_force: FloatArray


class StepSettings(NamedTuple):
    """The constants of a post-step (change with the curriculum).

    Attributes:
        future: Future reference frames in the observation.
        bound: The observation's clipping bound.
        fps: The policy rate (Hz).
        physics_mode: One of `kernels.PHYSICS_*`.
        qp: The packed contact model (`hoic.physics.dual_problem.pack_params`).
        reward: The packed reward constants (`hoic.envs.reward.pack_reward`).
        thresholds: The termination thresholds (`hoic.envs.termination.pack_termination`).
    """

    future: int
    bound: float
    fps: float
    physics_mode: int
    qp: FloatArray
    reward: FloatArray
    thresholds: FloatArray


class ActionSettings(NamedTuple):
    """How `kernels.apply_action` turns an action into PD targets and a wrench.

    Attributes:
        target_offset: 1 to target the next reference frame, 0 the current one.
        lead: Per PD target, kd/kp (s) times the reference velocity added (26,).
        grip: The grip prior's press-in (rad per unit grip direction).
        pd_scale: The residual per action unit (26,), m or rad.
        wrench_scale: The compensation force and torque per action unit (6,), N and N·m.
    """

    target_offset: int
    lead: FloatArray
    grip: float
    pd_scale: FloatArray
    wrench_scale: FloatArray


class QpWorkspace(NamedTuple):
    """The buffers of the compiled QP assembly (`hoic.physics.qp.DualSolver.workspace`)."""

    columns: FloatArray
    lower: FloatArray
    points: FloatArray
    multipliers: FloatArray


class StepBuffers(NamedTuple):
    """The env's buffers that a post-step reads and writes (fixed per env).

    Attributes:
        obs: The observation (float32).
        record: `kernels.RECORD_NAMES` values.
        velocity_state: The object's centre-of-mass velocity and world angular velocity at the
            previous step (6,).
        wrench: The compensation wrench the action applied (6,), N and N·m, world.
        residual: The residual wrench (6,), world, about the centre of mass.
        contact_totals: The simulated contacts' forces on the object
            (`hoic.physics.contact_forces.TOTALS_SIZE`).
        qp_wrench: The scaled target wrench of the last QP assembly (6,).
    """

    obs: NDArray[np.float32]
    record: FloatArray
    velocity_state: FloatArray
    wrench: FloatArray
    residual: FloatArray
    contact_totals: FloatArray
    qp_wrench: FloatArray


def entry_point(kernel: numba.core.dispatcher.Dispatcher, *args: Any) -> Callable[..., Any]:
    """Returns `kernel` compiled (or loaded from numba's cache) for the types of `args`, as a
    function that takes arguments of those types without numba's dispatch.

    The arrays of a `ContactArrays` are typed with any layout (numba's ``A``): MuJoCo's
    contact fields are strided views, contiguous only while there is at most one contact, and
    the compiled code then reads them through their strides either way. Call it again when an
    argument's dtype, rank or layout may have changed: the function it returns does not check.
    """
    kinds = [numba.typeof(arg) for arg in args]
    for i, arg in enumerate(args):
        if isinstance(arg, ContactArrays):
            layouts = [kind.copy(layout="A") for kind in kinds[i].types]
            kinds[i] = numba.types.NamedTuple(layouts, ContactArrays)
    return kernel.compile(tuple(kinds))


def type_key(values: tuple[Any, ...]) -> tuple[Any, ...]:
    """What decides numba's types of a tuple of arrays and scalars (dtype, rank, layout,
    writability, alignment; the Python type of a scalar): equal keys, equal types, at a small
    part of ``numba.typeof``'s cost (a reference's key and check: about 60 µs, where
    ``numba.typeof`` took 440 µs and resolving the kernels 1.4 ms)."""
    return tuple(
        (v.dtype.str, v.ndim, v.flags.c_contiguous, v.flags.f_contiguous, v.flags.writeable,
         v.flags.aligned)
        if isinstance(v, np.ndarray)
        else type(v)
        for v in values
    )  # fmt: skip
