"""Open floe's surface meshes of frame 1 with meshio, in every format, and
check their vertex and triangle counts. Usage:
read_surfaces.py OUT_DIR PART:VERTICES:TRIANGLES ..."""
import sys

import meshio

out = sys.argv[1]
for spec in sys.argv[2:]:
    part, vertices, triangles = spec.split(":")
    for ext in ("obj", "ply", "vtu"):
        path = f"{out}/surfaces/{part}_00001.{ext}"
        mesh = meshio.read(path)
        assert mesh.points.shape == (int(vertices), 3), (path, mesh.points.shape)
        cells = [c for c in mesh.cells if c.type == "triangle"]
        assert len(cells) == 1 and len(cells[0].data) == int(triangles), (path, mesh.cells)
        assert cells[0].data.max() < int(vertices), path
print("ok")
