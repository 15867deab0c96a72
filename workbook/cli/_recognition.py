"""The CLI's recognition commands: recognize, grade, clutter."""
from __future__ import annotations

import time
from pathlib import Path

import matplotlib.pyplot as plt

from ..sim import Camera, frame_to_cloud, build_scene
from ..world import load_catalogue, load_world, world_pick_list
from ..base import DEFAULT_MODEL
from ..learning import load_model
from ._common import backend, table
from ..jobs import accuracy_by_visibility, pick_pose_accuracy, run_clutter
from ..perception import match_clusters
from ..view import save_figure, plot_visibility
from ..recognition import ORIGINAL_TOLERANCE, card_matches_catalogue, grade, plan_requests, recognize, write_requests


def cmd_recognize(args) -> dict:
    catalogue = load_catalogue(args.catalogue)
    world = load_world(args.world)
    pick_list = world_pick_list(world, catalogue, args.pick_list)
    classifier = load_model(args.model or DEFAULT_MODEL)
    card_matches_catalogue(classifier.card, catalogue)
    out = Path(args.out) / f"output_{world.test_scene_num}.yaml"
    t0 = time.perf_counter()
    with build_scene(world, catalogue) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=args.seed))
    rec = recognize(cloud, classifier)
    requests = plan_requests(rec, pick_list, world.boxes, world.test_scene_num)
    write_requests(requests, out)
    seconds = time.perf_counter() - t0
    truth = [m.object for m in match_clusters(rec.perception, cloud)]
    clusters = [{"label": label, "confidence": round(float(c), 4), "centroid": [round(float(v), 4) for v in xyz],
                 "ground_truth": t} for label, c, xyz, t in zip(rec.labels, rec.confidence, rec.centroids, truth)]
    result = {"world": world.name, "file": str(out), "clusters": clusters,
              "requests": [{"object": r["object_name"], "arm": r["arm_name"]} for r in requests["object_list"]],
              "fragments": rec.fragments, "not_found": requests["not_found"], "seconds": round(seconds, 2)}
    if not args.json:
        print(table([[i, c["label"], f"{c['confidence']:.2f}", c["ground_truth"] or "-",
                      "(" + ", ".join(f"{v:.3f}" for v in c["centroid"]) + ")"] for i, c in enumerate(clusters)],
                    ["cluster", "label", "confidence", "ground truth", "centroid (m)"]))
        if rec.fragments:
            print(f"{len(rec.fragments)} fragments: " + ", ".join(f"{f['points']} points ({f['label']}) {f['fate']}"
                                                          for f in rec.fragments))
        print(f"{len(requests['object_list'])} requests written to {out}"
              + (f"; not found: {', '.join(requests['not_found'])}" if requests["not_found"] else ""))
    return result


def cmd_grade(args) -> dict:
    report = grade(args.file, args.world, seed=args.seed, catalogue=args.catalogue, pick_list=args.pick_list)
    if not args.json:
        yes = {True: "yes", False: "NO", None: "-"}
        print(table([[r["object"], yes[r.get("label_correct")] if r["requested"] else "not found",
                      yes[r.get("arm_correct")], yes[r.get("box_correct")],
                      "-" if r.get("pick_error_cm") is None else f"{r['pick_error_cm']:.1f}"] for r in report["rows"]],
                    ["object", "label", "arm", "box", "pick error (cm)"]))
        s = report["summary"]
        bar = f" (the original's pass bar here: {s['original_bar']:.0%})" if s["original_bar"] else ""
        print(f"original grading (label right, pick within {100 * ORIGINAL_TOLERANCE:.0f} cm): "
              f"{s['original_score']:.0%}{bar}")
        print(f"strict grading (label, arm and box right, pick within 2 cm): {s['strict_score']:.0%}")
    return report


def cmd_clutter(args) -> dict:
    card = load_model(args.model or DEFAULT_MODEL).card   # checked here, before any worker loads it
    card_matches_catalogue(card, load_catalogue(args.catalogue))
    t0 = time.perf_counter()
    records = run_clutter(args.scenes, args.seed, args.catalogue, args.model, progress=not args.json,
                          backend=backend(args), family=args.family)
    rows = accuracy_by_visibility(records)
    pick = pick_pose_accuracy(records)
    seconds = time.perf_counter() - t0
    if args.png:
        fig = plot_visibility(records, rows)
        save_figure(fig, args.png)
        plt.close(fig)
    if not args.json:
        print(table([[f"{100 * r['from']:.0f}-{100 * r['to']:.0f}%" + (" (all at least 50%)" if r.get("summary") else ""),
                      r["objects"], r["correct"], "-" if r["accuracy"] is None else f"{r['accuracy']:.1%}"]
                     for r in rows], ["visible", "objects", "labelled correctly", "accuracy"]))
        if pick["objects"]:
            print(f"pick pose within 2 cm of the visible points' centre: {pick['within']} of the {pick['objects']} "
                  f"objects at least 50% visible and labelled right ({pick['share']:.1%})")
        print(f"{args.scenes} {args.family} scenes of series {args.seed}, {len(records)} objects, in {seconds:.0f} s"
              + (f"; plot in {args.png}" if args.png else ""))
    return {"scenes": args.scenes, "seed": args.seed, "family": args.family, "rows": rows, "pick_pose": pick, "records": records, "seconds": round(seconds, 1)}
