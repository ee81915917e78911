"""The surface-contact model (paper Sec. 3.2, Eq. 12–15): which part of an object's dynamics its
contacts cannot explain.

Each contact is extended to a small patch: the point itself and four points `offset` away along
±tangent1 and ±tangent2 (5 points; 1 for the point-contact ablation). Every point carries a 4-edge
friction pyramid with edges ``x = (n ± μ t_j) / √(1 + μ²)``, so its force on the object is
``A λ`` with λ ≥ 0 (4 edge forces, N). The model finds the λ that minimise

    E(λ) = ‖Σ A_i λ_i − f*‖² + w_τ ‖Σ (p_i − c) × A_i λ_i − τ*‖² + w_rel Σ (β_i e + A_iᵀ v_i) · λ_i

with β_i = ‖A_iᵀ v_i‖_∞, and the target wrench of the object's motion about its centre of mass c:

    f* = m (a − g),    τ* = I_w α + ω × I_w ω,

all in the world frame; I_w is the inertia about the centre of mass in world axes. The residual
wrench is what the contacts leave unexplained: ``f_res = f* − Σ A_i λ_i`` and
``τ_res = τ* − Σ (p_i − c) × A_i λ_i``. `hoic.physics.qp` solves the problem exactly.

The E_rel term: with ``v_i`` the full relative velocity (object minus hand) at the point, the cost
of an edge is the tangential max-dissipation cost (zero for the edge that best opposes the slide,
up to 2μ‖v_t‖/√(1+μ²) for the one along it) plus ``2 max(0, n·v_i)/√(1+μ²)`` on every edge:
pressure costs where the surfaces separate and nothing where they approach or rest. With
``RelativeVelocity.TANGENTIAL`` only the tangential part of ``v_i`` enters (no normal term). See
docs/physics.md for the deviations from the paper and the authors' code.

Two physics models (`PhysicsModel`, `SurfaceContactConfig.bound`) differ in how much force a contact
may give. In the paper's model λ is unbounded above, so any wrench counts as explained once contacts
touch opposite sides, even when the simulator's contacts push with no force and a compensation
wrench carries the object. The grounded model lets each contact give only what its actual normal
force N_i (`Contacts.normal_force`, MuJoCo's `mj_contactForce`) can give, redistributed over its
points: it minimises the same E(λ) subject to

    λ ≥ 0,    Σ_{p ∈ i} Σ_k n_i · x_pk λ_pk = Σ_{p ∈ i} Σ_k λ_pk / √(1 + μ²) ≤ N_i   for each i,

with p the points of contact i and k their edges (n_i · x = 1/√(1 + μ²) for every edge), so the
patch can still shift the normal force between its points (torsional and rolling effects) and add
friction within each pyramid, but never push harder in total than the simulator did.
`hoic.physics.grounded` solves it exactly.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hoic.errors import ConfigError
from hoic.physics.contacts import Contacts, cross

if TYPE_CHECKING:
    from hoic.scene.build import Scene

FloatArray = NDArray[np.float64]

NUM_EDGES = 4
"""Edges of each point's friction pyramid."""


class ContactModel(enum.Enum):
    """How much of the object's dynamics the contacts may explain (the paper's ablations).

    Attributes:
        SURFACE: Each contact extended to 5 points (the paper's surface-contact model, SCM).
        POINT: One point per contact (the point-contact model, PCM).
        NONE: No contact explains anything: the residual is the compensation wrench itself
            (the paper's "w/o CM").
    """

    SURFACE = "surface"
    POINT = "point"
    NONE = "none"


class PhysicsModel(enum.Enum):
    """How large the contacts' forces may be.

    Attributes:
        PAPER: Edge forces unbounded above (the paper's model): the residual says whether the
            contact configuration could explain the motion.
        BOUNDED: The normal components of each contact's edge forces add up to at most the
            simulator's normal force there (`Contacts.normal_force`). It still explains a
            compensation wrench that squeezes the object into the fingers: the squeeze makes the
            normal forces that then license it (docs/physics.md has the measurement).
        GROUNDED: They add up to exactly the simulator's normal force: each contact's actual
            normal force is redistributed over its points (torsional and rolling effects of the
            patch) and its friction may take any value in the pyramids; what a contact could
            do by pushing less is not an explanation.
    """

    PAPER = "paper"
    BOUNDED = "bounded"
    GROUNDED = "grounded"


