"""The gait kernel: parameters, state and one control step (paper Section II, Fig. 2; Section III-C parameters).

``step(params, state, sensors) -> (joint_targets, state)`` runs the online planners (footsteps, step timing, swing
spline, LIP COM plan, DCM plan, eq. 1 step adjustment) and the PD controllers (torso eq. 2, DCM tracker eq. 4), then
the leg IK, once per control period ``CONTROL_DT``. It is pure and has no Python control flow on traced values, so it
can be jitted and vmapped over any leading batch of (params, state, sensors).

Frames: world (x forward, y left, z up); the *heading frame* is the world frame turned by the measured torso yaw.

* Support leg: the kernel commands the pelvis at ``c_cmd - R_z(psi) (COM_OFFSET_XY + com_bias)`` with
  ``c_cmd = c_d - u_zeta`` (DCM tracker, eq. 4), at height ``com_height - COM_ABOVE_PELVIS`` above the support sole,
  with orientation ``(roll, pitch) = Phi_d - u_Phi`` (torso PD, eq. 2; ``Phi_d = 0``) in the heading frame; the support
  foot stays flat where it was measured at touchdown, and its joint targets are the IK of the foot relative to
  that commanded pelvis.
* Swing leg: the cubic spline to the (eq. 1 adjusted) foothold is a world-frame target; it is expressed in the
  *measured* pelvis frame (IMU attitude; pelvis position from the measured support sole and the support leg's FK of
  ``Sensors.joint_pos``), so servo compliance or a push that tilts the robot does not move the landing point.
* ``com_bias`` slowly integrates the measured-minus-planned COM (``COM_BIAS_TAU``) so that a steady COM offset (model
  mismatch, servo sag) is corrected instead of being read by eq. 1 as a DCM error.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from kernel import coman
from kernel.controllers import dcm_tracker, saturate, torso_pd
from kernel.dcm import StepLimits, adjust_footstep, clamp_footstep, measured_dcm
from kernel.ik import LEFT, RIGHT, leg_fk, leg_ik
from kernel.lip import dcm_of, dcm_rate_of, lip_bvp, lip_omega
from kernel.planners import next_footstep, step_timing, support_switch
from kernel.rotations import rot_x, rot_y, rot_z, rotate_z_2d, rpy_to_matrix
from kernel.swing import swing_foot_trajectory
from kernel.types import Sensors

CONTROL_DT = 0.005  # control period of the kernel [s] (200 Hz)

# Hard safety clamps applied inside ``step`` (whatever the policy asks).
STEP_TIME_BOUNDS = (0.15, 0.6)  # [s]
COM_HEIGHT_BOUNDS = (0.40, 0.52)  # [m] (pelvis 0.368-0.488 above the sole; leg reach 0.517)
# Controller output saturations.
TORSO_U_MAX = np.array([0.1, 0.3])  # (roll, pitch) [rad] (GitHub MohammadKasaei/HumanoidWalking: roll 0.1, pitch 0.3)
DCM_U_MAX = 0.04  # per axis [m]
# Eq. (1) step adjustment acts on the DCM error beyond this dead band [m], i.e. when the DCM tracker (output
# saturated at DCM_U_MAX) is taken to be unable to absorb it; without a dead band the small constant adjustments
# turn the robot while walking in place (the push measurements behind 0.02 m: docs/kernel_notes.md).
DCM_STEP_DEADBAND = 0.02
DCM_RATE_FILTER_TAU = 0.02  # first-order filter on the finite-difference DCM rate [s]
SWING_FREEZE = 0.9  # after this fraction of the swing the landing foothold is frozen [-]
# Slow estimate of the COM-pelvis offset error (model mismatch, servo sag): the measured COM minus the planned COM,
# low-passed with this time constant and clipped; the pelvis command subtracts it (an integral action that keeps
# a steady COM offset from being read as a DCM error by eq. 1, which would make the robot walk away).
COM_BIAS_TAU = 2.0  # [s]
COM_BIAS_MAX = 0.05  # [m]
STEP_LIMITS = StepLimits(max_length=0.20, min_width=0.12, max_width=0.36)  # reachable: see tests/kernel/test_gait


class Params(NamedTuple):
    """Kernel parameters (every field may carry leading batch dimensions).

    The policy modulates ``step_length``, ``com_height``, ``k_torso``, ``k_dcm`` and ``step_time`` (ranges in
    ``policy_param_ranges``); ``swing_height``, ``foot_separation`` and ``ds_ratio`` are settings.
    """

    step_length: jax.Array  # (2,) step length (x, y) per step, heading frame [m]; zero = walking in place
    com_height: jax.Array  # () COM height above the support sole c_z (sets omega and the pelvis height) [m]
    k_torso: jax.Array  # (4,) K_Phi of eq. 2: roll [-], roll rate [s], pitch [-], pitch rate [s]
    k_dcm: jax.Array  # (4,) K_zeta of eq. 4: x position [-], x rate [s], y position [-], y rate [s]
    step_time: jax.Array  # () step (stride) duration T [s]
    swing_height: jax.Array  # () swing-foot apex height [m]
    foot_separation: jax.Array  # () lateral distance between the feet [m]
    ds_ratio: jax.Array  # () double-support fraction of a step [-]


class State(NamedTuple):
    """Kernel internal state (world frame; leading batch dimensions allowed)."""

    phase_time: jax.Array  # () time since the current step started [s]
    support: jax.Array  # () int32, 0 = right foot supports (left swings), 1 = left supports
    step_count: jax.Array  # () int32, completed steps since the kernel was anchored
    anchored: jax.Array  # () bool, False until the world-frame plan has been anchored on measured feet
    support_pos: jax.Array  # (3,) support sole position, measured at touchdown [m]
    swing_start: jax.Array  # (3,) swing sole position at lift-off (measured at the last switch) [m]
    swing_target: jax.Array  # (2,) current (adjusted, clamped) landing foothold of the swing foot [m]
    com_start: jax.Array  # (2,) COM boundary value at the start of the step (LIP BVP c_0) [m]
    dcm_prev: jax.Array  # (2,) measured DCM at the previous control cycle [m]
    dcm_rate: jax.Array  # (2,) filtered measured DCM rate [m/s]
    ik_clamped: jax.Array  # (2,) bool [right, left]: the last IK target was outside the workspace/limits
    com_bias: jax.Array  # (2,) estimated COM offset error (measured - planned), heading frame [m]


def _default_values() -> dict[str, np.ndarray]:
    """``default_params`` as float32 numpy arrays (no JAX backend needed: the envs' tables are built from these at
    import, before ``jax.distributed.initialize`` may run)."""
    f32 = np.float32
    return {
        "step_length": np.zeros(2, f32),
        "com_height": np.asarray(coman.HIP_TO_ANKLE_HEIGHT + coman.ANKLE_TO_SOLE + coman.COM_ABOVE_PELVIS, f32),
        "k_torso": np.asarray([0.5, 0.05, 1.0, 0.05], f32),
        "k_dcm": np.asarray([1.0, 0.0, 1.0, 0.0], f32),
        "step_time": np.asarray(0.30, f32),
        "swing_height": np.asarray(0.03, f32),
        "foot_separation": np.asarray(0.17, f32),
        "ds_ratio": np.asarray(0.1, f32),
    }


def default_params() -> Params:
    """COMAN defaults that walk in place.

    Values from the paper author's COMAN code (GitHub MohammadKasaei/HumanoidWalking): step time 0.30 s, swing
    height 0.03 m, feet 0.17 m apart, hip-to-ankle height 0.365 m.
    """
    return Params(**{name: jnp.asarray(value) for name, value in _default_values().items()})


# Policy-modulated fields, in the order of a flat action vector (see params_from_action).
MODULATED_FIELDS = ("step_length", "com_height", "k_torso", "k_dcm", "step_time")


def policy_param_ranges() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(low, high) of every policy-modulated field, around ``default_params()``.

    ``params_from_action`` maps a policy action ``a`` in [-1, 1] onto them piecewise linearly through the default.
    Every value in these boxes keeps the legs inside the IK workspace and the joint limits for walking in place
    (checked in tests/kernel/test_gait.py):

    - ``step_length``: x in [-0.05, 0.05] m, y in [-0.03, 0.03] m per step (the step clamp keeps feet >= 0.12 m apart);
    - ``com_height``: default +- 0.03 m (hip-to-ankle 0.335-0.395 m against a 0.427 m leg);
    - ``k_torso``, ``k_dcm``: each gain in [0, 2 x default] (rate gains whose default is 0 or small: [0, 0.1] s);
    - ``step_time``: [0.2, 0.5] s (the author's COMAN clamp).
    """
    d = _default_values()
    ch = float(d["com_height"])
    k_torso_hi = np.maximum(2.0 * d["k_torso"], [0.0, 0.1, 0.0, 0.1])
    k_dcm_hi = np.maximum(2.0 * d["k_dcm"], [0.0, 0.1, 0.0, 0.1])
    return {
        "step_length": (np.array([-0.05, -0.03], np.float32), np.array([0.05, 0.03], np.float32)),
        "com_height": (np.array(ch - 0.03, np.float32), np.array(ch + 0.03, np.float32)),
        "k_torso": (np.zeros(4, np.float32), k_torso_hi.astype(np.float32)),
        "k_dcm": (np.zeros(4, np.float32), k_dcm_hi.astype(np.float32)),
        "step_time": (np.array(0.2, np.float32), np.array(0.5, np.float32)),
    }


