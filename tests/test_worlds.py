"""Worlds that place one object more than once, pick lists that ask for it
more than once, and requests graded one to one (issue 16, Build 5)."""
import json
import subprocess
import sys
import textwrap

import pytest
import yaml

from workbook.sim import Camera, frame_to_cloud, build_scene
from workbook.base import WorkbookError, object_of
from workbook.recognition import grade, load_requests, plan_requests, recognize, write_requests
from workbook.world import load_pick_list, load_world

TWO_SOAPS = textwrap.dedent("""\
    name: two_soaps
    test_scene_num: 1
    objects:
      - {name: soap, pose: [0.50, 0.16, 0.61, 0.4]}
      - {name: biscuits, pose: [0.62, -0.05, 0.61, 0.0]}
      - {name: soap, pose: [0.48, -0.25, 0.61, -0.9]}
    """)
PICK_TWO_SOAPS = textwrap.dedent("""\
    test_scene_num: 1
    object_list:
      - {name: soap, group: red}
      - {name: biscuits, group: green}
      - {name: soap, group: green}
      - {name: soap, group: green}
      - {name: glue, group: red}
    """)


@pytest.fixture(scope="module")
def two_soaps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two_soaps")
    (folder / "world.yaml").write_text(TWO_SOAPS)
    (folder / "pick.yaml").write_text(PICK_TWO_SOAPS)
    world = load_world(folder / "world.yaml")
    with build_scene(world) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
        rests = {n: scene.object_pose(n)[0] for n in scene.labels}
    return folder, world, cloud, rests


def test_a_world_places_one_object_twice_as_two_named_instances(two_soaps):
    _, world, cloud, rests = two_soaps
    assert [p.name for p in world.objects] == ["soap", "biscuits", "soap#2"]
    assert [p.object for p in world.objects] == ["soap", "biscuits", "soap"]
    assert cloud.names == ["soap", "biscuits", "soap#2"]                    # the ground truth tells them apart
    assert all(cloud.label_counts()[n] > 100 for n in cloud.names)          # both soaps in view
    assert abs(rests["soap"][1] - rests["soap#2"][1]) > 0.3                 # standing where the file put them


def test_instance_names_written_out_and_given_by_the_loader_do_not_clash(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_text("test_scene_num: 1\nobjects:\n  - {name: soap#2, pose: [0.5, 0.1, 0.61, 0]}\n"
                    "  - {name: soap, pose: [0.5, -0.1, 0.61, 0]}\n  - {name: soap, pose: [0.6, 0.1, 0.61, 0]}\n")
    assert [p.name for p in load_world(path).objects] == ["soap#2", "soap", "soap#3"]
    assert object_of("soap#3") == "soap" and object_of("soap") == "soap"
    path.write_text("test_scene_num: 1\nobjects:\n  - {name: soap#2, pose: [0.5, 0.1, 0.61, 0]}\n"
                    "  - {name: soap#2, pose: [0.5, -0.1, 0.61, 0]}\n")
    with pytest.raises(WorkbookError, match=r"w\.yaml:4: objects\[1\]\.name: 'soap#2' is placed twice"):
        load_world(path)


def test_a_pick_list_asking_twice_gets_one_request_per_instance_and_grades_one_to_one(two_soaps, tmp_path):
    folder, world, cloud, _ = two_soaps
    pick_list = load_pick_list(folder / "pick.yaml")
    rec = recognize(cloud)
    assert sorted(rec.labels) == ["biscuits", "soap", "soap"]
    requests = plan_requests(rec, pick_list, world.boxes, world.test_scene_num)
    # three soaps asked for, two on the table: the third is not found, and neither is the glue
    assert [r["object_name"] for r in requests["object_list"]] == ["soap", "biscuits", "soap"]
    assert requests["not_found"] == ["soap", "glue"]
    path = write_requests(requests, tmp_path / "output_1.yaml")
    report = grade(path, folder / "world.yaml", pick_list=folder / "pick.yaml")
    rows = report["rows"]
    assert [r["requested"] for r in rows] == [True, True, True, False, False]
    assert sorted(r["instance"] for r in rows[:3]) == ["biscuits", "soap", "soap#2"]   # one object each
    assert all(r["strict_pass"] and r["pick_error_cm"] <= 2.0 for r in rows[:3]), rows
    assert report["summary"]["strict_score"] == pytest.approx(3 / 5)


def test_two_requests_for_one_physical_object_count_once(two_soaps, tmp_path):
    folder, world, cloud, _ = two_soaps
    requests = plan_requests(recognize(cloud), load_pick_list(folder / "pick.yaml"), world.boxes, 1)
    entries = requests["object_list"]
    second = json.loads(json.dumps(entries[0]))          # the first soap's request again, 5 mm off
    second["pick_pose"]["position"]["x"] += 0.005
    entries[2] = second
    report = grade(write_requests(requests, tmp_path / "o.yaml"), folder / "world.yaml",
                   pick_list=folder / "pick.yaml")
    first, twice = report["rows"][0], report["rows"][2]
    assert first["instance"] == twice["instance"] and first["strict_pass"] and not first["answered_twice"]
    assert twice["answered_twice"] and not twice["strict_pass"] and not twice["original_pass"]
    assert report["summary"]["strict_score"] == pytest.approx(2 / 5)


def test_requests_may_name_an_object_twice(two_soaps, tmp_path):
    folder, world, cloud, _ = two_soaps
    requests = plan_requests(recognize(cloud), load_pick_list(folder / "pick.yaml"), world.boxes, 1)
    path = write_requests(requests, tmp_path / "o.yaml")
    assert [r["object_name"] for r in load_requests(path)] == ["soap", "biscuits", "soap"]


def test_run_takes_a_pick_list(two_soaps, tmp_path):
    folder = two_soaps[0]
    pick = tmp_path / "pick.yaml"
    pick.write_text("test_scene_num: 1\nobject_list:\n  - {name: biscuits, group: green}\n  - {name: glue, group: red}\n")
    proc = subprocess.run([sys.executable, "-m", "workbook", "run", "--world", folder / "world.yaml", "--pick-list",
                           pick, "--out", tmp_path / "out", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)["worlds"][0]
    assert [r["object"] for r in report["rows"]] == ["biscuits"] and report["not_found"] == ["glue"]
    written = yaml.safe_load((tmp_path / "out" / "output_1.yaml").read_text())
    assert [r["object_name"] for r in written["object_list"]] == ["biscuits"]
    assert sorted(report["recognised"]) == ["biscuits", "soap", "soap#2"]     # instances, each its object's label


@pytest.mark.parametrize("extra", [["--world", "all"], ["--clutter", "1"]])
def test_run_refuses_a_pick_list_for_more_than_one_world(tmp_path, extra):
    pick = tmp_path / "pick.yaml"
    pick.write_text("test_scene_num: 1\nobject_list:\n  - {name: soap, group: green}\n")
    proc = subprocess.run([sys.executable, "-m", "workbook", "run", *extra, "--pick-list", pick,
                           "--out", tmp_path / "out"], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--pick-list" in proc.stderr, proc.stderr
    assert not (tmp_path / "out").exists()
