"""CI's check of the ARGoS experiment file `run.sh` writes (ARGoS itself is not built in CI):
well-formed, and saying what tools/argos/README.md says it runs."""
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

here = Path(__file__).resolve().parent
robots, side, steps = 100, 9.487, 400


def experiment(occlusions):
    env = dict(os.environ, ARGOS_OCCLUSIONS="1" if occlusions else "0")
    xml = subprocess.run(
        [str(here / "run.sh"), "--experiment", str(robots), str(side), str(steps), "/lib/libchapar_reference"],
        check=True, capture_output=True, text=True, env=env,
    ).stdout
    return ET.fromstring(xml)


root = experiment(False)
problems = []


def want(what, got, expected):
    if got != expected:
        problems.append(f"{what}: {got!r}, expected {expected!r}")


exp = root.find("framework/experiment")
want("steps per second", exp.get("ticks_per_second"), "4")
want("length (s)", exp.get("length"), f"{steps / 4:.2f}")
want("threads", root.find("framework/system").get("threads"), "0")
want("controller library", root.find("controllers/chapar_reference").get("library"), "/lib/libchapar_reference")
arena = root.find("arena")
want("walls", sorted(b.get("id") for b in arena.findall("box")), ["wall_east", "wall_north", "wall_south", "wall_west"])
want("arena size", [float(v) for v in arena.get("size").split(",")][:2], [side + 1, side + 1])
entity = arena.find("distribute/entity")
want("robots", int(entity.get("quantity")), robots)
epuck = entity.find("e-puck")
want("radio range", epuck.get("rab_range"), "0.5")
want("payload bytes", epuck.get("rab_data_size"), "64")
rab = root.find("media/range_and_bearing")
want("occlusions", rab.get("check_occlusions"), "false")
want("occlusions when asked", experiment(True).find("media/range_and_bearing").get("check_occlusions"), "true")
# Grid cells no wider than the radio's range, over the arena with its margin.
cells = math.ceil((side + 1) / 0.5)
want("radio grid", rab.get("grid_size"), f"{cells}, {cells}, 1")
want("arena grid", arena.get("positional_grid_size"), f"{cells}, {cells}, 1")
want("physics", [e.tag for e in root.find("physics_engines")], ["dynamics2d"])
# Bad arguments: no prefix, a prefix that is not a folder, sizes that are not robots:side_m.
for bad in (
    [], ["/nonexistent"], ["/", "abc"], ["/", "100:"], ["/", "0:3"], ["/", "10:0"], ["/", "10:0.2"],
    ["/", "50000:3"], ["--experiment", "100"], ["--experiment", "a", "b", "c", "d"],
    ["--experiment", "10", "3", "0", "x"],
):
    r = subprocess.run([str(here / "run.sh"), *bad], capture_output=True, text=True)
    want(f"exit code for {bad}", r.returncode, 2)
# Bad settings, before anything is built.
for var, value in (("ARGOS_OCCLUSIONS", "yes"), ("ARGOS_LOGS", "/nonexistent")):
    r = subprocess.run([str(here / "run.sh"), "/", "10:3"], capture_output=True, text=True,
                       env=dict(os.environ, **{var: value}))
    want(f"exit code for {var}={value}", r.returncode, 2)
if problems:
    sys.exit("tools/argos/run.sh --experiment: " + "; ".join(problems))
print("tools/argos: the experiment file is as documented")
