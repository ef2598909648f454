"""The robot's frames as TF carries them, from the model the plant steps (pure: no ROS).

The tree is the URDF's (sim_bridge/urdf.py), link names = the MJCF's body and site names:

* moving: every body with a joint, a transform from its parent body (``world`` for the world
  body) to it, read from MuJoCo's own kinematics (``data.xpos``, ``data.xquat``) of the true
  state -- not the encoders' -- so that what is drawn is where the robot is. A body whose
  joints the URDF splits into intermediate links (several joints, or one anchored off the
  body's origin; none of the shipped robots) gets one transform, parent to body: its massless
  intermediate links have no geometry and are left out.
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

    @property
    def names(self) -> set[str]:
        """Every frame the transforms name."""
        return {WORLD} | {c for _, c in self.moving} | {t.child for t in self.static} | \
            {p for p, _ in self.moving} | {t.parent for t in self.static}

    def values(self, data: mujoco.MjData) -> np.ndarray:
        """The moving transforms at ``data``'s kinematics (``mj_kinematics`` done): per
        transform translation (3) then rotation (x, y, z, w), flat, float64."""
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
