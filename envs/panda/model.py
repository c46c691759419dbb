"""The Panda push scene (envs/assets/panda_push.xml) and the indices the environment reads.

The MJCF is the one source of truth for names; everything the jitted code needs from it (qpos
and dof addresses, the end-effector site, joint limits, the home pose) is read here once, by
name, into :class:`Layout`, so the environment never hard-codes an index.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

ASSET = Path(__file__).resolve().parent.parent / "assets" / "panda_push.xml"
ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_left", "finger_right")
CUBES = ("cube1", "cube2")
TARGET_SITES = ("target1", "target2")
EE_SITE = "ee"


def load_model(path: Path | str = ASSET) -> mujoco.MjModel:
    """The compiled MuJoCo model of the scene."""
    return mujoco.MjModel.from_xml_path(str(path))


@dataclass(frozen=True)
class Layout:
    """Addresses and constants of the scene, as numpy arrays (static under jit).

    arm_qpos / arm_dof: the 7 arm joints' qpos and dof addresses (hinges: one of each);
    finger_qpos: the two finger slides; cube_qpos: int[2, 7] each cube's free-joint qpos
    (position, quaternion); cube_dof: int[2, 3] each cube's linear-velocity dofs (world frame);
    arm_low / arm_high: joint limits; finger_open: the finger travel; home_qpos: the start
    keyframe (``home``, or another of :data:`.layout.STARTS`), where every reset puts the arm
    and the posture the IK's null space keeps; home_pos, home_rot: the end-effector position [3]
    and orientation [3, 3] there (the controller holds that orientation: fingers down, closing
    along world y);
    home_jacp, home_jacr: its [3, 7] Jacobians over the arm joints there, so that a reset needs
    no forward kinematics; ee_site / ee_body: ids for the Jacobian."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    finger_qpos: np.ndarray
    cube_qpos: np.ndarray
    cube_dof: np.ndarray
    arm_low: np.ndarray
    arm_high: np.ndarray
    finger_open: float
    home_qpos: np.ndarray
    home_pos: np.ndarray
    home_rot: np.ndarray
    home_jacp: np.ndarray
    home_jacr: np.ndarray
    ee_site: int
    ee_body: int

    @classmethod
    def from_model(cls, m: mujoco.MjModel, start: str = "home") -> Layout:
        arm = [m.joint(n) for n in ARM_JOINTS]
        cubes = [m.joint(n) for n in CUBES]
        ee = m.site(EE_SITE)
        data = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, data, m.key(start).id)
        mujoco.mj_forward(m, data)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, data, jacp, jacr, ee.id)
        arm_dof = np.array([int(j.dofadr[0]) for j in arm])
        return cls(
            arm_qpos=np.array([int(j.qposadr[0]) for j in arm]),
            arm_dof=arm_dof,
            finger_qpos=np.array([int(m.joint(n).qposadr[0]) for n in FINGER_JOINTS]),
            cube_qpos=np.array([int(j.qposadr[0]) + np.arange(7) for j in cubes]),
            cube_dof=np.array([int(j.dofadr[0]) + np.arange(3) for j in cubes]),
            arm_low=np.array([j.range[0] for j in arm]),
            arm_high=np.array([j.range[1] for j in arm]),
            finger_open=float(m.joint(FINGER_JOINTS[0]).range[1]),
            home_qpos=data.qpos.copy(),
            home_pos=data.site(EE_SITE).xpos.copy(),
            home_rot=data.site(EE_SITE).xmat.reshape(3, 3).copy(),
            home_jacp=jacp[:, arm_dof],
            home_jacr=jacr[:, arm_dof],
            ee_site=int(ee.id),
            ee_body=int(ee.bodyid[0]),
        )