def num_modulated() -> int:
    """Length of the flat action vector of ``params_from_action`` (12); from shapes alone, so that importing the
    envs does not start a JAX backend (``jax.distributed.initialize`` must come first)."""
    return int(sum(np.size(lo) for lo, _ in policy_param_ranges().values()))


def params_from_action(action: jax.Array, base: Params | None = None) -> Params:
    """Map a flat policy action (..., 12) in [-1, 1] to kernel parameters (fields in ``MODULATED_FIELDS`` order).

    Piecewise linear per entry: a = -1 gives the low end of ``policy_param_ranges()``, a = 0 the ``base`` value
    (default ``default_params()``), a = +1 the high end, so a policy that outputs 0 runs the kernel unchanged. A
    ``base`` step length other than the default (a walking command) shifts the step-length range with it; the other
    ranges are absolute. Fields outside ``MODULATED_FIELDS`` come from ``base``. The one map from actions to
    parameters: the envs call it.
    """
    with jax.ensure_compile_time_eval():
        default: Params = jax.tree.map(np.asarray, default_params())
    base = default if base is None else base
    a = jnp.clip(action, -1.0, 1.0)
    batch = a.shape[:-1]
    fields = base._asdict()
    i = 0
    for name, (lo, hi) in policy_param_ranges().items():
        n = int(np.size(lo))
        mid = jnp.asarray(getattr(base, name), jnp.float32).reshape(-1)
        shift = (mid - jnp.asarray(getattr(default, name)).reshape(-1)) if name == "step_length" else 0.0
        lo_, hi_ = jnp.asarray(lo).reshape(-1) + shift, jnp.asarray(hi).reshape(-1) + shift
        x = a[..., i : i + n]
        v = jnp.where(x >= 0, mid + x * (hi_ - mid), mid + x * (mid - lo_))
        fields[name] = v.reshape(batch + np.shape(lo))
        i += n
    for name in fields:
        if name not in MODULATED_FIELDS:
            fields[name] = jnp.broadcast_to(fields[name], batch + jnp.shape(fields[name]))
    return Params(**fields)


