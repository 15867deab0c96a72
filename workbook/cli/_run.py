"""The `run` command: the main job, the PR2 sorting worlds or a clutter series into the boxes."""
from __future__ import annotations

import json
import time
from pathlib import Path

from ..base import DEFAULT_MODEL, WorkbookError, atomic_write_text
from ..jobs import RunTotals, run_clutter_picks, run_world
from ..learning import load_model
from ..manipulation import PickParams
from ..recognition import card_matches_catalogue
from ..world import load_catalogue, load_world, world_pick_list
from ._common import backend, table
from ._import import accepts_gazebo_world

@accepts_gazebo_world
def cmd_run(args) -> dict:
    catalogue = load_catalogue(args.catalogue)
    classifier = load_model(args.model or DEFAULT_MODEL)
    card_matches_catalogue(classifier.card, catalogue)
    if args.attempts < 1:
        raise WorkbookError(f"expected at least 1, got {args.attempts}", field="--attempts")
    if args.seed < 0:
        raise WorkbookError(f"expected a seed >= 0, got {args.seed}", field="--seed")
    if args.workers == 0:
        raise WorkbookError("expected a number of processes, or -1 for one per core, not 0", field="--workers")
    if not args.clutter and args.family != "spread":
        raise WorkbookError("only run --clutter N takes a clutter family", field="--family")
    if args.pick_list is not None and (args.clutter or args.world == "all"):
        raise WorkbookError("a pick list is for one world: give --world too (not all, not --clutter)",
                            field="--pick-list")
    t0 = time.perf_counter()
    if args.clutter:
        summary = run_clutter_picks(args.clutter, args.seed, catalogue=args.catalogue, model_path=args.model,
                                    assist=args.assist, progress=not args.json, workers=args.workers,
                                    backend=backend(args), family=args.family)
        if not args.json:
            print(f"{args.clutter} {args.family} clutter scenes of series {args.seed}: {summary['placed']} of "
                  f"{summary['pickable']} recognised objects within reach placed in the right box "
                  f"({summary['rate']:.1%}); {summary['recognised']} of {summary['objects']} recognised; "
                  f"{summary['knocked_off']} knocked off the table; {summary['picks_knocking_a_neighbour_off']} picks "
                  f"knocked a neighbour off, {summary['picks_toppling_a_neighbour']} toppled one; "
                  f"{time.perf_counter() - t0:.0f} s")
        return summary
    worlds = ["1", "2", "3"] if args.world == "all" else [args.world]
    # every world and its pick list checked before the first one runs
    pick_lists = [world_pick_list(load_world(w), catalogue, args.pick_list) for w in worlds]
    reports = [run_world(w, catalogue=catalogue, classifier=classifier, seed=args.seed, assist=args.assist,
                         params=PickParams(max_attempts=args.attempts), out_dir=args.out, gui=args.gui,
                         progress=not args.json, pick_list=p) for w, p in zip(worlds, pick_lists)]
    total = RunTotals.of(reports, time.perf_counter() - t0)
    result = {"worlds": [r.to_json() for r in reports], "total": total.to_json(), "assist": args.assist}
    report_file = Path(args.out) / "run_report.json"
    atomic_write_text(report_file, json.dumps(result, indent=2) + "\n")
    result["report"] = str(report_file)
    if not args.json:
        print_reports(reports, total, args.assist, report_file)
    return result


def print_reports(reports, total, assist: bool, report_file):
    """The run's text: per world (RunReports) a table of its requests and what went wrong, then the totals."""
    yes = {True: "yes", False: "NO", None: "-"}
    for r in reports:
        print(f"\n{r.world}: {r.placed_correctly} of {r.requested} placed in the right box"
              f" ({r.seconds:.0f} s); requests in {r.requests_file}; snapshot {r.snapshot}")
        print(table([[row.object, yes[row.label_correct], row.arm, yes[row.placed], f"{row.seconds:.1f}", row.attempts,
                      row.failure or ""] for row in r.rows],
                    ["object", "label right", "arm", "in the right box", "seconds", "attempts", "problem"]))
        if r.not_found:
            print("not found: " + ", ".join(r.not_found))
        unknown = [c.object or "?" for c in r.clusters if c.label == "unknown"]
        if unknown:
            print(f"{len(unknown)} clusters left alone as unknown (in truth: {', '.join(unknown)})")
        if r.distractors_labelled:
            print("distractors taken for catalogue objects: " + ", ".join(r.distractors_labelled))
        if r.knocked_off:
            print("knocked off the table: " + ", ".join(r.knocked_off))
    print(f"\nall: {total.placed_correctly} of {total.requested} placed, {total.knocked_off} knocked off, "
          f"deepest penetration {100 * total.max_penetration_m:.1f} cm, {total.seconds:.0f} s"
          + (" (grasp assist ON)" if assist else "") + f"; report in {report_file}")
