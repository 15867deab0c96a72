"""`import-world`: a Gazebo world file into a catalogue and a world YAML the workbook runs.

    python -m workbook import-world test1.world --models models/ --dropbox dropbox.yaml --out my/world1
    python -m workbook run --world my/world1/world.yaml --catalogue my/world1/catalogue.yaml --model ...

Each <model> of the world, inline or by <include> (its model:// URI found in
the --models folders, then in GAZEBO_MODEL_PATH's), is read as import-models
reads a folder; its pose is the <state> block's if that names it (as Gazebo
loads a saved world), else its own. Objects go into the catalogue, placed at
their pose; a static table whose flat top is at a height the PR2 reaches
(TABLE_HEIGHTS) becomes a table (its top read from its SDF boxes or its mesh),
any other static model is not placed; drop boxes come from the original
exercise's dropbox.yaml (`dropbox:` a list of name, group, position) when it
is given, else from static open containers (left of the robot: the left
arm's, group red; right: the right arm's, green). The world frame is taken as the
workbook's: the robot at the origin facing +x. Lights, the ground plane and
anything else are listed in the report as not used.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from ..world import element_pose, is_static, line_of, load_boxes, load_pick_list, read_xml, sdf_link
from ..base import WorkbookError, FileContext, check_out_file, load_yaml, parse_mapping, parse_vector, valid_name
from ._gazebo_folder import read_model
from ._imported import Furniture
from ._importer import write_imported

TABLE_HEIGHTS = (0.4, 0.9)   # metres: table tops the workbook's PR2 picks from (its own main table is at 0.61 m)
BOX_SIZE = (0.4, 0.3, 0.3)   # metres: a drop box dropbox.yaml places (it gives only the opening's position)
SNAP = 0.02                  # metres: an object this near a table's top is put on it
GROUP_COLOURS = {"red": "#c0392b", "green": "#27ae60", "blue": "#2e86c1", "yellow": "#f1c40f"}
_NOT_MODELS = {"ground_plane", "sun"}


def _model_dirs(models) -> list:
    """The folders model:// names are looked up in: --models, then GAZEBO_MODEL_PATH's."""
    dirs = [Path(m) for m in models or ()]
    dirs += [Path(p) for p in os.environ.get("GAZEBO_MODEL_PATH", "").split(os.pathsep) if p]
    missing = next((d for d in dirs[:len(models or ())] if not d.is_dir()), None)
    if missing is not None:
        raise WorkbookError("no such folder of model folders", file=missing, field="--models")
    return dirs


def _find_model(name: str, dirs: list, world: Path, element):
    folder = next((d / name for d in dirs if any((d / name / f).is_file() for f in ("model.sdf", "model.config"))),
                  None)
    if folder is None:
        raise WorkbookError(f"model://{name} is in none of the model folders ({', '.join(map(str, dirs)) or 'none'}): "
                            "give its folder's parent with --models", file=world, field="include.uri",
                            line=line_of(element))
    return folder


def _entries(root, path: Path, dirs: list) -> list:
    """[(name, (4, 4) pose, model folder, SDF file, <model> element, first <link>, line, catalogue name)] of
    the world's models: an inline model whose meshes are model://NAME/... is the object NAME (a saved world
    writes each included model out inline under an instance name); the pose None for what is not placed."""
    world = root.find("world") if root.tag != "world" else root
    if world is None:
        raise WorkbookError("expected an <sdf> with a <world>", file=path, field="world", line=line_of(root))
    states = {m.get("name"): m for m in world.findall("state/model")}
    found = []
    for element in world:
        if element.tag == "include":
            uri = (element.findtext("uri") or "").strip()
            if not uri.startswith("model://"):
                raise WorkbookError(f"expected a model:// URI, got {uri!r}", file=path, field="include.uri",
                                    line=line_of(element))
            if uri[len("model://"):].strip("/") in _NOT_MODELS:
                found.append([uri, None, None, path, element, None, line_of(element), None])
                continue
            folder = _find_model(uri[len("model://"):].strip("/"), dirs, path, element)
            sdf, model, link = sdf_link(folder)
            name = (element.findtext("name") or (model.get("name") if model is not None else folder.name)).strip()
            pose = element_pose(element, path, "include")
            static = element.find("static")
            if static is not None and model is not None:
                model.append(static)
            found.append([name, pose, folder, sdf, model, link, line_of(element), None])
        elif element.tag == "model":
            name = element.get("name", "?")
            link = element.find("link")
            if name in _NOT_MODELS or link is None:
                found.append([name, None, None, path, element, None, line_of(element), None])
                continue
            uris = [(u.text or "").strip() for u in element.iter("uri")]
            uri = next((u for u in uris if u.startswith("model://")), "")
            base = uri[len("model://"):].split("/")[0]
            folder = _find_model(base, dirs, path, element) if base else path.parent
            found.append([name, element_pose(element, path, "model"), folder, path, element, link, line_of(element),
                          base or None])
    for entry in found:
        state = states.get(entry[0])
        if state is not None and state.find("pose") is not None and entry[1] is not None:
            entry[1] = element_pose(state, path, "state.model")
    return found