def param_mirror_signs() -> np.ndarray:
    """(12,) sign of each parameter action under the sagittal mirror, in ``params_from_action`` order: the lateral
    step length flips, every other parameter (forward step, COM height, gains, step time) is its own mirror."""
    signs = {"step_length": np.array([1.0, -1.0])}
    return np.concatenate(
        [signs.get(name, np.ones(int(np.size(lo)))) for name, (lo, _) in policy_param_ranges().items()]
    ).astype(np.float32)


def _upper_body_targets(dtype) -> jax.Array:
    return jnp.asarray(np.concatenate([coman.WAIST_TARGETS, coman.RIGHT_ARM_TARGETS, coman.LEFT_ARM_TARGETS]), dtype)


def standing_targets(params: Params | None = None) -> jax.Array:
    """Joint targets (23,) [rad] of the neutral double-support stance: feet ``foot_separation`` apart under the
    pelvis, pelvis ``com_height - COM_ABOVE_PELVIS`` above the soles, upright. Useful as the reset posture."""
    p = default_params() if params is None else params
    z = -(p.com_height - coman.COM_ABOVE_PELVIS)
    half = 0.5 * p.foot_separation
    off = jnp.asarray(coman.COM_OFFSET_XY, jnp.float32)  # feet midpoint under the COM, not under the pelvis
    eye = jnp.eye(3, dtype=jnp.float32)
    dx = off[0] - coman.ZMP_OFFSET_X
    q_r, _ = leg_ik(jnp.stack([dx, off[1] - half, z]), eye, RIGHT)
    q_l, _ = leg_ik(jnp.stack([dx, off[1] + half, z]), eye, LEFT)
    return jnp.concatenate([q_r, q_l, _upper_body_targets(jnp.float32)])


