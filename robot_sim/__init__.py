"""Simulated Puma 560: model, kinematics, dynamics, the 1 kHz driver loop.

robot_sim depends on numpy, scipy (a LAPACK solve) and numba (the compiled
dynamics kernel of dynamics_fast.py) and never imports backend.
"""

from robot_sim.controller import JointControllers, PIDGains, default_gains
from robot_sim.dynamics import (
    DynamicsTerms,
    coriolis,
    dynamics_terms,
    forward_dynamics,
    friction,
    gravload,
    inertia,
    kinetic_energy,
    potential_energy,
    rne,
)
from robot_sim.errors import RobotSimError
from robot_sim.kinematics import (
    IK_CONFIGS,
    fkine,
    ikine_puma,
    ikine_puma_config,
    jacob0,
    link_frames,
)
from robot_sim.model import GRAVITY_M_S2, SerialModel
from robot_sim.plant import Plant, PlantFaults
from robot_sim.puma560 import Puma560, puma560_model
from robot_sim.ringbuffer import ReadStatus, RingBuffer, WriteStatus
from robot_sim.sim import ManualClock, Simulation, StepCounters, WallClock
from robot_sim.trajectory import (
    JointQuintic,
    Reference,
    SampledTrajectory,
    cartesian_line,
    interpolate_pose,
    quintic_scaling,
)
from robot_sim.vision import (
    Camera,
    LocateAlgorithm,
    LocateResult,
    expected_reliability,
    standard_algorithms,
)
from robot_sim.workcell import Gripper, Table, Workcell, WorkObject, translation

__all__ = [
    "GRAVITY_M_S2",
    "IK_CONFIGS",
    "Camera",
    "DynamicsTerms",
    "Gripper",
    "JointControllers",
    "JointQuintic",
    "LocateAlgorithm",
    "LocateResult",
    "ManualClock",
    "PIDGains",
    "Plant",
    "PlantFaults",
    "Puma560",
    "ReadStatus",
    "Reference",
    "RingBuffer",
    "RobotSimError",
    "SampledTrajectory",
    "SerialModel",
    "Simulation",
    "StepCounters",
    "Table",
    "WallClock",
    "WorkObject",
    "Workcell",
    "WriteStatus",
    "cartesian_line",
    "coriolis",
    "default_gains",
    "dynamics_terms",
    "expected_reliability",
    "fkine",
    "forward_dynamics",
    "friction",
    "gravload",
    "ikine_puma",
    "ikine_puma_config",
    "inertia",
    "interpolate_pose",
    "jacob0",
    "kinetic_energy",
    "link_frames",
    "potential_energy",
    "puma560_model",
    "quintic_scaling",
    "rne",
    "standard_algorithms",
    "translation",
]
