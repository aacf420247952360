"""Open floe's frames with meshio (the reader behind many ParaView/Blender
pipelines) and check every field. Usage: read_frames.py OUT_DIR PARTICLES"""
import sys

import meshio

out, n = sys.argv[1], int(sys.argv[2])
for path in (f"{out}/frames/frame_00001.vtu", f"{out}/frames/frame_00001.ply"):
    mesh = meshio.read(path)
    assert mesh.points.shape == (n, 3), (path, mesh.points.shape)
    data = mesh.point_data
    for key in ("density", "pressure", "temperature", "latent_fraction", "phase", "id", "beta"):
        assert key in data, (path, key, list(data))
    assert sorted(int(i) for i in data["id"].ravel()) == list(range(n)), path
    assert abs(float(data["temperature"].mean()) - 35.0) < 0.01, path  # air cools it a little
    assert 500.0 < float(data["density"].mean()) < 1100.0, path
    velocity = data["velocity"] if "velocity" in data else None
    if velocity is not None:
        assert velocity.shape == (n, 3), path
    else:
        assert "velocity_x" in data, path
print("ok")
