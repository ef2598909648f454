"""The simulated hardware: MuJoCo + DC motors + drives + encoders + F/T sensor + environment.

Timing contract (DESIGN.md): ``measure()`` samples the sensors at t_k; the command given with
``command()`` is then held by the drives over [t_k, t_k + control_period), which ``step()``
integrates in ``control_period / physics_step`` MuJoCo steps. Everything is deterministic: the
same parameters and seed give bit-identical measurements.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping, Sequence

import mujoco
import numpy as np

from robot_control.errors import CommandError, ConfigError
from robot_control.messages import stamped_seconds, torque_per_amp
from robot_control.signals import Measurement, basic_index
from sim_bridge.environment import LoadTorque, Push, RailMass, Table, ToolEnvironment, Wall
from sim_bridge.frames import Frames
from sim_bridge.motors import DriveArrays, current_limited_voltage, voltage_limited
from sim_bridge.parameters import SIM_BRIDGE_PARAMETERS
from sim_bridge.robots import (ENCODER_SUFFIX, LOAD_ENCODER_SUFFIX, build_robot)
from sim_bridge.sensors import Encoders

_BADQPOS, _BADQVEL, _BADQACC = (int(mujoco.mjtWarning.mjWARN_BADQPOS),
                                int(mujoco.mjtWarning.mjWARN_BADQVEL),
                                int(mujoco.mjtWarning.mjWARN_BADQACC))
RUNTIME_NAMES = tuple(s.name for s in SIM_BRIDGE_PARAMETERS if s.runtime)


# MuJoCo's counters of a non-finite or huge qpos, qvel and qacc: three in a row in mjtWarning,
# so that a slice of the counters is a view of them
if (_BADQVEL, _BADQACC) != (_BADQPOS + 1, _BADQPOS + 2):  # pragma: no cover - MuJoCo's enum
    raise ImportError('mujoco.mjtWarning: BADQPOS, BADQVEL and BADQACC are not consecutive')
_BAD_STATE = slice(_BADQPOS, _BADQACC + 1)
_FLOAT64 = np.dtype(np.float64)  # (native float64 arrays share this one dtype object)


def validate_command(voltage: Any, names: Sequence[str]) -> np.ndarray:
    """A finite vector with one voltage per motor, or CommandError saying what is wrong (the
    caller's own array when it is one already: copy what must outlive it)."""
    try:
        command = np.asarray(voltage, dtype=float)
    except (TypeError, ValueError) as error:
        raise CommandError(f'motor_voltage is not a vector of numbers: {error}') from None
    if command.ndim != 1 or command.shape[0] != len(names):
        raise CommandError(f'motor_voltage has {command.size} values, expected {len(names)} '
                           f'(one per motor: {", ".join(names)})')
    bad = np.flatnonzero(~np.isfinite(command))
    if bad.size:
        raise CommandError(f'motor_voltage[{bad[0]}]={command[bad[0]]} is not finite')
    return command


def _with_obstacles(robot: str, scene: str, edit: Callable[[mujoco.MjSpec], None] | None
                    ) -> Callable[[mujoco.MjSpec], None]:
    """A spec edit adding the scene's obstacles, colliding with the robot's links (and only
    with them), after ``edit``."""
    from robot_control.planning.scene import OBSTACLE_BIT, add_obstacles, load_scene
    obstacles = load_scene(scene)

    def add(spec: mujoco.MjSpec) -> None:
        if edit is not None:
            edit(spec)
        for geom in spec.geoms:
            if geom.parent.name != spec.worldbody.name:  # a link: touches obstacles
                geom.conaffinity = OBSTACLE_BIT
        add_obstacles(spec, obstacles, robot, contype=OBSTACLE_BIT)
    return add


class Plant:
    """DC-motor-driven robot on MuJoCo. Pure Python: no ROS."""

    def __init__(self, parameters: Mapping[str, Any] | None = None,
                 edit: Callable[[mujoco.MjSpec], None] | None = None) -> None:
        resolved = SIM_BRIDGE_PARAMETERS.resolve(dict(parameters or {}), where='sim_bridge')
        self.parameters = resolved
        steps = resolved['control_period'] / resolved['physics_step']
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(f'sim_bridge: control_period={resolved["control_period"]:g} is not '
                              f'an integer multiple of physics_step={resolved["physics_step"]:g}')
        self.substeps = int(round(steps))
        if resolved['scene']:
            edit = _with_obstacles(resolved['robot'], resolved['scene'], edit)
        self.model, self.description = build_robot(resolved['robot'], resolved, edit)
        initial = resolved['initial_position']
        if initial and len(initial) != self.description.n_joints:
            raise ConfigError(f'sim_bridge: initial_position has {len(initial)} values, robot '
                              f'{resolved["robot"]!r} has {self.description.n_joints} joints '
                              f'({", ".join(self.description.joint_names)})')
        for name, angle in zip(self.description.joint_names, initial or ()):
            joint = self.model.joint(name)
            low, high = (float(v) for v in joint.range)
            if bool(self.model.jnt_limited[joint.id]) and not low <= angle <= high:
                raise ConfigError(f'sim_bridge: initial_position {name} = {angle:g} rad is '
                                  f'outside its limits [{low:g}, {high:g}]')
        self.model.opt.timestep = resolved['physics_step']
        # a diverging state is latched as a fault here, never silently reset by MuJoCo
        self.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self.data = mujoco.MjData(self.model)
        desc = self.description
        self._n = desc.n_joints
        self._drive = DriveArrays.from_params(list(desc.motors))
        # the window inside every drive's +-V_max: a command in it is its own limited value
        self._inside_limits = desc.inside_voltage_limits
        # the current limit depends on the motor speed: applied every substep
        self._limit_per_substep = self.substeps > 1 and self._drive.any_current_limit
        self._torque_per_amp = torque_per_amp(desc.motors)
        # (index arrays for take: one new array, cheaper than a slice's view and its copy)
        self._current_adr = np.array(self.model.actuator_actadr[:self._n], dtype=np.intp)
        self._period = float(resolved['control_period'])
        # views of the MjData arrays the loop reads and writes (mj_resetData keeps them)
        data = self.data
        self._qpos, self._qvel, self._act = data.qpos, data.qvel, data.act
        self._ctrl = data.ctrl[:self._n]
        self._sensordata = data.sensordata
        self._warnings = data.warning.number
        self._bad_state_counts = self._warnings[_BAD_STATE]  # (a view: read every step)
        # contacts are counted only where two geoms can touch (an obstacle scene, as a rule):
        # MuJoCo's own contype/conaffinity filter, or an explicit <pair>
        types, affinities = self.model.geom_contype, self.model.geom_conaffinity
        self._may_touch = self.model.npair > 0 or bool(
            (np.bitwise_and.outer(types, affinities) != 0).any())
        self._bind_joints()
        self._bind_sensors()
        self.frames = Frames(self.model)  # what /tf and /tf_static carry
        self.obstacles: tuple[Any, ...] = ()  # the scene's (drawn on the environment topic)
        if resolved['scene']:
            from robot_control.planning.scene import load_scene
            self.obstacles = load_scene(resolved['scene']).obstacles
        self.rejected_commands = 0
        self.last_rejection = ''
        self.contact_ticks = 0  # control periods ending with a link touching an obstacle
        self.rail: RailMass | None = None
        self._tool_force_set = False  # xfrc_applied on the tool holds an environment's force
        self.apply_runtime(resolved)
        self.reset()

    # -- set-up ---------------------------------------------------------------------------
    def _sensor_adr(self, name: str) -> int:
        sensor = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sensor < 0:
            raise ConfigError(f'robot {self.description.name!r} has no sensor {name!r}')
        return int(self.model.sensor_adr[sensor])

    def _bind_sensors(self) -> None:
        desc, p = self.description, self.parameters
        motor_names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
                       for a in range(self._n)]
        load_names = desc.measured_names[self._n:]
        # The MJCF sensors declare the encoders; each must exist (raises otherwise).
        for name in [a + ENCODER_SUFFIX for a in motor_names] + \
                [j + LOAD_ENCODER_SUFFIX for j in load_names]:
            self._sensor_adr(name)
        counts = [p['encoder_counts_per_rev']] * self._n \
            + [p['load_encoder_counts_per_rev']] * len(load_names)
        gears = list(desc.gear_ratios) + [1.0] * len(load_names)
        self._rng = np.random.default_rng(p['seed'])
        self.encoders = Encoders(np.array(counts), np.array(gears), p['control_period'],
                                 p['velocity_filter_cutoff'], p['encoder_noise_counts'], self._rng)
        self._n_load = len(load_names)
        self._ft_index = None
        if desc.has_ft_sensor:
            force, torque = self._sensor_adr('ft_force'), self._sensor_adr('ft_torque')
            self._ft_index = np.r_[force:force + 3, torque:torque + 3].astype(np.intp)
            self._tool_site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE,
                                                desc.ft_frame)
            self._tool_body = int(self.model.site_bodyid[self._tool_site])

    def _bind_joints(self) -> None:
        model, desc = self.model, self.description
        jnt = mujoco.mjtObj.mjOBJ_JOINT

        def joint_id(name: str) -> int:
            return mujoco.mj_name2id(model, jnt, name)
        self._output_dof = basic_index([model.jnt_dofadr[joint_id(j)] for j in desc.joint_names])
        self._output_qpos = basic_index([model.jnt_qposadr[joint_id(j)]
                                         for j in desc.joint_names])
        motor_qpos = np.array([model.jnt_qposadr[joint_id(j)] for j in desc.motor_joint_names])
        self._motor_qpos = basic_index(motor_qpos)
        self._motor_dof = basic_index([model.jnt_dofadr[joint_id(j)]
                                       for j in desc.motor_joint_names])
        self._gear = desc.gear_ratios
        load_joints = desc.measured_names[self._n:]
        # Encoder channels, declared by the MJCF sensors: motor shafts (r q), then link joints.
        self._encoder_qpos = basic_index(np.concatenate([motor_qpos, np.array(
            [model.jnt_qposadr[joint_id(j)] for j in load_joints], dtype=int)]))

    def apply_runtime(self, values: Mapping[str, Any]) -> None:
        """Take the run-time parameters (load torque, noise, environments, filter); others are
        ignored."""
        changes = {k: v for k, v in values.items() if k in RUNTIME_NAMES}
        self.parameters = SIM_BRIDGE_PARAMETERS.update(self.parameters, changes, self._n)
        p = self.parameters
        torques = np.array(p['load_torque'] or [0.0] * self._n, dtype=float)
        self.load = LoadTorque(torques, p['load_torque_step_time'])
        self.current_noise = p['current_noise']
        self.encoders.noise_counts = p['encoder_noise_counts']
        cutoff = p['velocity_filter_cutoff']
        self.encoders.smoothing = (1.0 - np.exp(-2 * np.pi * cutoff * p['control_period'])
                                   if cutoff > 0 else 1.0)
        self._configure_environment(p, changes)

    def _configure_environment(self, p: Mapping[str, Any], changes: Mapping[str, Any]) -> None:
        """The contact environments on the tool, from the current parameters."""
        wanted = [name for name, on in (('wall.enabled', p['wall.enabled']),
                                        ('table.enabled', p['table.enabled']),
                                        ('rail.enabled', p['rail.enabled']),
                                        ('push.force', any(p['push.force']))) if on]
        if wanted and self._ft_index is None:
            raise ConfigError(f'{wanted[0]}: robot {self.description.name!r} has no tool F/T '
                              'site for the environment to act on')
        self.wall = (Wall(p['wall.position'], p['wall.stiffness'], p['wall.damping'])
                     if p['wall.enabled'] else None)
        self.table = (Table(p['table.height'], p['table.stiffness'], p['table.damping'],
                            p['table.friction'], p['table.slip_velocity'])
                      if p['table.enabled'] else None)
        previous = self.rail
        self.rail = None
        if p['rail.enabled']:
            # the mass keeps its motion when only its parameters change; it starts at rest at
            # rail.position when the rail is switched on or rail.position is set
            position, velocity = p['rail.position'], 0.0
            if previous is not None and 'rail.position' not in changes:
                position, velocity = previous.position, previous.velocity
            self.rail = RailMass(p['rail.mass'], p['rail.damping'], p['rail.stiffness'],
                                 p['rail.contact_damping'], position, velocity)
        self.push = (Push(np.array(p['push.force']), p['push.start_time'], p['push.duration'])
                     if any(p['push.force']) else None)
        self.environments: list[ToolEnvironment] = [
            e for e in (self.wall, self.table, self.rail, self.push) if e is not None]

    def rail_state(self) -> tuple[float, float] | None:
        """The rail mass's (face position x [m], velocity x_dot [m/s]) in the world frame, or
        None when rail.enabled is false."""
        if self.rail is None:
            return None
        return self.rail.position, self.rail.velocity

    # -- running --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Sim time [s]."""
        return float(self.data.time)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Motor order of a command vector."""
        return self.description.motor_joint_names

    def reset(self) -> None:
        """Back to t = 0 at the initial position, at rest, zero volts, noise re-seeded."""
        mujoco.mj_resetData(self.model, self.data)
        initial = self.parameters['initial_position']
        if initial:
            self.data.qpos[self._output_qpos] = initial
            self.data.qpos[self._motor_qpos] = initial
        self._rng = np.random.default_rng(self.parameters['seed'])
        self.encoders.rng = self._rng
        self._tool_force_set = False  # mj_resetData zeroed xfrc_applied
        self.contact_ticks = 0
        if self.rail is not None:  # the rail mass back at rest at rail.position
            self.rail.position, self.rail.velocity = self.parameters['rail.position'], 0.0
            self.rail.contact_force = 0.0
        self._command = np.zeros(self._n)
        self._applied = np.zeros(self._n)
        self._load_written: np.ndarray | None = None  # mj_resetData zeroed qfrc_applied
        self.fault = ''
        self._bad_state_warnings = self._state_warnings()
        self.reset_sensors()
        if self._ft_index is not None:  # (where the environment's markers are placed)
            self._tool_start = self.data.site_xpos[self._tool_site].copy()

    def _state_warnings(self) -> int:
        """How often MuJoCo has found a non-finite or huge (> 1e10) qpos, qvel or qacc: its
        own checks, which run in every mj_step."""
        return sum(self._bad_state_counts.tolist())

    def _check_divergence(self) -> None:
        """Latch a fault when the simulated state blew up (MuJoCo counted a bad state since the
        reset): zero volts and no more steps until reset."""
        data = self.data
        number = data.warning.number
        what = '/'.join(name for index, name in ((_BADQPOS, 'qpos'), (_BADQVEL, 'qvel'),
                                                 (_BADQACC, 'qacc')) if number[index])
        self.fault = (f'the simulation diverged at t={data.time:.6f} s (MuJoCo found a bad '
                      f'{what}; largest |qvel| {np.nanmax(np.abs(data.qvel)):.3g}): zero '
                      'volts, no more steps until reset')
        self._command = np.zeros(self._n)

    def reset_sensors(self) -> None:
        """Recompute the state-derived quantities after the state was set by hand."""
        mujoco.mj_forward(self.model, self.data)
        self._stage1_fresh = True
        self._state_checked = False  # (set by hand: MuJoCo checks it in the next step)
        self.encoders.reset(self._encoder_angles(), self.time)

    def _encoder_angles(self) -> np.ndarray:
        # The joint angles the declared encoder sensors turn with (actuatorpos = r q, jointpos
        # = q), at the current time: MuJoCo's own sensordata is computed at the start of each
        # step, so after mj_step it describes t_k, not t_k+1.
        return self._qpos[self._encoder_qpos]

    def command(self, voltage: Any) -> np.ndarray:
        """Set the voltage held from now on, within the drives' +-V_max; bad input is counted
        and the last one is kept."""
        inside = False
        if isinstance(voltage, np.ndarray) and voltage.dtype is _FLOAT64 and voltage.ndim == 1 \
                and len(values := voltage.tolist()) == self._n and math.isfinite(sum(values)):
            # a controller's output, as a rule: finite (a sum is not when a term is not, or
            # beyond 1e308), and most often inside every drive's limits already
            checked, (lowest, highest) = voltage, self._inside_limits
            inside = lowest <= min(values) and max(values) <= highest
        else:
            try:
                checked = validate_command(voltage, self.joint_names)
            except CommandError as error:
                self.rejected_commands += 1
                self.last_rejection = str(error)
                raise
        # the voltage limit holds for the whole period (a new array: the caller's may change;
        # inside the limits, a copy is what the limit would give)
        if self.fault:
            self._command = np.zeros(self._n)
        else:
            self._command = checked.copy() if inside else voltage_limited(checked, self._drive)
        return self._command

    def hold_zero(self) -> None:
        """Command zero volts (watchdog, e-stop, fault)."""
        self._command = np.zeros(self._n)

    def step(self) -> None:
        """Advance one control period holding the current command (none once faulted)."""
        if self.fault:
            return
        now = self.data.time
        acting = False
        if self.environments:
            acting = any(e.acts_during(now, now + self._period) for e in self.environments)
        if self._tool_force_set and not acting:
            # no environment acts this period (switched off, or a push that is over)
            self.data.xfrc_applied[self._tool_body] = 0.0
            self._tool_force_set = False
        if acting or self._limit_per_substep or now < self.load.start_time < now + self._period:
            self._integrate_substeps(acting)
        else:
            # one drive update and one load value hold for the whole period: let MuJoCo run
            # the substeps in C
            self._apply_drive_and_load(now)
            mujoco.mj_step(self.model, self.data, self.substeps)
            self._stage1_fresh = False
        if self._state_warnings() != self._bad_state_warnings:
            self._check_divergence()
        self._state_checked = True
        if self._may_touch and self.data.ncon:  # (reading ncon costs as much as a ufunc)
            self.contact_ticks += 1

    def _integrate_substeps(self, acting: bool) -> None:
        """One period substep by substep: the drives' current limit, the load's step and the
        acting environments' forces updated in each."""
        model, data = self.model, self.data
        applied = np.zeros(self._n)
        for _ in range(self.substeps):
            if not self._stage1_fresh:
                mujoco.mj_step1(model, data)
            self._stage1_fresh = False
            self._apply_drive_and_load(data.time)
            applied += self._applied
            if acting:
                self._apply_environment()
            mujoco.mj_step2(model, data)
        self._applied = applied / self.substeps  # what the drives applied, period average

    def _apply_drive_and_load(self, now: float) -> None:
        if self._drive.any_current_limit:  # (the voltage limit is in the command already)
            self._applied = current_limited_voltage(
                self._command, self._gear * self._qvel[self._motor_dof], self._drive)
        else:
            self._applied = self._command
        self._ctrl[...] = self._applied
        load = self.load.opposing(now)
        if load is not self._load_written:  # the load's arrays are fixed: written on change
            self.data.qfrc_applied[self._output_dof] = load
            self._load_written = load

    def _apply_environment(self) -> None:
        """The active environments' forces on the tool, summed into its xfrc_applied for this
        substep (applied at the F/T site), and their own states advanced over it."""
        data, site = self.data, self._tool_site
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, site, velocity, 0)
        point = data.site_xpos[site]
        time, dt = data.time, self.model.opt.timestep
        force = None
        for environment in self.environments:
            push = environment.force_on_tool(point, velocity[3:], time)
            force = push if force is None else force + push
            environment.advance(dt)
        assert force is not None  # only called with an active environment
        lx, ly, lz = (point - data.xipos[self._tool_body]).tolist()
        fx, fy, fz = force.tolist()
        data.xfrc_applied[self._tool_body, :3] = force
        # lever x force, written out: np.cross's own products and differences (the same
        # bits), without its per-call cost on 3-vectors (~60 us, once per substep in contact)
        data.xfrc_applied[self._tool_body, 3:] = (ly * fz - lz * fy, lz * fx - lx * fz,
                                                  lx * fy - ly * fx)
        self._tool_force_set = True

    def measure(self) -> Measurement:
        """Sample the sensors at the current sim time."""
        data = self.data
        now = data.time
        position, velocity = self.encoders.read(self._encoder_angles(), now)
        current = self._act.take(self._current_adr)
        if self.current_noise > 0.0:
            current = current + self._rng.normal(0.0, self.current_noise, current.shape)
        effort = self._torque_per_amp * current
        if self._n_load:
            effort = np.concatenate([effort, np.zeros(self._n_load)])
        # MuJoCo's force/torque sensor gives the force the child (tool) body receives from its
        # parent; at rest that balances what the tool receives from the environment, so it
        # equals the force the robot exerts on the environment (F_e of eq 103).
        wrench = self._sensordata.take(self._ft_index) if self._ft_index is not None \
            else None
        # the time as a stamp carries it (integer ns), so a controller sees the very same float
        # here and behind ROS, where it reads the time from the header
        time = stamped_seconds(now)
        measurement = Measurement(time, self.description.measured_names, position, velocity,
                                  effort, current, self._applied, wrench)
        # every value derives from a state MuJoCo found finite (and below 1e10) in each step
        # so far -- qpos, qvel, qacc; a bad one latches the fault -- and from a validated
        # command: the controller need not check them again (a state set by hand: it does)
        measurement.known_finite = self._state_checked and not self.fault
        return measurement

    def environment_markers(self) -> dict[str, Any]:
        """The environments the parameters switch on and the scene's obstacles, as a
        visualization_msgs/MarkerArray (sim_bridge.markers), placed by the tool's start and
        stamped now."""
        from sim_bridge.markers import environment_markers
        tool: Sequence[float] = (0.0, 0.0, 0.0)
        if self._ft_index is not None:
            tool = self._tool_start.tolist()
        return environment_markers(self.parameters, self.obstacles, tool, self.time)

    def announcements(self) -> dict[str, tuple[str, dict[str, Any]]]:
        """What the plant says once (latched), by topic: (message type, message) -- the URDF
        of the model it steps on /robot_description, its own description (JSON) on
        sim_bridge's plant_description, the fixed frames on /tf_static, the environment's
        markers (no /tf_static where ``publish_tf`` is false: robot_state_publisher's then).
        The node publishes them; the embedded runner writes them into its bags."""
        from robot_control import messages as msgs
        from robot_control.model import description_to_json
        from sim_bridge.urdf import urdf_from_model
        said = {
            msgs.TOPIC_ROBOT_DESCRIPTION: (msgs.STRING, msgs.string(
                urdf_from_model(self.model, self.description))),
            msgs.TOPIC_PLANT_DESCRIPTION: (msgs.STRING, msgs.string(
                description_to_json(self.description))),
            msgs.TOPIC_TF_STATIC: (msgs.TF_MESSAGE, msgs.tf_static_message(self.frames.static)),
            msgs.TOPIC_ENVIRONMENT: (msgs.MARKER_ARRAY, self.environment_markers())}
        if not self.parameters['publish_tf']:
            del said[msgs.TOPIC_TF_STATIC]
        return said

    def link_transforms(self) -> np.ndarray:
        """The moving links' transforms of ``frames`` at the current sim time, from the true
        state (``Frames.values``): /tf's numbers, one function for the node and the embedded
        runner. (Where MuJoCo's kinematics is read, it is run again on the state now -- after
        a step its link poses are those of the step's start --, which the next step
        recomputes alike.)"""
        return self.frames.values(self.model, self.data)

    def motor_speed(self) -> np.ndarray:
        """True motor shaft speeds [rad/s] (for tests; controllers use the encoder)."""
        return self.data.actuator_velocity[:self._n].copy()

    def motor_current(self) -> np.ndarray:
        """True armature currents [A] (for tests)."""
        return self.data.act.take(self._current_adr)
