"""Base of the COMAN scenario envs: the gait kernel inside an MJX scene (paper Sections III and IV).

One control step (200 Hz) of ``ComanEnv.step`` (``action_repeat`` k > 1: the action is held for k control steps,
one env step = k control steps, see ``ComanEnv.step``):

1. the policy action a in [-1, 1]^35 (low-pass filtered with ``action_filter`` < 1) is split into 23 joint residuals
   delta = S * a[:23] and the 12 kernel parameters a[23:] (``kernel_params``: a = 0 gives the kernel's defaults);
2. the gait kernel maps the sensors of the previous step to joint targets; the position actuators get
   targets + delta (clipped to the joint ranges);
3. the scene's own actuators (a tilting platform) and the push schedule set ``ctrl`` / ``xfrc_applied``;
4. MJX runs ``control_dt / timestep`` physics steps;
5. observation (38, see ``envs/mirror.py`` for the layout; with ``privileged_obs`` 5 more for the critic), reward
   R = 1 - NNI (eq. 5), termination.

Residual saturations S_i (rad), ``default_config().residual_limits``: hips 0.30, knees 0.30, ankles 0.20,
waist 0.20, shoulders 0.50, elbows 0.50: large enough to change a step (hip/knee ~17 deg), to tilt the feet, and to
swing the arms for balance, small next to the joint ranges. The kernel parameters' ranges are
``kernel.policy_param_ranges()``; ``kernel.params_from_action`` maps a[23:] piecewise linearly so that a = -1, 0,
+1 give low, default (or the scenario's command), high.
"""

from __future__ import annotations

from typing import Any, cast

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import Env, State
from ml_collections import config_dict
from mujoco import mjx

import kernel
from envs import constants, mirror, pushes
from envs.sensors import SceneIds, measure
from kernel import joints

GROUPS = {"legs": joints.LEG_IDX, "arms": joints.ARM_IDX, "waist": joints.WAIST_IDX}
# optional ``state.info`` entries a caller may add after a reset (experiments.play; training never does): the
# external force and torque on every body [nbody, 6] (world frame, ``xfrc_applied``; the push schedule's force is added
# at the torso), and a traced step-length command (2,) [m] in place of ``step_length_command``
USER_FORCE_KEY = "user_xfrc"
STEP_COMMAND_KEY = "step_command"


def default_config() -> config_dict.ConfigDict:
    """Tunables shared by every scenario (each scenario module copies and edits this)."""
    return config_dict.ConfigDict(
        {
            "scene": "flat",
            "control_dt": constants.CONTROL_DT,  # [s]
            # control steps (kernel + physics at control_dt) each policy action is held for; one env step = this many
            # control steps, ``env.dt`` = control_dt * action_repeat (Brax's ``action_repeat``, MuJoCo Playground's
            # ctrl_dt / sim_dt). The one default of the policy rate: 4, a 50 Hz policy (the rate that
            # ``ppo.config.PPOConfig``'s defaults are for: discount, unroll_length, total_steps; it learned better than
            # the paper's 200 Hz at the paper's budget, docs/ablations.md). 1: the paper's 200 Hz policy.
            "action_repeat": 4,
            # first-order low-pass of the policy's action at the control rate, a_t = alpha a_new + (1 - alpha) a_{t-1}
            # (the first author's COMAN gym, MohammadKasaei/HumanoidWalking, Agents/ComanAgent.py: alpha 0.1 at
            # 200 Hz): it passes a held mean in full and white exploration noise of std s at about
            # s sqrt(alpha / (2 - alpha)). 1.0: off. The filter state (info["action_filter"]) starts at 0, the
            # kernel's defaults and no residual, at every reset.
            "action_filter": 1.0,
            "termination_height": 0.35,  # [m] pelvis height below which an episode terminates
            "residual_limits": {
                "hip": 0.30,
                "knee": 0.30,
                "ankle": 0.20,
                "waist": 0.20,
                "shoulder": 0.50,
                "elbow": 0.50,
            },
            "obs_noise": 1.0,  # N of the paper's z ~ U(1, N) multiplicative observation noise (1.0 = off, 1.4 = 40 %)
            "init_joint_noise": 0.02,  # [rad] U(-x, x) on every joint at reset
            "init_vel_noise": 0.02,  # [m/s, rad/s] U(-x, x) on the root velocity at reset
            "step_length_command": (0.0, 0.0),  # [m] per step (x, y); the policy modulates around it
            # append the push schedule (envs.mirror.PRIVILEGED_BLOCKS, 5 values) to the observation for the critic
            # alone (an asymmetric actor-critic: the policy's input stays the first 38, ``policy_observation_size``)
            "privileged_obs": False,
            "push": pushes.default_push_config(),
        }
    )


