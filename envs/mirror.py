"""Sagittal (x-z plane) mirror maps of the observation (f) and the action (g_s), paper Section III and Fig. 4.

Both are signed permutations, ``f(s) = s[..., OBS_PERM] * OBS_SIGN`` and ``g(a) = a[..., ACT_PERM] * ACT_SIGN``.

Observation (38), by the paper's two categories:

| index | quantity | category | mirror |
|---|---|---|---|
| 0-22 | joint positions, ``kernel.joints`` order | A (legs, arms) and B (waist) | R<->L swapped, signs below |
| 23-25 | right foot CoP x, CoP y, normal force | A | swapped with 26-28, CoP y negated |
| 26-28 | left foot CoP x, CoP y, normal force | A | swapped with 23-25, CoP y negated |
| 29-31 | torso linear velocity x, y, z (pelvis frame) | B | y inverted |
| 32-34 | torso angular velocity x, y, z (pelvis frame) | B | x (roll rate) and z (yaw rate) inverted |
| 35 | torso height | B | unchanged |
| 36 | torso pitch | B | unchanged |
| 37 | torso roll | B | inverted |

Joint positions: the right and left legs and arms are swapped; the roll and yaw joints (HipLat, HipYaw, AnkLat,
ShLat, ShYaw) are negated, the pitch joints kept; of the waist, WaistLat (roll) and WaistYaw are inverted, WaistSag
unchanged (``kernel.coman.MIRROR_PERM`` / ``MIRROR_SIGN``).

Action (35): 23 joint residuals (mirrored like the joint positions), then the 12 kernel parameters of
``kernel.MODULATED_FIELDS``: step length x (unchanged), step length y (inverted), COM height (unchanged), K_Phi
(roll, roll rate, pitch, pitch rate: unchanged, the gains of a mirrored controller are the same), K_zeta (x, x rate,
y, y rate: unchanged), step time (unchanged).
"""

from __future__ import annotations

import jax
import numpy as np

import kernel
from envs import constants
from kernel import coman

# The observation's blocks in order: (name, size). The one statement of the layout; ``assemble_obs`` builds the
# observation from named blocks in this order, ``OBS`` gives each block's slice, the mirror table is built from it.
OBS_BLOCKS: tuple[tuple[str, int], ...] = (
    ("joint_pos", 23),  # kernel.joints order [rad]
    ("right_foot", 3),  # CoP x, CoP y in the sole frame [m], normal force [N]
    ("left_foot", 3),
    ("torso_linvel", 3),  # pelvis frame [m/s]
    ("torso_gyro", 3),  # pelvis frame [rad/s]
    ("torso_height", 1),  # pelvis height [m]
    ("torso_pitch", 1),  # [rad]
    ("torso_roll", 1),  # [rad]
)


