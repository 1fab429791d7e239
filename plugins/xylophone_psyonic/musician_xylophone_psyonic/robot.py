"""The robot: a 6-DoF arm (PAPRAS-like) carrying a Psyonic-Ability-like hand whose thumb holds the
mallet (Sec. III).

Kinematic chain (MuJoCo): ``arm_j1`` yaw, ``arm_j2`` shoulder pitch, ``arm_j3`` elbow pitch,
``arm_j4`` forearm roll, ``wrist`` (wrist pitch, the wrist joint of thumb-wrist control) and
``arm_j6`` wrist roll; then the palm, the thumb pitch joint ``thumb`` and the mallet, held by the
thumb through a stiff but compliant grip (``mallet_grip``, the give of the fingers and of the
shaft). Thumb and wrist rotate about parallel axes, so both raise and lower the mallet head.

Position control at 30 Hz (Sec. III-B): each command moves the servo target of the thumb (and the
wrist) by one of the discrete moves of Tables I and II.

Under-actuation of the thumb (Sec. IV-B): the thumb's drive stalls on position errors within its
deadband (static friction of the linkage): a commanded target that lies within the deadband of
where the thumb stands is not executed at all. The deadband is larger in a band of angles
(``thumb_sticky_band_deg``) and varies from episode to episode (seeded); every command is executed
with a small random error and the joint has some Coulomb friction. Moves of a degree or two are
therefore often lost, while Table I's moves (5 degrees and more) execute: the reason the paper's
actions are discrete. The wrist has no deadband: it is precise but slower.

Arm motion between bars (Sec. V-D): a predefined minimum-jerk joint motion to the arm posture that
puts the mallet over the bar, found once by damped-least-squares inverse kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from musician.errors import SimulationError
from musician.interfaces import Actuator, ModelPart, PhysicsBackend

from musician_xylophone_psyonic.config import THUMB_MOVES_DEG, WRIST_MOVES_RAD, XylophoneConfig
from musician_xylophone_psyonic.instrument import HEAD_GEOM, HEAD_SITE, bar_x_m

ARM_JOINTS: tuple[str, ...] = ("arm_j1", "arm_j2", "arm_j3", "arm_j4", "wrist", "arm_j6")
THUMB = "thumb"
WRIST = "wrist"
GRIP = "mallet_grip"
ARM_BASE_M = (0.0, -0.60, 0.55)
"""Arm base position: at the table edge, in front of the B6 bar."""
MALLET_LENGTH_M = 0.22


def robot_mjcf(config: XylophoneConfig) -> dict[str, str]:
    """MJCF fragments of arm, hand, thumb and mallet, and their position servos."""
    lo, hi = (np.deg2rad(v) for v in config.thumb_range_deg)
    bx, by, bz = ARM_BASE_M
    arm_joint = 'armature="0.2" damping="2" limited="true"'
    link = 'contype="0" conaffinity="0" rgba="0.75 0.75 0.78 1"'
    worldbody = f"""