class RelativeVelocity(enum.Enum):
    """Which relative velocity enters E_rel.

    Attributes:
        FULL: The full relative velocity (object minus hand) at the point; adds a cost on
            pressure at separating points (see the module docstring).
        TANGENTIAL: Its tangential part only.
    """

    FULL = "full"
    TANGENTIAL = "tangential"


@dataclass(frozen=True)
class SurfaceContactConfig:
    """Parameters of the surface-contact model.

    Attributes:
        model: Surface, point or no contact model.
        friction: Friction coefficient μ of the pyramid (-); 1.0, the simulator's value.
        offset: Distance of the extended points from the contact along each tangent (m).
        torque_weight: w_τ (1/m²), the weight of E_torque relative to E_force; 1e4 weighs a
            torque like a force at a 1 cm arm, as the authors' QP did.
        rel_weight: Weight of E_rel (N·s/m): its cost is ``rel_weight · (β e + Aᵀ v) · λ`` with v
            in m/s and λ in N; 1 as in the paper; 0 disables E_rel.
        rel_velocity: Which relative velocity enters E_rel.
        bound: The paper's unbounded edge forces, or forces bounded by each contact's actual
            normal force (`PhysicsModel.GROUNDED`, which needs `Contacts.normal_force`).
    """

    model: ContactModel = ContactModel.SURFACE
    friction: float = 1.0
    offset: float = 2.5e-3
    torque_weight: float = 1e4
    rel_weight: float = 1.0
    rel_velocity: RelativeVelocity = RelativeVelocity.FULL
    bound: PhysicsModel = PhysicsModel.PAPER

    def __post_init__(self) -> None:
        checks = {
            "friction": self.friction >= 0.0,
            "offset": self.offset >= 0.0,
            "torque_weight": self.torque_weight > 0.0,
            "rel_weight": self.rel_weight >= 0.0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and np.isfinite(value)):
                raise ConfigError(
                    f"SurfaceContactConfig.{name} = {value!r} is invalid; use a finite value "
                    f"{'> 0' if name == 'torque_weight' else '≥ 0'}"
                )
        if not isinstance(self.model, ContactModel):
            raise ConfigError(
                f"SurfaceContactConfig.model = {self.model!r}; use a hoic.physics."
                "surface_contact.ContactModel member"
            )
        if not isinstance(self.rel_velocity, RelativeVelocity):
            raise ConfigError(
                f"SurfaceContactConfig.rel_velocity = {self.rel_velocity!r}; use a "
                "RelativeVelocity member"
            )
        if not isinstance(self.bound, PhysicsModel):
            raise ConfigError(
                f"SurfaceContactConfig.bound = {self.bound!r}; use a hoic.physics."
                "surface_contact.PhysicsModel member (PAPER or GROUNDED)"
            )

    @property
    def uses_normal_force(self) -> bool:
        """Whether the model needs the contacts' actual normal forces (bounded, grounded)."""
        return self.bound is not PhysicsModel.PAPER

    @property
    def points_per_contact(self) -> int:
        """5 for the surface model, 1 for point contacts, 0 for none."""
        return {ContactModel.SURFACE: 5, ContactModel.POINT: 1, ContactModel.NONE: 0}[self.model]


PHYS_RATIO_CONTACT = SurfaceContactConfig(torque_weight=1.0, rel_weight=0.0)
"""The model behind the Phys. ratio metric, as the authors evaluated it: 5 points at ±2.5 mm,
μ = 1, torque weight 1, no E_rel."""


@dataclass(frozen=True)
class TargetWrench:
    """The wrench the object's motion requires from everything but gravity.

    Attributes:
        force_w: f* = m (a − g) (3,), N, world.
        torque_w: τ* = I_w α + ω × I_w ω about the centre of mass (3,), N·m, world.
        com_w: Centre of mass (3,), m, world.
        mass: Object mass (kg).
    """

    force_w: FloatArray
    torque_w: FloatArray
    com_w: FloatArray
    mass: float