def _zmp_offset(heading: jax.Array, dtype) -> jax.Array:
    """(..., 2) offset of the planned ZMP from the sole-frame origin, world frame [m] (``coman.ZMP_OFFSET_X``)."""
    off = jnp.asarray([coman.ZMP_OFFSET_X, 0.0], dtype)
    return rotate_z_2d(jnp.broadcast_to(off, jnp.shape(heading) + (2,)), heading)


def _expand(cond: jax.Array, like: jax.Array) -> jax.Array:
    """Append trailing unit axes to ``cond`` so that it broadcasts against ``like``."""
    return cond.reshape(cond.shape + (1,) * (like.ndim - cond.ndim))


def _anchored(state: State, sensors: Sensors) -> State:
    """Anchor the world-frame plan on the measured feet and COM (first call after ``init_state`` without sensors)."""
    right, left = sensors.foot_pos[..., 0, :], sensors.foot_pos[..., 1, :]
    is_left = (state.support == 1)[..., None]
    support_pos = jnp.where(is_left, left, right)
    swing_pos = jnp.where(is_left, right, left)
    dcm = sensors.com_pos[..., :2]  # at rest; the velocity term is added by the first step's measurement
    return state._replace(
        anchored=jnp.ones_like(state.anchored),
        support_pos=support_pos,
        swing_start=swing_pos,
        swing_target=swing_pos[..., :2],
        com_start=sensors.com_pos[..., :2],
        dcm_prev=dcm,
        dcm_rate=jnp.zeros_like(dcm),
        step_count=jnp.zeros_like(state.step_count),
        com_bias=jnp.zeros_like(state.com_bias),
    )


