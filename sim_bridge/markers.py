"""What the robot meets, drawn: visualization_msgs markers as message dicts (pure: no ROS).

``environment_markers`` draws, in the ``world`` frame, every environment the plant's
parameters switch on -- the wall (the plane x = wall.position), the table (z = table.height),
the rail mass (at its face's start, rail.position), the push (an arrow along push.force at the
tool, with its time window as text) -- and the scene's obstacles, each as MuJoCo's geom (a
capsule is a cylinder and two spheres). The first marker deletes every marker before it, so
that a re-published array (a parameter changed at run time) leaves nothing stale.
``wrench_marker`` is the F/T reading as an arrow in the sensor frame, one per tick.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from robot_control.bag_blocks import Fixed
from robot_control.messages import stamp

ARROW, CUBE, SPHERE, CYLINDER, TEXT = 0, 1, 2, 3, 9  # visualization_msgs/Marker types
ADD, DELETEALL = 0, 3
WORLD = 'world'
WRENCH_SCALE = 0.01  # m of arrow per N of force
WALL_EXTENT = (0.01, 1.0, 1.0)  # m: the wall drawn as a slab this thick, wide and tall
TABLE_EXTENT = (1.0, 1.0, 0.01)
RAIL_MASS_EDGE = 0.05  # m: the rail mass drawn as a cube of this edge
COLORS = {'wall': (0.6, 0.6, 0.65, 0.5), 'table': (0.55, 0.4, 0.25, 0.6),
          'rail': (0.2, 0.5, 0.8, 0.8), 'push': (0.9, 0.2, 0.2, 1.0),
          'wrench': (1.0, 0.5, 0.0, 1.0), 'text': (1.0, 1.0, 1.0, 1.0)}


def _color(rgba: Sequence[float]) -> dict[str, float]:
    r, g, b, a = (Fixed(v) for v in rgba)
    return {'r': r, 'g': g, 'b': b, 'a': a}


Vector = Sequence[float] | np.ndarray


def _point(xyz: Vector) -> dict[str, float]:
    x, y, z = (float(v) for v in xyz)
    return {'x': x, 'y': y, 'z': z}


def marker(ns: str, index: int, kind: int, position: Vector, scale: Vector,
           rgba: Sequence[float], frame: str = WORLD,
           quaternion: Vector = (0.0, 0.0, 0.0, 1.0), time: float = 0.0,
           **extra: Any) -> dict[str, Any]:
    """One visualization_msgs/Marker (``quaternion`` x, y, z, w)."""
    qx, qy, qz, qw = (float(v) for v in quaternion)
    return {'header': {'stamp': stamp(time), 'frame_id': frame}, 'ns': ns, 'id': index,
            'type': kind, 'action': ADD,
            'pose': {'position': _point(position),
                     'orientation': {'x': qx, 'y': qy, 'z': qz, 'w': qw}},
            'scale': _point(scale), 'color': _color(rgba), **extra}


def _obstacle_markers(obstacle: Any, index: int) -> list[dict[str, Any]]:
    """An obstacle (robot_control.planning.scene.Obstacle) as MuJoCo draws its geom."""
    w, x, y, z = obstacle.quaternion
    quaternion = (x, y, z, w)
    size = np.asarray(obstacle.size, dtype=float)
    rgba = tuple(float(v) for v in obstacle.rgba)
    at = np.asarray(obstacle.position, dtype=float)
    ns = f'obstacle/{obstacle.name}'
    if obstacle.kind == 'box':
        return [marker(ns, index, CUBE, at, 2.0 * size[:3], rgba, quaternion=quaternion)]
    if obstacle.kind == 'sphere':
        return [marker(ns, index, SPHERE, at, [2.0 * size[0]] * 3, rgba)]
    if obstacle.kind == 'ellipsoid':
        return [marker(ns, index, SPHERE, at, 2.0 * size[:3], rgba, quaternion=quaternion)]
    radius, half = float(size[0]), float(size[1])
    out = [marker(ns, index, CYLINDER, at, (2 * radius, 2 * radius, 2 * half), rgba,
                  quaternion=quaternion)]
    if obstacle.kind == 'capsule':
        axis = np.asarray(obstacle.rotation, dtype=float)[:, 2]
        out += [marker(ns, index + 1 + end, SPHERE, at + sign * half * axis, [2 * radius] * 3,
                       rgba) for end, sign in enumerate((-1.0, 1.0))]
    return out


def environment_markers(parameters: Mapping[str, Any], obstacles: Sequence[Any] = (),
                        tool: Vector = (0.0, 0.0, 0.0), time: float = 0.0
                        ) -> dict[str, Any]:
    """visualization_msgs/MarkerArray of the environments the sim_bridge ``parameters``
    switch on and of the scene's ``obstacles``, stamped ``time`` (when they were set);
    ``tool`` is the tool's position at the start [m] (where the wall and table are centred
    and the push is drawn)."""
    p = parameters
    tx, ty, tz = (float(v) for v in tool)
    out: list[dict[str, Any]] = [{'header': {'stamp': stamp(0.0), 'frame_id': WORLD},
                                  'ns': '', 'id': 0, 'action': DELETEALL,
                                  'pose': {'orientation': {'w': 1.0}}}]
    if p.get('wall.enabled'):
        x = float(p['wall.position'])
        out.append(marker('wall', 0, CUBE, (x + WALL_EXTENT[0] / 2, ty, tz), WALL_EXTENT,
                          COLORS['wall']))
    if p.get('table.enabled'):
        z = float(p['table.height'])
        out.append(marker('table', 0, CUBE, (tx, ty, z - TABLE_EXTENT[2] / 2), TABLE_EXTENT,
                          COLORS['table']))
    if p.get('rail.enabled'):
        x = float(p['rail.position'])
        out.append(marker('rail', 0, CUBE, (x + RAIL_MASS_EDGE / 2, ty, tz),
                          [RAIL_MASS_EDGE] * 3, COLORS['rail'],
                          text=f'rail mass {float(p["rail.mass"]):g} kg'))
    force = np.asarray(p.get('push.force') or (0.0, 0.0, 0.0), dtype=float)
    if force.any():
        start = float(p['push.start_time'])
        out.append(marker('push', 0, ARROW, (0.0, 0.0, 0.0), (0.006, 0.012, 0.02),
                          COLORS['push'], points=[_point((tx, ty, tz)),
                                                  _point(np.array(tool) + WRENCH_SCALE * force)]))
        out.append(marker('push', 1, TEXT, (tx, ty, tz + 0.05), (0.0, 0.0, 0.03),
                          COLORS['text'], text=f'push {np.round(force, 3).tolist()} N from '
                          f't={start:g} s for {float(p["push.duration"]):g} s'))
    index = 0
    for obstacle in obstacles:
        drawn = _obstacle_markers(obstacle, index)
        index += len(drawn)
        out += drawn
    for item in out:
        item['header']['stamp'] = stamp(time)
    return {'markers': out}


def wrench_marker(time: float, frame: str, wrench: Sequence[float] | np.ndarray
                  ) -> dict[str, Any]:
    """visualization_msgs/Marker: the force of the F/T reading ``wrench`` (the force the
    robot exerts on the environment, in the sensor frame ``frame``) as an arrow from the
    frame's origin, WRENCH_SCALE m per N. Its only values: the arrow's tip (3)."""
    fx, fy, fz = (WRENCH_SCALE * float(v) for v in wrench[:3])
    zero = Fixed(0.0)
    return {'header': {'stamp': stamp(time), 'frame_id': frame}, 'ns': 'wrench', 'id': 0,
            'type': ARROW, 'action': ADD,
            'pose': {'position': {'x': zero, 'y': zero, 'z': zero},
                     'orientation': {'x': zero, 'y': zero, 'z': zero, 'w': Fixed(1.0)}},
            'scale': {'x': Fixed(0.004), 'y': Fixed(0.008), 'z': Fixed(0.01)},
            'color': _color(COLORS['wrench']), 'frame_locked': True,
            'points': [{'x': zero, 'y': zero, 'z': zero}, {'x': fx, 'y': fy, 'z': fz}]}
