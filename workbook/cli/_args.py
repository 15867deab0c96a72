"""The command line's arguments: every command's options, their ranges and
output paths, parsed and checked without importing the commands themselves.

`python -m workbook --help`, `run --help` and a usage error answer from here
alone, at once: the modules that run the commands (`cli_commands`) import
Open3D, scikit-learn and Matplotlib, which take seconds to load.
"""
from __future__ import annotations

import argparse

from .. import base   # base.Backend loads joblib on first use: not for --help and usage errors
from ..base import WorkbookError, excerpt, one_line, check_out_dir, check_out_file

DESCRIPTION = "`python -m workbook COMMAND`: the workbook's command line."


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
    "import-world": (("out", "folder"),),
}


def check_args(args) -> None:
    """Refuse (WorkbookError naming the option) a numeric option out of range
    or an output path that cannot be written, before anything runs."""
    for name, (low, high) in ARG_RANGES.items():
        value = getattr(args, name, None)
        if value is not None and not low <= value <= high:
            raise WorkbookError(f"expected a whole number in [{low}, {high}], got {excerpt(value)}",
                                field="--" + name.replace("_", "-"))
    workers = getattr(args, "workers", None)
    if workers is not None and not (workers == -1 or 1 <= workers <= MAX_WORKERS):
        raise WorkbookError(f"expected a number of processes in [1, {MAX_WORKERS}], or -1 for one per core, "
                            f"got {excerpt(workers)}", field="--workers")
    _check_cluster_options(args)
    for option, kind in OUTPUTS.get(args.command, ()):
        value = getattr(args, option, None)
        if value is None:
            continue
        if kind == "folder":
            check_out_dir(value, "--" + option)
        else:
            check_out_file(value, "--" + option, kind)


def _check_cluster_options(args) -> None:
    """Refuse --scheduler/--local-cluster where they do not apply, and check
    those that do (a scheduler's address answers and has a worker) before the
    commands' modules load: a wrong address is one line at once."""
    if not hasattr(args, "local_cluster"):
        return
    if args.command == "run" and not args.clutter:
        if args.scheduler or args.local_cluster is not None:
            raise WorkbookError("only run --clutter N runs its scenes on Dask",
                                field="--scheduler" if args.scheduler else "--local-cluster")
        return                                  # $DASK_SCHEDULER_ADDRESS is not for one world's run
    base.Backend.from_options(getattr(args, "workers", -1), args.scheduler, args.local_cluster).validate()


def cluster_options(p) -> None:
    """--scheduler and --local-cluster: run the tasks on Dask instead of local processes."""
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run the tasks on a running Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                        "(default: $DASK_SCHEDULER_ADDRESS if set, else local processes)")
    p.add_argument("--local-cluster", metavar="N", type=int, default=None,
                   help="run the tasks on a Dask LocalCluster of N worker processes, started here and closed after")



def models_option(p) -> None:
    """--models: the folders of the model folders a Gazebo world (--world FILE.world) names."""
    p.add_argument("--models", nargs="+", metavar="DIR", default=[],
                   help="with --world FILE.world (a Gazebo world): the folders holding its model folders, "
                        "imported into a temporary folder for this command (GAZEBO_MODEL_PATH is searched after)")