def init_state(
    sensors: Sensors | None = None,
    phase: jax.Array | float = 0.0,
    first_swing_left: jax.Array | bool = True,
    params: Params | None = None,
) -> State:
    """Initial kernel state.

    Args:
      sensors: measured state at reset. If given, the plan is anchored now on the measured feet and COM; if
        ``None``, the state is a placeholder anchored by the first ``step`` call.
      phase: fraction of the first step already elapsed, in [0, 1) (randomisable; may be traced).
      first_swing_left: True if the left foot swings first (right support) (randomisable; may be traced).
      params: used for the step time that converts ``phase`` to seconds (default ``default_params()``).

    Returns:
      The ``State`` (unbatched unless the arguments are batched; vmap it for a batch).
    """
    p = default_params() if params is None else params
    f32 = jnp.float32
    support = jnp.where(jnp.asarray(first_swing_left), 0, 1).astype(jnp.int32)
    half = 0.5 * p.foot_separation
    sigma = jnp.where(support == 0, -1.0, 1.0)  # support foot y sign
    zero3 = jnp.zeros(3, f32)
    state = State(
        phase_time=(jnp.clip(jnp.asarray(phase, f32), 0.0, 0.999) * jnp.clip(p.step_time, *STEP_TIME_BOUNDS)),
        support=support,
        step_count=jnp.asarray(0, jnp.int32),
        anchored=jnp.asarray(False),
        support_pos=zero3.at[1].set(sigma * half),
        swing_start=zero3.at[1].set(-sigma * half),
        swing_target=jnp.stack([jnp.asarray(0.0, f32), -sigma * half]),
        com_start=jnp.zeros(2, f32),
        dcm_prev=jnp.zeros(2, f32),
        dcm_rate=jnp.zeros(2, f32),
        ik_clamped=jnp.zeros(2, bool),
        com_bias=jnp.zeros(2, f32),
    )
    if sensors is not None:
        state = _anchored(state, sensors)
    return state


def mirror_state(state: State) -> State:
    """Sagittal (x-z plane) mirror of the kernel state: left/right support swapped, lateral (y) quantities negated.

    A mirrored robot (mirrored sensors) driven by the mirrored state produces mirrored joint targets
    (``coman.MIRROR_SIGN * q[coman.MIRROR_PERM]``) and evolves into the mirror of the original state.
    """
    flip = jnp.asarray([1.0, -1.0, 1.0])
    return state._replace(
        support=1 - state.support,
        support_pos=state.support_pos * flip,
        swing_start=state.swing_start * flip,
        swing_target=state.swing_target * flip[:2],
        com_start=state.com_start * flip[:2],
        dcm_prev=state.dcm_prev * flip[:2],
        dcm_rate=state.dcm_rate * flip[:2],
        ik_clamped=state.ik_clamped[..., ::-1],
        com_bias=state.com_bias * flip[:2],
    )


def mirror_params(params: Params) -> Params:
    """Sagittal mirror of the parameters: only the lateral step length changes sign."""
    return params._replace(step_length=params.step_length * jnp.asarray([1.0, -1.0]))


def mirror_joints(q: jax.Array) -> jax.Array:
    """Sagittal mirror of a joint vector (..., 23) in kernel.joints order."""
    return q[..., coman.MIRROR_PERM] * jnp.asarray(coman.MIRROR_SIGN, q.dtype)


class _Support(NamedTuple):
    """Stage 1 output: the support after a possible switch and the step's phase."""

    switch: jax.Array  # [...] bool: a new step starts now
    support: jax.Array  # [...] 0 right, 1 left
    t: jax.Array  # [...] time in the step [s]
    support_pos: jax.Array  # [..., 3] support sole, measured at touchdown
    swing_start: jax.Array  # [..., 3] swing sole at lift-off
    com_start: jax.Array  # [..., 2] the COM plan's start (the previous plan's end)
    step_count: jax.Array  # [...] int32