def _slices(layout: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    out, start = {}, 0
    for name, size in layout:
        out[name] = slice(start, start + size)
        start += size
    return out


OBS: dict[str, slice] = _slices(OBS_BLOCKS)
NUM_OBS = OBS["torso_roll"].stop  # 38
NUM_RESIDUALS = len(coman.MIRROR_PERM)  # 23, one per joint
NUM_PARAMS = kernel.num_modulated()  # 12, in kernel.MODULATED_FIELDS order
NUM_ACTIONS = NUM_RESIDUALS + NUM_PARAMS
RESIDUALS = slice(0, NUM_RESIDUALS)  # a[:23]: joint residuals, kernel.joints order
PARAMS = slice(NUM_RESIDUALS, NUM_ACTIONS)  # a[23:]: kernel parameters, kernel.MODULATED_FIELDS order


def assemble_obs(blocks: dict[str, jax.Array], layout: tuple[tuple[str, int], ...] = OBS_BLOCKS) -> jax.Array:
    """A vector from its named blocks (each (size,)), checked against ``layout`` (default ``OBS_BLOCKS``; the
    critic's ``PRIVILEGED_BLOCKS``) at trace time."""
    if tuple(blocks) != tuple(name for name, _ in layout):
        raise ValueError(f"observation blocks {tuple(blocks)} are not the layout's {tuple(n for n, _ in layout)}")
    for name, size in layout:
        if blocks[name].shape != (size,):
            raise ValueError(f"observation block {name!r} has shape {blocks[name].shape}; expected ({size},)")
    return jax.numpy.concatenate(list(blocks.values()))


def _obs_tables() -> tuple[np.ndarray, np.ndarray]:
    perm, sign = np.arange(NUM_OBS), np.ones(NUM_OBS, np.float32)

    def block(name: str) -> np.ndarray:
        return np.arange(NUM_OBS)[OBS[name]]

    j = block("joint_pos")
    perm[j], sign[j] = j[coman.MIRROR_PERM], coman.MIRROR_SIGN
    right, left = block("right_foot"), block("left_foot")
    perm[right], perm[left] = left, right  # feet swapped ...
    sign[[right[1], left[1]]] = -1.0  # ... CoP y inverted
    sign[block("torso_linvel")[1]] = -1.0  # lateral velocity
    sign[block("torso_gyro")[[0, 2]]] = -1.0  # roll rate, yaw rate
    sign[block("torso_roll")] = -1.0  # roll; height and pitch unchanged
    return perm, sign


def _action_tables() -> tuple[np.ndarray, np.ndarray]:
    perm = list(coman.MIRROR_PERM) + list(range(NUM_RESIDUALS, NUM_RESIDUALS + NUM_PARAMS))
    sign = list(coman.MIRROR_SIGN) + list(kernel.param_mirror_signs())  # step length y inverted
    return np.asarray(perm), np.asarray(sign, np.float32)


OBS_PERM, OBS_SIGN = _obs_tables()
ACT_PERM, ACT_SIGN = _action_tables()
assert OBS_PERM.shape == (NUM_OBS,) and ACT_PERM.shape == (NUM_ACTIONS,)
assert sorted(OBS_PERM) == list(range(NUM_OBS)) and sorted(ACT_PERM) == list(range(NUM_ACTIONS))


# The critic's privileged block (env option ``privileged_obs=true``): appended after the 38 observations, read by the
# critic only (the policy's input is the first NUM_OBS); the push schedule that the observations cannot show.
PRIVILEGED_BLOCKS: tuple[tuple[str, int], ...] = (
    ("time_to_push", 1),  # [s] to the next push onset
    ("time_since_push", 1),  # [s] since the last push onset (or the reset), at most the push interval's upper bound
    ("push_force", 2),  # [kN] the last push's horizontal force in the heading frame (x forward, y left); 0 before one
    ("push_active", 1),  # 1 if the push acted in the env step just run (its action_repeat control steps)
)
PRIVILEGED: dict[str, slice] = _slices(PRIVILEGED_BLOCKS)
NUM_PRIVILEGED = PRIVILEGED["push_active"].stop  # 5
PRIVILEGED_SIGN = np.ones(NUM_PRIVILEGED, np.float32)
PRIVILEGED_SIGN[PRIVILEGED["push_force"].start + 1] = -1.0  # mirrored in place: the lateral force inverted


def obs_tables(privileged: bool) -> tuple[np.ndarray, np.ndarray]:
    """The observation mirror (perm, sign), with the privileged block (each entry mirrored in place) when asked."""
    if not privileged:
        return OBS_PERM, OBS_SIGN
    perm = np.concatenate([OBS_PERM, NUM_OBS + np.arange(NUM_PRIVILEGED)])
    return perm, np.concatenate([OBS_SIGN, PRIVILEGED_SIGN])


def mirror_obs(obs: jax.Array) -> jax.Array:
    """f: the observation of the mirrored state (..., 38)."""
    return obs[..., OBS_PERM] * OBS_SIGN


def mirror_action(action: jax.Array) -> jax.Array:
    """g_s: the mirrored action (..., 35)."""
    return action[..., ACT_PERM] * ACT_SIGN


def mirror_qpos(qpos: jax.Array) -> jax.Array:
    """Mirror of the robot's generalised position (30,): root y negated, quaternion (w, -x, y, -z), joints mirrored."""
    pos = qpos[..., 0:3] * np.array([1.0, -1.0, 1.0], np.float32)
    quat = qpos[..., 3:7] * np.array([1.0, -1.0, 1.0, -1.0], np.float32)
    joints = qpos[..., constants.JOINT_QPOS][..., coman.MIRROR_PERM] * coman.MIRROR_SIGN.astype(np.float32)
    return jax.numpy.concatenate([pos, quat, joints, qpos[..., 30:]], axis=-1)


def mirror_qvel(qvel: jax.Array) -> jax.Array:
    """Mirror of the robot's generalised velocity (29,): linear (x, -y, z), angular (-x, y, -z), joints mirrored."""
    lin = qvel[..., 0:3] * np.array([1.0, -1.0, 1.0], np.float32)
    ang = qvel[..., 3:6] * np.array([-1.0, 1.0, -1.0], np.float32)
    joints = qvel[..., constants.JOINT_QVEL][..., coman.MIRROR_PERM] * coman.MIRROR_SIGN.astype(np.float32)
    return jax.numpy.concatenate([lin, ang, joints, qvel[..., 29:]], axis=-1)
