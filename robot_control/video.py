"""A video of a run, drawn from its bag by MuJoCo's own renderer (offscreen).

The robot is the MJCF the plant ran (``sim_bridge.plant.Plant`` builds it from the scenario's
sim_bridge parameters, the planning scene's obstacles included), posed at each frame by the
bag's ``/joint_states`` positions (the encoders' angles; the newest sample at or before the
frame's time), at 30 frames per second of sim time. Drawn with it: the environment of the
scenario (the wall x = position and the table z = height as slabs; the rail mass as a block
whose face is re-integrated from the tool's recorded motion, since the bag does not hold its
state; the push as an orange arrow on the tool while it acts) and the wrench of ``/wrench`` as
a red arrow at ``ft_site`` (the force, in the world, 1 cm per newton; torque is not drawn).
The camera frames every pose of the run: a side view square to the joint axes of a planar
arm, an oblique one otherwise. The bag does not name its robot or environment: the robot is
found from its joint names, the environment needs the scenario's parameter file.

Offscreen OpenGL: MuJoCo reads ``MUJOCO_GL`` when it is first imported, so ``select_gl`` runs
before that -- ``MUJOCO_GL`` if the user set it, else the first of EGL and OSMesa that can
render (each tried in a child process). Writing: MP4 through imageio-ffmpeg
(``pip install robot_control[video]``), GIF through Pillow, or one PNG still (``at``).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from robot_control.errors import ConfigError, RobotControlError

if TYPE_CHECKING:
    import mujoco

    from robot_control.scenario import Scenario

FPS = 30.0  # frames per second of sim time
WIDTH, HEIGHT = 640, 480  # pixels (even: what H.264 in yuv420p takes)
FORMATS = ('.mp4', '.gif', '.png')
BACKENDS = ('egl', 'osmesa')  # tried in this order where MUJOCO_GL is not set
INSTALL_HINT = ('no OpenGL for offscreen rendering: install EGL (apt-get install libegl1 '
                'libegl-mesa0 libgl1-mesa-dri, or a GPU driver) or OSMesa (apt-get install '
                'libosmesa6), or set MUJOCO_GL to a backend that works here')
VIDEO_EXTRA_HINT = ('an MP4 needs imageio and imageio-ffmpeg: pip install '
                    "'robot_control[video]' (or write a .gif)")
BACKGROUND = (0.93, 0.94, 0.96)  # the flat backdrop (rgb)
NEWTONS_TO_METRES = 0.01  # the wrench arrow: 1 cm per newton
WRENCH_RGBA = (0.85, 0.1, 0.1, 1.0)
PUSH_RGBA = (1.0, 0.55, 0.0, 1.0)
WALL_RGBA = (0.55, 0.62, 0.9, 0.5)
SLAB_DEPTH = 0.12  # m: half the width of the wall across the arm's plane as drawn
TABLE_RGBA = (0.6, 0.45, 0.3, 0.8)
RAIL_RGBA = (0.35, 0.6, 0.35, 1.0)
_PROBE = ('import mujoco\n'
          "renderer = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8)\n"
          'renderer.render()\n'
          'renderer.close()\n')


class VideoUnavailable(RobotControlError):
    """Nothing here can render offscreen, or write the format asked for: the message says
    what to install."""


def renders(backend: str) -> bool:
    """Whether MuJoCo renders offscreen with ``MUJOCO_GL=backend`` (tried in a child process:
    a backend that fails can leave the process unable to try another)."""
    environment = dict(os.environ, MUJOCO_GL=backend)
    environment.pop('PYOPENGL_PLATFORM', None)
    try:
        probe = subprocess.run([sys.executable, '-c', _PROBE], env=environment,
                               capture_output=True, timeout=60)
    except subprocess.TimeoutExpired:
        return False
    return probe.returncode == 0


def gl_backend() -> str | None:
    """The OpenGL backend MuJoCo renders with here: ``MUJOCO_GL`` where set (if it works),
    else the first of EGL, OSMesa (and GLFW where there is a display) that does; None where
    none does."""
    chosen = os.environ.get('MUJOCO_GL', '').strip().lower()
    candidates = (chosen,) if chosen else BACKENDS + (('glfw',) if os.environ.get('DISPLAY')
                                                      else ())
    for backend in candidates:  # (each probe costs a second: a child imports MuJoCo)
        if renders(backend):
            return backend
    return None


def select_gl() -> str:
    """Make MuJoCo render offscreen in this process (before it is imported): the backend's
    name; VideoUnavailable, saying what to install, where none works."""
    chosen = os.environ.get('MUJOCO_GL', '').strip().lower()
    if chosen:  # the user's choice, tried when the renderer starts (Scene)
        return chosen
    if 'mujoco' in sys.modules:  # it chose already: GLFW, which needs a display
        if os.environ.get('DISPLAY'):
            return 'glfw'
        raise VideoUnavailable('mujoco was imported before an offscreen OpenGL backend was '
                               'chosen: set MUJOCO_GL=egl (or osmesa) before importing it')
    backend = gl_backend()
    if backend is None:
        raise VideoUnavailable(INSTALL_HINT)
    os.environ['MUJOCO_GL'] = backend
    return backend


@dataclass(frozen=True)
class VideoReport:
    """What ``render_bag`` wrote."""

    path: Path
    robot: str
    frames: int
    start: float  # sim time of the first frame [s]
    duration: float  # s of sim time the frames span
    fps: float
    backend: str
    environment: tuple[str, ...]  # what of the scenario's environment was drawn
    wrench: bool  # whether the bag's /wrench was drawn

    def lines(self) -> list[str]:
        """The summary the command line prints."""
        drawn = ', '.join(self.environment) if self.environment else 'none'
        what = (f'a still of {self.robot} at t = {self.start:.3f} s' if self.frames == 1 else
                f'{self.frames} frames of {self.robot}, {self.duration:.3f} s of sim time at '
                f'{self.fps:g} fps')
        return [f'{self.path.resolve()}: {what} (MUJOCO_GL={self.backend})',
                f'environment: {drawn}; wrench arrow: {"yes" if self.wrench else "no /wrench"}']


def robot_of_joints(names: Sequence[str]) -> str:
    """The robot whose joint_states carry exactly ``names`` (ConfigError if none does)."""
    from sim_bridge.robots import ROBOTS, build_robot
    for robot in ROBOTS:
        if tuple(build_robot(robot)[1].measured_names) == tuple(names):
            return robot
    raise ConfigError(f'no robot has the joints {", ".join(names)} of the bag: give its '
                      'scenario with --params')


def frame_times(time: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Sim times of the frames: from the first sample, every 1/fps s, to the last one."""
    count = int(math.floor((time[-1] - time[0]) * fps + 1e-9)) + 1
    return time[0] + np.arange(count) / fps


