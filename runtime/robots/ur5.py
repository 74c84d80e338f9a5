"""The Universal Robots UR5 (6 joints), from example-robot-data's URDF."""

from __future__ import annotations

import math

from runtime.robots.description import RobotDescription

UR5 = RobotDescription(
    name="ur5",
    title="Universal Robots UR5",
    source=("example-robot-data 6 ur_description/urdf/ur5_robot.urdf (ROS-Industrial's "
            "URDF); armature MuJoCo Menagerie's ur5e.xml; friction chosen"),
    model_file="package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf",
    flange_frame="tool0",
    joint_names=("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                 "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"),
    # the URDF's limits (a test checks them against the file)
    lower_rad=(-6.28318530718,) * 2 + (-3.14159265359,) + (-6.28318530718,) * 3,
    upper_rad=(6.28318530718,) * 2 + (3.14159265359,) + (6.28318530718,) * 3,
    velocity_limit_rad_s=(3.15,) * 3 + (3.2,) * 3,
    torque_limit_Nm=(150.0,) * 3 + (28.0,) * 3,
    # tool0 straight down at (0.487, 0.109, 0.432) m; elbow at 90°, wrist 2 at −90°
    # (away from the elbow and wrist singularities), σ_min 0.19 m.
    home_rad=(0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0),
    viscous_Nm_s_rad=(1.0,) * 6,
    coulomb_Nm=(1.5,) * 3 + (0.28,) * 3,
    armature_kg_m2=(0.1,) * 6,
    table_gap_m=0.010,
    characteristic_length_m=0.425,  # a2, the upper arm (0.392 m forearm)
    effective_mass_home_kg={"finger": 4.0370, "wrist": 5.6670},
    damper_mass_home_kg={"finger": 5.2813, "wrist": 6.8313},
    friction_at_tool_N=4.54,
    notes=(
        "visual .dae meshes dropped (MuJoCo cannot read them); the collision .stl meshes "
        "are what the plant draws, and they collide with nothing",
        "the URDF gives no friction or damping (0.0): Coulomb friction chosen at 1 % of "
        "each joint's effort limit (1.5, 1.5, 1.5, 0.28, 0.28, 0.28 N·m) and viscous "
        "1 N·m·s/rad, no identified values being at hand; armature 0.1 kg m² per joint "
        "as in MuJoCo Menagerie's ur5e.xml",
        "the controller's model equals the plant's arm (no model error)",
        "the tool and sensor mount at tool0 (z out of the flange); ee_link (x out) unused",
    ),
)
