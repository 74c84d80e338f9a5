"""The campaign's shrunk reproducers (FINDINGS.md D1–D18; the docs generator's C1–C10 and S1–S2 of
notes/campaign2-findings.md) and the rate-probe matrix, as data, so that each can be re-run
on any tree (``bench/campaign.py --repros`` and ``--matrix``)."""

from __future__ import annotations

from pathlib import Path

from tests.campaign.classify import Result, run_script
from tests.campaign.generator import DOCUMENTED_SERVO_RATES_HZ, Script

ROOT = Path(__file__).resolve().parents[2]

REPROS: dict[str, str] = {
    "D1 wrist free": "sensor wrist\ncontact z at -1.969in/s\nfree x y\n",
    "D1 finger free chatter": "rates servo 400Hz\ncontact z\nfree x for 0.8s\n",
    "D1 finger free limit": "rates servo 400Hz\nlimit force 10N\ncontact z\nfree x for 0.8s\n",
    "D2 40Hz move": "rates servo 40Hz\nmove y 0.5in\n",
    "D2 200Hz slide preload": ("rates servo 200Hz\ncontact z at -2in/s with damping for 0.2s\n"
                               "move y -1in at 0.5in/s\n"),
    "D3 50Hz force": "rates servo 50Hz\ncontact z with damping\nforce z -10N\n",
    "D3 125Hz press": ("rates servo 125Hz\ncontact z at -1in/s with damping\n"
                       "force z -20oz for 1s\n"),
    "D3 250Hz wrist free preload": ("sensor wrist\nrates servo 250Hz\ncontact z with damping\n"
                                    "free x y for 400ms\n"),
    "D13 200Hz preload takeover": ("rates servo 200Hz\ncontact z at -1in/s with damping for 0.2s\n"
                                   "free x y\n"),
    "D13 200Hz wrist preload press": ("sensor wrist\nrates servo 200Hz\n"
                                      "contact z at -4in/s with damping for 0.2s\n"
                                      "force z -1N for 0.5s\n"),
    "D13 250Hz undamped preload": "rates servo 250Hz\ncontact z at -4in/s\nfree x for 500ms\n",
    "D4 torque": "contact z at -3in/s with damping\ntorque rz 3oz*in for 0.2s\n",
    "D5 limit impact": "limit force 10N\ncontact z at -3in/s with damping\nforce z -5N for 0.5s\n",
    "D6 docs gains": "gains motion kp 400 kv 40\nmove joints (5, 45, -180, 0, -45, 0) deg\n",
    "D8 wrist free-space": ("sensor wrist\nrates servo 200Hz\n"
                            "move joints (5, 45, -180, 0, -45, 0) deg\n"),
    "D8 wrist lift 2000": ("sensor wrist\nrates servo 2000Hz\ncontact z at -1in/s with damping\n"
                           "force z -5lb for 1s\nmove z 1in\n"),
    "D9 panda": "robot panda\nmove z 1in\n",
    "D10 panda wrist press": ("robot panda\nsensor wrist\nrates servo 250Hz\n"
                              "contact z with damping for 100ms within 1.969in\nfree x y\n"
                              "repeat 3 { force z -50N for 0.5s; force z -5N for 0.5s }\n"),
    "D10 ur5 wrist freeze": ("robot ur5\nsensor wrist\nrates servo 2000Hz\n"
                             "gains motion kp 400 kv 40\ncontact z at -50mm/s with damping\n"
                             "force z -10lb\nmove z 1.27cm\ncontact z at -1.27cm/s\n"),
    "D11 docs force gains": ("robot panda\nsensor wrist\nrates servo 1000Hz\n"
                             "gains force kf 2 kv 30\ncontact z at -4in/s\n"
                             "force z -80oz for 1s\n"),
    "D16 ramp cut by a wait": ("rates servo 250Hz\ncontact z\n"
                               "wait until force z < -1.8oz timeout 2s\nfree x for 0.5s\n"),
    "D16 panda wrist ramp cut": ("robot panda\nsensor wrist\nrates servo 400Hz dynamics 40Hz\n"
                                 "contact z at -50mm/s\nwait until force z < -0.5N timeout 2s\n"
                                 "move y 0.5in at 1in/s\n"),
    "D12 panda 25Hz joint move": ("robot panda\nrates servo 25Hz dynamics 25Hz\n"
                                  "move joints (10, -45, 0, -135, 0, 90, 0) deg in 1s\n"),
    "D18 panda free then press": ("robot panda\nsensor finger\nrates servo 400Hz\n"
                                  "contact z at -25mm/s with damping for 200ms\n"
                                  "force z -2lb for 0.3s\nfree x y for 400ms\n"
                                  "force z -15N for 0.4s\nforce z -2lb for 0.4s\n"),
}
"""Name → script text (a user's file: the script says its sensor, rates and arm)."""