@dataclass(frozen=True)
class Track:
    """One topic's rows by header stamp: ``values[k]`` at ``time[k]`` [s], increasing."""

    names: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray

    def at(self, times: np.ndarray) -> np.ndarray:
        """The row in force at each time (the newest sample at or before it)."""
        return self.values[self.index(times)]

    def index(self, times: np.ndarray) -> np.ndarray:
        """The row in force at each time, by number."""
        found = np.searchsorted(self.time, np.asarray(times) + 1e-12, side='right') - 1
        return np.clip(found, 0, len(self.time) - 1)


def read_tracks(bag: str | Path) -> tuple[Track | None, Track | None, dict[str, int]]:
    """(joint_states positions, wrench (force, torque) in the sensor frame, messages per
    topic) of any of our bags, by header stamp; a stamp seen twice keeps its first message."""
    from robot_control import messages as msgs
    from robot_control.bag import BagContents, iter_bag
    rows: dict[str, dict[int, list[float]]] = {msgs.TOPIC_JOINT_STATES: {},
                                                msgs.TOPIC_WRENCH: {}}
    names: tuple[str, ...] = ()
    counts: dict[str, int] = {}
    for message in iter_bag(bag, BagContents({}, False)):
        topic, body = message.topic, message.message
        counts[topic] = counts.get(topic, 0) + 1
        if topic == msgs.TOPIC_JOINT_STATES and message.msgtype == msgs.JOINT_STATE:
            if not names:
                names = tuple(body.name)
            if tuple(body.name) == names:
                rows[topic].setdefault(message.stamp_ns, [float(v) for v in body.position])
        elif topic == msgs.TOPIC_WRENCH and message.msgtype == msgs.WRENCH_STAMPED:
            rows[topic].setdefault(message.stamp_ns, msgs.wrench_vector(body).tolist())

    def track(topic: str, labels: tuple[str, ...]) -> Track | None:
        if not rows[topic]:
            return None
        stamps = sorted(rows[topic])
        return Track(labels, np.array(stamps) * 1e-9,
                     np.array([rows[topic][s] for s in stamps], dtype=float))
    return (track(msgs.TOPIC_JOINT_STATES, names),
            track(msgs.TOPIC_WRENCH, ('fx', 'fy', 'fz', 'tx', 'ty', 'tz')), counts)