<body name="arm_base" pos="{bx} {by} {bz}">
  <geom type="cylinder" size="0.07 0.05" {link}/>
  <body name="arm_link1" pos="0 0 0.1" gravcomp="1">
    <joint name="arm_j1" axis="0 0 1" range="-1.5 1.5" {arm_joint}/>
    <geom type="capsule" fromto="0 0 -0.05 0 0 0.05" size="0.045" mass="1.5" {link}/>
    <body name="arm_link2" pos="0 0 0.05" gravcomp="1">
      <joint name="arm_j2" axis="1 0 0" range="-1.5 1.5" {arm_joint}/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.04" mass="1.2" {link}/>
      <body name="arm_link3" pos="0 0 0.2" gravcomp="1">
        <joint name="arm_j3" axis="1 0 0" range="-2.0 2.0" {arm_joint}/>
        <geom type="capsule" fromto="0 0 0 0 0.2 0" size="0.035" mass="1.0" {link}/>
        <body name="arm_link4" pos="0 0.2 0" gravcomp="1">
          <joint name="arm_j4" axis="0 1 0" range="-2.0 2.0" {arm_joint}/>
          <geom type="cylinder" fromto="0 0 0 0 0.04 0" size="0.032" mass="0.5" {link}/>
          <body name="arm_link5" pos="0 0.04 0" gravcomp="1">
            <joint name="wrist" axis="1 0 0" range="{config.wrist_range[0]} {config.wrist_range[1]}"
                   armature="0.01" damping="0.05"/>
            <geom type="cylinder" fromto="-0.025 0 0 0.025 0 0" size="0.025" mass="0.3" {link}/>
            <body name="arm_link6" pos="0 0.03 0" gravcomp="1">
              <joint name="arm_j6" axis="0 1 0" range="-2.0 2.0" {arm_joint}/>
              <body name="palm" pos="0 0.05 0" gravcomp="1">
                <geom name="palm_geom" type="box" size="0.04 0.045 0.015" mass="0.45"
                      contype="0" conaffinity="0" rgba="0.15 0.15 0.17 1"/>
                <geom type="capsule" fromto="-0.03 0.045 0 -0.03 0.07 -0.025" size="0.008" contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1"/>
                <geom type="capsule" fromto="-0.01 0.045 0 -0.01 0.075 -0.025" size="0.008" contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1"/>
                <geom type="capsule" fromto="0.01 0.045 0 0.01 0.075 -0.025" size="0.008" contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1"/>
                <geom type="capsule" fromto="0.03 0.045 0 0.03 0.07 -0.025" size="0.008" contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1"/>
                <body name="thumb_link" pos="0.0 0.045 -0.03">
                  <joint name="thumb" axis="1 0 0" range="{lo:.5f} {hi:.5f}" armature="0.0012"
                         damping="0.005" frictionloss="{config.thumb_friction_nm}"/>
                  <geom type="capsule" fromto="0 0 0 0 0.035 0" size="0.009" mass="0.03"
                        contype="0" conaffinity="0" rgba="0.2 0.2 0.22 1"/>
                  <body name="mallet" pos="0 0.035 0">
                    <joint name="mallet_grip" axis="1 0 0" stiffness="{config.grip_stiffness_nm}" damping="{config.grip_damping_nms}"
                           range="-0.3 0.3"/>
                    <geom name="mallet_shaft" type="capsule" fromto="0 0 0 0 {MALLET_LENGTH_M} 0"
                          size="0.004" mass="0.012" contype="0" conaffinity="0" rgba="0.8 0.7 0.5 1"/>
                    <geom name="{HEAD_GEOM}" type="sphere" pos="0 {MALLET_LENGTH_M} 0" size="0.0125"
                          mass="0.02" contype="2" conaffinity="0" condim="3" friction="0.4"
                          solref="{config.contact_timeconst_s} {config.contact_dampratio}"
                          solimp="0.95 0.99 0.001" rgba="0.9 0.9 0.85 1"/>
                    <site name="{HEAD_SITE}" pos="0 {MALLET_LENGTH_M} 0" size="0.003"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </body>
