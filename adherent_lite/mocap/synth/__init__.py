"""Synthetic human walking, written as BVH at 60 Hz (the book's stand-in for the thesis dataset).

The thesis trains on about an hour of Xsens motion capture (Table 5.1: forward, backward, side,
diagonal and mixed walking with continuous steering, stops and restarts) plus 25 minutes of
crouched walking with crouch↔upright transitions (Table 6.1). That data cannot ship with the book,
so this package makes motions with the same structure from a seeded procedural gait model. **The
shipped data are synthetic**; :func:`adherent_lite.mocap.read_bvh` reads real CMU clips and
:func:`adherent_lite.mocap.read_adherent_log` the real dataset through the same pipeline.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

How a clip is made (one module per step)
----------------------------------------
1. Commands (:mod:`~adherent_lite.mocap.synth.commands`): a joystick-like command process
   (:func:`joystick_commands`) draws, segment by segment, a planar velocity in the body frame, a
   yaw rate with a slow wander (continuous steering), stops, and for crouched sets a crouch level;
   commands are low-pass filtered like a thumb on a stick and have a small dead zone. Integrating
   them gives a body reference path c(t), θ(t).
2. Footsteps and feet (:mod:`~adherent_lite.mocap.synth.gait`): each swing foot lands where the
   body reference will be half a step after touchdown, offset sideways by half the step width, so
   consecutive footprints are v·T apart (step length L and period T follow the human walk ratio
   L ≈ 0.0065 m·min × cadence for forward walking, a shorter one backwards; double support takes
   20–35 % of each step, more when slow). Stance feet are flat and do not move; in the double
   support before lift-off the heel rises, the foot pivoting about the ball, which stays put; swing
   feet follow minimum-jerk paths with a clearance bump and a toes-down/toes-up pitch profile.
3. Pelvis (:mod:`~adherent_lite.mocap.synth.pose`): horizontally, a zero-phase Gaussian smoothing
   of a ZMP-like reference that sits under the stance foot and moves across in double support
   (this gives the lateral sway toward the stance leg); vertically, as high as the legs allow below
   a nominal height (this gives the double-support dip, the "bob"), lowered by the crouch level;
   yaw follows the feet with a rotation toward the swinging leg, roll drops on the swing side.
4. The rest of the body (:mod:`~adherent_lite.mocap.synth.pose`): legs by analytic two-link
   inverse kinematics (knee in the plane of the foot direction); spine interpolating from the
   pelvis to a counter-rotating, slightly leaning thorax; a steady head that looks along the path;
   arms swinging in counter-phase with the legs, elbows flexing more on the forward swing.

:mod:`~adherent_lite.mocap.synth.dataset` makes whole clips and the Table 5.1/6.1-sized dataset,
and is the ``adherent-lite synth-mocap`` command. The skeleton is
:class:`~adherent_lite.mocap.skeleton.SyntheticSkeleton` (Xsens segment names). Every number of the
model is a named constant of its module, documented with its source (thesis table, human gait
literature) or its reason. Everything is deterministic for a seed.

>>> clip = generate_clip("forward", duration=6.0, seed=1)
>>> clip.motion.frame_rate, clip.motion.n_frames
(60.0, 360)
"""

from adherent_lite.mocap.synth.commands import FPS, KINDS, Commands, joystick_commands
from adherent_lite.mocap.synth.dataset import (TABLE_5_1_MINUTES, TABLE_6_1_MINUTES, VERSION, dataset_plan,
                                               dataset_summary, default_dataset_dir, generate_clip, generate_dataset,
                                               synth_mocap_main)
from adherent_lite.mocap.synth.pose import SynthClip, synthesize

__all__ = ["FPS", "KINDS", "TABLE_5_1_MINUTES", "TABLE_6_1_MINUTES", "Commands", "joystick_commands", "SynthClip",
           "synthesize", "generate_clip", "dataset_plan", "default_dataset_dir", "generate_dataset", "dataset_summary",
           "synth_mocap_main", "VERSION"]
