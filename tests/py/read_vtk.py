"""Reads hopper-dem ParaView frames with meshio (an independent reader) and prints what it
found as JSON: for each .pvd collection, the number of frames and, for its last frame, the
point and cell counts and the point/cell data arrays with their shapes."""
import json
import os
import sys
import xml.etree.ElementTree as ET

import meshio


def collection(pvd):
    root = ET.parse(pvd).getroot()
    sets = root.find("Collection").findall("DataSet")
    out = {"frames": len(sets), "times": [float(s.get("timestep")) for s in sets]}
    last = os.path.join(os.path.dirname(pvd), sets[-1].get("file"))
    m = meshio.read(last)
    out["points"] = int(m.points.shape[0])
    out["cells"] = {c.type: int(len(c.data)) for c in m.cells}
    out["point_data"] = {k: list(v.shape) for k, v in m.point_data.items()}
    out["cell_data"] = {k: [list(a.shape) for a in v] for k, v in m.cell_data.items()}
    return out


def main():
    d = sys.argv[1]
    res = {}
    for name in ("particles", "hulls", "walls"):
        p = os.path.join(d, name + ".pvd")
        if os.path.exists(p):
            res[name] = collection(p)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
