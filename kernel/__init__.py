"""Parametric closed-loop gait kernel for COMAN (paper Section II): planners, LIP/DCM, PD controllers, leg IK.

Public API::

    params = default_params(); state = init_state(sensors, phase=0.0, first_swing_left=True)
    joint_targets, state = step(params, state, sensors)     # pure; jit/vmap-safe

The kernel imports nothing from envs/, ppo/ or experiments/.
"""

from kernel.controllers import dcm_tracker, saturate, torso_pd
from kernel.dcm import StepLimits, adjust_footstep, clamp_footstep, measured_dcm, next_step_eq1
from kernel.gait import (
    CONTROL_DT,
    MODULATED_FIELDS,
    Params,
    State,
    default_params,
    init_state,
    mirror_joints,
    mirror_params,
    mirror_state,
    num_modulated,
    param_mirror_signs,
    params_from_action,
    policy_param_ranges,
    standing_targets,
    step,
)
from kernel.ik import LEFT, RIGHT, leg_fk, leg_ik
from kernel.lip import dcm_of, dcm_rate_of, lip_bvp, lip_omega
from kernel.planners import next_footstep, plan_footsteps, step_timing, support_switch
from kernel.swing import swing_foot_trajectory
from kernel.types import Sensors

__all__ = [
    "CONTROL_DT",
    "LEFT",
    "MODULATED_FIELDS",
    "Params",
    "RIGHT",
    "Sensors",
    "State",
    "StepLimits",
    "adjust_footstep",
    "clamp_footstep",
    "dcm_of",
    "dcm_rate_of",
    "dcm_tracker",
    "default_params",
    "init_state",
    "leg_fk",
    "leg_ik",
    "lip_bvp",
    "lip_omega",
    "measured_dcm",
    "mirror_joints",
    "mirror_params",
    "mirror_state",
    "next_footstep",
    "next_step_eq1",
    "num_modulated",
    "param_mirror_signs",
    "params_from_action",
    "plan_footsteps",
    "policy_param_ranges",
    "saturate",
    "standing_targets",
    "step",
    "step_timing",
    "support_switch",
    "swing_foot_trajectory",
    "torso_pd",
]