class Scene:
    """A robot and its environment, posed and drawn one frame at a time."""

    def __init__(self, sim: dict[str, Any], width: int = WIDTH, height: int = HEIGHT) -> None:
        """``sim``: sim_bridge parameters (robot, scene, wall, table, rail, push, ...)."""
        import mujoco

        from sim_bridge.plant import Plant
        self.mujoco = mujoco

        def studio(spec: mujoco.MjSpec) -> None:
            spec.visual.global_.offwidth = max(width, spec.visual.global_.offwidth)
            spec.visual.global_.offheight = max(height, spec.visual.global_.offheight)
            spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
            spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
            light = spec.worldbody.add_light()
            light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
            light.pos, light.dir = [0.0, -1.0, 3.0], [0.5, 0.5, -0.7]
            light.diffuse = [0.5, 0.5, 0.5]
            light.castshadow = False  # (a shadow pass per frame: slow in software GL)
            sky = spec.add_texture()
            sky.name, sky.type = 'video_backdrop', mujoco.mjtTexture.mjTEXTURE_SKYBOX
            sky.builtin, sky.width, sky.height = mujoco.mjtBuiltin.mjBUILTIN_FLAT, 16, 16
            sky.rgb1 = sky.rgb2 = list(BACKGROUND)

        self.plant = Plant(sim, studio)
        self.model = self.plant.model
        self.data = mujoco.MjData(self.model)
        self.description = self.plant.description
        wall = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, 'wall')
        if wall >= 0:  # the MJCF's drawn wall stands anywhere: the scenario's is drawn instead
            self.model.geom_rgba[wall, 3] = 0.0
        try:
            with warnings.catch_warnings():  # (GLFW warns before it fails: the error says it)
                warnings.simplefilter('ignore')
                self.renderer = mujoco.Renderer(self.model, height, width)
        except Exception as error:  # (mujoco raises several kinds): one line, what to do
            chosen = os.environ.get('MUJOCO_GL', '') or 'glfw'
            raise VideoUnavailable(f'MUJOCO_GL={chosen} cannot render here '
                                   f'({type(error).__name__}); {INSTALL_HINT}') from error
        self.camera = mujoco.MjvCamera()
        self.site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE,
                                      self.description.ft_frame)
        self.rail_face: np.ndarray | None = None
        self.rail_height = 0.0  # z of the rail mass's centre: the tool's at the start
        self._qpos_index: np.ndarray = np.zeros(0, dtype=np.intp)

    # -- poses ------------------------------------------------------------------------------
    def bind(self, names: Sequence[str]) -> None:
        """The joints a row of positions gives, in its order."""
        mujoco, model = self.mujoco, self.model
        index = []
        for name in names:
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if joint < 0:
                raise ConfigError(f'joint {name!r} of the bag is not a joint of '
                                  f'{self.description.name!r}: give the scenario it ran')
            index.append(int(model.jnt_qposadr[joint]))
        self._qpos_index = np.array(index, dtype=np.intp)

    def pose(self, position: np.ndarray) -> None:
        """Put the robot at ``position`` (one row of joint_states positions)."""
        self.data.qpos[self._qpos_index] = position
        self.mujoco.mj_kinematics(self.model, self.data)

    def tool_position(self) -> np.ndarray:
        """The F/T site's world position at the present pose."""
        return self.data.site_xpos[self.site].copy()

    def frame_run(self, positions: np.ndarray) -> None:
        """Point the camera so that every pose in ``positions`` (rows) is in view."""
        model, data = self.model, self.data
        points = []
        step = max(1, len(positions) // 200)
        drawn = [g for g in range(model.ngeom) if model.geom_rgba[g, 3] > 0.0
                 and model.geom_type[g] != self.mujoco.mjtGeom.mjGEOM_PLANE]
        for row in positions[::step].tolist() + [positions[-1].tolist()]:
            self.pose(np.asarray(row))  # the robot's poses, the obstacles where they stand
            for geom in drawn:
                radius = float(model.geom_rbound[geom])
                points += [data.geom_xpos[geom] + radius, data.geom_xpos[geom] - radius]
            points += list(data.xpos[1:])
        cloud = np.array(points)
        forward = self._view_direction()
        up = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        right = np.cross(forward, up)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        low, high = cloud.min(axis=0), cloud.max(axis=0)
        centre = 0.5 * (low + high)
        offsets = cloud - centre
        half_width = max(float(np.abs(offsets @ right).max()), 0.05)
        half_height = max(float(np.abs(offsets @ up).max()), 0.05)
        depth = float(np.abs(offsets @ forward).max())
        tangent = math.tan(math.radians(model.vis.global_.fovy) / 2.0)
        aspect = self.renderer.width / self.renderer.height
        distance = 1.15 * max(half_height / tangent, half_width / (tangent * aspect)) + depth
        self.camera.lookat[:] = centre
        self.camera.distance = distance
        self.camera.azimuth = math.degrees(math.atan2(forward[1], forward[0]))
        self.camera.elevation = math.degrees(math.asin(max(-1.0, min(1.0, forward[2]))))

    def _view_direction(self) -> np.ndarray:
        """Where the camera looks: along the joint axes of a planar arm (+x to the right, or
        down onto a horizontal one), obliquely from the front otherwise."""
        model, data = self.model, self.data
        hinges = [j for j in range(model.njnt)
                  if model.jnt_type[j] == self.mujoco.mjtJoint.mjJNT_HINGE]
        axes = [data.xaxis[j] / np.linalg.norm(data.xaxis[j]) for j in hinges]
        if axes and all(np.linalg.norm(np.cross(axes[0], a)) < 1e-9 for a in axes):
            axis = axes[0]
            if abs(axis[2]) > 0.9:
                return np.array([0.0, 0.0, -1.0])  # a horizontal arm: from above
            forward = np.array([axis[0], axis[1], 0.0]) / math.hypot(axis[0], axis[1])
            if np.cross(forward, [0.0, 0.0, 1.0])[0] < 0.0:
                forward = -forward  # so that +x runs to the right
            forward = forward + np.array([0.0, 0.0, -0.08])  # a little from above
            return forward / np.linalg.norm(forward)
        forward = np.array([-0.55, 0.75, -0.35])
        return forward / np.linalg.norm(forward)

    # -- the environment --------------------------------------------------------------------
    def environment(self) -> tuple[str, ...]:
        """What of the scenario's environment is drawn."""
        plant, drawn = self.plant, []
        for name, on in (('wall', plant.wall), ('table', plant.table), ('rail mass', plant.rail),
                         ('push', plant.push)):
            if on is not None:
                drawn.append(name)
        if plant.parameters['scene']:
            drawn.append(f'obstacles ({plant.parameters["scene"]})')
        return tuple(drawn)

    def track_rail(self, time: np.ndarray, positions: np.ndarray) -> None:
        """The rail mass's face over the run, integrated from the tool's recorded motion with
        the plant's own law (one step per joint_states sample)."""
        rail = self.plant.rail
        if rail is None or self.site < 0:
            return
        faces = np.empty(len(time))
        self.pose(positions[0])
        self.rail_height = float(self.tool_position()[2])
        previous: np.ndarray | None = None
        for k in range(len(time)):
            self.pose(positions[k])
            point = self.tool_position()
            dt = float(time[k] - time[k - 1]) if k else 0.0
            velocity = (point - previous) / dt if previous is not None and dt > 0 else \
                np.zeros(3)
            faces[k] = rail.position
            if k + 1 < len(time):
                rail.force_on_tool(point, velocity, float(time[k]))
                rail.advance(float(time[k + 1] - time[k]))
            previous = point
        self.rail_face = faces

    def _add(self, kind: 'mujoco.mjtGeom', size: Sequence[float], position: Sequence[float],
             rgba: Sequence[float], emission: float = 0.0) -> Any:
        scene = self.renderer.scene
        if scene.ngeom >= scene.maxgeom:
            return None
        geom = scene.geoms[scene.ngeom]
        self.mujoco.mjv_initGeom(geom, kind, np.asarray(size, dtype=float),
                                 np.asarray(position, dtype=float), np.eye(3).ravel(),
                                 np.asarray(rgba, dtype=np.float32))
        geom.emission = emission  # (a slab seen edge-on to the lights stays visible)
        scene.ngeom += 1
        return geom

    def _arrow(self, start: np.ndarray, vector: np.ndarray, rgba: Sequence[float]) -> None:
        if float(np.linalg.norm(vector)) < 1e-4:
            return
        geom = self._add(self.mujoco.mjtGeom.mjGEOM_ARROW, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0],
                         rgba)
        if geom is not None:
            self.mujoco.mjv_connector(geom, self.mujoco.mjtGeom.mjGEOM_ARROW, 0.006,
                                      np.asarray(start, dtype=float),
                                      np.asarray(start + vector, dtype=float))

    def _draw_environment(self, time: float, sample: int) -> None:
        plant, boxes = self.plant, self.mujoco.mjtGeom.mjGEOM_BOX
        span = max(0.3, 0.6 * self.camera.distance)
        centre = np.array(self.camera.lookat)
        if plant.wall is not None:
            self._add(boxes, [0.004, SLAB_DEPTH, span],
                      [plant.wall.position + 0.004, centre[1], centre[2]], WALL_RGBA, 0.5)
        if plant.table is not None:
            self._add(boxes, [span, span, 0.004],
                      [centre[0], centre[1], plant.table.height - 0.004], TABLE_RGBA, 0.3)
        if plant.rail is not None and self.rail_face is not None:
            face = float(self.rail_face[min(sample, len(self.rail_face) - 1)])
            self._add(boxes, [0.03, 0.03, 0.03], [face + 0.03, 0.0, self.rail_height],
                      RAIL_RGBA)
        if plant.push is not None and plant.push.on(time) and self.site >= 0:
            force = np.asarray(plant.push.force, dtype=float)
            self._arrow(self.tool_position() - NEWTONS_TO_METRES * force,
                        NEWTONS_TO_METRES * force, PUSH_RGBA)

    # -- drawing ----------------------------------------------------------------------------
    def render(self, position: np.ndarray, time: float, sample: int,
               wrench: np.ndarray | None = None) -> np.ndarray:
        """One frame (height x width x 3, uint8): the robot at ``position``, the environment
        at ``time`` (``sample``: the joint_states row), the wrench (sensor frame) as an
        arrow."""
        self.pose(position)
        self.renderer.update_scene(self.data, camera=self.camera)
        self._draw_environment(time, sample)
        if wrench is not None and self.site >= 0:
            rotation = self.data.site_xmat[self.site].reshape(3, 3)
            self._arrow(self.tool_position(), NEWTONS_TO_METRES * (rotation @ wrench[:3]),
                        WRENCH_RGBA)
        return self.renderer.render().copy()

    def close(self) -> None:
        """Free the renderer's OpenGL context."""
        self.renderer.close()


