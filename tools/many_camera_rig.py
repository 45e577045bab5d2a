#!/usr/bin/env python3
"""Writes a rig of N copies of the first camera of RIG (same images, so every camera sees the
same stars): the reproducer of issue 25's N^2 registration (docs/register.md, "Pairs").
Usage: tools/many_camera_rig.py N RIG OUT [--exposures K]"""
import argparse
import json

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("n", type=int)
parser.add_argument("rig")
parser.add_argument("out")
parser.add_argument("--exposures", type=int, default=0, help="keep only the first K (0 = all)")
args = parser.parse_args()
rig = json.load(open(args.rig))
if args.exposures > 0:
    rig["exposures"] = rig["exposures"][: args.exposures]
keep = {e["name"] for e in rig["exposures"]}
camera = dict(rig["cameras"][0])
camera["images"] = {k: v for k, v in camera["images"].items() if k in keep}
rig["cameras"] = [dict(camera, name=f"c{i:03d}") for i in range(args.n)]
with open(args.out, "w") as f:
    json.dump(rig, f, indent=1)