def _switch_support(
    params: Params, state: State, sensors: Sensors, heading: jax.Array, step_time: jax.Array, dtype
) -> _Support:
    """Stage 1: support switching; the previous plan's end point is the new plan's start (a continuous COM
    reference)."""
    old_f_sup = state.support_pos[..., :2]
    old_nominal = next_footstep(old_f_sup, state.support, params.step_length, params.foot_separation, heading)
    old_nominal = clamp_footstep(old_nominal, old_f_sup, state.support, heading, STEP_LIMITS)
    old_com_end = 0.5 * (old_f_sup + old_nominal) + _zmp_offset(heading, dtype)
    switch, support, t, sup_meas, swing_meas = support_switch(
        state.phase_time, step_time, state.support, sensors.foot_pos, CONTROL_DT
    )
    sw = switch[..., None]
    return _Support(
        switch=switch,
        support=support,
        t=t,
        support_pos=jnp.where(sw, sup_meas, state.support_pos),
        swing_start=jnp.where(sw, swing_meas, state.swing_start),
        com_start=jnp.where(sw, old_com_end, state.com_start),
        step_count=state.step_count + switch.astype(jnp.int32),
    )


def _plan(params: Params, sup: _Support, heading: jax.Array, omega: jax.Array, step_time: jax.Array, dtype):
    """Stages 2-3: the nominal next foothold (footstep planner) and the COM plan (LIP BVP from ``com_start`` to the
    midpoint of support and next foothold) with its DCM ``zeta_d = c_d + c_d'/omega`` and rate.

    Returns (f_sup, f_nom, zmp, c_d, dcm_d, dcm_rate_d)."""
    f_sup = sup.support_pos[..., :2]
    f_nom = next_footstep(f_sup, sup.support, params.step_length, params.foot_separation, heading)
    f_nom = clamp_footstep(f_nom, f_sup, sup.support, heading, STEP_LIMITS)
    zmp = f_sup + _zmp_offset(heading, dtype)
    com_end = 0.5 * (f_sup + f_nom) + _zmp_offset(heading, dtype)
    c_d, cd_d, cdd_d = lip_bvp(sup.com_start, com_end, zmp, omega, sup.t, step_time)
    return f_sup, f_nom, zmp, c_d, dcm_of(c_d, cd_d, omega), dcm_rate_of(cd_d, cdd_d, omega)


def _feedback(
    params: Params, state: State, sensors: Sensors, omega: jax.Array, dcm_d: jax.Array, dcm_rate_d: jax.Array, dtype
):
    """Stage 4: the measured DCM and its filtered rate; DCM tracker eq. (4) and torso PD eq. (2), saturated.

    Returns (dcm, dcm_rate, u_dcm, u_torso)."""
    dcm = measured_dcm(sensors.com_pos, sensors.com_vel, omega)
    alpha = float(np.exp(-CONTROL_DT / DCM_RATE_FILTER_TAU))
    dcm_rate = alpha * state.dcm_rate + (1.0 - alpha) * (dcm - state.dcm_prev) / CONTROL_DT
    u_dcm = saturate(dcm_tracker(params.k_dcm, dcm_d, dcm_rate_d, dcm, dcm_rate), DCM_U_MAX)
    u_torso = saturate(torso_pd(params.k_torso, sensors.torso_rpy, sensors.torso_gyro), jnp.asarray(TORSO_U_MAX, dtype))
    return dcm, dcm_rate, u_dcm, u_torso


def _adjust_next_step(
    params: Params, state: State, sup: _Support, f_sup, f_nom, zmp, dcm, dcm_d, omega, step_time, heading
):
    """Stage 5: eq. (1) next-step adjustment from the second step on (on the DCM deviation beyond
    ``DCM_STEP_DEADBAND``), clamped to ``STEP_LIMITS``, frozen after ``SWING_FREEZE`` of the swing.

    Returns (swing_target [..., 2], t_lift, t_land)."""
    t_lift, t_land = step_timing(step_time, params.ds_ratio)
    adjusted = adjust_footstep(f_nom, zmp, dcm, dcm_d, omega, step_time, sup.t, DCM_STEP_DEADBAND)
    adjusted = jnp.where((sup.step_count > 0)[..., None], adjusted, f_nom)
    adjusted = clamp_footstep(adjusted, f_sup, sup.support, heading, STEP_LIMITS)
    swing_s = (sup.t - t_lift) / jnp.maximum(t_land - t_lift, 1e-6)
    frozen = (swing_s > SWING_FREEZE) & ~sup.switch
    return jnp.where(frozen[..., None], state.swing_target, adjusted), t_lift, t_land


