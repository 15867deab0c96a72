"""Making each imported mesh object stand without hand edits, and saying how.

Each object is settled alone on the table (`workbook.sim.settle_alone`) as
its files give it. One that tips more than STAND_DEGREES is changed a step at
a time, settled again after each, until it stands: first a centre of mass
the SDF puts outside or at the edge of the mesh moves to the mesh's own
(trimesh computes it); then the collision shape goes down the list: the
SDF's own shape (its box or cylinder; 'hull' when its collision is the mesh
or there is none), a box fitted to the mesh as it stands
(`workbook.sim.fitted_box`), the convex hull. If none stands within
STAND_DEGREES, the step that tilted least is kept if it is within
`workbook.sim.MAX_TILT_DEGREES`, else the import is refused, saying what
each step did and what to write. Every change goes into the object's
report (`adjustments`), with the tilt that called for it.
"""
from __future__ import annotations

from ..sim import MAX_TILT_DEGREES, fitted_box, settle_alone, settle_catalogue
from ..base import WorkbookError

STAND_DEGREES = 1.0   # an object settling within this of upright stands as it is


def _kind(collision) -> str:
    return collision if isinstance(collision, str) else next(iter(collision))


def _steps(item, catalogue):
    """The changes to try on `item`, in order: (what changes, new value, why) tuples."""
    if item.com_at_edge:
        yield "centre_of_mass", item.mesh_com, "the mesh's own centre of mass, since the SDF's lies at its edge"
    current = item.entry["collision"]
    box = fitted_box(catalogue[item.name])
    for collision, why in ((item.sdf_collision, "the SDF's own shape"), (box, "box fitted to the mesh"),
                           ("hull", "hull (the mesh's convex hull)")):
        if collision != current:
            current = collision
            yield "collision", collision, why


def _describe_entry(entry) -> str:
    com = entry.get("centre_of_mass")
    return f"{_kind(entry['collision'])} collision" + (f", centre of mass {com} m" if com is not None else "")


def _describe(item) -> str:
    return _describe_entry(item.entry)


def settle_imported(out, imported: list, write) -> list:
    """Settle every object of `imported` (written to the catalogue `out` by
    `write(out, imported)`, which returns it loaded), change those that tip
    as the module docstring says, and return each object's report."""
    catalogue = write(out, imported)
    settled = dict(settle_catalogue(catalogue))
    tries = {item.name: [(settled[item.name], dict(item.entry))] for item in imported}
    plans = {item.name: _steps(item, catalogue) for item in imported if item.mesh}
    pending = [item for item in imported if item.mesh and settled[item.name].tilt > STAND_DEGREES]
    while pending:
        moved = []
        for item in pending:
            step = next(plans[item.name], None)
            if step is None:
                continue
            field, value, why = step
            before = settled[item.name]
            item.entry[field] = value
            if field == "centre_of_mass":
                item.report["centre_of_mass"] = value
            else:
                item.report["collision"] = (f"{why}, since its {_kind(tries[item.name][-1][1]['collision'])} tips "
                                            f"{before.tilt:.1f} deg; was {item.report['collision']}")
            if tries[item.name][-1][1]["collision"] == "hull":
                item.report["hull_stability"] = before.as_dict()
            item.adjust(f"{field.replace('_', ' ')}: {why}; it tipped {before.tilt:.1f} deg with "
                        f"{_describe_entry(tries[item.name][-1][1])}, now {_describe(item)}")
            moved.append(item)
        if not moved:
            break
        catalogue = write(out, imported)
        for item in moved:
            settled[item.name] = settle_alone(catalogue, item.name)
            tries[item.name].append((settled[item.name], dict(item.entry)))
        pending = [item for item in moved if settled[item.name].tilt > STAND_DEGREES]
    if pending := [item for item in imported if settled[item.name].tilt > STAND_DEGREES]:
        for item in pending:
            _keep_the_best(item, tries[item.name], settled)
        catalogue = write(out, imported)
    for item in imported:
        item.report["stability"] = settled[item.name].as_dict()
        item.report["tries"] = [{"collision": _kind(e["collision"]) if item.mesh else e["shape"],
                                 "centre_of_mass": e.get("centre_of_mass"), **s.as_dict()} for s, e in tries[item.name]]
    return [item.report for item in imported]


def _keep_the_best(item, tries: list, settled: dict):
    """Put back the entry that tilted least among `tries`, or refuse if even it tips past MAX_TILT_DEGREES."""
    best, entry = min(tries, key=lambda t: t[0].tilt)
    moved = lambda e: item.mesh_com and e.get("centre_of_mass") == item.mesh_com   # noqa: E731
    said = "; ".join(f"{_kind(e['collision'])}{' with the mesh centre of mass' if moved(e) else ''} "
                     f"tips {s.tilt:.1f} deg" for s, e in tries)
    if best.tilt > MAX_TILT_DEGREES:
        raise WorkbookError(f"{item.name} does not stand however the import sets it up ({said}); write its "
                            f"catalogue entry by hand with a collision box under its centre of mass, e.g. "
                            f"collision: {{box: {{size: [x, y, z]}}}} and centre_of_mass: [0, 0, z]",
                            file=item.report["source"], field="collision")
    item.entry.clear()
    item.entry.update(entry)
    item.report["centre_of_mass"] = entry.get("centre_of_mass")
    item.adjust(f"kept {_describe(item)}, which tilted least ({best.tilt:.1f} deg, within the "
                f"{MAX_TILT_DEGREES:g} allowed): {said}")
    settled[item.name] = best
