"""Compiled kernels of the env's hot path: the observation and the tracking errors.

Small-array numpy calls cost about a microsecond each; a policy step needs hundreds of them, so
the per-step arithmetic lives here, in numba (`cache=True`: compiled once per machine). The
layouts are documented in `hoic.envs.observation` and `hoic.envs.reward`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

NUM_POINTS = 21
"""Hand points: 16 body origins (palm first) and 5 fingertip sites."""
NUM_BODIES = 16
NUM_FINGERS = 20
NUM_ERRORS = 9
"""Entries of the error vector (see `ERROR_NAMES`)."""
ERROR_NAMES = (
    "finger_angle",
    "hand_points",
    "palm_position",
    "body_rotation",
    "palm_rotation",
    "hand_velocity",
    "object_position",
    "object_rotation",
    "object_velocity",
)
"""Units: rad (mean abs), m (mean), m, rad (mean), rad, mean abs (m/s, rad/s), m, rad, mean abs."""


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
    qpos: np.ndarray,
    qvel: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    site_xpos: np.ndarray,
    bodies: np.ndarray,
    sites: np.ndarray,
    obj_body: int,
    obj_qvel: np.ndarray,
    ref_qpos: np.ndarray,
    ref_root_pos: np.ndarray,
    ref_root_rot: np.ndarray,
    ref_points: np.ndarray,
    ref_obj_pos: np.ndarray,
    ref_obj_rot: np.ndarray,
    t: int,
    future: int,
    bound: float,
) -> None:  # pragma: no cover
    """Writes the observation (see `hoic.envs.observation`) into `out` (float32)."""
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
    last = ref_qpos.shape[0] - 1
    delta = np.empty((3, 3))
    for i in range(future):
        f = min(t + 1 + i, last)
        for j in range(NUM_FINGERS):
            buf[k + j] = ref_qpos[f, 6 + j] - qpos[6 + j]
        k += NUM_FINGERS
        _in_root(rot, ref_root_pos[f], p, buf, k)
        k += 3
        _rot6d_rel(rot, ref_root_rot[f], buf, k)
        k += 6
        for b in range(1, NUM_POINTS):
            _in_root(rot, ref_points[f, b], pts[b], buf, k)
            k += 3
        _in_root(rot, ref_obj_pos[f], po, buf, k)
        k += 3
        # world rotation from the current to the future object pose, in root axes:
        # Rᵀ (R̃_o R_oᵀ) R
        for r in range(3):
            for c in range(3):
                s = 0.0
                for m in range(3):
                    s += ref_obj_rot[f, r, m] * ro[c, m]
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
    out: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    xpos: np.ndarray,
    xquat: np.ndarray,
    xmat: np.ndarray,
    site_xpos: np.ndarray,
    bodies: np.ndarray,
    sites: np.ndarray,
    obj_body: int,
    obj_qvel: np.ndarray,
    ref_qpos: np.ndarray,
    ref_qvel: np.ndarray,
    ref_points: np.ndarray,
    ref_body_quat: np.ndarray,
    ref_obj_pos: np.ndarray,
    ref_obj_quat: np.ndarray,
    ref_obj_vel: np.ndarray,
    ref_obj_omega: np.ndarray,
    f: int,
) -> None:  # pragma: no cover
    """Writes the errors against reference frame f (order: `ERROR_NAMES`) into `out` (9,)."""
    s = 0.0
    for j in range(NUM_FINGERS):
        s += abs(qpos[6 + j] - ref_qpos[f, 6 + j])
    out[0] = s / NUM_FINGERS
    s = 0.0
    for b in range(NUM_POINTS):
        x = xpos[bodies[b]] if b < NUM_BODIES else site_xpos[sites[b - NUM_BODIES]]
        d = 0.0
        for m in range(3):
            e = x[m] - ref_points[f, b, m]
            d += e * e
        d = math.sqrt(d)
        if b == 0:
            out[2] = d
        s += d
    out[1] = s / NUM_POINTS
    s = 0.0
    for b in range(NUM_BODIES):
        a = _quat_angle(xquat[bodies[b]], ref_body_quat[f, b])
        if b == 0:
            out[4] = a
        s += a
    out[3] = s / NUM_BODIES
    s = 0.0
    n = qpos.shape[0]
    for j in range(n):
        s += abs(qvel[j] - ref_qvel[f, j])
    out[5] = s / n
    po = xpos[obj_body]
    d = 0.0
    for m in range(3):
        e = po[m] - ref_obj_pos[f, m]
        d += e * e
    out[6] = math.sqrt(d)
    out[7] = _quat_angle(xquat[obj_body], ref_obj_quat[f])
    ro = xmat[obj_body].reshape(3, 3)
    s = 0.0
    for r in range(3):
        s += abs(obj_qvel[r] - ref_obj_vel[f, r])
        w = ro[r, 0] * obj_qvel[3] + ro[r, 1] * obj_qvel[4] + ro[r, 2] * obj_qvel[5]
        s += abs(w - ref_obj_omega[f, r])
    out[8] = s / 6.0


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
def hand_object_contacts(
    geom: np.ndarray,
    frame: np.ndarray,
    pos: np.ndarray,
    dist: np.ndarray,
    roles: np.ndarray,
    geom_bodyid: np.ndarray,
    body_rootid: np.ndarray,
    cvel: np.ndarray,
    subtree_com: np.ndarray,
):  # pragma: no cover
    """The hand–object contacts of MuJoCo's contact arrays, with the semantics of
    `hoic.physics.contacts.hand_object_contacts` (normal from the hand into the object; relative
    velocities from `cvel`), without its numpy overhead.

    Returns:
        (pos, normal, tangent1, tangent2, dist, hand_geom, object_geom, v_rel, omega_rel), K rows.
    """
    ncon = geom.shape[0]
    keep = np.empty(ncon, dtype=np.int64)
    sign = np.empty(ncon)
    k = 0
    for i in range(ncon):
        r0, r1 = roles[geom[i, 0]], roles[geom[i, 1]]
        if r0 == 1 and r1 == 2:
            keep[k] = i
            sign[k] = 1.0
            k += 1
        elif r0 == 2 and r1 == 1:
            keep[k] = i
            sign[k] = -1.0
            k += 1
    p = np.empty((k, 3))
    n = np.empty((k, 3))
    t1 = np.empty((k, 3))
    t2 = np.empty((k, 3))
    d = np.empty(k)
    hg = np.empty(k, dtype=np.int64)
    og = np.empty(k, dtype=np.int64)
    v = np.empty((k, 3))
    w = np.empty((k, 3))
    for j in range(k):
        i = keep[j]
        s = sign[j]
        if s > 0:
            hg[j], og[j] = geom[i, 0], geom[i, 1]
        else:
            hg[j], og[j] = geom[i, 1], geom[i, 0]
        d[j] = dist[i]
        for m in range(3):
            p[j, m] = pos[i, m]
            n[j, m] = s * frame[i, m]
            t1[j, m] = frame[i, 3 + m]
            t2[j, m] = s * frame[i, 6 + m]
        bo, bh = geom_bodyid[og[j]], geom_bodyid[hg[j]]
        co, ch = subtree_com[body_rootid[bo]], subtree_com[body_rootid[bh]]
        vo, vh = cvel[bo], cvel[bh]
        ao = np.empty(3)
        ah = np.empty(3)
        for m in range(3):
            ao[m] = p[j, m] - co[m]
            ah[m] = p[j, m] - ch[m]
        v[j, 0] = (vo[3] + vo[1] * ao[2] - vo[2] * ao[1]) - (vh[3] + vh[1] * ah[2] - vh[2] * ah[1])
        v[j, 1] = (vo[4] + vo[2] * ao[0] - vo[0] * ao[2]) - (vh[4] + vh[2] * ah[0] - vh[0] * ah[2])
        v[j, 2] = (vo[5] + vo[0] * ao[1] - vo[1] * ao[0]) - (vh[5] + vh[0] * ah[1] - vh[1] * ah[0])
        for m in range(3):
            w[j, m] = vo[m] - vh[m]
    return p, n, t1, t2, d, hg, og, v, w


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