_ARMS = ROOT / "examples" / "robots"
DOCS_REPROS: dict[str, str] = {
    "C1 unloading step lifts off": ("rates servo 200Hz\ncontact z at -1in/s\n"
                                    "force z -45oz for 1s\nforce z -4oz for 1s\n"),
    "C2 unloading step kicks sideways": ("sensor wrist\nlimit torque 273oz*in\n"
                                         "contact z at -5cm/s with damping for 0.1s\n"
                                         "force z -82N for 1s\nforce z -5N for 0.6s\n"),
    "C3 tilted free axis loses contact": ("contact z at -13mm/s\n"
                                          "frame force rotate z 30deg rotate x 10deg\n"
                                          "free x y for 1s\n"),
    "C4 tilted free axis never settles": ("sensor wrist\ncontact z at -2in/s\n"
                                          "frame force rotate y 10deg\nfree x for 1000ms\n"
                                          "force z -4.5lb until settled timeout 2000ms\n"),
    "C5 ur10 free never settles": (f"sensor wrist\nrobot {_ARMS / 'ur10.toml'}\n"
                                   "contact z at -0.5in/s\nfree x y until settled timeout 2s\n"),
    "C6 z1 tool roll stuck": f"robot {_ARMS / 'z1.toml'}\nmove rz 10deg\n",
    "C7 z1 hold after contact": (f"rates servo 250Hz\nrobot {_ARMS / 'z1.toml'}\n"
                                 "contact z at -2.5cm/s\nmove\n"),
    "C8 slide under a press, user gains": ("sensor wrist\ngains motion kp 400 kv 43\n"
                                           "contact z at -1.5cm/s\nforce z -18.5lb for 0.25s\n"
                                           "move y -2.5cm at 1.5cm/s\n"),
    "C9 z1 2000Hz free then unload": (f"sensor wrist\nrobot {_ARMS / 'z1.toml'}\n"
                                      "rates servo 2000Hz\n"
                                      "contact z at -13mm/s with damping for 0.1s\n"
                                      "force z -10lb for 0.6s\nfree x y for 0.2s\n"
                                      "force z -2.5lb for 0.75s\n"),
    "C10 kinova 2000Hz free then press": ("rates servo 2000Hz dynamics 16Hz\nsensor wrist\n"
                                          f"robot {_ARMS / 'kinova.toml'}\n"
                                          "contact z at -5cm/s\nframe force rotate z 45deg\n"
                                          "free y for 800ms\n"
                                          "force z -89.5N until force z < -36.5N timeout 2000ms\n"
                                          "wait 600ms\n"),
    "T1 kinova compensator internal error": ("sensor wrist\n"
                                             f"robot {_ARMS / 'kinova.toml'}\n"
                                             "rates servo 250Hz dynamics 10Hz\n"
                                             "gains force law compensator kf 10 kv 300\n"
                                             "contact z at -1in/s with damping within 1.25in\n"
                                             "free x y until settled\n"
                                             "force z -19lb until force z < -13lb\n"),
    "S1 slope slide a frozen sensor": ("scene slope angle 5deg\n"
                                       "contact z at -25.4mm/s with damping for 0.05s\n"
                                       "force z -10oz for 0.8s\nmove y 0.508cm at 0.635cm/s\n"),
    "S2 slope tilted press a faulty sensor": ("rates servo 2000Hz\nscene slope angle 5deg\n"
                                              "contact z at -25.4mm/s with damping for 100ms\n"
                                              "frame force rotate y 20deg\n"
                                              "force z -5N for 0.4s\n"),
}
"""The docs generator's campaign (notes/campaign2-findings.md): faults `check` gave no
warning for, shrunk (C1 is issue 18's first kind as the issue wrote it); S1, S2: the first
generator's scripts with a `scene` (issue 16)."""

PROBES: dict[str, str] = {
    "move z 1in": "move z 1in\n",
    "move joints J1+5°": "move joints (5, 45, -180, 0, -45, 0) deg\n",
    "press 1s": "contact z at -1in/s with damping\nforce z -{f} for 1s\nmove z 1in\n",
    "step down": ("contact z at -1in/s with damping\nforce z -{f2} for 1s\nforce z -{f} for 2s\n"
                  "move z 1in\n"),
    "free x y 1s": ("contact z at -1in/s with damping\nforce z -{f} for 0.5s\nfree x y for 1s\n"
                    "force z -{f} for 0.5s\nmove z 1in\n"),
    "slide": ("contact z at -1in/s with damping\nforce z -{f} for 0.5s\n"
              "move x 1in at 0.5in/s\nmove z 1in\n"),
}
"""The rate matrix's probes: {f}, {f2} = the sensor's light and firm press."""
PRESS = {"finger": ("20oz", "40oz"), "wrist": ("5lb", "10lb")}


def _script(text: str) -> Script:
    sensor = "wrist" if "sensor wrist" in text else "finger"
    robot = next((ln.split()[1] for ln in text.splitlines() if ln.startswith("robot ")),
                 "puma560")
    return Script(0, 0, text, sensor, None, None, robot)


def run_repros() -> dict[str, Result]:
    """Each reproducer (the first campaign's and the docs generator's), run once."""
    return {name: run_script(_script(text))
            for name, text in {**REPROS, **DOCS_REPROS}.items()}


def matrix_row(rate: int, sensor: str) -> dict[str, Result]:
    """The probes at one servo rate with one sensor."""
    f, f2 = PRESS[sensor]
    out = {}
    for name, body in PROBES.items():
        text = f"sensor {sensor}\nrates servo {rate}Hz\n" + body.format(f=f, f2=f2)
        out[name] = run_script(_script(text))
    return out


RATES = DOCUMENTED_SERVO_RATES_HZ