def world_inertia(principal: ArrayLike, inertial_rot_w: ArrayLike) -> FloatArray:
    """Returns the inertia tensor about the centre of mass in world axes (3, 3), kg·m².

    Args:
        principal: Principal moments (3,), kg·m² (MuJoCo's `body_inertia`).
        inertial_rot_w: Orientation of the principal axes in the world (3, 3) or (9,) (MuJoCo's
            `ximat`, which includes `body_iquat` and the body's orientation).
    """
    rot = np.asarray(inertial_rot_w, dtype=np.float64).reshape(3, 3)
    return (rot * np.asarray(principal, dtype=np.float64)) @ rot.T


def target_wrench(
    mass: float,
    inertia_w: ArrayLike,
    com_w: ArrayLike,
    acc_w: ArrayLike,
    omega_w: ArrayLike,
    alpha_w: ArrayLike,
    gravity_w: ArrayLike,
) -> TargetWrench:
    """Returns the wrench an object's motion requires (Eq. 13–14), all in the world frame.

    Args:
        mass: Mass (kg).
        inertia_w: Inertia about the centre of mass in world axes (3, 3), kg·m².
        com_w: Centre of mass (3,), m.
        acc_w: Linear acceleration of the centre of mass (3,), m/s².
        omega_w: Angular velocity (3,), rad/s, world frame.
        alpha_w: Angular acceleration (3,), rad/s², world frame.
        gravity_w: Gravity (3,), m/s² (`model.opt.gravity`).
    """
    inertia = np.asarray(inertia_w, dtype=np.float64)
    omega = np.asarray(omega_w, dtype=np.float64)
    force = mass * (np.asarray(acc_w, dtype=np.float64) - np.asarray(gravity_w, dtype=np.float64))
    torque = inertia @ np.asarray(alpha_w, dtype=np.float64) + cross(omega, inertia @ omega)
    return TargetWrench(force, torque, np.array(com_w, dtype=np.float64), float(mass))


def object_velocity_w(scene: Scene) -> tuple[FloatArray, FloatArray]:
    """Returns the object's centre-of-mass velocity and angular velocity, both world frame.

    The free joint's `qvel` holds the body origin's linear velocity and the body-frame angular
    velocity; this converts both (m/s, rad/s). Forward kinematics must be current.
    """
    data, index = scene.data, scene.index
    qvel = data.qvel[index.object_dofs]
    rot = data.xmat[index.object_body].reshape(3, 3)
    omega_w = rot @ qvel[3:]
    arm = data.xipos[index.object_body] - data.xpos[index.object_body]
    return qvel[:3] + cross(omega_w, arm), omega_w


def object_target_wrench(
    scene: Scene, acc_w: ArrayLike, omega_w: ArrayLike, alpha_w: ArrayLike
) -> TargetWrench:
    """Returns the target wrench of the scene's object for a given motion of its centre of mass.

    Mass, principal inertia, centre of mass and principal axes come from the scene (forward
    kinematics must be current), gravity from `model.opt.gravity`.

    Args:
        scene: The scene.
        acc_w: Acceleration of the centre of mass (3,), m/s², world.
        omega_w: Angular velocity (3,), rad/s, world.
        alpha_w: Angular acceleration (3,), rad/s², world.
    """
    model, data, body = scene.model, scene.data, scene.index.object_body
    inertia = world_inertia(model.body_inertia[body], data.ximat[body])
    return target_wrench(
        float(model.body_mass[body]),
        inertia,
        data.xipos[body],
        acc_w,
        omega_w,
        alpha_w,
        model.opt.gravity,
    )


def extended_points(contacts: Contacts, config: SurfaceContactConfig) -> FloatArray:
    """Returns the points of the model (K · points_per_contact, 3), m, world.

    Per contact: the contact point, then ± offset along tangent1, then ± offset along tangent2.
    """
    n = config.points_per_contact
    if n == 0 or contacts.count == 0:
        return np.zeros((0, 3))
    pos = contacts.pos_w[:, None, :]
    if n == 1:
        return contacts.pos_w.copy()
    d = config.offset
    t1, t2 = contacts.tangent1_w[:, None, :], contacts.tangent2_w[:, None, :]
    signs = np.array([0.0, 1.0, -1.0, 0.0, 0.0])[None, :, None]
    signs2 = np.array([0.0, 0.0, 0.0, 1.0, -1.0])[None, :, None]
    return (pos + d * (signs * t1 + signs2 * t2)).reshape(-1, 3)


