#!/usr/bin/env python3
"""A night of one fixed camera as a rig for `skyreg simulate --rig` (docs/night.md).

    tools/night_rig.py INPUT_RIG.json N OUT.json [--start 2021-03-15T19:30:00Z] [--hours 8]

INPUT_RIG.json is a single-exposure rig with a `simulation` object (e.g. the input_rig.json that
`skyreg simulate --scenario meteor --out D` writes). OUT.json holds the same camera and truth
with N exposures t0 .. t<N-1> spread evenly over --hours from --start, every one at the rig's
mount pointing (the simulator renders the TRUE pointing: the camera never moves; the user rig
it writes back carries a reported pointing with the scenario's mount error per exposure).
"""
import argparse
import datetime
import json


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input_rig")
    p.add_argument("n", type=int)
    p.add_argument("out")
    p.add_argument("--start", default="2021-03-15T19:30:00Z")
    p.add_argument("--hours", type=float, default=8.0)
    a = p.parse_args()
    if a.n < 1:
        p.error("N must be >= 1")
    with open(a.input_rig) as f:
        rig = json.load(f)
    if "exposures" in rig:
        p.error(f"{a.input_rig}: already has exposures; give a single-exposure rig")
    mount = rig.pop("mount")
    rig.pop("time", None)
    start = datetime.datetime.fromisoformat(a.start.replace("Z", "+00:00"))
    exposures = []
    for k in range(a.n):
        t = start + datetime.timedelta(hours=a.hours * (k / (a.n - 1) if a.n > 1 else 0))
        exposures.append({"name": f"t{k}", "time": t.strftime("%Y-%m-%dT%H:%M:%SZ"), "mount": mount})
    rig["exposures"] = exposures
    for camera in rig["cameras"]:
        camera.pop("images", None)
    with open(a.out, "w") as f:
        json.dump(rig, f, indent=2)
        f.write("\n")


if __name__ == "__main__":
    main()
