"""Compiled kernels of the env's hot path.

Small-array numpy calls cost about a microsecond each, and Python code that runs right after
the simulator finds its caches cold (measured: 3–4× its warm cost). So everything an env step
does after `mj_step` (contacts, the residual QP, tracking errors, reward, termination,
observation) is one compiled call, `post_step`; `apply_action` does the action before it. Both
use numba with `cache=True` (compiled once per machine) and take their inputs as the named
structures of `hoic.envs.kernel_inputs`. The layouts are documented in `hoic.envs.observation`,
`hoic.envs.reward` and `RECORD_NAMES` below.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hoic.envs import kernel_inputs as inputs
from hoic.envs import layout as L
from hoic.envs.layout import ERROR_NAMES, NUM_ERRORS
from hoic.envs.reference import Reference
from hoic.envs.reward import REWARD_TERMS, W_TORQUE, physics_value, reward_values
from hoic.envs.termination import first_exceeded
from hoic.physics.contact_forces import (
    OTHER_FORCE,
    OTHER_TORQUE,
    TOTAL_FORCE,
    object_contact_forces,
)
from hoic.physics.contacts import read_contacts
from hoic.physics.dual_active_set import EXIT_OK, assemble_and_solve
from hoic.physics.dual_problem import POINTS_PER_CONTACT
from hoic.physics.grounded import assemble_and_solve_grounded
from hoic.physics.surface_contact import NUM_EDGES

NUM_POINTS = 21
"""Hand points: 16 body origins (palm first) and 5 fingertip sites."""
NUM_BODIES = 16
NUM_FINGERS = 20
RECORD_NAMES = (
    *ERROR_NAMES,
    *REWARD_TERMS,
    "residual_force",
    "residual_torque",
    "residual_score",
    "num_contacts",
    "qp_code",
    "termination_code",
    "comp_share",
    "contact_support",
)
"""Layout of `post_step`'s record: the errors, the reward terms, ‖f_res‖ (N), ‖τ_res‖ (N·m),
‖f_res‖ + w_torque ‖τ_res‖ (N), the hand–object contact count, the residual's origin (index
of `QP_OUTCOMES`), the termination (index of `termination.TERMINATION_REASONS`, −1: none), the
compensation share ‖f_c‖/(m‖g‖) and the contact support (`contact_support`)."""
RECORD_SIZE = len(RECORD_NAMES)
TERMS_AT = NUM_ERRORS
"""Offset of the reward terms in the record (the errors come first)."""
# the record's slots, by name
REWARD = RECORD_NAMES.index("reward")
RESIDUAL_FORCE = RECORD_NAMES.index("residual_force")
RESIDUAL_TORQUE = RECORD_NAMES.index("residual_torque")
RESIDUAL_SCORE = RECORD_NAMES.index("residual_score")
NUM_CONTACTS = RECORD_NAMES.index("num_contacts")
QP_CODE = RECORD_NAMES.index("qp_code")
TERMINATION_CODE = RECORD_NAMES.index("termination_code")
COMP_SHARE = RECORD_NAMES.index("comp_share")
CONTACT_SUPPORT = RECORD_NAMES.index("contact_support")

QP_OUTCOMES = ("optimal", "no_contacts", "no_model", "invalid_input", "failed")
"""How the residual was obtained (`hoic.physics.qp.SolverStatus` values)."""
QP_OPTIMAL, QP_NO_CONTACTS, QP_NO_MODEL, QP_INVALID, QP_FAILED = range(5)

PHYSICS_OFF, PHYSICS_QP, PHYSICS_COMPENSATION, PHYSICS_GROUNDED = 0, 1, 2, 3
"""`post_step` physics modes: no compensation (r_phys = 1), the contact-model QP (the paper's),
no contact model (the residual is the whole compensation wrench), and the QP on the simulated
normal forces (`PhysicsModel.BOUNDED` or `GROUNDED`, which `qp_params` tells apart; the other
contacts' simulated wrench, the table's, is taken off the target as it is)."""

STEP_OK, STEP_NAN, STEP_WARNING, STEP_DAQP, STEP_GROW = range(5)
"""`post_step` results: done; the state is not finite; MuJoCo warned; the compiled QP solver
stopped (the caller solves the assembled dual with DAQP and recomputes the reward); the QP
buffers are too small (nothing was changed: grow them and call again)."""
ALL_STAGES = 4
"""`post_step` stages: 1 contacts, 2 residual, 3 errors, reward and termination, 4 observation."""


@numba.njit(cache=True, nogil=True)
def root_omega(qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """World angular velocity of the palm from the hinges R = Rz(yaw) Rx(pitch) Ry(roll)."""
    yaw, pitch = qpos[3], qpos[4]
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    dy, dp, dr = qvel[3], qvel[4], qvel[5]
    out[0] = cy * dp - sy * cp * dr
    out[1] = sy * dp + cy * cp * dr
    out[2] = dy + sp * dr


@numba.njit(cache=True, nogil=True)
def _rot6d_rel(ra: np.ndarray, rb: np.ndarray, out: np.ndarray, k: int) -> None:  # pragma: no cover
    """Writes the 6-D representation of raᵀ·rb (columns 0 and 1) at out[k:k+6]."""
    for c in range(2):
        for r in range(3):
            s = 0.0
            for m in range(3):
                s += ra[m, r] * rb[m, c]
            out[k + 3 * c + r] = s


@numba.njit(cache=True, nogil=True)
def _in_root(
    rot: np.ndarray, a: np.ndarray, b: np.ndarray, out: np.ndarray, k: int
) -> None:  # pragma: no cover
    """out[k:k+3] = rotᵀ (a − b): a world difference expressed in the root frame."""
    for r in range(3):
        s = 0.0
        for m in range(3):
            s += rot[m, r] * (a[m] - b[m])
        out[k + r] = s


@numba.njit(cache=True, nogil=True)
def observe(
    out: np.ndarray,
    sim: inputs.SimArrays,
    model: inputs.ModelArrays,
    ref: Reference,
    t: int,
    future: int,
    bound: float,
) -> None:  # pragma: no cover
    """Writes the observation (see `hoic.envs.observation`) into `out` (float32) against
    reference frame t."""
    qpos, qvel, xpos, xmat, site_xpos = sim.qpos, sim.qvel, sim.xpos, sim.xmat, sim.site_xpos
    bodies, sites, obj_body = model.bodies, model.sites, model.obj_body
    obj_qvel = qvel[model.obj_dof : model.obj_dof + 6]
    palm = bodies[0]
    p = xpos[palm]
    rot = xmat[palm].reshape(3, 3)
    pts = np.empty((NUM_POINTS, 3))
    for b in range(NUM_BODIES):
        pts[b] = xpos[bodies[b]]
    for s in range(NUM_POINTS - NUM_BODIES):
        pts[NUM_BODIES + s] = site_xpos[sites[s]]
    po = xpos[obj_body]
    ro = xmat[obj_body].reshape(3, 3)
    buf = np.empty(out.shape[0])
    k = 0
    # 1. absolute root orientation, 6-D
    for c in range(2):
        for r in range(3):
            buf[k] = rot[r, c]
            k += 1
    # 2-3. finger angles and velocities
    for j in range(NUM_FINGERS):
        buf[k + j] = qpos[6 + j]
        buf[k + NUM_FINGERS + j] = qvel[6 + j]
    k += 2 * NUM_FINGERS
    # 4. root linear and angular velocity in the root frame
    zero = np.zeros(3)
    omega = np.empty(3)
    root_omega(qpos, qvel, omega)
    _in_root(rot, qvel[:3], zero, buf, k)
    _in_root(rot, omega, zero, buf, k + 3)
    k += 6
    # 5. hand points (without the palm) relative to the palm, root frame
    for b in range(1, NUM_POINTS):
        _in_root(rot, pts[b], p, buf, k)
        k += 3
    # 6. object pose in the root frame
    _in_root(rot, po, p, buf, k)
    k += 3
    _rot6d_rel(rot, ro, buf, k)
    k += 6
    # 7. object velocity (world ω from the body-frame qvel), root frame
    wo = np.empty(3)
    for r in range(3):
        wo[r] = ro[r, 0] * obj_qvel[3] + ro[r, 1] * obj_qvel[4] + ro[r, 2] * obj_qvel[5]
    _in_root(rot, obj_qvel[:3], zero, buf, k)
    _in_root(rot, wo, zero, buf, k + 3)
    k += 6
    # 8. future frames as differences to the current state, root frame
    last = ref.hand_qpos.shape[0] - 1
    delta = np.empty((3, 3))
    for i in range(future):
        f = min(t + 1 + i, last)
        for j in range(NUM_FINGERS):
            buf[k + j] = ref.hand_qpos[f, 6 + j] - qpos[6 + j]
        k += NUM_FINGERS
        _in_root(rot, ref.root_pos[f], p, buf, k)
        k += 3
        _rot6d_rel(rot, ref.root_rot[f], buf, k)
        k += 6
        for b in range(1, NUM_POINTS):
            _in_root(rot, ref.points[f, b], pts[b], buf, k)
            k += 3
        _in_root(rot, ref.obj_pos[f], po, buf, k)
        k += 3
        # world rotation from the current to the future object pose, in root axes:
        # Rᵀ (R̃_o R_oᵀ) R
        for r in range(3):
            for c in range(3):
                s = 0.0
                for m in range(3):
                    s += ref.obj_rot[f, r, m] * ro[c, m]
                delta[r, c] = s
        tmp = delta @ rot
        _rot6d_rel(rot, tmp, buf, k)
        k += 6
    for j in range(out.shape[0]):
        v = buf[j]
        if v != v:
            v = 0.0
        elif v > bound:
            v = bound
        elif v < -bound:
            v = -bound
        out[j] = v


@numba.njit(cache=True, nogil=True)
def _quat_angle(a: np.ndarray, b: np.ndarray) -> float:  # pragma: no cover
    na = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3])
    nb = math.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3])
    d = abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]) / (na * nb)
    return 2.0 * math.acos(min(d, 1.0))


@numba.njit(cache=True, nogil=True)
def tracking_errors(
    out: np.ndarray, sim: inputs.SimArrays, model: inputs.ModelArrays, ref: Reference, f: int
) -> None:  # pragma: no cover
    """Writes the errors against reference frame f (order: `ERROR_NAMES`) into `out` (11,)."""
    qpos, qvel, xpos, xquat = sim.qpos[:26], sim.qvel[:26], sim.xpos, sim.xquat
    xmat, site_xpos = sim.xmat, sim.site_xpos
    bodies, sites, obj_body = model.bodies, model.sites, model.obj_body
    obj_qvel = sim.qvel[model.obj_dof : model.obj_dof + 6]
    s = 0.0
    for j in range(NUM_FINGERS):
        s += abs(qpos[6 + j] - ref.hand_qpos[f, 6 + j])
    out[L.FINGER_ANGLE] = s / NUM_FINGERS
    s = 0.0
    for b in range(NUM_POINTS):
        x = xpos[bodies[b]] if b < NUM_BODIES else site_xpos[sites[b - NUM_BODIES]]
        d = 0.0
        for m in range(3):
            e = x[m] - ref.points[f, b, m]
            d += e * e
        d = math.sqrt(d)
        if b == 0:
            out[L.PALM_POSITION] = d
        s += d
    out[L.HAND_POINTS] = s / NUM_POINTS
    s = 0.0
    for b in range(NUM_BODIES):
        a = _quat_angle(xquat[bodies[b]], ref.body_quat[f, b])
        if b == 0:
            out[L.PALM_ROTATION] = a
        s += a
    out[L.BODY_ROTATION] = s / NUM_BODIES
    s = 0.0
    n = qpos.shape[0]
    for j in range(n):
        s += abs(qvel[j] - ref.hand_qvel[f, j])
    out[L.HAND_VELOCITY] = s / n
    po = xpos[obj_body]
    d = 0.0
    for m in range(3):
        e = po[m] - ref.obj_pos[f, m]
        d += e * e
    out[L.OBJECT_POSITION] = math.sqrt(d)
    out[L.OBJECT_ROTATION] = _quat_angle(xquat[obj_body], ref.obj_quat[f])
    ro = xmat[obj_body].reshape(3, 3)
    s = 0.0
    for r in range(3):
        s += abs(obj_qvel[r] - ref.obj_vel[f, r])
        w = ro[r, 0] * obj_qvel[3] + ro[r, 1] * obj_qvel[4] + ro[r, 2] * obj_qvel[5]
        s += abs(w - ref.obj_omega[f, r])
    out[L.OBJECT_VELOCITY] = s / 6.0
    # the object in the palm frame: R_pᵀ (p_o − p_p) and R_pᵀ R_o, simulated and reference
    rp = xmat[bodies[0]].reshape(3, 3)
    pp = xpos[bodies[0]]
    rr = ref.root_rot[f]
    ro_ref = ref.obj_rot[f]
    d = 0.0
    trace = 0.0
    for r in range(3):
        in_sim = 0.0
        in_ref = 0.0
        for m in range(3):
            in_sim += rp[m, r] * (po[m] - pp[m])
            in_ref += rr[m, r] * (ref.obj_pos[f, m] - ref.root_pos[f, m])
        d += (in_sim - in_ref) * (in_sim - in_ref)
        for c in range(3):  # trace of (R_pᵀ R_o)ᵀ (R̃_pᵀ R̃_o)
            a = 0.0
            b = 0.0
            for m in range(3):
                a += rp[m, r] * ro[m, c]
                b += rr[m, r] * ro_ref[m, c]
            trace += a * b
    out[L.OBJECT_IN_HAND_POSITION] = math.sqrt(d)
    out[L.OBJECT_IN_HAND_ROTATION] = math.acos(min(1.0, max(-1.0, 0.5 * (trace - 1.0))))


@numba.njit(cache=True, nogil=True)
def all_finite(a: np.ndarray, b: np.ndarray) -> bool:  # pragma: no cover
    """Whether every entry of two arrays is finite."""
    ok = True
    for x in a:
        ok &= math.isfinite(x)
    for x in b:
        ok &= math.isfinite(x)
    return ok


@numba.njit(cache=True, nogil=True)
def object_com_velocity(
    qvel6: np.ndarray, xmat: np.ndarray, xpos: np.ndarray, xipos: np.ndarray
):  # pragma: no cover
    """Centre-of-mass velocity and angular velocity of a free body, both world frame, from its
    free-joint qvel (linear of the origin, world; angular, body frame) and its pose (9,)/(3,)."""
    rot = xmat.reshape(3, 3)
    w = np.empty(3)
    for r in range(3):
        w[r] = rot[r, 0] * qvel6[3] + rot[r, 1] * qvel6[4] + rot[r, 2] * qvel6[5]
    a = xipos - xpos
    v = np.empty(3)
    v[0] = qvel6[0] + w[1] * a[2] - w[2] * a[1]
    v[1] = qvel6[1] + w[2] * a[0] - w[0] * a[2]
    v[2] = qvel6[2] + w[0] * a[1] - w[1] * a[0]
    return v, w


@numba.njit(cache=True, nogil=True)
def target_wrench(
    mass: float,
    principal: np.ndarray,
    ximat: np.ndarray,
    acc: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    gravity: np.ndarray,
):  # pragma: no cover
    """f* = m (a − g) and τ* = I_w α + ω × I_w ω, I_w = ximat diag(I) ximatᵀ (world frame)."""
    rot = ximat.reshape(3, 3)
    inertia = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            inertia[r, c] = (
                rot[r, 0] * principal[0] * rot[c, 0]
                + rot[r, 1] * principal[1] * rot[c, 1]
                + rot[r, 2] * principal[2] * rot[c, 2]
            )
    force = mass * (acc - gravity)
    iw = inertia @ omega
    torque = inertia @ alpha
    torque[0] += omega[1] * iw[2] - omega[2] * iw[1]
    torque[1] += omega[2] * iw[0] - omega[0] * iw[2]
    torque[2] += omega[0] * iw[1] - omega[1] * iw[0]
    return force, torque


@numba.njit(cache=True, nogil=True)
def apply_action(
    action: np.ndarray,
    ref: Reference,
    t: int,
    settings: inputs.ActionSettings,
    ctrl: np.ndarray,
    xfrc_row: np.ndarray,
    wrench: np.ndarray,
) -> None:  # pragma: no cover
    """Writes the PD targets into ``ctrl[:26]``: reference frame f = t + ``target_offset`` (the
    last frame at most) plus ``lead`` · its velocity plus ``grip`` · its grip direction
    (fingers) plus the clipped residuals; and, when the action has 32 entries, the compensation
    wrench into `wrench` and `xfrc_row` (the object's row of ``data.xfrc_applied``)."""
    pd_scale, lead, grip = settings.pd_scale, settings.lead, settings.grip
    n = pd_scale.shape[0]
    f = min(t + settings.target_offset, ref.hand_qpos.shape[0] - 1)
    for j in range(n):
        residual = pd_scale[j] * min(max(action[j], -1.0), 1.0)
        ctrl[j] = ref.hand_qpos[f, j] + lead[j] * ref.hand_qvel[f, j] + residual
        if j >= 6:
            ctrl[j] += grip * ref.grip_direction[f, j - 6]
    if action.shape[0] > n:
        for j in range(6):
            value = settings.wrench_scale[j] * min(max(action[n + j], -1.0), 1.0)
            wrench[j] = value
            xfrc_row[j] = value


@numba.njit(cache=True, nogil=True)
def contact_support(
    contact_totals: np.ndarray, required_force: np.ndarray
) -> float:  # pragma: no cover
    """The share (0–1) of the object's required force m(a − g) that the simulated contacts
    supply along it: clip(f_contacts · f* / ‖f*‖², 0, 1); 1 when nothing is required."""
    dot = 0.0
    square = 0.0
    for j in range(3):
        dot += contact_totals[TOTAL_FORCE + j] * required_force[j]
        square += required_force[j] * required_force[j]
    if square == 0.0:
        return 1.0
    return min(1.0, max(0.0, dot / square))


@numba.njit(cache=True, nogil=True)
def _norm3(v: np.ndarray, at: int) -> float:  # pragma: no cover
    return math.sqrt(v[at] * v[at] + v[at + 1] * v[at + 1] + v[at + 2] * v[at + 2])


@numba.njit(cache=True, nogil=True)
def post_step(
    out: inputs.StepBuffers,
    sim: inputs.SimArrays,
    contacts: inputs.ContactArrays,
    model: inputs.ModelArrays,
    ref: Reference,
    settings: inputs.StepSettings,
    workspace: inputs.QpWorkspace,
    t: int,
    stages: int,
) -> int:  # pragma: no cover
    """Everything an env step does after the simulator, against reference frame t.

    Expects MuJoCo's state after `mj_step` and `mj_kinematics` (contacts and ``cvel`` of the last
    substep, poses of the new state). Writes ``out.obs`` (float32, `hoic.envs.observation`),
    ``out.record`` (`RECORD_NAMES`), ``out.residual`` (the residual force and torque about the
    centre of mass, world frame, (6,)) and ``out.contact_totals`` (the simulated contact forces
    on the object, `hoic.physics.contact_forces.TOTALS_SIZE`), and moves
    ``out.velocity_state`` on to this step.

    Args:
        stages: Run stages 1..stages only (`ALL_STAGES` in the env; fewer to time them).

    Returns:
        One of the ``STEP_*`` codes.
    """
    record, residual, totals = out.record, out.residual, out.contact_totals
    velocity_state, physics_mode, qp = out.velocity_state, settings.physics_mode, settings.qp
    qpos, qvel, warnings = sim.qpos, sim.qvel, sim.warnings
    obj_body, obj_dof = model.obj_body, model.obj_dof
    for i in range(warnings.shape[0]):
        if warnings[i] > 0:
            for w in sim.nan_warnings:
                if warnings[w] > 0:
                    return STEP_NAN
            return STEP_WARNING
    if not all_finite(qpos, qvel):
        return STEP_NAN
    # 1. contacts of the last substep
    solves = physics_mode in (PHYSICS_QP, PHYSICS_GROUNDED)
    pos, normal, t1, t2, dist, _, _, v_rel, w_rel = read_contacts(
        contacts.geom,
        contacts.frame,
        contacts.pos,
        contacts.dist,
        model.roles,
        model.geom_bodyid,
        model.body_rootid,
        sim.cvel,
        sim.subtree_com,
        solves,  # E_rel needs the relative velocities
    )
    count = dist.shape[0]
    if solves and count * int(qp[POINTS_PER_CONTACT]) * NUM_EDGES > workspace.lower.shape[0]:
        return STEP_GROW
    hand_normal = np.empty(count)
    object_contact_forces(
        contacts.geom,
        contacts.frame,
        contacts.pos,
        contacts.efc_address,
        contacts.dim,
        contacts.friction,
        contacts.efc_force,
        model.roles,
        model.pyramidal,
        sim.xipos[obj_body],
        hand_normal,
        totals,
    )
    record[NUM_CONTACTS] = count
    if stages < 2:
        return STEP_OK
    # 2. the residual wrench of the motion's required wrench (paper Eq. 12-16)
    result = STEP_OK
    vel, omega = object_com_velocity(
        qvel[obj_dof : obj_dof + 6], sim.xmat[obj_body], sim.xpos[obj_body], sim.xipos[obj_body]
    )
    acc = (vel - velocity_state[:3]) * settings.fps
    alpha = (omega - velocity_state[3:]) * settings.fps
    mean_omega = 0.5 * (omega + velocity_state[3:])
    velocity_state[:3] = vel
    velocity_state[3:] = omega
    residual[:] = 0.0
    outcome = QP_NO_MODEL
    mass, gravity = model.mass, model.gravity
    force, torque = target_wrench(
        mass, model.principal, sim.ximat[obj_body], acc, mean_omega, alpha, gravity
    )
    record[COMP_SHARE] = _norm3(out.wrench, 0) / (mass * _norm3(gravity, 0))
    record[CONTACT_SUPPORT] = contact_support(totals, force)
    if physics_mode != PHYSICS_OFF:
        if physics_mode == PHYSICS_COMPENSATION:
            residual[:] = out.wrench
        else:
            com = sim.xipos[obj_body]
            ws = workspace
            if physics_mode == PHYSICS_GROUNDED:
                for j in range(3):  # what the table supplies is real: explain the rest
                    force[j] -= totals[OTHER_FORCE + j]
                    torque[j] -= totals[OTHER_TORQUE + j]
                num, code, _, _, _, _, _, solved = assemble_and_solve_grounded(
                    pos, normal, t1, t2, v_rel, w_rel, True, hand_normal, force, torque, com,
                    qp, ws.columns, ws.lower, ws.points, out.qp_wrench, ws.multipliers, True,
                )  # fmt: skip
            else:
                num, code, _, _, _, _, _, solved = assemble_and_solve(
                    pos, normal, t1, t2, v_rel, w_rel, True, force, torque, com,
                    qp, ws.columns, ws.lower, ws.points, out.qp_wrench, ws.multipliers, True,
                )  # fmt: skip
            if num > 0 and code == EXIT_OK:
                residual[:] = solved
                outcome = QP_OPTIMAL
            else:  # unexplained: the whole required wrench (until DAQP solves the paper's)
                residual[:3] = force
                residual[3:] = torque
                if num > 0:
                    result = STEP_DAQP if physics_mode == PHYSICS_QP else STEP_OK
                    outcome = QP_FAILED
                else:
                    outcome = QP_NO_CONTACTS if num == 0 else QP_INVALID
    f_res, t_res = _norm3(residual, 0), _norm3(residual, 3)
    score = f_res + settings.reward[W_TORQUE] * t_res
    record[RESIDUAL_FORCE] = f_res
    record[RESIDUAL_TORQUE] = t_res
    record[RESIDUAL_SCORE] = score
    record[QP_CODE] = outcome
    if stages < 3:
        return result
    # 3. errors against frame t, reward, termination
    errors = record[0:NUM_ERRORS]
    tracking_errors(errors, sim, model, ref, t)
    r_phys = 1.0 if physics_mode == PHYSICS_OFF else physics_value(score, settings.reward)
    reward_values(errors, r_phys, settings.reward, record, TERMS_AT)
    record[TERMINATION_CODE] = first_exceeded(errors, settings.thresholds)
    if stages < 4:
        return result
    # 4. observation
    observe(out.obs, sim, model, ref, t, settings.future, settings.bound)
    return result
