"""Who carries the object in a refined motion: the compensation wrench or the contacts.

The paper's Phys. ratio asks whether contacts *could* explain the object's motion, so a motion
can score 100 % while the compensation wrench carries the object (`design.md`, "Metrics beyond the
paper's"). Two measures answer the question from a refinement's own force records:

- compensation share: mean over frames of ‖f_c‖ / (m‖g‖), the compensation force in units of the
  object's weight (``comp_share``; 0 when the fingers and the table do all the work);
- contact support: mean over frames of clip(f_contacts · f* / ‖f*‖², 0, 1), the share of the
  object's required force f* = m(a − g) that the simulated contacts (hand and table, MuJoCo's
  contact forces at the frame's last simulator step) supply along it (``contact_support``; 1
  when they supply all of it). f* comes from the refined trajectory exactly as the audit's
  (central differences of the centre of mass), so both measures and the Phys. ratio judge the
  same required force. Frames within two of a reset are left out: the trajectory jumps there,
  and the differences with it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from hoic.data.sequence import Sequence
from hoic.physics.audit import object_dynamics
from hoic.scene import Scene, build_scene

FloatArray = NDArray[np.float64]

RESET_MARGIN = 2
"""Frames on each side of a reset whose differences span the jump."""


def compensation_share(sequence: Sequence, mass: float, gravity: float) -> float:
    """Mean ‖f_c‖/(m‖g‖) over the frames of a refined sequence (NaN without compensation data).

    Args:
        sequence: A refined sequence (its ``compensation_force`` extra, N).
        mass: The object's mass (kg).
        gravity: ‖g‖ (m/s²).
    """
    force = sequence.extras.get("compensation_force")
    if force is None:
        return float("nan")
    return float(np.linalg.norm(force, axis=1).mean() / (mass * gravity))


def support_per_frame(required_force: FloatArray, contact_force: FloatArray) -> FloatArray:
    """clip(f_contacts · f* / ‖f*‖², 0, 1) per frame (T,); 1 where nothing is required.

    Args:
        required_force: f* = m(a − g) (T, 3), N, world frame.
        contact_force: The contacts' total force on the object (T, 3), N, world frame.
    """
    square = np.einsum("ti,ti->t", required_force, required_force)
    dot = np.einsum("ti,ti->t", contact_force, required_force)
    share = np.divide(dot, square, out=np.ones_like(dot), where=square > 0.0)
    return np.clip(share, 0.0, 1.0)


def usable_frames(sequence: Sequence) -> NDArray[np.bool_]:
    """Frames whose central differences span no reset (T,)."""
    usable = np.ones(sequence.num_frames, dtype=bool)
    reset = sequence.extras.get("reset")
    if reset is not None:
        for t in np.flatnonzero(reset):
            usable[max(t - RESET_MARGIN, 0) : t + RESET_MARGIN + 1] = False
    return usable


def contact_support_curve(sequence: Sequence, scene: Scene | None = None) -> FloatArray | None:
    """The contact support of every frame (T,; NaN near resets), or None without a
    ``contact_force`` extra (a kinematic sequence).

    Args:
        sequence: A refined sequence.
        scene: A scene of its object (built when None).
    """
    contact_force = sequence.extras.get("contact_force")
    if contact_force is None:
        return None
    scene = scene or build_scene(sequence.object)
    required, _, _ = object_dynamics(scene, sequence.obj_pos, sequence.obj_quat, sequence.fps)
    curve = support_per_frame(required, contact_force)
    curve[~usable_frames(sequence)] = np.nan
    return curve


def contact_support(sequence: Sequence, scene: Scene | None = None) -> float:
    """Mean contact support over the usable frames (NaN without contact forces or frames)."""
    curve = contact_support_curve(sequence, scene)
    if curve is None or not np.isfinite(curve).any():
        return float("nan")
    return float(np.nanmean(curve))


def force_bookkeeping(sequence: Sequence, scene: Scene | None = None) -> dict[str, float]:
    """``{"comp_share", "contact_support"}`` of a sequence (NaN where it has no such records)."""
    scene = scene or build_scene(sequence.object)
    model, body = scene.model, scene.index.object_body
    mass, gravity = float(model.body_mass[body]), float(np.linalg.norm(model.opt.gravity))
    return {
        "comp_share": compensation_share(sequence, mass, gravity),
        "contact_support": contact_support(sequence, scene),
    }
