"""The simulated cell (paper, "Hardware Configuration"): UR5e, gripper, GelSight finger, USB plug and hub.

Public API::

    from tsnvae_lite.sim import Cell, CellConfig, GraspPose, WorkspaceError
    cell = Cell(CellConfig())            # builds the MuJoCo scene from assets/cell.xml
    cell.reset(grasp, start_xy=None)     # grasp the plug; arm at the insertion position (or start_xy)
    cell.step(velocity_xy, period)       # Cartesian velocity control in X, Y (m/s, s)
    cell.camera_image()                  # wrist camera, (R, R, 3) uint8
    cell.gel_depth()                     # camera behind the gel, (64, 64) float32 m
    cell.gel_surface_distance, cell.gel_thickness   # indentation = clip(d_s - depth, 0, thickness)
    cell.tcp_position(), cell.insertion_position()  # ground truth, for evaluation only
    cell.insert()                        # InsertionResult(success, error_mm, ...), judged by contact physics
    cell.model, cell.data                # MuJoCo, for viewers
"""

from tsnvae_lite.sim.arm import WorkspaceError, dh_forward
from tsnvae_lite.sim.camera import indentation
from tsnvae_lite.sim.cell import Cell
from tsnvae_lite.sim.config import CellConfig
from tsnvae_lite.sim.insertion import InsertionConfig, InsertionResult, InsertionSim, success_curve, yaw_curve
from tsnvae_lite.sim.scene import GraspPose

__all__ = ["Cell", "CellConfig", "GraspPose", "InsertionConfig", "InsertionResult", "InsertionSim",
           "WorkspaceError", "dh_forward", "indentation", "success_curve", "yaw_curve"]
