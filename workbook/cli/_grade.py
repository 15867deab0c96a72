"""The `grade` command: a requests file graded against a world's truth, the original's way and strictly."""
from __future__ import annotations

from ..recognition import ORIGINAL_TOLERANCE, grade
from ._common import table
from ._import import accepts_gazebo_world

@accepts_gazebo_world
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