def _rpy(T) -> tuple:
    return tuple(float(v) for v in Rotation.from_matrix(T[:3, :3]).as_euler("xyz"))


def _placement(item, T_model, link, sdf) -> dict:
    """The world YAML placement of object `item` whose model frame is at `T_model` (world frame)."""
    T = T_model @ element_pose(link, sdf, "link")
    origin = T[:3, :3] @ np.asarray(item.origin) + T[:3, 3]
    roll, pitch, yaw = _rpy(T)
    pose = [round(float(v), 5) for v in (*origin, yaw)]
    if abs(roll) > 1e-3 or abs(pitch) > 1e-3:
        pose += [round(roll, 5), round(pitch, 5)]
    return {"name": item.name, "pose": pose}


def _onto_tables(placements: list, tables: dict) -> list:
    """Put each object within SNAP metres above or below the top of the table under it onto that top (a
    mesh a few millimetres into the table, as files place them, would be shot out of it); returns what moved."""
    notes = []
    for p in placements:
        for name, t in tables.items():
            c, s = np.cos(t["yaw"]), np.sin(t["yaw"])
            dx, dy = p["pose"][0] - t["centre"][0], p["pose"][1] - t["centre"][1]
            over = abs(c * dx + s * dy) <= t["size"][0] / 2 and abs(-s * dx + c * dy) <= t["size"][1] / 2
            if over and 1e-4 < abs(p["pose"][2] - t["height"]) <= SNAP:
                notes.append(f"{p['name']}: its origin {p['pose'][2]:.4f} m put on {name}'s top at {t['height']} m")
                p["pose"][2] = t["height"]
    return notes


def _table(name, furniture: Furniture, T_model) -> dict:
    centre = T_model @ [*furniture.centre, 0.0, 1.0]
    return {"centre": [round(float(v), 4) for v in centre[:2]], "size": list(furniture.size),
            "height": round(float(T_model[2, 3] + furniture.top), 4), "yaw": round(_rpy(T_model)[2], 5)}


def _box_yaml(box) -> dict:
    """A `workbook.world.DropBox` as a world YAML box."""
    return {"name": box.name, "arm": box.arm, "group": box.group,
            "colour": "#" + "".join(f"{round(c * 255):02x}" for c in box.colour), "position": list(box.position),
            "size": list(box.size), "wall": box.wall}


def _container_boxes(containers: list) -> list:
    """World YAML boxes of the world's open containers: the one on the robot's left is the left arm's (group
    red, as the exercise's pick lists have it), on its right the right arm's (green); at most those two."""
    boxes = []
    for arm, group, side in (("left", "red", 1), ("right", "green", -1)):
        found = [c for c in containers if side * c["position"][1] > 0]
        if found:
            c = max(found, key=lambda c: side * c["position"][1])
            boxes.append({"name": c["name"], "arm": arm, "group": group, "colour": GROUP_COLOURS[group],
                          "position": c["position"], "size": c["size"], "wall": 0.01})
    return boxes


def read_dropbox(path: Path) -> list:
    """The original exercise's dropbox.yaml (`dropbox:` list of name, group, position) as world YAML boxes."""
    ctx = FileContext(path)
    data = parse_mapping(ctx, load_yaml(path), "a 'dropbox' list")
    boxes = data.get("dropbox")
    if not isinstance(boxes, list) or not 0 < len(boxes) <= 8:
        ctx.fail(data, "dropbox" if "dropbox" in data else None, "dropbox", "expected a list of 1 to 8 boxes")
    out = []
    for i, b in enumerate(boxes):
        where = f"dropbox[{i}]"
        if not isinstance(b, dict) or not valid_name(b.get("name")) or not valid_name(b.get("group")):
            ctx.fail(b if isinstance(b, dict) else data, None, where, "expected a mapping with a name and a group")
        position = parse_vector(ctx, b, "position", where, low=-20, high=20)
        arm = b["name"] if b["name"] in ("left", "right") else ("left" if position[1] >= 0 else "right")
        out.append({"name": b["name"], "arm": arm, "group": b["group"],
                    "colour": GROUP_COLOURS.get(b["group"], "#7f8c8d"), "position": list(position),
                    "size": list(BOX_SIZE), "wall": 0.01})
    return out