def pyramid_edges(contacts: Contacts, friction: float) -> FloatArray:
    """Returns the unit edges of each contact's friction pyramid (K, 4, 3).

    Edge order: n + μ t1, n − μ t1, n + μ t2, n − μ t2 (normalised); forces on the object.
    """
    n = contacts.normal_w[:, None, :]
    t = np.stack(
        [contacts.tangent1_w, -contacts.tangent1_w, contacts.tangent2_w, -contacts.tangent2_w],
        axis=1,
    )
    return (n + friction * t) / np.sqrt(1.0 + friction * friction)


def residual_score(force: ArrayLike, torque: ArrayLike, torque_weight: float) -> float:
    """Returns ‖f_res‖ + w·‖τ_res‖ (N), the quantity in the physics reward (Eq. 16).

    Args:
        force: Residual force (3,), N.
        torque: Residual torque (3,), N·m.
        torque_weight: w (1/m); √(SurfaceContactConfig.torque_weight) weighs the torque as the
            QP does.
    """
    f = np.asarray(force, dtype=np.float64)
    t = np.asarray(torque, dtype=np.float64)
    return float(np.sqrt(f @ f) + torque_weight * np.sqrt(t @ t))


def physics_reward(
    force: ArrayLike, torque: ArrayLike, *, k: float = 1.0, torque_weight: float = 100.0
) -> float:
    """Returns r_phys = exp(−k (‖f_res‖ + w ‖τ_res‖)) (Eq. 16), in [0, 1].

    A non-finite residual (a failed or invalid solve) gives 0, the least reward.

    Args:
        force: Residual force (3,), N.
        torque: Residual torque (3,), N·m.
        k: k_phys (1/N); the authors raised it from 0.1 to 1.1 over training.
        torque_weight: w_torque (1/m); 100 matches the QP's default w_τ = 1e4 = 100².
    """
    score = residual_score(force, torque, torque_weight)
    return float(np.exp(-k * score)) if np.isfinite(score) else 0.0


def random_grasp_problem(
    rng: np.random.Generator,
    num_contacts: int,
    *,
    half_size: float = 0.03,
    mass: float = 0.05,
) -> tuple[Contacts, TargetWrench]:
    """Returns a random grasp-like problem, for benchmarks and tests.

    Contacts lie on a cube of half size `half_size`: 85 % on the two faces normal to x (thumb
    and fingers), the rest on the other faces, normals pointing into the cube. Relative
    velocities ~ N(0, 2 cm/s) (30 % of the contacts not sliding), relative angular velocities
    ~ N(0, 0.5 rad/s); the object (a uniform cube of `mass`, centred at the origin) has
    a ~ N(0, 1 m/s²), ω ~ N(0, 2 rad/s), α ~ N(0, 10 rad/s²) and gravity −9.81 z.

    Args:
        rng: Random generator.
        num_contacts: K.
        half_size: Half edge of the cube (m).
        mass: Its mass (kg).
    """
    k = num_contacts
    faces = np.where(rng.random(k) < 0.15, rng.integers(2, 6, size=k), rng.integers(0, 2, size=k))
    axis, sign = faces // 2, np.where(faces % 2 == 0, 1.0, -1.0)
    pos = rng.uniform(-half_size, half_size, size=(k, 3))
    pos[np.arange(k), axis] = sign * half_size
    normal = np.zeros((k, 3))
    normal[np.arange(k), axis] = -sign
    tangent1 = cross(normal, rng.normal(size=(k, 3)))
    tangent1 /= np.linalg.norm(tangent1, axis=1, keepdims=True)
    tangent2 = cross(normal, tangent1)
    v_rel = rng.normal(scale=0.02, size=(k, 3))
    v_rel[rng.random(k) < 0.3] = 0.0
    omega_rel = rng.normal(scale=0.5, size=(k, 3))
    ids = np.zeros(k, dtype=np.int64)
    contacts = Contacts(pos, normal, tangent1, tangent2, np.zeros(k), ids, ids, v_rel, omega_rel)
    inertia = np.eye(3) * mass * (2 * half_size) ** 2 / 6
    target = target_wrench(
        mass,
        inertia,
        np.zeros(3),
        rng.normal(size=3),
        rng.normal(scale=2.0, size=3),
        rng.normal(scale=10.0, size=3),
        np.array([0.0, 0.0, -9.81]),
    )
    return contacts, target
