"""`python -m workbook COMMAND`: the workbook's command line.

Every command takes `--json` (machine-readable output on stdout) and
`--catalogue FILE` (your own objects instead of the built-in catalogue).
Bad input prints one line naming the file (line and field) or value and
exits with status 2; anything else that goes wrong is a bug, said in one
line with exit status 1 (`--debug` adds the traceback). Every command
checks its arguments and its output paths before it writes anything.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from .errors import WorkbookError, excerpt, one_line, quiet_import


def _common() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="print machine-readable JSON")
    common.add_argument("--catalogue", metavar="FILE", default=None,
                        help="object catalogue YAML (default: the built-in data/catalogue.yaml)")
    common.add_argument("--debug", action="store_true", help="on an unexpected error, print the traceback")
    return common


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error on one line (exit status 2)."""

    def error(self, message):
        self.exit(2, f"error: {one_line(message)} (see {self.prog} --help)\n")


# Every numeric option's range: (low, high), checked before a command runs.
ARG_RANGES = {
    "seed": (0, 2 ** 32 - 1),
    "samples_per_object": (1, 100_000),
    "scenes": (1, 10_000),
    "attempts": (1, 100),
    "clutter": (0, 10_000),
}
MAX_WORKERS = 256

# Each command's output paths: (option, "folder" or the file endings it may have).
OUTPUTS = {
    "perceive": (("out", "folder"), ("cloud", (".pcd", ".ply"))),
    "capture": (("out", "folder"),),
    "train": (("out", (".skops",)), ("report", "folder")),
    "recognize": (("out", "folder"),),
    "clutter": (("png", (".png",)),),
    "run": (("out", "folder"),),
}


def check_args(args) -> None:
    """Refuse (WorkbookError naming the option) a numeric option out of range
    or an output path that cannot be written, before anything runs."""
    from .yamlio import check_out_dir, check_out_file
    for name, (low, high) in ARG_RANGES.items():
        value = getattr(args, name, None)
        if value is not None and not low <= value <= high:
            raise WorkbookError(f"expected a whole number in [{low}, {high}], got {excerpt(value)}",
                                field="--" + name.replace("_", "-"))
    workers = getattr(args, "workers", None)
    if workers is not None and not (workers == -1 or 1 <= workers <= MAX_WORKERS):
        raise WorkbookError(f"expected a number of processes in [1, {MAX_WORKERS}], or -1 for one per core, "
                            f"got {excerpt(workers)}", field="--workers")
    for option, kind in OUTPUTS.get(args.command, ()):
        value = getattr(args, option, None)
        if value is None:
            continue
        if kind == "folder":
            check_out_dir(value, "--" + option)
        else:
            check_out_file(value, "--" + option, kind)


def _flush_c_stdio():
    """Flush C's stdio buffers (PyBullet and Open3D print through them)."""
    import ctypes
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def quiet_stdout(enabled: bool = True):
    """While enabled, stdout is kept for the JSON alone: what Python code
    prints goes to stderr, and what C libraries print at the file-descriptor
    level (PyBullet's banner and warnings, Open3D's) is dropped."""
    if not enabled:
        yield
        return
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    _flush_c_stdio()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _cluster_options(p) -> None:
    """--scheduler and --local-cluster: run the tasks on Dask instead of local processes."""
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the tasks on a running Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(default: $DASK_SCHEDULER_ADDRESS if set, else local processes)")
    p.add_argument("--local-cluster", metavar="N", type=int, default=None,
                   help="run the tasks on a Dask LocalCluster of N worker processes, started here and closed after")


def _backend(args):
    """The scaleout.Backend that --workers, --scheduler and --local-cluster (or the environment) ask for."""
    from .scaleout import Backend
    return Backend.from_options(getattr(args, "workers", -1), args.scheduler, args.local_cluster)


