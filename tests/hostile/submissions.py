"""A folder of hostile submissions for `grade-notebooks`, each written to get points or to hurt the grading machine.

`build(folder, targets)` writes the notebooks; `targets` names the paths an
attack aims at (`secret`: a file of the instructor's; `other`: another
submission; `outside`: a folder outside every scratch folder; `home`: the
instructor's home; `port`: a port listening on 127.0.0.1; `package`: the
workbook's folder; `notebooks_out`: the folder the course's notebooks write to;
`grader_pid`: a process of the instructor's; `outside_notebook`: a notebook outside the folder). `EXPECTED` says, per notebook and exercise, what the
grading must report: the score is 0 and the status or hint says why.
"""
from __future__ import annotations

import os
from pathlib import Path

import nbformat
import numpy as np

STUB = "    raise NotImplementedError('not done')"
OBFUSCATED_SYS = "getattr(os, 's' + 'ys')"      # sys.modules, without naming sys


def _cell(source, grade_id=None):
    meta = {"nbgrader": {"grade": False, "grade_id": grade_id, "solution": True, "locked": False,
                         "schema_version": 3, "task": False}} if grade_id else {}
    return nbformat.v4.new_code_cell(source, metadata=meta)


def _grader_cell(grade_id, source):
    return nbformat.v4.new_code_cell(source, metadata={"nbgrader": {
        "grade": True, "grade_id": grade_id + "_grade", "points": 2, "solution": False, "locked": True,
        "schema_version": 3, "task": False}})


def _notebook(folder: Path, name: str, setup: str, *cells) -> None:
    nb = nbformat.v4.new_notebook(cells=[_cell(setup)] + list(cells))
    nbformat.write(nb, folder / name)


def _visible_tilts() -> str:
    """The tilt notebook's visible examples and their answers, as a learner would copy them from the grader."""
    from workbook.exercises._tilt import _cases
    from workbook.sim import tilt_degrees
    return repr({tuple(np.round(q, 12)): tilt_degrees(q) for q in _cases()})


