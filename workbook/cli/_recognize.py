"""The `recognize` command: one world's clusters labelled and its requests written."""
from __future__ import annotations

import time
from pathlib import Path

from ..base import DEFAULT_MODEL
from ..learning import load_model
from ..perception import match_clusters
from ..recognition import card_matches_catalogue, plan_requests, recognize, write_requests
from ..sim import Camera, build_scene, frame_to_cloud
from ..world import load_catalogue, load_world, world_pick_list
from ._common import table
from ._import import accepts_gazebo_world

@accepts_gazebo_world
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
                    ["cluster", "label", "margin", "ground truth", "centroid (m)"]))
        if rec.fragments:
            print(f"{len(rec.fragments)} fragments: " + ", ".join(f"{f['points']} points ({f['label']}) {f['fate']}"
                                                          for f in rec.fragments))
        print(f"{len(requests['object_list'])} requests written to {out}"
              + (f"; not found: {', '.join(requests['not_found'])}" if requests["not_found"] else ""))
    return result