def _pelvis_command(state: State, sensors: Sensors, sup: _Support, c_d, u_dcm, u_torso, com_height, heading, dtype):
    """Stage 6a: the commanded pelvis: position from the COM plan minus the tracker's correction and the slow
    COM-offset estimate; orientation (roll, pitch) = Phi_d - u_Phi with Phi_d = 0, in the heading frame.

    Returns (pelvis_pos [..., 3], r_pelvis [..., 3, 3], com_bias [..., 2])."""
    com_cmd = c_d - u_dcm
    com_err = rotate_z_2d(sensors.com_pos[..., :2] - c_d, -heading)  # heading frame [m]
    com_bias = jnp.clip(state.com_bias + (CONTROL_DT / COM_BIAS_TAU) * com_err, -COM_BIAS_MAX, COM_BIAS_MAX)
    pelvis_xy = com_cmd - rotate_z_2d(jnp.asarray(coman.COM_OFFSET_XY, dtype) + com_bias, heading)
    pelvis_z = sup.support_pos[..., 2] + com_height - coman.COM_ABOVE_PELVIS
    pelvis_pos = jnp.concatenate([pelvis_xy, pelvis_z[..., None]], axis=-1)
    r_pelvis = rot_y(-u_torso[..., 1]) @ rot_x(-u_torso[..., 0])
    return pelvis_pos, r_pelvis, com_bias


def _leg_joint_targets(sensors: Sensors, support: jax.Array, support_pos, swing_pos, pelvis_pos, r_pelvis, heading):
    """Stage 6b: closed-form IK of both legs. The support foot stays where it was measured at touchdown, relative
    to the commanded pelvis; the swing target is taken relative to the *measured* pelvis (IMU attitude; position
    from the measured support sole and the support leg's forward kinematics), so that compliance or a push tilting
    the robot does not move the landing point.

    Returns (q_right [..., 6], q_left [..., 6], ik_clamped [..., 2])."""
    to_pelvis = jnp.swapaxes(r_pelvis, -1, -2) @ rot_z(-heading)  # world -> commanded pelvis frame
    right_is_support = (support == 0)[..., None]
    support_rel = jnp.einsum("...ij,...j->...i", to_pelvis, support_pos - pelvis_pos)
    support_rot = jnp.swapaxes(r_pelvis, -1, -2)  # flat foot aligned with the heading, in the commanded pelvis frame
    r_meas_t = jnp.swapaxes(rpy_to_matrix(sensors.torso_rpy), -1, -2)
    fk_right, _ = leg_fk(sensors.joint_pos[..., 0:6], RIGHT)
    fk_left, _ = leg_fk(sensors.joint_pos[..., 6:12], LEFT)
    support_fk = jnp.where(right_is_support, fk_right, fk_left)
    support_meas = jnp.where(right_is_support, sensors.foot_pos[..., 0, :], sensors.foot_pos[..., 1, :])
    swing_rel = jnp.einsum("...ij,...j->...i", r_meas_t, swing_pos - support_meas) + support_fk
    swing_rot = r_meas_t @ rot_z(heading)
    rs = right_is_support[..., None]
    q_right, clamp_r = leg_ik(
        jnp.where(right_is_support, support_rel, swing_rel), jnp.where(rs, support_rot, swing_rot), RIGHT
    )
    q_left, clamp_l = leg_ik(
        jnp.where(right_is_support, swing_rel, support_rel), jnp.where(rs, swing_rot, support_rot), LEFT
    )
    return q_right, q_left, jnp.stack([clamp_r, clamp_l], axis=-1)


