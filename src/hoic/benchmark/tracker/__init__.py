"""The tracker model of the synthetic benchmark: a documented, seeded corruption of ground truth.

`corrupt` turns a ground-truth `Sequence` (its pose fields are the truth) into what a kinematic
hand–object tracker such as that of Zhang et al. (2021) would report: the pose fields carry the
artefacts below, ``gt`` holds the untouched ground truth and ``valid`` marks the frames the tracker
lost. `strip_ground_truth` removes the ground truth for training files.

The artefacts, in the order they are applied (the fields of `TrackerConfig`):

1. ``push_in``: fingers pushed 1–4 mm into the object while they touch it (ground-truth contacts).
2. ``lift``: fingers lifted 2–8 mm off the object for short intervals while they touch it.
3. ``sliding``: the object slides along the hand (its pose in the hand-root frame drifts) while
   the ground truth holds it.
4. ``drift``: slowly varying AR(1) errors on every channel.
5. ``jitter``: white Gaussian errors on every channel.
6. ``lag``: a first-order low-pass on root and object poses; errors grow with speed.
7. ``dropout``: short runs of lost frames (``valid = False``), frozen or perturbed.
8. ``hand_size``: the tracker's estimate of the hand's size, reported as ``meta["hand_scale"]``
   (the truth's size stays in ``meta["gt_hand_scale"]``); it touches no pose field.

Contact-dependent artefacts come first because they need the ground-truth contacts; lag acts on
the noisy track like a tracker's temporal smoothing; dropouts come last, so a frozen frame repeats
the last reported pose. The channels are the root position (m), the root rotation (rad), the 20
finger angles (rad), the object position (m) and the object rotation (rad). Rotation errors are
rotation vectors r turned into quaternions and multiplied on the left, q' = exp(r) ⊗ q: r is in
the world frame.

Seeding: every artefact draws from its own stream, child k of ``numpy.random.SeedSequence(seed)``
for the k-th name of `ARTEFACTS`, so switching one artefact off, or changing its magnitudes,
leaves the random draws of every other artefact unchanged, and the same seed, ground truth and
configuration give identical arrays. Contact-dependent artefacts read the ground-truth contacts
once per frame from MuJoCo (`hoic.physics.contacts.hand_object_contacts` at the kinematic pose).

The modules: `config` (the settings and presets), `contacts` (push-in, lift and sliding, from the
ground-truth contacts), `noise` (drift, jitter, lag, dropouts, the reported hand size), `events`
(what was drawn), `intervals` (runs, ramps and renewal intervals on the frame axis) and `model`
(`corrupt`).
"""

from hoic.benchmark.tracker.config import (
    ARTEFACTS,
    CHANNELS,
    PRESETS,
    ChannelStd,
    DriftConfig,
    DropoutConfig,
    HandSizeConfig,
    JitterConfig,
    LagConfig,
    LiftConfig,
    PushInConfig,
    SlidingConfig,
    TrackerConfig,
)
from hoic.benchmark.tracker.contacts import move_contact_points
from hoic.benchmark.tracker.events import TrackerEvents
from hoic.benchmark.tracker.model import MODEL, corrupt, corrupt_with_events, strip_ground_truth

__all__ = [
    "ARTEFACTS",
    "CHANNELS",
    "MODEL",
    "PRESETS",
    "ChannelStd",
    "DriftConfig",
    "DropoutConfig",
    "HandSizeConfig",
    "JitterConfig",
    "LagConfig",
    "LiftConfig",
    "PushInConfig",
    "SlidingConfig",
    "TrackerConfig",
    "TrackerEvents",
    "corrupt",
    "corrupt_with_events",
    "move_contact_points",
    "strip_ground_truth",
]
