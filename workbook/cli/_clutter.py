"""The `clutter` command: recognition over a series of clutter scenes, by how much of each object is visible."""
from __future__ import annotations

import time

import matplotlib.pyplot as plt

from ..base import DEFAULT_MODEL
from ..jobs import accuracy_by_visibility, pick_pose_accuracy, run_clutter
from ..learning import load_model
from ..recognition import card_matches_catalogue
from ..view import plot_visibility, save_figure
from ..world import load_catalogue
from ._common import backend, table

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