def sim_parameters_of(path: str | Path) -> dict[str, Any]:
    """The ``sim_bridge`` section of a parameter file, flat (the plant checks the values):
    all a video needs of a scenario, read without loading the controllers."""
    import yaml

    from robot_control.params import flatten
    from robot_control.scenario import SIM_SECTION, read_parameter_file
    path = Path(path)
    try:
        document = read_parameter_file(path.read_text())
    except OSError as error:
        raise ConfigError(f'{path}: cannot read: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ConfigError(f'{path}: malformed YAML: {getattr(error, "problem", error)}') from None
    section = document.get(SIM_SECTION) if isinstance(document, dict) else None
    if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
        raise ConfigError(f'{path}: no {SIM_SECTION}: ros__parameters section')
    return flatten(section['ros__parameters'])


def scenario_parameters(scenario: 'Scenario | str | Path | None', names: Sequence[str]
                        ) -> dict[str, Any]:
    """sim_bridge parameters for the scene: the scenario's (a Scenario or its file), else
    the robot of ``names``."""
    if isinstance(scenario, (str, Path)):
        return sim_parameters_of(scenario)
    if scenario is not None:
        return dict(scenario.sim)
    return {'robot': robot_of_joints(names)}


def check_output(output: str | Path, width: int = WIDTH, height: int = HEIGHT) -> str:
    """Refuse a size or a format that cannot be written (ConfigError), an MP4 without
    imageio-ffmpeg (VideoUnavailable) -- before anything runs; the output's suffix."""
    output = Path(output)
    suffix = output.suffix.lower()
    if not (16 <= width <= 4096 and 16 <= height <= 4096 and width % 2 == height % 2 == 0):
        raise ConfigError(f'--size {width}x{height}: give an even width and height from 16 to '
                          '4096 pixels')
    if suffix not in FORMATS:
        raise ConfigError(f'--output {output}: the name must end in one of {", ".join(FORMATS)}')
    if suffix == '.mp4':
        _need_ffmpeg()
    return suffix


def render_bag(bag: str | Path, output: str | Path, scenario: 'Scenario | str | Path | None'
               = None, at: float | None = None, width: int = WIDTH, height: int = HEIGHT,
               fps: float = FPS) -> VideoReport:
    """Render the run in ``bag`` to ``output`` (.mp4, .gif, or .png: one still at sim time
    ``at``, default the last sample); ``scenario`` (a Scenario or its parameter file) gives
    the robot's edits and the environment. Chooses the OpenGL backend (``select_gl``)."""
    check_output(output, width, height)
    backend = select_gl()
    from robot_control import messages as msgs
    from robot_control.errors import BagError
    positions, wrench, counts = read_tracks(bag)
    if positions is None:
        raise BagError(f'{bag}: no {msgs.TOPIC_JOINT_STATES} to draw the robot from; the bag '
                       f'holds {", ".join(sorted(counts)) or "no messages"}')
    return render_tracks(positions, wrench, output, scenario, at, width, height, fps, backend)


def tracks_of_log(log: Any) -> tuple[Track, Track | None]:
    """The joint-state positions and the wrench of an embedded run's log (RunLog), as
    ``read_tracks`` gives them from its bag: ``robot-control run --video`` needs no bag."""
    time = np.asarray(log.time, dtype=float)
    positions = Track(tuple(log.names), time, np.asarray(log.position, dtype=float))
    wrench = Track(('fx', 'fy', 'fz', 'tx', 'ty', 'tz'), time,
                   np.asarray(log.wrench, dtype=float)) if log.wrench else None
    return positions, wrench


def render_tracks(positions: Track, wrench: Track | None, output: str | Path,
                  scenario: 'Scenario | str | Path | None' = None, at: float | None = None,
                  width: int = WIDTH, height: int = HEIGHT, fps: float = FPS,
                  backend: str | None = None) -> VideoReport:
    """``render_bag`` from the tracks themselves (a bag's, or a run's: ``tracks_of_log``)."""
    output = Path(output)
    suffix = check_output(output, width, height)
    backend = backend or select_gl()
    scene = Scene(scenario_parameters(scenario, positions.names), width, height)
    try:
        scene.bind(positions.names)
        times = frame_times(positions.time, fps)
        if suffix == '.png':
            moment = positions.time[-1] if at is None else float(at)
            if not positions.time[0] <= moment <= positions.time[-1]:
                raise ConfigError(f'--at {moment:g}: outside the run ({positions.time[0]:g} '
                                  f'to {positions.time[-1]:g} s)')
            times = np.array([moment])
        rows, samples = positions.at(times), positions.index(times)
        wrenches = wrench.at(times) if wrench is not None else None
        scene.frame_run(positions.values)
        scene.track_rail(positions.time, positions.values)
        frames = [scene.render(row, float(t), int(k),
                               None if wrenches is None else wrenches[i])
                  for i, (row, t, k) in enumerate(zip(rows, times, samples))]
    finally:
        scene.close()
    write_frames(frames, output, fps)
    return VideoReport(output, scene.description.name, len(frames), float(times[0]),
                       float(times[-1] - times[0]), fps, backend, scene.environment(),
                       wrenches is not None)


def _need_ffmpeg() -> None:
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg  # noqa: F401
    except ImportError as error:
        raise VideoUnavailable(VIDEO_EXTRA_HINT) from error


def write_frames(frames: Sequence[np.ndarray], output: Path, fps: float = FPS) -> None:
    """MP4 (imageio-ffmpeg, H.264), GIF (Pillow) or, for one frame, PNG (Pillow)."""
    from PIL import Image
    suffix = output.suffix.lower()
    output.parent.mkdir(parents=True, exist_ok=True)
    if suffix == '.png':
        Image.fromarray(frames[-1]).save(output)
    elif suffix == '.gif':
        images = [Image.fromarray(frame) for frame in frames]
        images[0].save(output, save_all=True, append_images=images[1:],
                       duration=max(20, int(round(1000.0 / fps))), loop=0)
    else:
        _need_ffmpeg()
        import imageio
        writer: Any = imageio.get_writer(str(output), fps=fps, codec='libx264', quality=8,
                                         pixelformat='yuv420p', macro_block_size=2)
        with writer:  # (imageio's ffmpeg writer)
            for frame in frames:
                writer.append_data(frame)
