"""The PUMA 560 of the paper (the default arm): the MJCF ``runtime/models/puma560.xml``."""

from __future__ import annotations

from runtime.robots.description import LinkInertia, RobotDescription
from runtime.robots.description import deg as _deg

PUMA560 = RobotDescription(
    name="puma560",
    title="PUMA 560",
    source=("runtime/models/puma560.xml: Corke's standard DH kinematics with the "
            "Armstrong-Khatib-Burdick 1986 dynamics (puma560.md)"),
    model_file="puma560.xml",
    flange_frame="flange",
    joint_names=("j1", "j2", "j3", "j4", "j5", "j6"),
    # the MATLAB model's limits (puma560.md; also in the MJCF)
    lower_rad=_deg(-160.0, -45.0, -225.0, -110.0, -100.0, -266.0),
    upper_rad=_deg(160.0, 225.0, 45.0, 170.0, 100.0, 266.0),
    velocity_limit_rad_s=(10.0,) * 6,
    torque_limit_Nm=(97.6, 186.4, 89.4, 24.2, 20.1, 21.3),
    # q3 = 180° in the brief is outside joint 3's range (−225°..45°); −180° is the same pose
    home_rad=_deg(0.0, 45.0, -180.0, 0.0, -45.0, 0.0),
    table_gap_m=0.010,
    characteristic_length_m=0.4318,
    effective_mass_home_kg={"finger": 7.0295, "wrist": 9.6713},
    damper_mass_home_kg={"finger": 13.4447, "wrist": 14.9947},
    friction_at_tool_N=20.1,
    model_inertias=(
        # Published (Armstrong-Khatib-Burdick 1986) inertias of the two links the plant
        # changes: the controller keeps them.
        LinkInertia("link1", 0.0, (0.0, 0.0, 0.0), (0.0, 0.35, 0.0)),
        LinkInertia("link3", 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.0125)),
    ),
    notes=(
        "MuJoCo rejects two published inertias; the plant changes link 3 to "
        "(0.0685, 0.0835, 0.0150) and link 1 to m = 1e-3 kg, Ixx = Izz = 0.18; the "
        "controller's model keeps the published values (docs/model.md)",
        "Coulomb friction is symmetric: the mean of |Tc+| and |Tc-|",
    ),
)