def step(params: Params, state: State, sensors: Sensors) -> tuple[jax.Array, State]:
    """One control cycle of the gait kernel (paper Section II, Fig. 2).

    1. Support switching and step timing (planners): at the end of a step the landed swing foot becomes support.
    2. Footstep planner: nominal next foothold from the stride parameters (walking in place for zero step length).
    3. COM planner: LIP boundary-value problem from ``com_start`` to the midpoint of the support and next foothold;
       desired DCM ``zeta_d = c_d + c_d'/omega`` and its rate.
    4. Measured DCM from ``Sensors.com_pos/com_vel``; DCM tracker eq. (4) and torso PD eq. (2), saturated.
    5. Eq. (1) next-step adjustment from the second step on, applied when the tracker saturates: on the part of the
       DCM deviation from the plan beyond ``DCM_STEP_DEADBAND``; clamped to ``STEP_LIMITS``; frozen after
       ``SWING_FREEZE`` of the swing.
    6. Swing-foot cubic spline; commanded pelvis pose; closed-form IK of both legs; constant upper-body targets.

    Args:
      params: the kernel parameters (``Params``).
      state: the kernel state (``State``).
      sensors: this cycle's measurements (``kernel.types.Sensors``).

    Returns:
      (joint_targets, state): joint_targets (23,) position targets [rad] in kernel.joints order (R leg 6, L leg 6,
      waist 3, R arm 4, L arm 4); state the updated ``State``.
    """
    dtype = sensors.com_pos.dtype
    state = jax.tree.map(lambda a, b: jnp.where(_expand(state.anchored, a), a, b), state, _anchored(state, sensors))
    step_time = jnp.clip(params.step_time, *STEP_TIME_BOUNDS)
    com_height = jnp.clip(params.com_height, *COM_HEIGHT_BOUNDS)
    omega = lip_omega(com_height)
    heading = sensors.torso_rpy[..., 2]

    sup = _switch_support(params, state, sensors, heading, step_time, dtype)  # 1
    f_sup, f_nom, zmp, c_d, dcm_d, dcm_rate_d = _plan(params, sup, heading, omega, step_time, dtype)  # 2, 3
    dcm, dcm_rate, u_dcm, u_torso = _feedback(params, state, sensors, omega, dcm_d, dcm_rate_d, dtype)  # 4
    swing_target, t_lift, t_land = _adjust_next_step(
        params, state, sup, f_sup, f_nom, zmp, dcm, dcm_d, omega, step_time, heading
    )  # 5
    landing = jnp.concatenate([swing_target, sup.support_pos[..., 2:]], axis=-1)  # 6
    swing_pos, _ = swing_foot_trajectory(sup.swing_start, landing, params.swing_height, sup.t, t_lift, t_land)
    pelvis_pos, r_pelvis, com_bias = _pelvis_command(
        state, sensors, sup, c_d, u_dcm, u_torso, com_height, heading, dtype
    )
    q_right, q_left, ik_clamped = _leg_joint_targets(
        sensors, sup.support, sup.support_pos, swing_pos, pelvis_pos, r_pelvis, heading
    )
    upper = jnp.broadcast_to(_upper_body_targets(dtype), q_right.shape[:-1] + (11,))
    targets = jnp.concatenate([q_right, q_left, upper], axis=-1)

    new_state = State(
        phase_time=sup.t + CONTROL_DT,
        support=sup.support,
        step_count=sup.step_count,
        anchored=jnp.ones_like(state.anchored),
        support_pos=sup.support_pos,
        swing_start=sup.swing_start,
        swing_target=swing_target,
        com_start=sup.com_start,
        dcm_prev=dcm,
        dcm_rate=dcm_rate,
        ik_clamped=ik_clamped,
        com_bias=com_bias,
    )
    return targets, new_state
