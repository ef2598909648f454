"""The robot's frames as TF carries them, from the model the plant steps (pure: no ROS).

The tree is the URDF's (sim_bridge/urdf.py), link names = the MJCF's body and site names:

* moving: every body with a joint, a transform from its parent body (``world`` for the world
  body) to it, at the true state -- not the encoders' -- so that what is drawn is where the
  robot is. Where every such body has one hinge or slide at its origin (every shipped robot)
  the transform is the joint's own: the body's pose in its parent (``body_pos``,
  ``body_quat``) then the rotation about, or the shift along, the axis by the joint's
  ``qpos`` -- linear in (cos q/2, sin q/2, 1, q), so one matrix product gives every
  transform (four numpy calls a tick, where the same from MuJoCo's ``xpos``/``xquat`` took
  15, ~85 us on a loaded machine). Otherwise they are read from MuJoCo's kinematics of
  the state (``data.xpos``, ``data.xquat``; ``mj_kinematics`` first), and a body whose joints
  the URDF splits into intermediate links (several joints, or one anchored off the body's
  origin) gets one transform, parent to body: its massless intermediate links have no
  geometry and are left out. Both are checked against MuJoCo's link poses (test_scene).
* static: every welded body (``world -> base``, ``link2 -> tool``) and every site
  (``tool -> ft_site``), from the MJCF's poses, as the URDF's fixed joints say.

Values are ROS's: translation (x, y, z) in metres, rotation as the quaternion (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

WORLD = 'world'
VALUES_PER_TRANSFORM = 7  # translation x, y, z; rotation x, y, z, w


@dataclass(frozen=True)
class StaticTransform:
    """A fixed frame: ``child`` in ``parent`` at ``translation``, ``rotation`` (x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a MuJoCo quaternion (w, x, y, z)."""
    matrix = np.zeros(9)
    mujoco.mju_quat2Mat(matrix, np.asarray(quat, dtype=float) / np.linalg.norm(quat))
    return matrix.reshape(3, 3)


def _ros_quaternion(wxyz: np.ndarray) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in np.asarray(wxyz, dtype=float) / np.linalg.norm(wxyz))
    return x, y, z, w


class Frames:
    """Which transforms a model's TF holds, and their values at a state."""

    def __init__(self, model: mujoco.MjModel) -> None:
        def name(kind: mujoco.mjtObj, index: int) -> str:
            return mujoco.mj_id2name(model, kind, index) or ''
        body_name = [WORLD] + [name(mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, model.nbody)]
        moving: list[tuple[str, str]] = []
        parents, children = [], []
        static: list[StaticTransform] = []
        for body in range(1, model.nbody):
            parent = int(model.body_parentid[body])
            if int(model.body_jntnum[body]) > 0:
                moving.append((body_name[parent], body_name[body]))
                parents.append(parent)
                children.append(body)
            else:
                static.append(StaticTransform(
                    body_name[parent], body_name[body],
                    tuple(float(v) for v in model.body_pos[body]),  # type: ignore[arg-type]
                    _ros_quaternion(model.body_quat[body])))
        for site in range(model.nsite):
            static.append(StaticTransform(
                body_name[int(model.site_bodyid[site])], name(mujoco.mjtObj.mjOBJ_SITE, site),
                tuple(float(v) for v in model.site_pos[site]),  # type: ignore[arg-type]
                _ros_quaternion(model.site_quat[site])))
        self.moving = tuple(moving)
        self.static = tuple(static)
        self._parents = np.array(parents, dtype=np.intp)
        self._children = np.array(children, dtype=np.intp)
        self._conjugate = np.array([1.0, -1.0, -1.0, -1.0])
        self.from_angles = self._linear_in_the_angles(model, children)

    def _linear_in_the_angles(self, model: mujoco.MjModel, children: list[int]) -> bool:
        """Set up values = (cos q/2, sin q/2, 1, q) W where each moving body has one hinge or
        slide at its origin (False otherwise)."""
        hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
        n = len(children)
        joints = [int(model.body_jntadr[b]) for b in children]
        if any(int(model.body_jntnum[b]) != 1 or np.any(model.jnt_pos[j])
               or int(model.jnt_type[j]) not in (hinge, slide)
               for b, j in zip(children, joints)):
            return False
        self._qpos = np.array([int(model.jnt_qposadr[j]) for j in joints], dtype=np.intp)
        self._weights = np.zeros((3 * n, VALUES_PER_TRANSFORM * n))
        self._offset = np.zeros(VALUES_PER_TRANSFORM * n)
        for i, (body, joint) in enumerate(zip(children, joints)):
            at = VALUES_PER_TRANSFORM * i
            w, x, y, z = np.asarray(model.body_quat[body], dtype=float) / np.linalg.norm(
                model.body_quat[body])
            axis = np.asarray(model.jnt_axis[joint], dtype=float)
            self._offset[at:at + 3] = model.body_pos[body]
            if int(model.jnt_type[joint]) == slide:  # the origin moves along the axis
                rotation = quat_to_matrix(model.body_quat[body])
                self._weights[2 * n + i, at:at + 3] = rotation @ axis
                self._offset[at + 3:at + 7] = (x, y, z, w)
                continue
            # body_quat (w, x, y, z) times (cos h, sin h axis): cos h body_quat + sin h
            # (body_quat times (0, axis)) -- in ROS's order (x, y, z, w)
            ax, ay, az = axis
            turned = (w * ax + y * az - z * ay, w * ay - x * az + z * ax,
                      w * az + x * ay - y * ax, -x * ax - y * ay - z * az)
            self._weights[i, at + 3:at + 7] = (x, y, z, w)
            self._weights[n + i, at + 3:at + 7] = turned
        # (cos h, sin h) of every hinge, then 1 -- as cos(A qpos - phase) --, and q of every
        # slide: only hinges (every shipped robot) make it cos(A qpos - phase) W, four numpy
        # calls a tick
        self._hinges_only = not any(int(model.jnt_type[j]) == slide for j in joints)
        self._select = np.zeros((2 * n + 1, model.nq))
        for i, address in enumerate(self._qpos):
            self._select[i, address] = self._select[n + i, address] = 0.5
        self._phase = np.r_[np.zeros(n), np.full(n, np.pi / 2), 0.0]
        self._weights = np.vstack([self._weights[:2 * n], self._offset]
                                  + ([] if self._hinges_only else [self._weights[2 * n:]]))
        return True

    @property
    def names(self) -> set[str]:
        """Every frame the transforms name."""
        return {WORLD} | {c for _, c in self.moving} | {t.child for t in self.static} | \
            {p for p, _ in self.moving} | {t.parent for t in self.static}

    def values(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """The moving transforms at ``data``'s state: per transform translation (3) then
        rotation (x, y, z, w), flat, float64."""
        if self.from_angles:
            qpos = data.qpos
            terms = np.cos(self._select @ qpos - self._phase)  # cos h, cos(h - pi/2), 1
            if self._hinges_only:
                return terms @ self._weights
            return np.concatenate((terms, qpos.take(self._qpos))) @ self._weights
        mujoco.mj_kinematics(model, data)
        parents, children = self._parents, self._children
        rotation = data.xmat[parents].reshape(-1, 3, 3)
        out = np.empty((len(children), VALUES_PER_TRANSFORM))
        # the child's origin in the parent's axes: R_p^T (x_c - x_p)
        out[:, :3] = np.einsum('nji,nj->ni', rotation, data.xpos[children] - data.xpos[parents])
        # the child's rotation in the parent's: conj(q_p) q_c (MuJoCo's w, x, y, z)
        pw, px, py, pz = (data.xquat[parents] * self._conjugate).T
        cw, cx, cy, cz = data.xquat[children].T
        out[:, 6] = pw * cw - px * cx - py * cy - pz * cz
        out[:, 3] = pw * cx + px * cw + py * cz - pz * cy
        out[:, 4] = pw * cy - px * cz + py * cw + pz * cx
        out[:, 5] = pw * cz + px * cy - py * cx + pz * cw
        return out.ravel()