</body>"""
    servo = 'kp="600" kv="60"'
    actuator = "\n".join(
        [f'<position name="{j}_servo" joint="{j}" {servo} forcerange="-80 80"/>'
         for j in ARM_JOINTS if j != WRIST]
        + [f'<position name="wrist_servo" joint="wrist" kp="{config.wrist_kp}" kv="{config.wrist_kv}" '
           'forcerange="-8 8"/>',
           f'<position name="thumb_servo" joint="thumb" kp="{config.thumb_kp}" kv="{config.thumb_kv}" '
           f'forcerange="{-config.thumb_max_torque_nm} {config.thumb_max_torque_nm}"/>'])
    return {"worldbody": worldbody, "actuator": actuator}


@dataclass(frozen=True)
class MoveToBar:
    """Predefined arm motion that brings the mallet over the bar of MIDI ``note``."""

    note: int


@dataclass(frozen=True)
class Strike:
    """A learned strike: one discrete action per 30 Hz control period (open loop)."""

    actions: tuple[tuple[int, ...], ...]


def min_jerk(s: float) -> float:
    """Minimum-jerk interpolation 0..1 of normalised time ``s`` in [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s ** 3 * (10 - 15 * s + 6 * s * s)


class PsyonicArm(Actuator):
    """Arm + hand + mallet; commands are the discrete thumb (and wrist) moves of Tables I-II.

    ``action_space``: ``Discrete(6)`` (thumb control) or ``MultiDiscrete([6, 7])`` (thumb-wrist
    control). One action is one 30 Hz control period. :class:`MoveToBar` and :class:`Strike`
    commands move the arm between bars and replay a learned strike (Twinkle, Sec. V-D).
    """

    def __init__(self, config: XylophoneConfig) -> None:
        self.config = config
        self.control_period_s = config.control_period_s
        self.thumb_moves_rad = np.deg2rad(np.asarray(THUMB_MOVES_DEG))
        self.wrist_moves_rad = np.asarray(WRIST_MOVES_RAD)
        self._ik_cache: dict[tuple[int, float], np.ndarray] = {}
        self._model: Any = None
        self._rng = np.random.default_rng(0)
        self.thumb_target = np.deg2rad(config.thumb_rest_deg)
        self.wrist_target = 0.0
        self.arm_target = np.zeros(len(ARM_JOINTS))
        self.bar = config.strike_note
        self._friction_scale = 1.0
        self._move_from = np.zeros(len(ARM_JOINTS))
        self._last_strike_step = -1
        self._last_move_elapsed = -1.0
        self.grip_offset_rad = 0.0

    # -- spaces and models ---------------------------------------------------------------------

    @property
    def wrist_controlled(self) -> bool:
        """True for thumb-wrist control."""
        return self.config.control == "thumb_wrist"

    @property
    def action_space(self):
        """Table I (thumb) or Tables I + II (thumb and wrist)."""
        from gymnasium import spaces

        if self.wrist_controlled:
            return spaces.MultiDiscrete([len(THUMB_MOVES_DEG), len(WRIST_MOVES_RAD)])
        return spaces.Discrete(len(THUMB_MOVES_DEG))

    def model(self) -> ModelPart:
        """Arm, hand, mallet and servos."""
        return ModelPart("psyonic_arm", mjcf=robot_mjcf(self.config),
                         instability_hints=("thumb_kp", "thumb_kv", "wrist_kp", "timestep_s"))

    # -- reset and joints ----------------------------------------------------------------------

    def _bind(self, backend: PhysicsBackend) -> None:
        import mujoco

        model, _ = backend.native
        if model is self._model:
            return
        self._model = model
        self._ik_cache = {}
        jid = {j: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)
               for j in (*ARM_JOINTS, THUMB, GRIP)}
        if min(jid.values()) < 0:
            raise SimulationError("the robot's joints are missing from the MuJoCo model",
                                  hint="load the PsyonicArm model part into the backend")
        self.qadr = {j: int(model.jnt_qposadr[i]) for j, i in jid.items()}
        self.dadr = {j: int(model.jnt_dofadr[i]) for j, i in jid.items()}
        self.arm_qadr = np.array([self.qadr[j] for j in ARM_JOINTS])
        act = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)
               for n in [f"{j}_servo" for j in ARM_JOINTS if j != WRIST] + ["wrist_servo", "thumb_servo"]}
        self.arm_act = np.array([act["wrist_servo" if j == WRIST else f"{j}_servo"] for j in ARM_JOINTS])
        self.thumb_act = act["thumb_servo"]
        self.wrist_act = act["wrist_servo"]
        self.thumb_range = tuple(float(v) for v in model.jnt_range[jid[THUMB]])
        self.wrist_range = tuple(float(v) for v in model.jnt_range[jid[WRIST]])
        self.head_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, HEAD_SITE)
        self.palm_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "palm")

    def reset(self, backend: PhysicsBackend, rng: np.random.Generator,
              note: int | None = None, lift_m: float = 0.0) -> None:
        """Arm over the strike bar (or the bar of ``note``), ``lift_m`` metres higher than the
        trained posture (a melody's per-bar loudness calibration; 0: the trained one), thumb
        raised to its rest angle, wrist at 0; draw this episode's thumb friction and grip angle."""
        self._bind(backend)
        self._rng = rng
        self.bar = self.config.strike_note if note is None else int(note)
        self.arm_target = self.arm_posture(backend, self.bar, lift_m)
        self.thumb_target = np.deg2rad(self.config.thumb_rest_deg)
        self.wrist_target = 0.0
        self.arm_target[ARM_JOINTS.index(WRIST)] = 0.0
        spread = self.config.thumb_deadband_spread
        self._friction_scale = float(np.clip(1.0 + spread * rng.standard_normal(), 0.3, 2.0))
        # the thumb problem: where the mallet sits in the grasp, so where it meets the bar
        self.grip_offset_rad = float(np.deg2rad(self.config.strike_threshold_sd_deg)
                                     * rng.standard_normal())
        model, data = backend.native
        model.qpos_spring[self.qadr[GRIP]] = self.grip_offset_rad
        data.qpos[self.arm_qadr] = self.arm_target
        data.qpos[self.qadr[THUMB]] = self.thumb_target
        data.qpos[self.qadr[GRIP]] = self.grip_offset_rad
        data.qvel[:] = 0.0
        self._apply(backend)
        import mujoco

        mujoco.mj_forward(self._model, data)
        self._last_strike_step = -1
        self._last_move_elapsed = -1.0

    def slip(self, backend: PhysicsBackend, impacts: int = 1) -> None:
        """The mallet turns in the grasp at each of ``impacts`` impacts (random, seeded)."""
        if impacts <= 0 or self.config.mallet_slip_sd_deg <= 0:
            return
        model, _ = backend.native
        turn = np.deg2rad(self.config.mallet_slip_sd_deg) * self._rng.standard_normal(impacts)
        self.grip_offset_rad = float(np.clip(self.grip_offset_rad + turn.sum(), -0.25, 0.25))
        model.qpos_spring[self.qadr[GRIP]] = self.grip_offset_rad

    def arm_posture(self, backend: PhysicsBackend, note: int, lift_m: float = 0.0) -> np.ndarray:
        """Arm joint angles (rad) that put the mallet over the bar of ``note``, ``lift_m``
        metres above the trained height (IK, cached)."""
        self._bind(backend)
        key = (int(note), float(lift_m))
        if key not in self._ik_cache:
            self._ik_cache[key] = self._solve_ik(note, lift_m)
        return self._ik_cache[key].copy()

    def _solve_ik(self, note: int, lift_m: float = 0.0) -> np.ndarray:
        """Damped least squares: the mallet head (thumb at 0) over the bar, at the height it has
        over the B6 bar in the zero posture plus ``lift_m``, with the thumb axis and the mallet
        level."""
        import mujoco

        model = self._model
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        target = data.site_xpos[self.head_site].copy()
        target[0] += bar_x_m(self.config, note)
        target[2] += float(lift_m)
        jac_p = np.zeros((3, model.nv))
        jac_r = np.zeros((3, model.nv))
        dofs = np.array([self.dadr[j] for j in ARM_JOINTS])
        err = np.ones(5)
        for _ in range(300):
            mujoco.mj_forward(model, data)
            rot = data.xmat[self.palm_body].reshape(3, 3)
            x_axis, y_axis = rot[:, 0], rot[:, 1]
            err = np.concatenate((target - data.site_xpos[self.head_site], [-x_axis[2], -y_axis[2]]))
            if np.linalg.norm(err) < 1e-8:
                break
            mujoco.mj_jacSite(model, data, jac_p, None, self.head_site)
            mujoco.mj_jacBody(model, data, None, jac_r, self.palm_body)
            jr = jac_r[:, dofs]
            rows = [np.cross(jr.T, x_axis)[:, 2], np.cross(jr.T, y_axis)[:, 2]]
            jac = np.vstack((jac_p[:, dofs], rows))
            step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(5), err)
            data.qpos[self.arm_qadr] += step
        if np.linalg.norm(err) > 1e-5:
            raise SimulationError(f"no arm posture reaches the bar of note {note}",
                                  hint="check bar_spacing_m against the arm's reach")
        return data.qpos[self.arm_qadr].copy()

    # -- commands ------------------------------------------------------------------------------

    def decode(self, action: Any) -> tuple[float, float]:
        """Thumb and wrist moves (rad) of one discrete action."""
        a = np.asarray(action).reshape(-1)
        thumb = float(self.thumb_moves_rad[int(a[0])])
        wrist = float(self.wrist_moves_rad[int(a[1])]) if self.wrist_controlled and len(a) > 1 else 0.0
        return thumb, wrist

    def command_duration_s(self, command: Any) -> float:
        """One control period per move; a strike lasts its moves; an arm move ``arm_move_s``."""
        if isinstance(command, MoveToBar):
            return self.config.arm_move_s
        if isinstance(command, Strike):
            return len(command.actions) * self.control_period_s
        return self.control_period_s

    def apply_move(self, backend: PhysicsBackend, action: Any) -> None:
        """Move the servo targets by one discrete action (the environment calls this)."""
        self._bind(backend)
        thumb, wrist = self.decode(action)
        self.move_thumb(backend, thumb)
        if self.wrist_controlled and wrist != 0.0:
            error = self.config.wrist_noise_rad * self._rng.standard_normal()
            self.wrist_target = float(np.clip(self.wrist_target + wrist + error, *self.wrist_range))
        self._apply(backend)

    def thumb_deadband_rad(self, q_rad: float) -> float:
        """This episode's deadband of the thumb at angle ``q_rad``: the drive's static friction
        (larger in the sticky band of angles)."""
        band = self.config.thumb_sticky_band_deg
        q_deg = float(np.rad2deg(q_rad))
        deadband = (self.config.thumb_sticky_deadband_deg if band[0] <= q_deg <= band[1]
                    else self.config.thumb_deadband_deg)
        return float(np.deg2rad(deadband) * self._friction_scale)

    def move_thumb(self, backend: PhysicsBackend, move_rad: float) -> None:
        """Command a thumb move: executed with a random error, or not at all when the new target
        lies within the deadband of where the thumb stands (under-actuation)."""
        if move_rad == 0.0:
            return
        _, data = backend.native
        q = float(data.qpos[self.qadr[THUMB]])
        noise = np.deg2rad(self.config.thumb_noise_deg) * self._rng.standard_normal()
        target = float(np.clip(self.thumb_target + move_rad + noise, *self.thumb_range))
        if abs(target - q) < self.thumb_deadband_rad(q):
            self.thumb_target = q  # the drive stalls: the thumb stays where it is
        else:
            self.thumb_target = target
        self._apply(backend)

    def _apply(self, backend: PhysicsBackend) -> None:
        """Write the servo targets into MuJoCo."""
        _, data = backend.native
        arm = self.arm_target.copy()
        arm[ARM_JOINTS.index(WRIST)] = self.wrist_target
        data.ctrl[self.arm_act] = arm
        data.ctrl[self.thumb_act] = self.thumb_target

    def controls(self, command: Any, elapsed_s: float, backend: PhysicsBackend) -> Mapping[str, float]:
        """Controls for :class:`World` playback (moves, strikes, arm motions); applied directly to
        MuJoCo, so the returned mapping is empty."""
        self._bind(backend)
        if isinstance(command, MoveToBar):
            if elapsed_s <= 1e-9:
                self._move_from = self.arm_target.copy()
                self._move_from[ARM_JOINTS.index(WRIST)] = self.wrist_target
                self._goal = self.arm_posture(backend, command.note)
                self._goal[ARM_JOINTS.index(WRIST)] = self.wrist_target
            s = min_jerk(elapsed_s / self.config.arm_move_s)
            self.arm_target = self._move_from + s * (self._goal - self._move_from)
            self.bar = command.note
            self._apply(backend)
        elif isinstance(command, Strike):
            step = int(round(elapsed_s / self.control_period_s))
            if step == 0:
                self.thumb_target = np.deg2rad(self.config.thumb_rest_deg)
                self.wrist_target = 0.0
            if step < len(command.actions):
                self.apply_move(backend, command.actions[step])
        else:
            if elapsed_s <= 1e-9:
                self.apply_move(backend, command)
        return {}

    def idle_controls(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Hold the targets (refreshing the thumb's angle-dependent friction)."""
        self._bind(backend)
        self._apply(backend)
        return {}

    def sense(self, backend: PhysicsBackend) -> Mapping[str, float]:
        """Thumb and wrist joint angles (rad): the hand's own encoders."""
        self._bind(backend)
        _, data = backend.native
        return {"thumb_rad": float(data.qpos[self.qadr[THUMB]]),
                "wrist_rad": float(data.qpos[self.qadr[WRIST]])}

    def joint_angles(self, backend: PhysicsBackend) -> tuple[float, float]:
        """Current thumb and wrist angles (rad)."""
        _, data = backend.native
        return float(data.qpos[self.qadr[THUMB]]), float(data.qpos[self.qadr[WRIST]])
