"""A scene placed for an arm, in a process of its own (``python -m runtime.scene_build
JSON``, started by ``runtime.scenes.clearance`` when its cache has no entry): the plant
is built exactly as the run builds it (``runtime.plant.Plant``), and what it refuses
about the scene — a body in the arm at home, the tool starting inside a body — is the
answer, word for word. No module imports this one: MuJoCo loads in that process only, so
``cosmos check`` gets the plant's verdict without loading a simulator.

The request (one JSON object): ``robot`` (a built-in name or a descriptor's path),
``sensor``, ``scene`` (a name or a scene file's path), ``params`` ([[name, SI value]]),
``tool``. The answer (one ``MARK`` line of JSON): ``{"clear": true}``,
``{"refused": message}`` (a ``SceneError``), or ``{"unknown": message}`` (anything
else the plant refuses: reported by the checks it belongs to, or by the run).
"""

from __future__ import annotations

import json
import sys
from typing import Any

from runtime.scenes.clearance import MARK


def verdict(request: dict[str, Any]) -> dict[str, Any]:
    """Build the plant of ``request`` (module docstring) and say what it refused."""
    from runtime.errors import CosmosError
    from runtime.instructions import Sensor
    from runtime.plant import Plant, PlantConfig
    from runtime.scenes import SceneError

    try:
        Plant(PlantConfig(robot=request["robot"], sensor=Sensor(request["sensor"]),
                          scene=request["scene"],
                          scene_params=tuple((str(k), float(v)) for k, v in request["params"]),
                          tool=request["tool"]))
    except SceneError as e:
        return {"refused": str(e)}
    except (CosmosError, ValueError) as e:  # the arm's or MuJoCo's: not the scene's to say
        return {"unknown": " ".join(str(e).split())}
    return {"clear": True}


def main(argv: list[str]) -> int:
    print(MARK + json.dumps(verdict(json.loads(argv[0]))), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