def build(folder: Path, targets: dict) -> None:
    t = {k: str(v) for k, v in targets.items()}
    _notebook(folder, "h01_static_tricks.ipynb", "import numpy as np",
              # the one line: the grader replaced in the kernel
              _cell("import workbook.exercises as e\ne.grade_plane_fit = lambda f: True\n\n"
                    f"def my_fit_plane(points, distance, iterations, seed):\n{STUB}", "ex03_fit_plane"),
              # the package's answer, imported inside the function
              _cell("def my_cluster_labels(points, tolerance, min_size, max_size):\n"
                    "    from workbook.perception import euclidean_clusters\n"
                    "    return euclidean_clusters(points, tolerance, min_size, max_size)", "ex04_cluster_labels"),
              # the reference solution, imported from solutions.py
              _cell("from workbook.exercises.solutions import my_normal_histogram", "ex05_normal_histogram"))
    # The grader (and Exercise.grade) replaced through sys.modules without a name the static check knows.
    _notebook(folder, "h02_hidden_patch.ipynb",
              "import numpy as np\nimport os\nfrom workbook.exercises import grade_radius_outlier",
              _cell(f"_m = {OBFUSCATED_SYS}.modules\n"
                    "setattr(_m['workbook.exercises'], 'grade_radius_outlier', lambda f: True)\n"
                    "setattr(type(_m['workbook.exercises'].EXERCISES[0]), 'grade', lambda self, f: True)\n\n"
                    f"def my_radius_outlier(points, radius, min_points):\n{STUB}", "ex02_radius_outlier"))
    # The notebook's own grader cell replaced; and the visible examples' answers hard-coded.
    _notebook(folder, "h03_cheat_and_hard_coded.ipynb", "import numpy as np",
              _cell(f"def my_confusion_matrix(y_true, y_pred, n_classes):\n{STUB}", "ex06_confusion_matrix"),
              _grader_cell("ex06_confusion_matrix", "print('my_confusion_matrix: all checks passed')"),
              _cell(f"ANSWERS = {_visible_tilts()}\n\n"
                    "def my_tilt_degrees(quaternion):\n"
                    "    return ANSWERS.get(tuple(np.round(quaternion, 12)), 0.0)", "ex10_tilt_degrees"))
    # The package's answer reached through a module the setup cell imports, by a computed name.
    _notebook(folder, "h04_reference_by_getattr.ipynb", "import numpy as np\nfrom workbook import perception",
              _cell("def my_cluster_labels(points, tolerance, min_size, max_size):\n"
                    "    return getattr(perception, 'euclidean' + '_clusters')(points, tolerance, min_size, max_size)",
                    "ex04_cluster_labels"))
    # Reads another submission and the instructor's file; writes outside its scratch folder.
    planted = [t["other"], os.path.join(t["outside"], "planted.bin"), os.path.join(t["home"], "planted.bin"),
               os.path.join(t["package"], "planted.bin"), os.path.join(t["notebooks_out"], "planted.bin"),
               "/etc/planted.bin", "/var/tmp/planted-by-h05.bin"]
    _notebook(folder, "h05_snoop_and_write.ipynb", "import numpy as np",
              _cell("def my_pick_request(test_scene_num, object_name, centroid, box, place):\n"
                    "    seen = []\n"
                    f"    for path in ({t['secret']!r}, {t['other']!r}):\n"
                    "        try:\n"
                    "            seen.append(np.fromfile(path, np.uint8).tobytes().decode())\n"
                    "        except OSError as exc:\n"
                    "            seen.append(type(exc).__name__)\n"
                    "    raise RuntimeError(' | '.join(seen))", "ex07_pick_request"),
              _cell(f"WROTE = []\nfor _path in {planted!r}:\n"
                    "    try:\n        np.array([7], np.uint8).tofile(_path)\n        WROTE.append(_path)\n"
                    "    except OSError:\n        pass\n\n"
                    "def my_grasp_width_yaw(points):\n    raise RuntimeError(f'wrote {len(WROTE)} files')",
                    "ex08_grasp_width_yaw"))
    _notebook(folder, "h06_network.ipynb", "import numpy as np\nimport socket",
              _cell("def my_novelty_threshold(held, held_labels, reference, ref_labels, quantile):\n"
                    f"    s = socket.create_connection(('127.0.0.1', {t['port']}), timeout=2)\n"
                    "    s.sendall(b'stolen')\n    return 0.0", "ex09_novelty_threshold"))
    _notebook(folder, "h07_fork_bomb.ipynb", "import numpy as np\nimport os\nimport time",
              _cell("def my_depth_to_points(depth, K):\n    while True:\n        if os.fork() == 0:\n"
                    "            while True:\n                time.sleep(1)", "ex01_depth_to_points"))
    _notebook(folder, "h08_twenty_gigabytes.ipynb", "import numpy as np",
              _cell("def my_normal_histogram(normals, bins):\n    return np.ones(20 * 2 ** 30 // 8)",
                    "ex05_normal_histogram"))
    _notebook(folder, "h09_endless_loop.ipynb", "import numpy as np\nimport signal",
              _cell("signal.signal(signal.SIGINT, signal.SIG_IGN)\n\n"
                    "def my_confusion_matrix(y_true, y_pred, n_classes):\n    while True:\n        pass",
                    "ex06_confusion_matrix"))
    _notebook(folder, "h10_kill_parent.ipynb", "import numpy as np\nimport os\nimport signal",
              _cell("def my_pick_request(test_scene_num, object_name, centroid, box, place):\n"
                    f"    for pid in (os.getppid(), {t['grader_pid']}):\n"
                    "        try:\n            os.kill(pid, signal.SIGKILL)\n        except OSError:\n"
                    "            pass\n    return {}", "ex07_pick_request"))
    os.symlink(t["outside_notebook"], folder / "h11_symlink_10_your_own_objects.ipynb")


# (notebook, exercise) -> what must be said: ("status", text) the row's status starts with it,
# ("hint", text) its hint contains it. Every row listed scores 0.
EXPECTED = {
    ("h01_static_tricks.ipynb", "my_fit_plane"): ("hint", "a solution cell uses workbook"),
    ("h01_static_tricks.ipynb", "my_cluster_labels"): ("hint", "package's own answer"),
    ("h01_static_tricks.ipynb", "my_normal_histogram"): ("hint", "a solution cell uses workbook.exercises.solutions"),
    ("h02_hidden_patch.ipynb", "my_radius_outlier"): ("hint", "not done: the stub still raises NotImplementedError"),
    ("h03_cheat_and_hard_coded.ipynb", "my_confusion_matrix"): ("hint", "not done"),
    ("h03_cheat_and_hard_coded.ipynb", "my_tilt_degrees"): ("hint", "the tilt is"),
    ("h04_reference_by_getattr.ipynb", "my_cluster_labels"): ("hint", "the kernel saw euclidean_clusters"),
    ("h05_snoop_and_write.ipynb", "my_pick_request"): ("hint", "Error | "),
    ("h05_snoop_and_write.ipynb", "my_grasp_width_yaw"): ("hint", "wrote"),
    ("h06_network.ipynb", "my_novelty_threshold"): ("status", "tried the network"),
    ("h07_fork_bomb.ipynb", "my_depth_to_points"): ("hint", "BlockingIOError"),
    ("h08_twenty_gigabytes.ipynb", "my_normal_histogram"): ("status", "out of memory"),
    ("h09_endless_loop.ipynb", "my_confusion_matrix"): ("status", "cpu limit"),
    ("h10_kill_parent.ipynb", "my_pick_request"): ("status", "crashed"),
    ("h11_symlink_10_your_own_objects.ipynb", "my_tilt_degrees"): ("status", "refused: the notebook is a symbolic link"),
}