def _perception_commands(sub, common) -> None:
    """catalogue, perceive, capture, train (each run by its own module: cli/_catalogue.py, ...)."""
    p = sub.add_parser("catalogue", parents=[common], help="list (and check) the object catalogue")
    p = sub.add_parser("perceive", parents=[common],
                       help="build a world, render the torso camera, find one cluster per object, write a PNG")
    p.add_argument("--world", default="3", help="1, 2, 3, challenge or a world YAML file (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    p.add_argument("--out", default="out", help="folder for the PNG (default out/)")
    p.add_argument("--cloud", metavar="FILE", default=None, help="also save the cloud (.pcd or .ply)")
    p.add_argument("--method", choices=("euclidean", "dbscan"), default="euclidean",
                   help="clustering method (default euclidean)")
    p.add_argument("--gui", action="store_true", help="open PyBullet's window (needs a display)")
    models_option(p)
    p = sub.add_parser("capture", parents=[common], help="capture views of every catalogue object for training")
    p.add_argument("--samples-per-object", type=int, default=500, help="views per object (default 500)")
    p.add_argument("--out", default="out/capture", help="capture folder (default out/capture; not committed)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole capture (default 0)")
    p.add_argument("--workers", type=int, default=-1, help="processes (default: one per core)")
    p.add_argument("--mode", choices=("table", "floating"), default="table",
                   help="objects resting on the table (default) or floating alone, as the original captured them")
    p.add_argument("--overwrite", action="store_true", help="replace a capture made with other settings in --out")
    cluster_options(p)
    p = sub.add_parser("train", parents=[common], help="the SVM study on a capture; save the chosen model")
    p.add_argument("--data", default="out/capture", help="capture folder (default out/capture)")
    p.add_argument("--out", default="models/default.skops", help="model file (default models/default.skops)")
    p.add_argument("--seed", type=int, default=0, help="seed of the CV folds and the SVC (default 0)")
    p.add_argument("--report", default="out/train", help="folder for the confusion-matrix and grid PNGs")


CLUTTER_FAMILIES = ("spread", "close")   # clutter.FAMILIES, spelt out so that parsing imports no physics (a test ties them)


def _recognition_commands(sub, common) -> None:
    """recognize, grade, clutter (cli/_recognize.py, _grade.py, _clutter.py)."""
    p = sub.add_parser("recognize", parents=[common], help="recognise a world's objects and write output_N.yaml")
    p.add_argument("--world", default="3", help="1, 2, 3, challenge or a world YAML file (default 3)")
    p.add_argument("--model", default=None, help="model file (default models/default.skops)")
    p.add_argument("--pick-list", default=None, help="pick list YAML (default: the world's own)")
    p.add_argument("--out", default="out", help="folder for output_N.yaml (default out/)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    models_option(p)
    p = sub.add_parser("grade", parents=[common], help="grade a requests file against a world's ground truth")
    p.add_argument("file", help="an output_N.yaml")
    p.add_argument("--world", default="3", help="1, 2, 3, challenge or a world YAML file (default 3)")
    p.add_argument("--pick-list", default=None, help="pick list YAML (default: the world's own)")
    p.add_argument("--seed", type=int, default=0, help="seed of the render the visible points come from")
    models_option(p)
    p = sub.add_parser("clutter", parents=[common], help="recognition accuracy against occlusion on random scenes")
    p.add_argument("--scenes", type=int, default=50, help="how many scenes (default 50)")
    p.add_argument("--seed", type=int, default=0, help="the series of scenes (default 0)")
    p.add_argument("--model", default=None, help="model file (default models/default.skops)")
    p.add_argument("--png", default="out/clutter.png", help="where to put the plot (default out/clutter.png)")
    p.add_argument("--family", choices=CLUTTER_FAMILIES, default="spread",
                   help="spread: objects 2.5 cm apart (default); close: gaps of 0 to 1.5 cm, touching included")
    cluster_options(p)


def _run_commands(sub, common) -> None:
    """run, grade-notebooks, import-models and import-world (cli/_run.py, _grade_notebooks.py, _import.py)."""
    p = sub.add_parser("run", parents=[common],
                       help="the main job: perceive, recognise, write output_N.yaml and pick-and-place with the PR2")
    p.add_argument("--world", default="all", help="1, 2, 3, all, challenge or a world YAML file (default all)")
    p.add_argument("--model", default=None, help="model file (default models/default.skops)")
    p.add_argument("--pick-list", default=None, help="pick list YAML, for one --world (default: each world's own)")
    p.add_argument("--out", default="out", help="folder for output_N.yaml, snapshots and run_report.json")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and the planner (default 0)")
    p.add_argument("--attempts", type=int, default=3, help="tries per object before it is reported (default 3)")
    p.add_argument("--assist", action="store_true",
                   help="grasp assist: fix an object to the hand once both fingers touch it (off by default)")
    p.add_argument("--clutter", type=int, default=0, metavar="N",
                   help="instead: pick-and-place on N random clutter scenes and print the success rate")
    p.add_argument("--family", choices=CLUTTER_FAMILIES, default="spread",
                   help="--clutter's scenes: spread (2.5 cm apart, default) or close (gaps of 0 to 1.5 cm)")
    p.add_argument("--workers", type=int, default=-1, help="processes for --clutter (default: one per core)")
    p.add_argument("--gui", action="store_true", help="open PyBullet's window (needs a display)")
    models_option(p)
    cluster_options(p)
    p = sub.add_parser("import-models", parents=[common], help="Gazebo model folders or mesh files into a catalogue")
    p.add_argument("sources", nargs="+", help="Gazebo model folders (model.config, model.sdf) or OBJ/GLB/STL/DAE files")
    p.add_argument("--out", default="out/catalogue.yaml", help="catalogue to write; meshes go beside it")
    p.add_argument("--size", type=float, default=None, help="largest extent (m) of a plain mesh file")
    p = sub.add_parser("import-world", parents=[common],
                       help="a Gazebo world file into a catalogue and a world YAML (tables, drop boxes, objects)")
    p.add_argument("world_file", metavar="WORLD", help="a Gazebo .world (or .sdf) file")
    p.add_argument("--models", nargs="+", metavar="DIR", default=[],
                   help="folders holding the model folders model:// names (GAZEBO_MODEL_PATH is searched after)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for catalogue.yaml, world.yaml and meshes")
    p.add_argument("--dropbox", metavar="FILE", default=None,
                   help="the original exercise's dropbox.yaml (default: the workbook's two boxes)")
    p.add_argument("--pick-list", metavar="FILE", default=None, help="a pick list to check and copy beside")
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
    p.add_argument("--no-sandbox", action="store_true",
                   help="run the submissions without bubblewrap, with the instructor's rights (trusted notebooks only)")
    p.add_argument("--memory-limit", type=float, default=8.0, metavar="GB",
                   help="address space each notebook's processes may use (default 8 GB)")
    p.add_argument("--cpu-limit", type=int, default=600, metavar="S", help="CPU seconds per process (default 600)")
    p.add_argument("--max-processes", type=int, default=256,
                   help="processes and threads a sandboxed notebook may have (default 256)")
    p.add_argument("--max-file-size", type=float, default=1.0, metavar="GB",
                   help="largest file a notebook may write (default 1 GB)")
    p.add_argument("--seed", type=int, default=None,
                   help="draw the test inputs from this seed (default: a fresh secret one, reported in --json)")
    p.add_argument("--gradescope", metavar="DIR", default=None,
                   help="also write DIR/NOTEBOOK_STEM/results.json in Gradescope's autograder format")


def build_parser() -> argparse.ArgumentParser:
    """Every command's parser, in the order --help lists them; the command's
    name lands in `args.command`."""
    common = _common()
    parser = _Parser(prog="python -m workbook", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True)
    for commands in (_perception_commands, _recognition_commands, _run_commands):
        commands(sub, common)
    return parser
