"""The Franka Emika Panda (7 joints: redundant), from example-robot-data's URDF."""

from __future__ import annotations

import math

from runtime.robots.description import RobotDescription

# Gaz, Cognetti, Oliva, Robuffo Giordano, De Luca, "Dynamic Identification of the Franka
# Emika Panda Robot With Retrieval of Feasible Parameters Using Penalty-Based
# Optimization", IEEE RA-L 4(4), 2019: friction τ_f = φ1/(1 + exp(−φ2 (q̇ + φ3))) − const,
# φ1 per joint (N·m). The sigmoid runs between about −φ1/2 and +φ1/2: the Coulomb level.
_GAZ_PHI1_NM = (0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489)

PANDA = RobotDescription(
    name="panda",
    title="Franka Emika Panda",
    source=("example-robot-data 6 panda_description/urdf/panda.urdf (Franka's URDF); "
            "friction Gaz et al. RA-L 2019; armature and damping MuJoCo Menagerie"),
    model_file="package://example-robot-data/robots/panda_description/urdf/panda.urdf",
    flange_frame="panda_link8",
    joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
    # the URDF's limits (a test checks them against the file)
    lower_rad=(-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973),
    upper_rad=(2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973),
    velocity_limit_rad_s=(2.175,) * 4 + (2.61,) * 3,
    torque_limit_Nm=(87.0,) * 4 + (12.0,) * 3,
    # Franka's "ready" pose: the flange points straight down at (0.307, 0, 0.590) m,
    # every joint at least 40° inside its limits, σ_min 0.20 m.
    home_rad=(0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4),
    viscous_Nm_s_rad=(1.0,) * 7,
    coulomb_Nm=tuple(round(0.5 * p, 5) for p in _GAZ_PHI1_NM),
    armature_kg_m2=(0.1,) * 7,
    table_gap_m=0.010,
    characteristic_length_m=0.384,  # d5, the forearm (0.316 m upper arm)
    effective_mass_home_kg={"finger": 3.9049, "wrist": 5.6995},
    damper_mass_home_kg={"finger": 5.9013, "wrist": 7.4513},
    friction_at_tool_N=2.57,
    removed_links=("panda_hand",),
    notes=(
        "the Franka Hand (0.73 kg) and its two finger joints are removed: the tool and "
        "sensor mount at the flange, panda_link8",
        "visual .dae meshes dropped (MuJoCo cannot read them); the collision .stl meshes "
        "are what the plant draws, and they collide with nothing",
        "the URDF's joint damping (0.003) and zero friction replaced: Coulomb friction "
        "φ1/2 of Gaz et al. RA-L 2019 (their sigmoid's half range; the smooth transition "
        "is MuJoCo's frictionloss, the offset φ3 dropped), viscous 1 N·m·s/rad and "
        "armature 0.1 kg m² per joint as in MuJoCo Menagerie's panda.xml",
        "the controller's model equals the plant's arm (no model error)",
        "the joint elasticity (K = 7000, D = 1 in the URDF's dynamics) is not simulated",
    ),
)