def with_options(cfg: config_dict.ConfigDict, overrides: dict[str, Any]) -> config_dict.ConfigDict:
    """Copy ``cfg`` and set typed dotted keys (``{"push.force": (800, 800)}``); an unknown key raises ValueError
    naming it. (The command line's strings are parsed by ``experiments.common.run_config``; this takes values.)"""
    cfg = config_dict.ConfigDict(cfg.to_dict())  # a copy: defaults are never mutated
    flat = flatten_options(cfg.to_dict())
    for key, value in overrides.items():
        if key not in flat:
            raise ValueError(f"unknown env option {key!r}; allowed: {', '.join(sorted(flat))}")
        node = cfg
        *parents, leaf = key.split(".")
        for p in parents:
            node = cast(config_dict.ConfigDict, node[p])  # (ml_collections infers a union of leaf types)
        node[leaf] = tuple(value) if isinstance(value, list) else value
    return cfg


def flatten_options(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested options (a config, or the ``env`` part of a saved run config) -> flat dotted keys."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(flatten_options(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def standing_qpos(model: mujoco.MjModel, params: kernel.Params | None = None) -> np.ndarray:  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    """The kernel's standing posture (feet 0.17 m apart, soles flat), the base lowered so the soles touch z = 0.

    Scene joints after the robot's (a platform's) stay at ``qpos0``.
    """
    data = mujoco.MjData(model)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    qpos = model.qpos0.copy()
    qpos[0:7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    qpos[constants.JOINT_QPOS] = np.asarray(kernel.standing_targets(params))
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    qpos[2] = -min(data.site_xpos[model.site(s).id][2] for s in constants.SOLE_SITES)
    return qpos


def home_pose(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    """The robot's ``home`` keyframe of ``xml/coman.xml`` placed in a scene model by joint and actuator name
    (a scene's own joints, e.g. the platform's, stay at ``qpos0``/0): ``(qpos, ctrl)``."""
    robot = mujoco.MjModel.from_xml_path(str(constants.ROBOT_XML))  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
    key = robot.key(constants.HOME_KEY)
    qpos, ctrl = model.qpos0.copy(), np.zeros(model.nu)
    qpos[:7] = key.qpos[:7]
    for name in joints.JOINT_NAMES:
        qpos[model.jnt_qposadr[model.joint(name).id]] = key.qpos[robot.jnt_qposadr[robot.joint(name).id]]
        ctrl[model.actuator(name).id] = key.ctrl[robot.actuator(name).id]
    return qpos, ctrl


def _residual_scale(limits) -> np.ndarray:
    kinds = {
        "HipSag": "hip",
        "HipLat": "hip",
        "HipYaw": "hip",
        "KneeSag": "knee",
        "AnkLat": "ankle",
        "AnkSag": "ankle",
        "WaistLat": "waist",
        "WaistSag": "waist",
        "WaistYaw": "waist",
        "ShSag": "shoulder",
        "ShLat": "shoulder",
        "ShYaw": "shoulder",
        "Elbj": "elbow",
    }
    return np.array([limits[kinds[n if n.startswith("Waist") else n[1:]]] for n in joints.JOINT_NAMES], np.float32)


class ComanEnv(Env):
    """COMAN + gait kernel in an MJX scene, Brax ``Env`` API; scenarios override the ``_scene_*`` hooks."""

    # the episode clocks of envs.wrappers (carried onto fresh states when a run resumes without its env state): the
    # control-step index and the push schedule (its times are indices of that step); the scene, kernel and physics
    # start afresh
    clock_keys: tuple[str, ...] = ("step", "push")
    # per-step event counts among the metrics whose per-episode totals the trainer logs too (``envs.wrappers.
    # event_metrics``; ``ppo.rollout.episode_summary``): pushes begun and falls after a push, by direction
    event_metrics: tuple[str, ...] = pushes.EVENT_METRICS

    def __init__(self, config: config_dict.ConfigDict | None = None, **overrides: Any):
        self.config = with_options(config if config is not None else default_config(), overrides)
        cfg = self.config
        pushes.check_push_config(cfg.push)
        if not cfg.obs_noise >= 1.0:
            raise ValueError(f"obs_noise={cfg.obs_noise!r} must be >= 1 (N of the noise z ~ U(1, N); 1 = off)")
        self.mj_model = mujoco.MjModel.from_xml_path(str(constants.SCENE_XML[cfg.scene]))  # mujoco C ext, no stubs  # pyright: ignore[reportAttributeAccessIssue]
        self.mjx_model = mjx.put_model(self.mj_model)
        self.ids = SceneIds.from_model(self.mj_model)
        self.control_dt = float(cfg.control_dt)  # the kernel's, the physics' and the push schedule's step
        if not (isinstance(cfg.action_repeat, int) and cfg.action_repeat >= 1):
            raise ValueError(f"action_repeat={cfg.action_repeat!r} is out of range; allowed: an integer >= 1")
        self.action_repeat = int(cfg.action_repeat)
        self.dt = self.control_dt * self.action_repeat  # one env step (a policy decision)
        alpha = cfg.action_filter
        if not 0.0 < alpha <= 1.0:  # (a float field: the config refuses other types)
            raise ValueError(f"action_filter={alpha!r} is out of range; allowed: a float in (0, 1] (1: off)")
        self.action_filter = float(alpha)
        if abs(self.control_dt - kernel.CONTROL_DT) > 1e-12:
            raise ValueError(
                f"control_dt={self.control_dt!r} differs from the gait kernel's period kernel.CONTROL_DT="
                f"{kernel.CONTROL_DT} (its planners and filters assume it)"
            )
        self.n_substeps = int(round(self.control_dt / self.mj_model.opt.timestep))
        if abs(self.n_substeps * self.mj_model.opt.timestep - self.control_dt) > 1e-9:
            raise ValueError(
                f"control_dt {self.control_dt} is not a multiple of the timestep {self.mj_model.opt.timestep}"
            )
        self.home_qpos = standing_qpos(self.mj_model)
        self.ctrl_lo = jnp.asarray(self.mj_model.actuator_ctrlrange[constants.JOINT_CTRL, 0])
        self.ctrl_hi = jnp.asarray(self.mj_model.actuator_ctrlrange[constants.JOINT_CTRL, 1])
        self.residual_scale = jnp.asarray(_residual_scale(cfg.residual_limits))
        self.base_params = kernel.default_params()._replace(
            step_length=jnp.asarray(cfg.step_length_command, jnp.float32)
        )
        self.privileged_obs = bool(cfg.privileged_obs)  # a bool field: the config refuses other types
        self.obs_mirror_perm, self.obs_mirror_sign = mirror.obs_tables(self.privileged_obs)
        self.action_mirror_perm, self.action_mirror_sign = mirror.ACT_PERM, mirror.ACT_SIGN
        # action indices by group: the residuals of each joint group (GROUPS) and the kernel parameters; read by the
        # trainer for the per-group initial std (``init_std_params``) and the per-group std in the logs
        self.action_groups = {
            **{g: np.asarray(idx, np.int32) for g, idx in GROUPS.items()},
            "params": np.arange(mirror.PARAMS.start, mirror.PARAMS.stop, dtype=np.int32),
        }

    # ---- Brax Env API ---------------------------------------------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return mirror.NUM_OBS + (mirror.NUM_PRIVILEGED if self.privileged_obs else 0)

    @property
    def policy_observation_size(self) -> int:
        """The policy reads the first this many observations (the paper's 38); the rest are the critic's."""
        return mirror.NUM_OBS

    @property
    def action_size(self) -> int:
        return mirror.NUM_ACTIONS

    @property
    def backend(self) -> str:
        return "mjx"

    def reset(self, rng: jax.Array) -> State:
        """A new episode: the kernel's standing posture with U(-0.02, 0.02) rad joint and small root-velocity noise,
        a random first swing side, a fresh push schedule, and the scenario's placement."""
        k_q, k_v, k_side, k_push, k_scene, k_obs, rng = jax.random.split(rng, 7)
        cfg = self.config
        qpos = jnp.asarray(self.home_qpos, jnp.float32)
        qpos = qpos.at[constants.JOINT_QPOS].add(
            jax.random.uniform(k_q, (constants.NUM_JOINTS,), minval=-1.0, maxval=1.0) * cfg.init_joint_noise
        )
        qvel = (
            jnp.zeros(self.mj_model.nv)
            .at[0:6]
            .set(jax.random.uniform(k_v, (6,), minval=-1.0, maxval=1.0) * cfg.init_vel_noise)
        )
        qpos, scene_info = self._scene_reset(k_scene, qpos)
        first_swing_left = jax.random.bernoulli(k_side)
        return self.reset_to(qpos, qvel, first_swing_left, scene_info, k_push, k_obs, rng)

    def reset_to(self, qpos, qvel, first_swing_left, scene_info, k_push, k_obs, rng) -> State:
        """Reset to a given robot state (the mirror test builds a mirrored twin through this)."""
        ctrl = jnp.zeros(self.mj_model.nu).at[constants.JOINT_CTRL].set(qpos[constants.JOINT_QPOS])
        data = mjx.make_data(self.mjx_model).replace(qpos=qpos, qvel=qvel, ctrl=ctrl)
        data = mjx.forward(self.mjx_model, data)
        sensors, cop, linvel = measure(self.mjx_model, data, self.ids)
        kernel_state = kernel.init_state(sensors, phase=0.0, first_swing_left=first_swing_left, params=self.base_params)
        info = {
            "rng": rng,
            "step": jnp.zeros((), jnp.int32),
            "kernel": kernel_state,
            "sensors": sensors,
            "push": pushes.init_push(k_push, self.config.push, self.control_dt),
            "scene": scene_info,
            # N of the observation noise, per env: traced, so an experiment can set it after a reset
            # (experiments.paper.noise)
            "obs_noise": jnp.asarray(self.config.obs_noise, jnp.float32),
        }
        if self.action_filter < 1.0:  # the low-pass state, in action space (mirrored like an action)
            info["action_filter"] = jnp.zeros(mirror.NUM_ACTIONS, jnp.float32)
        obs = self._obs(data, sensors, cop, linvel, k_obs, info["obs_noise"])
        obs = self._with_privileged(obs, info["push"], info["step"], sensors)
        zero = jnp.zeros(())
        metrics = {
            "nni": zero,
            "nni_legs": zero,
            "nni_arms": zero,
            "nni_waist": zero,
            "push_active": zero,
            **{name: zero for name in pushes.EVENT_METRICS},
            "fell": zero,
            "nonfinite": zero,
            "torso_height": data.qpos[2],
        }
        return State(pipeline_state=data, obs=obs, reward=zero, done=zero, metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        """One env step: ``action`` held for ``action_repeat`` control steps (``_control_step``).

        With k > 1 the control steps after a termination do not run (the state stays the terminal one); the reward is
        the sum of the control steps' rewards up to the termination over k (in [0, 1] like one control step's),
        the event counts (``pushes.EVENT_METRICS``: pushes begun, falls after a push) summed over them,
        ``push_active`` the fraction of the k under a push; every other metric and ``done`` are those of the last
        control step run."""
        if self.action_repeat == 1:
            return self._control_step(state, action)

        # summed over the k control steps (a count per env step)
        events = tuple(name for name in pushes.EVENT_METRICS if name in state.metrics)

        def one(carry, _):
            s, ended, reward, counts, pushed = carry
            new = self._control_step(s, action)
            keep = lambda old, nxt: jnp.where(ended, old, nxt)
            live = 1.0 - ended
            carry = (
                jax.tree.map(keep, s, new),
                jnp.maximum(ended, new.done * live),
                reward + live * new.reward,
                {name: counts[name] + live * new.metrics[name] for name in events},
                pushed + live * new.metrics["push_active"],
            )
            return carry, None

        zero = jnp.zeros(())  # one scan of k: the control step is compiled once
        init = (state, zero, zero, {name: zero for name in events}, zero)
        (last, _, reward, counts, pushed), _ = jax.lax.scan(one, init, None, length=self.action_repeat)
        k = float(self.action_repeat)
        metrics = {**last.metrics, **counts, "push_active": pushed / k}
        return last.replace(reward=reward / k, metrics=metrics)  # flax struct: replace() set at runtime  # pyright: ignore[reportAttributeAccessIssue]

    def _control_step(self, state: State, action: jax.Array) -> State:
        """One control step (the module doc's 1-5)."""
        info = dict(state.info)
        rng, k_push, k_scene, k_obs = jax.random.split(info["rng"], 4)
        a = jnp.clip(action, -1.0, 1.0)
        if self.action_filter < 1.0:  # a_t = alpha a_new + (1 - alpha) a_{t-1}, the applied action
            a = self.action_filter * a + (1.0 - self.action_filter) * info["action_filter"]
            info["action_filter"] = a
        residual = a[mirror.RESIDUALS] * self.residual_scale
        params = self.kernel_params(a[mirror.PARAMS], info.get(STEP_COMMAND_KEY))
        targets, kernel_state = kernel.step(params, info["kernel"], info["sensors"])
        q_des = jnp.clip(targets + residual, self.ctrl_lo, self.ctrl_hi)

        data0 = cast(mjx.Data, state.pipeline_state)  # (brax declares its own pipeline State, Optional)
        push, force = pushes.update_push(info["push"], info["step"], k_push, self.config.push, self.control_dt)
        scene_ctrl, scene_info = self._scene_ctrl(k_scene, info["scene"], data0, info["step"])
        ctrl = data0.ctrl.at[constants.JOINT_CTRL].set(q_des)
        if scene_ctrl is not None:
            ctrl = ctrl.at[constants.JOINT_CTRL.stop :].set(scene_ctrl)
        xfrc = data0.xfrc_applied.at[self.ids.torso_body, :3].set(force)
        if USER_FORCE_KEY in info:  # a viewer's perturbation (experiments.play): every body's, the push on top
            xfrc = info[USER_FORCE_KEY].at[self.ids.torso_body, :3].add(force)
        data = data0.replace(ctrl=ctrl, xfrc_applied=xfrc)
        # the physics substeps as a loop, not unrolled: one copy of the MJX step in the program (its compile time
        # scales with the copies; MuJoCo Playground's mjx_env.step scans its substeps alike)
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(self.mjx_model, d), None), data, None, length=self.n_substeps)

        finite = jnp.isfinite(data.qpos).all() & jnp.isfinite(data.qvel).all()
        # a non-finite physics state never reaches the observation or the learner: keep the last finite one
        data = jax.tree.map(lambda new, old: jnp.where(finite, new, old), data, data0)
        sensors, cop, linvel = measure(self.mjx_model, data, self.ids)
        obs = self._with_privileged(
            self._obs(data, sensors, cop, linvel, k_obs, info["obs_noise"]), push, info["step"] + 1, sensors
        )

        nni_joint = jnp.abs(a[mirror.RESIDUALS])  # |delta_i| / S_i
        nni = nni_joint.mean()
        reward = jnp.where(finite, 1.0 - nni, 0.0)
        fell = data.qpos[2] < self.config.termination_height
        done = (fell | ~finite).astype(jnp.float32)
        metrics = {  # every incoming key is kept (Brax's wrappers add their own, e.g. EvalWrapper's 'reward')
            **state.metrics,
            "nni": nni,
            **{f"nni_{g}": nni_joint[jnp.asarray(idx)].mean() for g, idx in GROUPS.items()},
            "push_active": (jnp.linalg.norm(force) > 0).astype(jnp.float32),
            **pushes.push_events(info["push"], push, info["step"], info["sensors"].torso_rpy[2], fell, self.control_dt),
            "fell": fell.astype(jnp.float32),
            "nonfinite": (~finite).astype(jnp.float32),
            "torso_height": data.qpos[2],
        }
        info.update(rng=rng, step=info["step"] + 1, kernel=kernel_state, sensors=sensors, push=push, scene=scene_info)
        # flax struct: replace() set at runtime
        return state.replace(pipeline_state=data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)  # pyright: ignore[reportAttributeAccessIssue]

    # ---- pieces ---------------------------------------------------------------------------------------------------
    def kernel_params(self, a: jax.Array, step_command: jax.Array | None = None) -> kernel.Params:
        """The 12 parameter actions -> kernel parameters (``kernel.params_from_action``: -1 low, 0 the default or
        the scenario's command, +1 high); ``step_command`` (2,) [m], a traced command, replaces the config's."""
        base = self.base_params
        if step_command is not None:
            base = base._replace(step_length=jnp.asarray(step_command, jnp.float32))
        return kernel.params_from_action(a, base)

    def _obs(
        self,
        data: mjx.Data,
        sensors: kernel.Sensors,
        cop: jax.Array,
        linvel: jax.Array,
        rng: jax.Array,
        noise: jax.Array,
    ) -> jax.Array:
        """The paper's 38 observations (layout: ``envs.mirror.OBS_BLOCKS``) times z ~ U(1, N), N = ``noise``
        (N = 1: exactly the noiseless observation); non-finite entries are replaced by 0."""
        obs = mirror.assemble_obs(
            {  # the blocks of mirror.OBS_BLOCKS, in its order
                "joint_pos": sensors.joint_pos,  # [rad], kernel.joints order
                "right_foot": jnp.append(cop[0], sensors.foot_force[0]),  # CoP x, y in the sole frame [m], force [N]
                "left_foot": jnp.append(cop[1], sensors.foot_force[1]),
                "torso_linvel": linvel,  # IMU (pelvis) frame [m/s]
                "torso_gyro": sensors.torso_gyro,  # IMU (pelvis) frame [rad/s]
                "torso_height": data.qpos[2:3],  # pelvis height [m]
                "torso_pitch": sensors.torso_rpy[1:2],
                "torso_roll": sensors.torso_rpy[0:1],
            }
        )
        obs = obs * jax.random.uniform(rng, obs.shape, minval=1.0, maxval=noise)
        return jnp.where(jnp.isfinite(obs), obs, 0.0)

    def _with_privileged(
        self, obs: jax.Array, push: pushes.PushState, step: jax.Array, sensors: kernel.Sensors
    ) -> jax.Array:
        """``obs`` with the critic's push features at control step ``step`` appended (``privileged_obs``; noiseless)."""
        if not self.privileged_obs:
            return obs
        yaw = sensors.torso_rpy[2]
        features = pushes.critic_features(push, step, yaw, self.config.push, self.control_dt, self.action_repeat)
        return jnp.concatenate([obs, features])

    # ---- scenario hooks -------------------------------------------------------------------------------------------
    def _scene_reset(self, rng: jax.Array, qpos: jax.Array) -> tuple[jax.Array, Any]:
        """Place the robot in the scene; returns (qpos, scene info pytree)."""
        return qpos, {}

    def _scene_ctrl(
        self, rng: jax.Array, scene_info: Any, data: mjx.Data, step: jax.Array
    ) -> tuple[jax.Array | None, Any]:
        """Targets of the scene's own actuators (ctrl[23:]) or None; returns (ctrl or None, scene info)."""
        return None, scene_info
