"""The `train` command: the classifier trained on a capture, with its card and report."""
from __future__ import annotations

import time

from ..base import WorkbookError
from ..learning import load_capture, save_training_report, train
from ..world import catalogue_hash, load_catalogue
from ._common import table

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