def import_world(world, models, out, dropbox=None, pick_list=None) -> dict:
    """Read the Gazebo world file `world` (models looked up in `models` folders), write `out`/catalogue.yaml,
    `out`/world.yaml (and the pick list, copied) and return the report (see the module docstring)."""
    path = Path(world)
    out = Path(out)
    check_out_file(out / "world.yaml", "out", (".yaml",))
    root = read_xml(path, "Gazebo world")
    entries = _entries(root, path, _model_dirs(models))
    objects, tables, placements, unused, read, containers = {}, {}, [], [], {}, []
    for name, T, folder, sdf, model, link, line, as_name in entries:
        if T is None:
            unused.append(f"{name} (line {line}): not a model the workbook places")
            continue
        key = str(folder) if sdf != path or as_name else f"{path}:{line}"
        if key not in read:
            read[key] = read_model(folder, sdf, model, link, roots=_model_dirs(models), name=as_name,
                                   root=path.parent if sdf == path and not as_name else None)
        item = read[key]
        if isinstance(item, Furniture):
            if item.kind == "container":
                opening = T @ [*item.centre, item.top, 1.0]
                containers.append({"name": name, "position": [round(float(v), 4) for v in opening[:3]],
                                   "size": list(item.size)})
                continue
            if item.kind == "table":
                height = T[2, 3] + item.top
                if TABLE_HEIGHTS[0] <= height <= TABLE_HEIGHTS[1]:
                    tables[name] = _table(name, item, T)
                    continue
                unused.append(f"{name}: a table with its top at {height:.3f} m, outside the {TABLE_HEIGHTS[0]:g} "
                              f"to {TABLE_HEIGHTS[1]:g} m the PR2 picks from")
            else:
                unused.append(f"{name}: {item.reason}")
            continue
        if is_static(model):
            unused.append(f"{name}: static (Gazebo holds it where it stands), so not an object the PR2 picks, and "
                          "neither a table nor an open container")
            continue
        objects[item.name] = item
        placements.append(_placement(item, T, link, sdf))
    unused += [f"light {e.get('name', '?')} (line {line_of(e)}): the workbook's camera has its own light"
               for e in root.iter("light")]
    unused += [f"plugin {e.get('name', '?')} ({e.get('filename', '?')}, line {line_of(e)}): not simulated"
               for e in root.iter("plugin")]
    if not objects:
        raise WorkbookError("the world places no object the workbook can pick", file=path, field="world.model")
    if not tables:
        raise WorkbookError("the world has no static table with a flat top at a height the PR2 reaches "
                            f"({TABLE_HEIGHTS[0]:g} to {TABLE_HEIGHTS[1]:g} m)", file=path, field="world.model")
    if dropbox:
        boxes = read_dropbox(Path(dropbox))
        unused += [f"{c['name']}: an open container; dropbox.yaml gives the drop boxes" for c in containers]
    elif containers:
        boxes = _container_boxes(containers)
    else:
        boxes = [_box_yaml(b) for b in load_boxes()]
        unused.append("no dropbox.yaml and no open container: the workbook's own two drop boxes")
    main = max(tables, key=lambda n: tables[n]["size"][0] * tables[n]["size"][1])
    tables = {("main" if n == main else n): t for n, t in tables.items()}
    notes = _onto_tables(placements, tables)
    picks = load_pick_list(Path(pick_list), groups=[b["group"] for b in boxes]) if pick_list is not None else None
    if picks is not None:
        unknown = [i.name for i in picks.items if i.name not in objects]
        if unknown:
            raise WorkbookError(f"the pick list names {unknown[0]!r}, which the world does not place (it places "
                                f"{', '.join(objects)})", file=picks.path, field="object_list")
    scene_num = picks.test_scene_num if picks is not None else 0
    world_yaml = {"name": path.stem, "test_scene_num": scene_num, "tables": tables, "boxes": boxes,
                  "objects": placements}
    out.mkdir(parents=True, exist_ok=True)
    reports = write_imported(list(objects.values()), out / "catalogue.yaml")
    header = f"# Written by `python -m workbook import-world {path.name}`: tables, drop boxes and objects.\n"
    (out / "world.yaml").write_text(header + yaml.safe_dump(world_yaml, sort_keys=False, default_flow_style=None))
    result = {"catalogue": str(out / "catalogue.yaml"), "world": str(out / "world.yaml"), "objects": reports,
              "placed": placements, "tables": tables, "boxes": [b["name"] for b in boxes], "not_used": unused,
              "placement_notes": notes}
    if picks is not None:
        (out / "pick_list.yaml").write_bytes(Path(pick_list).read_bytes())
        result["pick_list"] = str(out / "pick_list.yaml")
    return result
