"""Settings of the ground-truth generator: perturbed physics, grasp search, programs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hoic.config import PDGains

PROGRAMS: tuple[str, ...] = ("hold", "translate", "rotate", "tilt", "shake", "regrasp", "pivot")
"""Names of the manipulation programs, in the order of `ProgramConfig.weights`."""


@dataclass(frozen=True)
class PhysicsPerturbation:
    """Ranges of the per-sequence perturbations of the simulated "real" hand and object.

    Each sequence draws one value uniformly from every range (the contact time constant
    log-uniformly), so the ground truth never shares the refinement model's exact physics.

    Attributes:
        hand_scale: Hand size relative to the refinement model's hand (-).
        friction: Sliding friction coefficient of hand and object geoms (-); the refinement
            model uses 1. At most 0.7: the simulated world uses elliptic cones, and the Phys.
            ratio's 4-edge pyramid of μ = 1 contains the friction circle of μ ≤ 1/√2 only, so
            a world with more friction holds objects by forces the audit cannot explain
            (docs/benchmark.md has the measurement).
        contact_timeconst: Contact stiffness as MuJoCo's solref time constant (s); the refinement
            model uses 0.01 (smaller is stiffer).
        object_mass_scale: Factor on the object's mass and inertia (-).
    """

    hand_scale: tuple[float, float] = (0.95, 1.05)
    friction: tuple[float, float] = (0.5, 0.7)
    contact_timeconst: tuple[float, float] = (0.005, 0.02)
    object_mass_scale: tuple[float, float] = (0.8, 1.2)


@dataclass(frozen=True)
class GroundTruthModel:
    """How the simulated "real" hand differs from the refinement model beyond the perturbations.

    A real arm moves the wrist: the root follows the scripted motion closely, while the fingers
    stay compliant so that contacts, not the servos, decide where the object goes. Real static
    friction does not creep; MuJoCo's soft pyramidal-cone contacts do (a grasp that holds for a
    second slides out over the next few), so the ground truth uses elliptic friction cones with a
    high `impratio`, which hold static friction at no extra cost per step (the no-slip solver
    does as well at 1.5–2.5× the cost). Finger pads are soft: their contacts also resist
    twisting (torsional friction, condim 4), without which a pinched bottle pivots out of the
    grip about the line through two contacts; its coefficient stays below what the Phys.
    ratio's contact patch (points ±2.5 mm along the tangents) can explain together with the
    sliding friction.

    Attributes:
        slide_gains: Root translation (N/m, N·s/m, N).
        wrist_gains: Root rotation (N·m/rad, N·m·s/rad, N·m).
        finger_gains: Finger joints (N·m/rad, N·m·s/rad, N·m).
        impratio: MuJoCo's frictional-to-normal impedance ratio (`opt.impratio`) with elliptic
            cones (-).
        condim: Contact dimensionality of hand and object geoms (4: sliding and torsional
            friction).
        torsional_friction: Torsional friction coefficient of hand and object geoms (m).
            With μ = 0.7 the elliptic condim-4 cone lies inside the audit's patch (five points
            ±2.5 mm apart, μ = 1 pyramids) up to 1.79 mm (measured with the audit's own
            solver); MuJoCo's default, 5 mm, is far beyond.
    """

    slide_gains: PDGains = field(default_factory=lambda: PDGains(3000.0, 120.0, 200.0))
    wrist_gains: PDGains = field(default_factory=lambda: PDGains(30.0, 1.5, 20.0))
    finger_gains: PDGains = field(default_factory=lambda: PDGains(2.0, 0.08, 1.5))
    impratio: float = 10.0
    condim: int = 4
    torsional_friction: float = 0.0015


@dataclass(frozen=True)
class GraspSearchConfig:
    """How grasps are found by simulation.

    The object floats at a random orientation; the palm is placed at a random offset, facing it;
    the fingers close under PD until each touches (the object held still meanwhile), the grip
    tightens with the object free and gravity off, and the grasp is kept only if it then holds
    the object against gravity for `hold_time` with no help.

    Attributes:
        max_attempts: Attempts before giving up on a sequence's grasp.
        max_finger_elevation: Largest angle of the finger axis above or below the horizontal
            (rad); the root hinges lose a rotation direction at ±90°.
        palm_offset_low: Lower corner of the object centre's offset from the palm, palm frame (m):
            x across the palm, y towards the fingers, z the gap below the palm surface.
        palm_offset_high: Upper corner of that offset (m).
        close_time: Time the fingers take from open to fully closed (s).
        touch_squeeze: Flexion beyond the touching angle while closing (rad).
        squeeze: Range of the final grip flexion beyond the touching angle (rad).
        settle_time: Time the grip tightens with the object free and gravity off (s).
        hold_time: Time the grasp must hold the object against gravity (s).
        max_hold_drift: Largest movement of the object relative to the palm while held (m).
        max_hold_creep: Largest such movement over the last half of the hold (m): grasps that
            hold for a second but keep creeping drop the object a few seconds later.
        min_touching: Least number of touching fingers and palm, the thumb among them.
        max_overlap: Deepest a hand geom may sink into the object's collision shapes (m), in
            the held grasp and in every recorded frame. A held grasp's soft contacts overlap
            by up to 2 mm; a finger that closed through the seam between two convex parts
            sits 9–11 mm inside, pressed outwards by both parts at once, and stays there.
    """

    max_attempts: int = 600
    max_finger_elevation: float = math.radians(45.0)
    palm_offset_low: tuple[float, float, float] = (-0.045, 0.035, 0.0)
    palm_offset_high: tuple[float, float, float] = (0.01, 0.09, 0.03)
    close_time: float = 0.6
    touch_squeeze: float = 0.03
    squeeze: tuple[float, float] = (0.25, 0.45)
    settle_time: float = 0.5
    hold_time: float = 1.0
    max_hold_drift: float = 0.01
    max_hold_creep: float = 0.002
    min_touching: int = 3
    max_overlap: float = 0.003


@dataclass(frozen=True)
class ProgramConfig:
    """Limits and mix of the manipulation programs chained into a sequence.

    Attributes:
        weights: Relative probability of each program, `PROGRAMS` order.
        max_speed: Peak root speed of a translation (m/s).
        max_angular_speed: Peak angular speed of a rotation (rad/s).
        max_shake_accel: Peak acceleration of a shake (m/s²).
        shake_frequency: Range of shake frequencies (Hz).
        max_finger_elevation: Finger-axis elevation the root may reach while moving (rad).
        workspace_low: Lower corner of the box the object's centre stays in, world (m).
        workspace_high: Upper corner of that box (m).
        regrasp_lift: Range of the flexion a regrasped finger opens by (rad).
        pivot_squeeze: Range of the loosened grip's flexion beyond touching (rad).
        max_slip: Largest movement of the object relative to the palm within one program (m);
            beyond it the program counts as a drop and is replaced.
        settle_time: Stillness that ends every program (s).
        max_settle_slip: Largest movement of the object relative to the palm during that
            stillness (m): a program must leave the object at rest in the hand, not sliding out.
    """

    weights: tuple[float, ...] = (0.5, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0)
    max_speed: float = 0.5
    max_angular_speed: float = 3.0
    max_shake_accel: float = 15.0
    shake_frequency: tuple[float, float] = (2.0, 4.0)
    max_finger_elevation: float = math.radians(60.0)
    workspace_low: tuple[float, float, float] = (-0.14, -0.08, 0.70)
    workspace_high: tuple[float, float, float] = (0.14, 0.14, 0.90)
    regrasp_lift: tuple[float, float] = (0.25, 0.5)
    pivot_squeeze: tuple[float, float] = (0.0, 0.06)
    max_slip: float = 0.03
    settle_time: float = 0.2
    max_settle_slip: float = 0.002


@dataclass(frozen=True)
class SynthConfig:
    """Everything the ground-truth generator does, for one sequence.

    Attributes:
        duration: Length of a sequence (s).
        fps: Recording rate (Hz); the simulation runs at the scene's 450 Hz.
        perturbation: Physics perturbation ranges.
        model: Servo gains and solver of the simulated hand.
        grasp: Grasp search.
        programs: Manipulation programs.
        max_program_failures: Failed programs (each rolled back and replaced) before the
            sequence restarts with a new grasp.
        max_restarts: New grasps tried before the generator gives up.
        min_plausible: Least fraction of the recorded frames that the physics audit
            (`hoic.physics.audit`, the paper's and the unit-consistent criterion) finds
            plausible (0–1); a program that would bring the recording below it is rolled back
            like a drop. 0 skips the audit.
    """

    duration: float = 60.0
    fps: float = 30.0
    perturbation: PhysicsPerturbation = field(default_factory=PhysicsPerturbation)
    model: GroundTruthModel = field(default_factory=GroundTruthModel)
    grasp: GraspSearchConfig = field(default_factory=GraspSearchConfig)
    programs: ProgramConfig = field(default_factory=ProgramConfig)
    max_program_failures: int = 100
    max_restarts: int = 20
    min_plausible: float = 0.97