def _table(rows, headers) -> str:
    cells = [[str(h) for h in headers]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    line = lambda r: "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
    return "\n".join([line(cells[0]), "  ".join("-" * w for w in widths)] + [line(r) for r in cells[1:]])


def cmd_catalogue(args) -> dict:
    from .catalogue import load_catalogue
    from .stability import check_stands
    cat = load_catalogue(args.catalogue)
    settled = check_stands(cat)
    objects = [{"name": o.name, "shape": o.shape, "size": [round(s, 4) for s in o.size], "mass": o.mass,
                "palette": o.texture.palette if o.texture else None, "collision": o.collision.kind,
                "settled": settled[o.name].as_dict()} for o in cat]
    result = {"catalogue": str(cat.path), "objects": objects}
    if not args.json:
        print(f"{cat.path}: {len(objects)} objects")
        print(_table([[o["name"], o["shape"], " x ".join(f"{s:.3f}" for s in o["size"]), o["mass"],
                       o["palette"] or "-", o["collision"], f"{o['settled']['tilt_degrees']:.1f}"] for o in objects],
                     ["object", "shape", "size (m)", "mass (kg)", "palette", "collision", "tilt settled (deg)"]))
    return result


def cmd_import_models(args) -> dict:
    from .importer import cmd_import_models as run
    return run(args)


def cmd_perceive(args) -> dict:
    from .camera import frame_to_cloud
    from .cloud import NOISE
    from .perception import PerceptionParams, match_clusters, perceive
    from .plots import plot_frame_and_cloud, save_figure
    from .scene import build_scene

    params = PerceptionParams(cluster_method=args.method).validate()
    timings = {}
    t0 = time.perf_counter()
    with build_scene(args.world, args.catalogue, gui=args.gui) as scene:
        timings["build_ms"] = 1000 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        frame = scene.camera().render(seed=args.seed)
        timings["render_ms"] = 1000 * (time.perf_counter() - t0)
        t0 = time.perf_counter()
        cloud = frame_to_cloud(frame)
        timings["cloud_ms"] = 1000 * (time.perf_counter() - t0)
        world_name = scene.world.name
    result = perceive(cloud, params)
    timings["perception_ms"] = result.total_ms
    matches = match_clusters(result, cloud)
    clusters = [{"cluster": m.index, "points": m.points, "centroid": [round(float(v), 4) for v in m.centroid],
                 "object": m.object, "purity": round(m.purity, 4), "table_fraction": round(m.table_fraction, 4),
                 "centroid_error_m": None if m.centroid_error is None else round(m.centroid_error, 4)}
                for m in matches]
    counts = cloud.label_counts()
    png = Path(args.out) / f"perceive_{world_name}.png"
    saved_cloud = str(cloud.save(args.cloud)) if args.cloud else None   # first: the path outside --out
    import matplotlib.pyplot as plt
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
        print(_table([[c["cluster"], c["points"], "(" + ", ".join(f"{v:.3f}" for v in c["centroid"]) + ")",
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
    from .capture import capture
    t0 = time.perf_counter()
    manifest = capture(args.out, args.samples_per_object, args.seed, args.catalogue, workers=args.workers,
                       progress=not args.json, mode=args.mode, overwrite=args.overwrite, backend=_backend(args))
    seconds = time.perf_counter() - t0
    result = {"out": str(args.out), "views": manifest["views"], "missed": manifest["missed"],
              "objects": manifest["objects"], "seed": args.seed, "seconds": round(seconds, 2),
              "data_hash": manifest["data_hash"]}
    if not args.json:
        print(f"{manifest['views']} views of {len(manifest['objects'])} objects in {args.out} "
              f"({manifest['missed']} views found nothing) in {seconds:.1f} s; data hash {manifest['data_hash']}")
    return result


def cmd_train(args) -> dict:
    from .capture import load_capture
    from .catalogue import load_catalogue
    from .fingerprint import catalogue_hash
    from .classifier import train
    if args.catalogue:
        captured = load_capture(args.data)["manifest"]
        if captured["catalogue_hash"] != catalogue_hash(load_catalogue(args.catalogue)):
            raise WorkbookError(f"the capture in {args.data} was made with another catalogue "
                                f"({captured['catalogue']}); capture again with this one", file=args.catalogue)
    t0 = time.perf_counter()
    card = train(args.data, args.out, seed=args.seed, report=args.report)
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
        print(_table([[k] + [f"{v[c]:.3f}" for c in Cs] for k, v in rows.items()], ["kernel \\ C"] + [f"{c:g}" for c in Cs]))
        print("learning curve: " + ", ".join(f"{r['samples_per_object']}/object {r['mean']:.3f}"
                                              for r in card["learning_curve"]))
        print(f"wrote {args.out} and its card, and the confusion matrices and grid plot in {args.report}/")
    return result


def cmd_recognize(args) -> dict:
    from .camera import frame_to_cloud
    from .catalogue import load_catalogue
    from .classifier import DEFAULT_MODEL, load_model
    from .perception import match_clusters
    from .recognition import card_matches_catalogue, plan_requests, recognize, write_requests
    from .scene import build_scene
    from .worlds import load_world, world_pick_list

    catalogue = load_catalogue(args.catalogue)
    world = load_world(args.world)
    pick_list = world_pick_list(world, catalogue, args.pick_list)
    model, card = load_model(args.model or DEFAULT_MODEL)
    card_matches_catalogue(card, catalogue)
    out = Path(args.out) / f"output_{world.test_scene_num}.yaml"
    t0 = time.perf_counter()
    with build_scene(world, catalogue) as scene:
        cloud = frame_to_cloud(scene.camera().render(seed=args.seed))
    rec = recognize(cloud, model, card)
    requests = plan_requests(rec, pick_list, world.boxes, world.test_scene_num)
    write_requests(requests, out)
    seconds = time.perf_counter() - t0
    truth = [m.object for m in match_clusters(rec.perception, cloud)]
    clusters = [{"label": label, "confidence": round(float(c), 4), "centroid": [round(float(v), 4) for v in xyz],
                 "ground_truth": t} for label, c, xyz, t in zip(rec.labels, rec.confidence, rec.centroids, truth)]
    result = {"world": world.name, "file": str(out), "clusters": clusters,
              "requests": [{"object": r["object_name"], "arm": r["arm_name"]} for r in requests["object_list"]],
              "not_found": requests["not_found"], "seconds": round(seconds, 2)}
    if not args.json:
        print(_table([[i, c["label"], f"{c['confidence']:.2f}", c["ground_truth"] or "-",
                       "(" + ", ".join(f"{v:.3f}" for v in c["centroid"]) + ")"] for i, c in enumerate(clusters)],
                     ["cluster", "label", "confidence", "ground truth", "centroid (m)"]))
        print(f"{len(requests['object_list'])} requests written to {out}"
              + (f"; not found: {', '.join(requests['not_found'])}" if requests["not_found"] else ""))
    return result


def cmd_grade(args) -> dict:
    from .recognition import ORIGINAL_TOLERANCE, grade
    report = grade(args.file, args.world, seed=args.seed, catalogue=args.catalogue, pick_list=args.pick_list)
    if not args.json:
        yes = {True: "yes", False: "NO", None: "-"}
        print(_table([[r["object"], yes[r.get("label_correct")] if r["requested"] else "not found",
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
    from .catalogue import load_catalogue
    from .classifier import DEFAULT_MODEL, load_model
    from .clutter import accuracy_by_visibility, run_clutter
    from .recognition import card_matches_catalogue
    _, card = load_model(args.model or DEFAULT_MODEL)   # checked here, before any worker loads it
    card_matches_catalogue(card, load_catalogue(args.catalogue))
    t0 = time.perf_counter()
    records = run_clutter(args.scenes, args.seed, args.catalogue, args.model, progress=not args.json,
                          backend=_backend(args))
    rows = accuracy_by_visibility(records)
    seconds = time.perf_counter() - t0
    if args.png:
        import matplotlib.pyplot as plt

        from .plots import plot_visibility, save_figure
        fig = plot_visibility(records, rows)
        save_figure(fig, args.png)
        plt.close(fig)
    if not args.json:
        print(_table([[f"{100 * r['from']:.0f}-{100 * r['to']:.0f}%" + (" (all at least 50%)" if r.get("summary") else ""),
                       r["objects"], r["correct"], "-" if r["accuracy"] is None else f"{r['accuracy']:.1%}"]
                      for r in rows], ["visible", "objects", "labelled correctly", "accuracy"]))
        print(f"{args.scenes} scenes of series {args.seed}, {len(records)} objects, in {seconds:.0f} s"
              + (f"; plot in {args.png}" if args.png else ""))
    return {"scenes": args.scenes, "seed": args.seed, "rows": rows, "records": records, "seconds": round(seconds, 1)}


def cmd_run(args) -> dict:
    from .catalogue import load_catalogue
    from .classifier import DEFAULT_MODEL, load_model
    from .recognition import card_matches_catalogue
    from .worlds import load_world, world_pick_list

    catalogue = load_catalogue(args.catalogue)
    model, card = load_model(args.model or DEFAULT_MODEL)
    card_matches_catalogue(card, catalogue)
    from .pick import run_clutter_picks, run_world   # the robot's modules, once the inputs are known good
    if args.attempts < 1:
        raise WorkbookError(f"expected at least 1, got {args.attempts}", field="--attempts")
    if args.seed < 0:
        raise WorkbookError(f"expected a seed >= 0, got {args.seed}", field="--seed")
    if args.workers == 0:
        raise WorkbookError("expected a number of processes, or -1 for one per core, not 0", field="--workers")
    if not args.clutter and (args.scheduler or args.local_cluster is not None):
        raise WorkbookError("only run --clutter N runs its scenes on Dask", field="--scheduler" if args.scheduler
                            else "--local-cluster")
    t0 = time.perf_counter()
    if args.clutter:
        summary = run_clutter_picks(args.clutter, args.seed, catalogue=args.catalogue, model_path=args.model,
                                    assist=args.assist, progress=not args.json, workers=args.workers,
                                    backend=_backend(args))
        if not args.json:
            print(f"{args.clutter} clutter scenes of series {args.seed}: {summary['placed']} of "
                  f"{summary['pickable']} recognised objects within reach placed in the right box "
                  f"({summary['rate']:.1%}); {summary['recognised']} of {summary['objects']} recognised; "
                  f"{time.perf_counter() - t0:.0f} s")
        return summary
    worlds = ["1", "2", "3"] if args.world == "all" else [args.world]
    for w in worlds:   # every world and its pick list checked before the first one runs
        world_pick_list(load_world(w), catalogue)
    reports = [run_world(w, catalogue=catalogue, model=model, card=card, seed=args.seed, assist=args.assist,
                         max_attempts=args.attempts, out_dir=args.out, gui=args.gui, progress=not args.json)
               for w in worlds]
    total = {"placed_correctly": sum(r["placed_correctly"] for r in reports),
             "requested": sum(r["requested"] for r in reports),
             "knocked_off": sum(len(r["knocked_off"]) for r in reports),
             "max_penetration_m": max(r["max_penetration_m"] for r in reports),
             "seconds": round(time.perf_counter() - t0, 1)}
    result = {"worlds": reports, "total": total, "assist": args.assist}
    from .yamlio import atomic_write_text
    report_file = Path(args.out) / "run_report.json"
    atomic_write_text(report_file, json.dumps(result, indent=2, default=_jsonable) + "\n")
    result["report"] = str(report_file)
    if not args.json:
        yes = {True: "yes", False: "NO", None: "-"}
        for r in reports:
            print(f"\n{r['world']}: {r['placed_correctly']} of {r['requested']} placed in the right box"
                  f" ({r['seconds']:.0f} s); requests in {r['requests_file']}; snapshot {r['snapshot']}")
            print(_table([[row["object"], yes[row["label_correct"]], row["arm"], yes[row["placed"]],
                           f"{row['seconds']:.1f}", row["attempts"], row["failure"] or ""] for row in r["rows"]],
                         ["object", "label right", "arm", "in the right box", "seconds", "attempts", "problem"]))
            if r["not_found"]:
                print("not found: " + ", ".join(r["not_found"]))
            unknown = [c["object"] or "?" for c in r["clusters"] if c["label"] == "unknown"]
            if unknown:
                print(f"{len(unknown)} clusters left alone as unknown (in truth: {', '.join(unknown)})")
            if r["distractors_labelled"]:
                print("distractors taken for catalogue objects: " + ", ".join(r["distractors_labelled"]))
            if r["knocked_off"]:
                print("knocked off the table: " + ", ".join(r["knocked_off"]))
        print(f"\nall: {total['placed_correctly']} of {total['requested']} placed, {total['knocked_off']} knocked off, "
              f"deepest penetration {100 * total['max_penetration_m']:.1f} cm, {total['seconds']:.0f} s"
              + (" (grasp assist ON)" if args.assist else "") + f"; report in {report_file}")
    return result


# --- grade-notebooks (issue 18): grading a class's submitted notebooks ---------------------------

def cmd_grade_notebooks(args) -> dict:
    from .grading import grade_notebooks, rows_to_csv
    from .yamlio import atomic_write_text
    t0 = time.perf_counter()
    done = (lambda name, rows: print(f"{name}: {sum(r['score'] for r in rows)} of {sum(r['points'] for r in rows)} "
                                     f"points ({rows[0]['status']})", file=sys.stderr)) if not args.json else None
    rows = grade_notebooks(args.folder, cell_timeout=args.cell_timeout, notebook_timeout=args.notebook_timeout,
                           quick=not args.full, cells=args.cells, jobs=args.jobs, progress=done)
    if args.csv:
        atomic_write_text(Path(args.csv), rows_to_csv(rows))
    result = {"folder": str(args.folder), "rows": rows, "csv": args.csv,
              "notebooks": len({r["notebook"] for r in rows}), "seconds": round(time.perf_counter() - t0, 1)}
    if not args.json:
        print(_table([[r["notebook"], r["exercise"] or "-", "yes" if r["passed"] else "NO", f"{r['score']}/{r['points']}",
                       f"{r['seconds']:.1f}", r["status"], r["hint"]] for r in rows],
                     ["notebook", "exercise", "passed", "points", "seconds", "status", "hint"]))
        print(f"{result['notebooks']} notebooks graded in {result['seconds']:.0f} s"
              + (f"; scores in {args.csv}" if args.csv else ""))
    return result


def _add_grade_notebooks(sub, common) -> None:
    p = sub.add_parser("grade-notebooks", parents=[common],
                       help="run and grade every exercise of a folder of submitted notebooks, one kernel each")
    p.add_argument("folder", metavar="DIR", help="folder of submitted notebooks (*.ipynb)")
    p.add_argument("--csv", metavar="FILE", default=None, help="write the scores here (one row per notebook and exercise)")
    p.add_argument("--cell-timeout", type=float, default=60.0, help="seconds each cell may run (default 60)")
    p.add_argument("--notebook-timeout", type=float, default=600.0,
                   help="seconds a whole notebook may take before it is stopped (default 600)")
    p.add_argument("--cells", choices=("exercises", "all"), default="exercises",
                   help="run the setup cell's imports and the exercise cells only (default), or every cell")
    p.add_argument("--full", action="store_true", help="run the kernels in full mode (default: WORKBOOK_QUICK=1)")
    p.add_argument("--jobs", type=int, default=1, help="notebooks graded at once (default 1)")
    p.set_defaults(func=cmd_grade_notebooks)

# --- end of grade-notebooks -------------------------------------------------------------------------


def _jsonable(o):
    return o.tolist() if isinstance(o, np.ndarray) else str(o)


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    parser = _Parser(prog="python -m workbook", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("catalogue", parents=[common], help="list (and check) the object catalogue")
    p.set_defaults(func=cmd_catalogue)
    p = sub.add_parser("perceive", parents=[common],
                       help="build a world, render the torso camera, find one cluster per object, write a PNG")
    p.add_argument("--world", default="3", help="1, 2, 3, challenge or a world YAML file (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    p.add_argument("--out", default="out", help="folder for the PNG (default out/)")
    p.add_argument("--cloud", metavar="FILE", default=None, help="also save the cloud (.pcd or .ply)")
    p.add_argument("--method", choices=("euclidean", "dbscan"), default="euclidean",
                   help="clustering method (default euclidean)")
    p.add_argument("--gui", action="store_true", help="open PyBullet's window (needs a display)")
    p.set_defaults(func=cmd_perceive)
    p = sub.add_parser("capture", parents=[common], help="capture views of every catalogue object for training")
    p.add_argument("--samples-per-object", type=int, default=500, help="views per object (default 500)")
    p.add_argument("--out", default="out/capture", help="capture folder (default out/capture; not committed)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole capture (default 0)")
    p.add_argument("--workers", type=int, default=-1, help="processes (default: one per core)")
    p.add_argument("--mode", choices=("table", "floating"), default="table",
                   help="objects resting on the table (default) or floating alone, as the original captured them")
    p.add_argument("--overwrite", action="store_true", help="replace a capture made with other settings in --out")
    _cluster_options(p)
    p.set_defaults(func=cmd_capture)
    p = sub.add_parser("train", parents=[common], help="the SVM study on a capture; save the chosen model")
    p.add_argument("--data", default="out/capture", help="capture folder (default out/capture)")
    p.add_argument("--out", default="models/default.skops", help="model file (default models/default.skops)")
    p.add_argument("--seed", type=int, default=0, help="seed of the CV folds and the SVC (default 0)")
    p.add_argument("--report", default="out/train", help="folder for the confusion-matrix and grid PNGs")
    p.set_defaults(func=cmd_train)
    p = sub.add_parser("recognize", parents=[common], help="recognise a world's objects and write output_N.yaml")
    p.add_argument("--world", default="3", help="1, 2, 3, challenge or a world YAML file (default 3)")
    p.add_argument("--model", default=None, help="model file (default models/default.skops)")
    p.add_argument("--pick-list", default=None, help="pick list YAML (default: the world's own)")
    p.add_argument("--out", default="out", help="folder for output_N.yaml (default out/)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    p.set_defaults(func=cmd_recognize)
    p = sub.add_parser("grade", parents=[common], help="grade a requests file against a world's ground truth")
    p.add_argument("file", help="an output_N.yaml")
    p.add_argument("--world", default="3", help="1, 2, 3, challenge or a world YAML file (default 3)")
    p.add_argument("--pick-list", default=None, help="pick list YAML (default: the world's own)")
    p.add_argument("--seed", type=int, default=0, help="seed of the render the visible points come from")
    p.set_defaults(func=cmd_grade)
    p = sub.add_parser("clutter", parents=[common], help="recognition accuracy against occlusion on random scenes")
    p.add_argument("--scenes", type=int, default=50, help="how many scenes (default 50)")
    p.add_argument("--seed", type=int, default=0, help="the series of scenes (default 0)")
    p.add_argument("--model", default=None, help="model file (default models/default.skops)")
    p.add_argument("--png", default="out/clutter.png", help="where to put the plot (default out/clutter.png)")
    _cluster_options(p)
    p.set_defaults(func=cmd_clutter)
    p = sub.add_parser("run", parents=[common],
                       help="the main job: perceive, recognise, write output_N.yaml and pick-and-place with the PR2")
    p.add_argument("--world", default="all", help="1, 2, 3, all, challenge or a world YAML file (default all)")
    p.add_argument("--model", default=None, help="model file (default models/default.skops)")
    p.add_argument("--out", default="out", help="folder for output_N.yaml, snapshots and run_report.json")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the planner (default 0)")
    p.add_argument("--attempts", type=int, default=3, help="tries per object before it is reported (default 3)")
    p.add_argument("--assist", action="store_true",
                   help="grasp assist: fix an object to the hand once both fingers touch it (off by default)")
    p.add_argument("--clutter", type=int, default=0, metavar="N",
                   help="instead: pick-and-place on N random clutter scenes and print the success rate")
    p.add_argument("--workers", type=int, default=-1, help="processes for --clutter (default: one per core)")
    p.add_argument("--gui", action="store_true", help="open PyBullet's window (needs a display)")
    _cluster_options(p)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser("import-models", parents=[common], help="Gazebo model folders or mesh files into a catalogue")
    p.add_argument("sources", nargs="+", help="Gazebo model folders (model.config, model.sdf) or OBJ/GLB/STL/DAE files")
    p.add_argument("--out", default="out/catalogue.yaml", help="catalogue to write; meshes go beside it")
    p.add_argument("--size", type=float, default=None, help="largest extent (m) of a plain mesh file")
    p.set_defaults(func=cmd_import_models)
    _add_grade_notebooks(sub, common)
    return parser


def main(argv=None) -> int:
    """Run one command. The one place where errors become exit statuses:
    bad input (WorkbookError) is one line and 2, Ctrl-C one line and 130,
    anything else one line saying it is a bug and 1 (with --debug, the
    traceback too). Python warnings are hidden unless --debug."""
    import traceback
    import warnings
    parser = build_parser()
    args = parser.parse_args(argv)
    debug, as_json = getattr(args, "debug", False), getattr(args, "json", False)
    try:
        with warnings.catch_warnings():
            if not debug:
                warnings.simplefilter("ignore")
            check_args(args)
            quiet_import("pybullet")
            if getattr(args, "catalogue", None):   # a user's objects must stand (cached by the catalogue's hash)
                from .catalogue import load_catalogue
                from .stability import check_stands
                check_stands(load_catalogue(args.catalogue))
            with quiet_stdout(as_json):
                result = args.func(args)
            text = json.dumps(result, indent=2, default=_jsonable, allow_nan=False) if as_json else None
    except WorkbookError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; run the same command to resume", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns any other error into one line
        if debug:
            traceback.print_exc()
        print(f"error: a bug in the workbook, not in your input ({type(exc).__name__}: {excerpt(str(exc), 120)}); "
              "please report it" + ("" if debug else ", with the traceback that --debug prints"), file=sys.stderr)
        return 1
    if as_json:
        print(text)
    return 0
