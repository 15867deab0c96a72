"""Notebooks are committed without outputs; exercise stubs are tagged so nbval runs through."""
import json
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found"


CHECK = "# NBVAL_CHECK_OUTPUT"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_with_outputs_stripped(path):
    """No outputs, except the printed text of the cells nbval compares
    (`# NBVAL_CHECK_OUTPUT`), which it needs as the reference.
    `make strip` (.ci/strip_notebooks.py) does this."""
    nb = json.loads(path.read_text())
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        if CHECK in "".join(cell["source"]):
            assert cell["outputs"], f"{path.name} cell {i} is checked by nbval but has no reference output"
            assert all(o["output_type"] == "stream" for o in cell["outputs"]), \
                f"{path.name} cell {i}: a checked cell keeps printed text only"
        else:
            assert cell.get("outputs") == [], f"{path.name} cell {i} has outputs"
            assert cell.get("execution_count") is None, f"{path.name} cell {i} has an execution count"
    assert "widgets" not in nb.get("metadata", {}), f"{path.name} carries widget state"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_stubs_raise_and_their_graders_are_tagged(path):
    """An exercise stub raises NotImplementedError; the cell that grades it
    is tagged raises-exception, so nbval runs through the notebook."""
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    stubs = set()
    for cell in code:
        source = "".join(cell["source"])
        if "raise NotImplementedError" in source:
            stubs |= set(re.findall(r"^def (\w+)\(", source, flags=re.M))
    for cell in code:
        source = "".join(cell["source"])
        for stub in re.findall(r"grade_\w+\((\w+)", source):
            if stub in stubs:
                assert "raises-exception" in cell.get("metadata", {}).get("tags", []), \
                    f"{path.name}: the cell grading {stub} is not tagged raises-exception"


def markdown_words(cells) -> int:
    return sum(len("".join(c["source"]).split()) for c in cells if c["cell_type"] == "markdown")


def test_notebook_04_main_line_is_a_first_course():
    """Neighbours, Euclidean clustering, DBSCAN, the image grid, the comparator
    on two boxes 5 mm apart and the exercise: at most 26 cells and 1 200 words
    before the optional part (the seam test, its sweep, the comparator written out)."""
    path = next(p for p in NOTEBOOKS if p.name.startswith("04_"))
    cells = json.loads(path.read_text())["cells"]
    start = [i for i, c in enumerate(cells) if "".join(c["source"]).startswith("## Going further")]
    assert len(start) == 1, "notebook 04 has no single '## Going further' part"
    main = cells[:start[0]]
    assert len(main) <= 26 and markdown_words(main) <= 1200, (len(main), markdown_words(main))
    assert not any("seam" in "".join(c["source"]) for c in main if c["cell_type"] == "code")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_the_exercise_comes_before_what_s_next(path):
    cells = json.loads(path.read_text())["cells"]
    graders = [i for i, c in enumerate(cells) if c["cell_type"] == "code" and re.search(r"grade_\w+\(", "".join(c["source"]))]
    following = [i for i, c in enumerate(cells) if "".join(c["source"]).startswith("## What's next")]
    assert graders and all(max(graders) < i for i in following), (graders, following)


def test_histogram_colours_match_their_channels_and_no_panel_is_empty():
    """Notebook 05 draws the soap's RGB histograms: red in red, green in
    green, blue in blue; asked for the colour part only, it draws no empty
    normal panels beside it."""
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt
    import numpy as np
    from workbook.perception import FeatureConfig
    from workbook.view import plot_histograms
    config = FeatureConfig(colour_space="rgb", colour_bins=4)
    fig = plot_histograms(np.full((2, 12), 0.25), ["a", "b"], config, parts=("colour",))
    assert len(fig.axes) == 2                              # one column, one row per object
    handles, labels = fig.axes[0].get_legend_handles_labels()
    colours = {label: mcolors.to_hex(h.patches[0].get_facecolor()) for h, label in zip(handles, labels)}
    assert colours == {"red": mcolors.to_hex("tab:red"), "green": mcolors.to_hex("tab:green"),
                       "blue": mcolors.to_hex("tab:blue")}
    plt.close("all")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_only_an_exercise_s_grader_may_be_tagged_to_raise(path):
    """A learner's Run All goes through with the stubs unsolved: no other
    cell is expected to raise (the graders say "not done yet" and do not)."""
    for i, cell in enumerate(json.loads(path.read_text())["cells"]):
        if "raises-exception" in cell.get("metadata", {}).get("tags", []):
            assert re.search(r"grade_\w+\(", "".join(cell["source"])), f"{path.name} cell {i} is tagged to raise"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_a_grader_s_verdict_shows_as_one_line_and_still_fails_the_cell(path):
    """The grader cell, given a wrong answer, re-raises the grader's
    ExerciseFailed (nbgrader counts the cell as failed) with one line for
    IPython to show: the function, "not right yet" and the hint, not the
    grader's traceback with its other hints."""
    from workbook.exercises import ExerciseFailed
    cell = next("".join(c["source"]) for c in json.loads(path.read_text())["cells"]
                if c["cell_type"] == "code" and re.search(r"grade_\w+\(", "".join(c["source"])))
    grader, function = re.search(r"(grade_\w+)\((my_\w+)\)", cell).groups()

    def wrong(fn):
        raise ExerciseFailed("return a tuple, not a list", "list")

    code = "\n".join(line for line in cell.splitlines() if not line.startswith("from workbook.exercises"))
    with pytest.raises(ExerciseFailed) as failed:
        exec(code, {grader: wrong, function: None, "ExerciseFailed": ExerciseFailed})
    assert failed.value._render_traceback_() == [f"{function}: not right yet: ExerciseFailed: return a tuple, not a list"]
