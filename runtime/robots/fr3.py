"""The Franka Research 3 (7 joints: redundant), from Franka's franka_description.

The model file ships with COSMOS (``runtime/models/fr3/``: the URDF written by
``make_urdf.py`` from franka_description's ``robots/fr3/*.yaml``, and its collision
meshes; Apache-2.0, see the NOTICE there), so the arm needs no package beyond the
run-time's own. It is the arm ``runtime.drivers.franka`` drives over libfranka: the
joint count and limits below are what the driver checks the robot against.
"""

from __future__ import annotations

import math

from runtime.robots.description import RobotDescription

# MuJoCo Menagerie franka_fr3/fr3.xml (changelog 2025-04-25: "armature, damping,
# friction parameters, identified in torque control"): joints 1-4 share one value,
# 5-7 their own. The same numbers are franky-sim's plant (its fr3.xml is Menagerie's).
_MENAGERIE_FRICTIONLOSS_NM = (1.137, 1.137, 1.137, 1.137, 0.763, 0.44, 0.248)
_MENAGERIE_ARMATURE_KG_M2 = (0.195,) * 4 + (0.074,) * 3
_MENAGERIE_DAMPING_NM_S_RAD = (0.21,) * 7

FR3 = RobotDescription(
    name="fr3",
    title="Franka Research 3",
    source=("franka_description (b299b39) robots/fr3 (Franka's URDF, generated: "
            "runtime/models/fr3); friction, damping and armature MuJoCo Menagerie's "
            "fr3.xml (identified in torque control)"),
    model_file="fr3/fr3.urdf",
    flange_frame="fr3_link8",
    joint_names=tuple(f"fr3_joint{i}" for i in range(1, 8)),
    # joint_limits.yaml (a test checks them against the file): the FR3's datasheet limits
    lower_rad=(-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159),
    upper_rad=(2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159),
    velocity_limit_rad_s=(2.62,) * 4 + (5.26, 4.18, 5.26),
    torque_limit_Nm=(87.0,) * 4 + (12.0,) * 3,
    # Franka's "ready" pose (the Panda's, same kinematics): the flange points straight
    # down at (0.307, 0, 0.590) m, every joint at least 39° inside its limits, σ_min 0.18 m.
    home_rad=(0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
    viscous_Nm_s_rad=_MENAGERIE_DAMPING_NM_S_RAD,
    coulomb_Nm=_MENAGERIE_FRICTIONLOSS_NM,
    armature_kg_m2=_MENAGERIE_ARMATURE_KG_M2,
    table_gap_m=0.010,
    characteristic_length_m=0.384,  # d5, the forearm (0.316 m upper arm)
    effective_mass_home_kg={"finger": 4.2703, "wrist": 6.2037},
    damper_mass_home_kg={"finger": 6.9808, "wrist": 8.5308},
    friction_at_tool_N=5.24,
    notes=(
        "the bare arm of franka_description (hand:=false): the tool and sensor mount at "
        "the flange, fr3_link8, 0.107 m past joint 7; on the real arm set the end "
        "effector in Desk to the sensor and tool (the robot adds their gravity)",
        "visual .dae meshes not shipped (MuJoCo cannot read them); the collision .stl "
        "meshes are what the plant draws, and they collide with nothing",
        "the URDF's joint damping (0.003) and friction (0.2 N·m, Gazebo's) replaced by "
        "MuJoCo Menagerie's fr3.xml values, identified in torque control: frictionloss "
        "1.137 (joints 1-4), 0.763, 0.44, 0.248 N·m; damping 0.21 N·m·s/rad; armature "
        "0.195 (1-4) and 0.074 kg m²",
        "the controller's model equals the plant's arm (no model error)",
        "the joint elasticity (K = 7000, D = 1 in franka_description's dynamics.yaml) "
        "is not simulated",
    ),
)
