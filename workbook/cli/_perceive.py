"""The `perceive` command: one frame of a world rendered, turned into a cloud and clustered, with its picture."""
from __future__ import annotations

import time
from pathlib import Path

import matplotlib.pyplot as plt

from ..geometry import NOISE
from ..perception import GridNormals, PerceptionParams, match_clusters, perceive
from ..sim import Camera, build_scene, frame_to_cloud
from ..view import plot_frame_and_cloud, save_figure
from ._common import table
from ._import import accepts_gazebo_world

@accepts_gazebo_world
def cmd_perceive(args) -> dict:
    params = PerceptionParams(cluster_method=args.method).validate()
    timings = {}
    t0 = time.perf_counter()
    with build_scene(args.world, args.catalogue, gui=args.gui) as scene:
        timings["build_ms"] = 1000 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        frame = Camera.from_scene(scene).render(seed=args.seed)
        timings["render_ms"] = 1000 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        cloud = frame_to_cloud(frame)
        timings["cloud_ms"] = 1000 * (time.perf_counter() - t0)
        world_name = scene.world.name
    result = perceive(cloud, params, GridNormals())
    timings["perception_ms"] = result.total_ms
    matches = match_clusters(result, cloud)
    clusters = [{"cluster": m.index, "points": m.points, "centroid": [round(float(v), 4) for v in m.centroid],
                 "object": m.object, "purity": round(m.purity, 4), "table_fraction": round(m.table_fraction, 4),
                 "centroid_error_m": None if m.centroid_error is None else round(m.centroid_error, 4)}
                for m in matches]
    counts = cloud.label_counts()
    png = Path(args.out) / f"perceive_{world_name}.png"
    saved_cloud = str(cloud.save(args.cloud)) if args.cloud else None   # first: the path outside --out
    fig = plot_frame_and_cloud(frame, cloud, clusters=result.clusters)
    save_figure(fig, png)
    plt.close(fig)
    out = {"world": world_name, "seed": args.seed, "image": [frame.intrinsics.width, frame.intrinsics.height],
           "points": int(len(cloud)), "noise_points": int((cloud.labels == NOISE).sum()),
           "visible_objects": counts, "clusters": clusters, "stages": result.stage_table(),
           "timings_ms": {k: round(v, 1) for k, v in timings.items()}, "png": str(png), "cloud": saved_cloud}
    if not args.json:
        print(f"{world_name}: {len(cloud)} points from a {frame.intrinsics.width}x{frame.intrinsics.height} frame "
              f"({out['noise_points']} speckle), {len(clusters)} clusters found ({args.method})")
        print(table([[c["cluster"], c["points"], "(" + ", ".join(f"{v:.3f}" for v in c["centroid"]) + ")",
                      c["object"] or "-", f"{100 * c['purity']:.1f}%",
                      "-" if c["centroid_error_m"] is None else f"{100 * c['centroid_error_m']:.1f}"]
                     for c in clusters],
                    ["cluster", "points", "centroid (m)", "ground truth", "purity", "centroid error (cm)"]))
        missed = [n for n, k in counts.items() if k and n not in {c["object"] for c in clusters}]
        if missed:
            print("not found: " + ", ".join(missed))
        print("stages: " + ", ".join(f"{s.name} {s.points} pts {s.ms:.1f} ms" for s in result.stages[1:]))
        print("times: " + ", ".join(f"{k[:-3]} {v:.0f} ms" for k, v in timings.items()))
        print(f"wrote {png}" + (f" and {saved_cloud}" if saved_cloud else ""))
    return out
