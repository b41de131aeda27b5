"""A careful measurement of a foot mesh made with trimesh and shapely, in the frame and
planes find-measure reports: the independent check of foot length, ball breadth and ball
girth on real scans (tests/scans.rs).

    manual_measure.py MESH REPORT.json  ->  {"foot_length_mm", "ball_breadth_mm", "ball_girth_mm"}

- foot length: from the back of the heel (the least x of the surface below 0.15 L) to
  the tip (the greatest x), along the reported foot axis;
- ball breadth: the extent across the axis of the surface between 0.6 L and 0.8 L along
  it and below 0.2 L, the slab cut out of the mesh with trimesh.intersections.slice_mesh_plane
  (its cut edges included, not only the vertices);
- ball girth: trimesh's section of the mesh by the reported ball-girth plane, the part
  below 0.3 L, the perimeter of its convex hull (a tape bridges concavities), by shapely.
"""

import json
import sys

import numpy as np
import shapely.geometry
import trimesh


def main():
    mesh = trimesh.load(sys.argv[1], force="mesh", process=True)
    report = json.load(open(sys.argv[2]))
    frame = report["frame"]
    origin = np.array(frame["origin"])
    axes = np.array([frame["x"], frame["y"], frame["z"]])
    local = (mesh.vertices - origin) @ axes.T
    tip = local[:, 0].max()
    length_guess = tip - local[:, 0].min()
    back = local[local[:, 2] < 0.15 * length_guess, 0].min()
    length = tip - back
    # The slab 0.6–0.8 L along the axis, below 0.2 L, in input coordinates.
    slab = mesh.copy()
    x, z = axes[0], axes[2]
    at = lambda s: origin + x * (back + s * length)
    slab = trimesh.intersections.slice_mesh_plane(slab, plane_normal=x, plane_origin=at(0.6))
    slab = trimesh.intersections.slice_mesh_plane(slab, plane_normal=-x, plane_origin=at(0.8))
    slab = trimesh.intersections.slice_mesh_plane(slab, plane_normal=-z, plane_origin=origin + z * (0.2 * length))
    across = (slab.vertices - origin) @ axes[1]
    breadth = across.max() - across.min()
    g = report["girths"]["ball_girth"]
    section = mesh.section(plane_origin=g["point"], plane_normal=g["normal"])
    pts = np.vstack([section.vertices])
    height = (pts - origin) @ z
    pts = pts[height < 0.3 * length]
    n = np.array(g["normal"]) / np.linalg.norm(g["normal"])
    u = np.cross(z, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    flat = np.c_[(pts - g["point"]) @ u, (pts - g["point"]) @ v]
    hull = shapely.geometry.MultiPoint([tuple(p) for p in flat]).convex_hull
    print(json.dumps({
        "foot_length_mm": 1e3 * length,
        "ball_breadth_mm": 1e3 * breadth,
        "ball_girth_mm": 1e3 * hull.length,
    }))


if __name__ == "__main__":
    main()
