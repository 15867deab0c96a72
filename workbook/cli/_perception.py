"""The CLI's perception and learning commands: catalogue, perceive, capture, train."""
from __future__ import annotations

import time
from pathlib import Path

import matplotlib.pyplot as plt

from ..sim import Camera, frame_to_cloud, build_scene, check_stands
from ..learning import capture, load_capture, save_training_report, train
from ..world import load_catalogue, catalogue_hash
from ._common import backend, table
from ..geometry import NOISE
from ..base import WorkbookError
from ..perception import GridNormals, PerceptionParams, match_clusters, perceive
from ..view import plot_frame_and_cloud, save_figure


def cmd_catalogue(args) -> dict:
    cat = load_catalogue(args.catalogue)
    settled = check_stands(cat)
    objects = [{"name": o.name, "shape": o.shape, "size": [round(s, 4) for s in o.size], "mass": o.mass,
                "palette": o.texture.palette if o.texture else None, "collision": o.collision.kind if o.shape == "mesh" else o.shape,
                "settled": settled[o.name].as_dict()} for o in cat]
    result = {"catalogue": str(cat.path), "objects": objects}
    if not args.json:
        print(f"{cat.path}: {len(objects)} objects")
        print(table([[o["name"], o["shape"], " x ".join(f"{s:.3f}" for s in o["size"]), o["mass"],
                      o["palette"] or "-", o["collision"], f"{o['settled']['tilt_degrees']:.1f}"] for o in objects],
                    ["object", "shape", "size (m)", "mass (kg)", "palette", "collision", "tilt settled (deg)"]))
    return result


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


def cmd_capture(args) -> dict:
    t0 = time.perf_counter()
    manifest = capture(args.out, args.samples_per_object, args.seed, args.catalogue, workers=args.workers,
                       progress=not args.json, mode=args.mode, overwrite=args.overwrite, backend=backend(args))
    seconds = time.perf_counter() - t0
    result = {"out": str(args.out), "views": manifest["views"], "missed": manifest["missed"],
              "objects": manifest["objects"], "seed": args.seed, "seconds": round(seconds, 2),
              "data_hash": manifest["data_hash"]}
    if not args.json:
        print(f"{manifest['views']} views of {len(manifest['objects'])} objects in {args.out} "
              f"({manifest['missed']} views found nothing) in {seconds:.1f} s; data hash {manifest['data_hash']}")
    return result


def cmd_train(args) -> dict:
    if args.catalogue:
        captured = load_capture(args.data)["manifest"]
        if captured["catalogue_hash"] != catalogue_hash(load_catalogue(args.catalogue)):
            raise WorkbookError(f"the capture in {args.data} was made with another catalogue "
                                f"({captured['catalogue']}); capture again with this one", file=args.catalogue)
    t0 = time.perf_counter()
    card = train(args.data, args.out, seed=args.seed)
    save_training_report(card, args.report)
    seconds = time.perf_counter() - t0
    result = {"model": str(args.out), "seconds": round(seconds, 1), **card}
    if not args.json:
        cv = card["cv"]
        print(f"trained {card['model']['kernel']} SVC, C={card['model']['C']:g} on {card['capture']['views']} views: "
              f"CV accuracy {cv['mean']:.4f} +/- {cv['std']:.4f} ({cv['folds']} folds) in {seconds:.0f} s")
        rows = {}
        for r in card["grid"]:
            rows.setdefault(r["kernel"], {})[r["C"]] = r["mean"]
        Cs = sorted({r["C"] for r in card["grid"]})
        print(table([[k] + [f"{v[c]:.3f}" for c in Cs] for k, v in rows.items()], ["kernel \\ C"] + [f"{c:g}" for c in Cs]))
        print("learning curve: " + ", ".join(f"{r['samples_per_object']}/object {r['mean']:.3f}"
                                              for r in card["learning_curve"]))
        print(f"wrote {args.out} and its card, and the confusion matrices and grid plot in {args.report}/")
    return result
