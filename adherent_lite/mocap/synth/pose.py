"""Whole-body pose of the synthetic walker from its feet (steps 3–4 of :mod:`adherent_lite.mocap.synth`).

Taught in ``book/07_mocap_and_retargeting.ipynb``. :func:`synthesize` takes the foot trajectories
of a :class:`~adherent_lite.mocap.synth.gait.Gait` and builds every segment of the
:class:`~adherent_lite.mocap.skeleton.SyntheticSkeleton`:

* pelvis: horizontally, a zero-phase Gaussian smoothing of a ZMP-like reference that sits under the
  stance foot and moves across in double support (the lateral sway toward the stance leg);
  vertically, as high as the legs allow below a nominal height (the double-support dip, the "bob"),
  lowered by the crouch level (a crouch also sets the hips back and leans the trunk forward, and
  :mod:`~adherent_lite.mocap.synth.commands` and :mod:`~adherent_lite.mocap.synth.gait` make its
  steps slower and shorter); yaw follows the feet with a rotation toward the swinging leg, roll
  drops on the swing side;
* legs by analytic two-link inverse kinematics (knee in the plane of the foot direction); spine
  interpolating from the pelvis to a counter-rotating, slightly leaning thorax; a steady head that
  looks along the path; arms swinging in counter-phase with the legs, elbows flexing more on the
  forward swing.

Angles are in rad, lengths in m at scale 1 (a 1.75 m subject), times in s. Where a value is
"measured", it was measured on the brisk part (commanded speed > 1.1 m/s) of a 120 s forward clip,
seed 1, as amplitudes (half the 2.5–97.5 percentile range) about a 1 s moving average.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from adherent_lite.mocap.motion import HumanMotion, chain_positions
from adherent_lite.mocap.segments import SEGMENT_MAPS
from adherent_lite.mocap.skeleton import SyntheticSkeleton
from adherent_lite.mocap.synth.commands import Commands
from adherent_lite.mocap.synth.gait import NORMAL_SPEED, TOE_OUT, Gait, gait_stats
from adherent_lite.rigid import axis_rotation

# --- pelvis ------------------------------------------------------------------------------------------
FOOT_CENTRE = 0.04
"""How far ahead of the ankle the support point of a flat foot sits: near the middle of the sole,
which spans from the heel (0.05 behind the ankle) to the ball (0.145 ahead) of the skeleton."""
SWAY_SIGMA = 0.25
"""Gaussian smoothing of the ZMP-like support reference that gives the pelvis path: chosen so that
the lateral sway toward the stance foot is a few centimetres (measured: ±3.8 cm about the feet
midpoint, more than a walking person's pelvis, which moves about 4–5 cm side to side in all:
Saunders, Inman & Eberhart 1953, "The major determinants in normal and pathological gait")."""
HEADING_SIGMA = 0.3
"""Smoothing of the mean foot yaw that gives the pelvis heading: about a step period, so the heading
follows the path but not each step."""
FORE_AFT_SIGMA = 0.05
"""Light smoothing of the fore-aft separation of the ankles that drives pelvis yaw, thorax counter-rotation and arm swing."""
PELVIS_YAW_GAIN = 0.15
"""Pelvis yaw toward the forward leg per metre of fore-aft ankle separation, rad/m: the transverse
pelvic rotation of walking, about ±4° at normal speed (Saunders et al. 1953); measured ±5.4° with
the ankles ±0.62 m apart fore and aft."""
PELVIS_ROLL = 0.06
"""Pelvis drop on the swing side at mid-swing, rad (3.4°): the pelvic obliquity of walking, about
±4–5° (Saunders et al. 1953); measured ±2.9° after smoothing."""
ROLL_SIGMA = 0.04
"""Light smoothing of the pelvis roll (and of the thorax's compensation of it)."""
PELVIS_PITCH = (0.03, 0.20)
"""Forward pelvis tilt upright, and its increase at full crouch (chosen by eye)."""
CROUCH_HIPS_BACK = 0.50
"""How far the pelvis sits back behind the support point at full crouch, m at scale 1: people crouch
by folding at the hips with the hips behind the feet and the trunk leaning forward over them, so
the thighs tilt more than the shanks (whose forward tilt the ankle's dorsiflexion limits). Chosen
with :data:`CROUCH_DROP` and :data:`THORAX_LEAN` to match the retargeted head of thesis Table 6.4
(numbers at :data:`CROUCH_DROP`) with iCub's ankle off its −35° pitch limit: on 30 s crouched
clips, seed 0, retargeted onto iCub v2.7, the ankle sits within 1° of the limit in 7 % of the
crouched frames walking forward and 0 % backward or sideways (version 3, with the 0.21 m
:data:`CROUCH_DROP`). Version 2 (0.30 m back, 0.22 m drop): 27 % forward and 14 % backward; the
first choice (0.15 m back, 0.26 m drop): 59 % forward. A stance ankle at its limit cannot keep the
sole flat (in the version-2 crouched forward clip the stance sole tilted 7° at the 95th
percentile, 0° sideways), and the chapter-10 MANN trained on such data walked crouched sideways
and backward but not forward."""

# --- pelvis height -----------------------------------------------------------------------------------
KNEE_SOFTENING = (0.002, 0.006)
"""Nominal pelvis lowering below straight legs, at rest and extra at :data:`~adherent_lite.mocap.synth.gait.NORMAL_SPEED`:
near full extension the knee angle is very sensitive to height (2 mm of drop bends it ~8°), so a few
millimetres keep the stance knee softly bent as in people (measured: 9° at the 2nd percentile of the
knee angle, 74° at its peak in swing; people flex about 5–20° in stance and 60° in swing, Perry &
Burnfield, "Gait Analysis", 2010)."""
CROUCH_DROP = 0.21
"""Pelvis drop at full crouch, m at scale 1 (23 % of the 0.92 m standing pelvis height: a deep
crouched walk, not a squat). Chosen with :data:`CROUCH_HIPS_BACK` and the crouch share of
:data:`THORAX_LEAN` so that, retargeted onto iCub v2.7, the head of crouched walking is as much
lower and further forward than upright as in thesis Table 6.4 (0.150 m and 0.115 m). Measured on a
30 s crouched forward clip, seed 0, crouch level 0.78 on average (:func:`adherent_lite.mann.head.head_statistics`
over its walking frames): 0.168 m lower and 0.119 m forward (version 2, 0.22 m drop and 0.30 m
back: 0.160 m and 0.119 m, with the ankle at its limit more often; first tuning, 0.26 m drop and
0.15 m back: 0.150 m and 0.117 m; before it, drop 0.14, no hips back, crouch lean 0.40, pelvis
tilt 0.25: 0.058 m and 0.024 m). With the hips further back the same drop lowers the head more:
less of it is lost to the ankle pitch limit (−35°)."""
LEG_REACH = 0.997
"""Fraction of the full leg length (thigh + shank) the hip may be from the ankle: keeps the knee just
off full extension, where the two-link IK is singular (no frame of the tests' clips is clipped)."""
HEIGHT_SIGMA = 0.08
"""Smoothing of the pelvis height: chosen so that the double-support dip is smooth, with a vertical
bob of a few centimetres (measured: 8.6 cm from the 5th to the 95th percentile, more than the
about 5 cm of people, Saunders et al. 1953; ``tests/test_mocap_synth.py`` allows 2–10 cm)."""

# --- thorax, spine, head -------------------------------------------------------------------------------
THORAX_LEAN = (0.05, 0.03, 0.90)
"""Forward lean of the thorax: upright at rest, extra per m/s of speed (up to 1.5 m/s), extra at full
crouch (chosen with :data:`CROUCH_DROP`: at the mean crouch level 0.78 the trunk leans about 43°,
the torso ~30° on the pelvis)."""
THORAX_COUNTER = 0.2
"""Thorax yaw against the pelvis per metre of fore-aft ankle separation, rad/m: the shoulders turn
opposite to the pelvis in walking (chosen by eye; measured thorax-pelvis yaw ±12.5°)."""
THORAX_ROLL_COMPENSATION = 0.3
"""Share of the pelvis roll the thorax undoes: the trunk stays more upright than the pelvis (chosen)."""
SPINE_FRACTIONS = (("L5", 0.25), ("L3", 0.5), ("T12", 0.75))
"""Lumbar segments interpolate pelvis → thorax orientation evenly (slerp fraction of the way)."""
HEAD_SIGMA = 0.35
"""Smoothing of the heading the head looks along: a steady gaze that ignores the step-to-step pelvis yaw."""
HEAD_PITCH = (0.06, 0.08)
"""Downward head pitch upright and its increase at full crouch: looking a few metres ahead (chosen;
the head tilts at most 3.4° upright, the tests allow 12°)."""
NECK_FRACTION = 0.5
"""The neck's orientation is halfway between thorax and head."""

# --- arms -------------------------------------------------------------------------------------------
ARM_SWING_GAIN = 0.45
"""Shoulder flexion per metre of fore-aft ankle separation, rad/m, in counter-phase with the leg
(chosen by eye; measured: the hand swings ±16 cm fore and aft of the shoulder)."""
ARM_FLEX = (0.05, 0.25)
"""Mean shoulder flexion upright, and extra at full crouch (chosen)."""
ARM_LAG = 0.08
"""Smoothing of the shoulder flexion, s: the arms lag the legs a little."""
ARM_ABDUCTION = 0.10
"""Arms held slightly away from the body, rad (6°): so that the hands clear the hips."""
ELBOW_FLEX = (0.30, 0.35, 0.25)
"""Elbow flexion: at rest, extra per rad of forward shoulder flexion (the elbow bends more on the
forward swing), extra at full crouch (chosen)."""
WRIST_FLEX = 0.1
"""Slight wrist flexion, rad (chosen)."""

# Elementary rotations, batched over angle arrays: R_z(yaw) @ R_y(pitch) @ R_x(roll) compose the segments.
_rx, _ry, _rz = (functools.partial(axis_rotation, axis) for axis in "xyz")


@dataclass
class SynthClip:
    """A synthetic clip: the motion plus the gait facts it was built from (for tests and tables).

    ``contact`` (N, 2) is True where the left/right foot is on the ground (flat, or pivoting on
    its ball during heel rise); ``flat`` (N, 2) where it is flat; ``standing`` (N,) where the
    subject stands still; ``footsteps`` lists each touchdown (side, time, ankle x, y, yaw).
    """

    motion: HumanMotion
    commands: Commands
    contact: np.ndarray
    flat: np.ndarray
    standing: np.ndarray
    footsteps: list[dict]
    kind: str
    crouched: bool
    seed: int | None = None
    stats: dict = field(default_factory=dict)

    @property
    def n_stops(self) -> int:
        """Times the subject comes to a stop after walking (thesis Tables 5.1/6.1 "Stops")."""
        s = self.standing.astype(int)
        return int(np.sum(np.diff(s) == 1))

    @property
    def n_transitions(self) -> int:
        """Crouch↔upright transitions made while stepping (Table 6.1 "Transitions")."""
        c = self.commands.crouch > 0.5
        changes = np.flatnonzero(np.diff(c.astype(int)) != 0) + 1
        return int(np.sum(~self.standing[changes]))

    def summary(self) -> dict:
        """One row of the dataset table: duration, datapoints, stops, transitions and gait stats."""
        return {"motion": self.kind + (" (crouched)" if self.crouched else ""),
                "duration_min": self.motion.duration / 60.0, "datapoints": self.motion.n_frames,
                "stops": self.n_stops, "transitions": self.n_transitions, **self.stats}

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``path`` (.bvh) and its sidecar ``path.with_suffix('.json')`` (gait facts)."""
        from adherent_lite.mocap.bvh_writer import write_bvh

        path = Path(path)
        write_bvh(path, self.motion)
        facts = {"kind": self.kind, "crouched": self.crouched, "seed": self.seed, **self.summary(),
                 "footsteps": self.footsteps}
        path.with_suffix(".json").write_text(json.dumps(facts, indent=1, default=float))
        return path


def _slerp(Ra: np.ndarray, Rb: np.ndarray, f: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    rel = Rotation.from_matrix(np.swapaxes(Ra, -1, -2) @ Rb).as_rotvec()
    return Ra @ Rotation.from_rotvec(f * rel).as_matrix()


def _gauss(x: np.ndarray, sigma_s: float, fps: int) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(x, sigma_s * fps, axis=0, mode="nearest")


def _leg_ik(hip: np.ndarray, ankle: np.ndarray, forward: np.ndarray, l1: float, l2: float):
    """Thigh and shank world orientations putting the ankle at ``ankle`` (knee toward ``forward``).

    Returns (R_thigh, R_shank, clipped) with the segment z axes along the bones (pointing up, as in
    the N-pose) and the y axes along the knee axis.
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=1)
    d_max = (l1 + l2) * (1.0 - 1e-7)
    clipped = d > d_max
    u = d_vec / d[:, None]
    d = np.minimum(d, d_max)
    y = np.cross(forward, u)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    ahead = np.cross(u, y)
    cos_a = np.clip((l1**2 + d**2 - l2**2) / (2 * l1 * d), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    knee = hip + l1 * (cos_a[:, None] * u + sin_a[:, None] * ahead)
    foot = hip + d[:, None] * u

    def frame(z: np.ndarray) -> np.ndarray:
        z = z / np.linalg.norm(z, axis=1, keepdims=True)
        yy = y - np.sum(y * z, axis=1, keepdims=True) * z
        yy /= np.linalg.norm(yy, axis=1, keepdims=True)
        return np.stack([np.cross(yy, z), yy, z], axis=2)

    return frame(hip - knee), frame(knee - foot), clipped


def synthesize(commands: Commands, rng: np.random.Generator, height: float = 1.75, kind: str = "mixed",
               crouched: bool = False, seed: int | None = None) -> SynthClip:
    """Turn a command sequence into a :class:`SynthClip` (module docstring, steps 2–4)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator")
    sk = SyntheticSkeleton(height)
    fps = int(round(1.0 / (commands.t[1] - commands.t[0])))
    gait = Gait(commands, sk, rng, fps)
    gait.run()
    n, k = commands.t.size, sk.scale
    J = len(sk.names)
    idx = sk.index
    R = np.broadcast_to(np.eye(3), (n, J, 3, 3)).copy()

    # feet (0 = left, 1 = right)
    R_foot = [_rz(gait.yaw[s]) @ _ry(gait.pitch[s]) for s in (0, 1)]
    ankle = [np.concatenate([gait.ankle_xy[s], gait.ankle_z[s][:, None]], axis=1) for s in (0, 1)]

    # pelvis: horizontal from the smoothed support point, orientation from the feet
    centre = [ankle[s][:, :2] + np.einsum("nab,b->na", _rz(gait.yaw[s])[:, :2, :2], [FOOT_CENTRE * k, 0.0])
              for s in (0, 1)]
    zmp = gait.weight[0][:, None] * centre[0] + gait.weight[1][:, None] * centre[1]
    mean_yaw = np.angle(np.exp(1j * (gait.yaw[0] - TOE_OUT)) + np.exp(1j * (gait.yaw[1] + TOE_OUT)))
    heading = _gauss(np.unwrap(mean_yaw), HEADING_SIGMA, fps)
    crouch = commands.crouch
    back = CROUCH_HIPS_BACK * k * crouch  # crouching sits the hips back over the heels
    pelvis_xy = _gauss(zmp, SWAY_SIGMA, fps) - back[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1)
    rel = np.einsum("nba,nb->na", _rz(heading)[:, :2, :2], ankle[0][:, :2] - ankle[1][:, :2])
    fore_aft = _gauss(rel[:, 0], FORE_AFT_SIGMA, fps) / k  # left ankle ahead of the right, m (scale 1)
    pelvis_yaw = heading - PELVIS_YAW_GAIN * fore_aft  # the hip of the forward leg leads
    pelvis_roll = -PELVIS_ROLL * (gait.swing_bump[0] - gait.swing_bump[1])
    pelvis_pitch = PELVIS_PITCH[0] + PELVIS_PITCH[1] * crouch
    R_pelvis = _rz(pelvis_yaw) @ _ry(pelvis_pitch) @ _rx(_gauss(pelvis_roll, ROLL_SIGMA, fps))

    # pelvis height: nominal (lowered by crouching) but never beyond what the legs reach
    hip_off = [sk.offsets[idx("LeftUpperLeg")], sk.offsets[idx("RightUpperLeg")]]
    leg = sk.thigh + sk.shank
    speed = np.linalg.norm(np.gradient(pelvis_xy, 1.0 / fps, axis=0), axis=1)
    soft = KNEE_SOFTENING[0] + KNEE_SOFTENING[1] * np.clip(speed / NORMAL_SPEED, 0.0, 1.0)
    z_nom = sk.standing_pelvis_height - k * soft - CROUCH_DROP * k * crouch
    z_max = np.full(n, np.inf)
    for s in (0, 1):
        hip_rel = R_pelvis @ hip_off[s]
        dxy = np.linalg.norm(pelvis_xy + hip_rel[:, :2] - ankle[s][:, :2], axis=1)
        reach = np.sqrt(np.clip((LEG_REACH * leg) ** 2 - dxy**2, 0.0, None))
        z_max = np.minimum(z_max, ankle[s][:, 2] + reach - hip_rel[:, 2])
    pelvis_z = np.minimum(_gauss(np.minimum(z_nom, z_max), HEIGHT_SIGMA, fps), z_max)
    pelvis = np.concatenate([pelvis_xy, pelvis_z[:, None]], axis=1)
    R[:, idx("Pelvis")] = R_pelvis

    clipped = np.zeros(n, bool)
    for s, (thigh, shank, foot, toe) in enumerate((("LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "LeftToe"),
                                                   ("RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToe"))):
        hip = pelvis + R_pelvis @ hip_off[s]
        fwd = R_foot[s][:, :, 0].copy()
        fwd[:, 2] = 0.0
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        R_t, R_s, c = _leg_ik(hip, ankle[s], fwd, sk.thigh, sk.shank)
        clipped |= c
        R[:, idx(thigh)], R[:, idx(shank)], R[:, idx(foot)] = R_t, R_s, R_foot[s]
        R[:, idx(toe)] = R_foot[s] @ _ry(gait.toe_rel[s])

    # thorax: counter-rotation, lean (more when crouched or fast), partial roll compensation
    lean = THORAX_LEAN[0] + THORAX_LEAN[1] * np.clip(speed, 0, 1.5) + THORAX_LEAN[2] * crouch
    R_t8 = (_rz(heading + THORAX_COUNTER * fore_aft) @ _ry(lean)
            @ _rx(-THORAX_ROLL_COMPENSATION * _gauss(pelvis_roll, ROLL_SIGMA, fps)))
    R[:, idx("T8")] = R_t8
    for name, f in SPINE_FRACTIONS:
        R[:, idx(name)] = _slerp(R_pelvis, R_t8, f)
    R_head = _rz(_gauss(heading, HEAD_SIGMA, fps)) @ _ry(HEAD_PITCH[0] + HEAD_PITCH[1] * crouch)
    R[:, idx("Head")] = R_head
    R[:, idx("Neck")] = _slerp(R_t8, R_head, NECK_FRACTION)

    # arms: counter-phase swing driven by the feet's fore-aft separation in the heading frame
    for side, (clav, upper, fore, hand, sign) in enumerate((("LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand", 1.0),
                                                            ("RightShoulder", "RightUpperArm", "RightForeArm", "RightHand", -1.0))):
        flex = ARM_FLEX[0] + ARM_FLEX[1] * crouch + ARM_SWING_GAIN * (-sign) * fore_aft
        flex = _gauss(flex, ARM_LAG, fps)
        R_ua = R_t8 @ _rx(sign * ARM_ABDUCTION) @ _ry(-flex)
        elbow = ELBOW_FLEX[0] + ELBOW_FLEX[1] * np.clip(flex, 0.0, None) + ELBOW_FLEX[2] * crouch
        R_fa = R_ua @ _ry(-elbow)
        R[:, idx(clav)], R[:, idx(upper)], R[:, idx(fore)] = R_t8, R_ua, R_fa
        R[:, idx(hand)] = R_fa @ _ry(-WRIST_FLEX)
    for j, p in enumerate(sk.parents):
        if sk.is_end_site[j]:
            R[:, j] = R[:, p]

    positions = chain_positions(sk.parents, sk.offsets, pelvis, R)
    t = commands.t
    motion = HumanMotion(t=t, names=sk.names, parents=sk.parents, positions=positions, orientations=R,
                         offsets=sk.offsets, is_end_site=sk.is_end_site, segment_map=SEGMENT_MAPS["xsens"],
                         source=f"synthetic {kind}{' crouched' if crouched else ''} (seed {seed})",
                         metadata={"format": "synthetic", "height": height})
    contact, flat = gait.contact.T.copy(), gait.flat.T.copy()
    stats = gait_stats(gait, contact, fps)
    stats["ik_clipped_frames"] = int(clipped.sum())
    return SynthClip(motion=motion, commands=commands, contact=contact, flat=flat, standing=gait.standing.copy(),
                     footsteps=gait.footsteps, kind=kind, crouched=crouched, seed=seed, stats=stats)
