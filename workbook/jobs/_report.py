"""The main job's report as types: one record per request, the clusters it saw and the run's totals.

    report = run_scene(scene)                     # a RunReport
    report.placed_correctly, report.rows[0].failure.kind
    text = json.dumps(report.to_json(), indent=2)  # the report file's JSON
    RunReport.from_json(json.loads(text)) == report

`to_json()` gives the JSON of the command line's report (`run_report.json`,
`run --json`) key for key and value for value; a failure is written as its
text (see `failures.Failure`) and read back by matching that text against
the kinds' templates.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

from ..base import WorkbookError
from ..manipulation import Failure, FailureKind, PickResult

# Kinds whose text is fixed are matched whole; the others by their text around the detail, the longest
# template first, so that NO_GRASP (the detail alone) is the last resort.
_FIXED = {kind.value: kind for kind in FailureKind if "{detail}" not in kind.value}
_TEMPLATED = sorted((kind for kind in FailureKind if "{detail}" in kind.value), key=lambda k: -len(k.value))


def failure_from_text(text: str | None) -> Failure | None:
    """The Failure whose text (`str(failure)`) is `text`, or None for None:
    the inverse of the report's rendering for every failure the job makes."""
    if text is None:
        return None
    if text in _FIXED:
        return Failure(_FIXED[text])
    for kind in _TEMPLATED:
        before, after = kind.value.split("{detail}")
        if text.startswith(before) and text.endswith(after) and len(text) >= len(before) + len(after):
            return Failure(kind, text[len(before):len(text) - len(after)])
    raise WorkbookError(f"{text!r} is no failure's text", field="failure")   # only if no kind's text is its detail


def _text(failure: Failure | None) -> str | None:
    return None if failure is None else str(failure)


def _keys(data, cls, optional=()) -> dict:
    """`data` (a dict read from JSON), checked to hold every key of `cls`'s JSON and no other (but `optional`)."""
    if not isinstance(data, dict):
        raise WorkbookError(f"expected a mapping, got {type(data).__name__}", field=cls.__name__)
    missing = [k for k in cls.JSON_KEYS if k not in data]
    unknown = [k for k in data if k not in cls.JSON_KEYS and k not in optional]
    if missing:
        raise WorkbookError(f"missing from a {cls.__name__}", field=missing[0])
    if unknown:
        raise WorkbookError(f"not a key of a {cls.__name__}", field=str(unknown[0]))
    return data


@dataclass(frozen=True)
class PickRecord:
    """One request's outcome as the report gives it: the picker's result
    (see `picker.PickResult`), whether the cluster's label named the object
    under it (`label_correct`, None when not judged), what the pick did to
    its neighbours (`disturbed`, failures), whether it was put after the
    requests behind it for want of a free grasp (`deferred`), and, once the
    run has settled (see `judge.judge_run`), whether its object lies in the
    right box (`placed`) and why not (`failure`, with the failures before it
    in `history`)."""

    object: str
    arm: str
    label_correct: bool | None = None
    placed: bool = False
    attempts: int = 0
    seconds: float = 0.0
    grasp: str | None = None
    failure: Failure | None = None
    assisted: bool = False
    history: tuple[Failure, ...] = ()
    disturbed: tuple[Failure, ...] = ()
    deferred: bool = False

    JSON_KEYS = ("object", "arm", "label_correct", "placed", "attempts", "seconds", "grasp", "failure", "assisted",
                 "history", "disturbed", "deferred")

    @classmethod
    def of(cls, result: PickResult, disturbed=()) -> PickRecord:
        """The record of the picker's `result`, with the failures for its disturbed neighbours."""
        return cls(result.object, result.arm, None, result.placed, result.attempts, result.seconds, result.grasp,
                   result.failure, result.assisted, tuple(result.history), tuple(disturbed))

    def then(self, later: PickRecord, deferred: bool) -> PickRecord:
        """One request tried twice: this first try and the `later` one, as one
        record (the later one's outcome, both tries' attempts, seconds, history
        and disturbed neighbours)."""
        return replace(later, attempts=self.attempts + later.attempts,
                       seconds=round(self.seconds + later.seconds, 2), history=self.history + later.history,
                       disturbed=self.disturbed + later.disturbed, deferred=deferred)

    def to_json(self) -> dict:
        """The report's row: every field, the failures as their text."""
        return {"object": self.object, "arm": self.arm, "label_correct": self.label_correct, "placed": self.placed,
                "attempts": self.attempts, "seconds": self.seconds, "grasp": self.grasp,
                "failure": _text(self.failure), "assisted": self.assisted,
                "history": [str(f) for f in self.history], "disturbed": [str(f) for f in self.disturbed],
                "deferred": self.deferred}

    @classmethod
    def from_json(cls, data: dict) -> PickRecord:
        """The record of a report's row (see `to_json`)."""
        d = _keys(data, cls)
        return cls(d["object"], d["arm"], d["label_correct"], d["placed"], d["attempts"], d["seconds"], d["grasp"],
                   failure_from_text(d["failure"]), d["assisted"], tuple(map(failure_from_text, d["history"])),
                   tuple(map(failure_from_text, d["disturbed"])), d["deferred"])


@dataclass(frozen=True)
class SeenCluster:
    """One cluster of the job's view: the label recognition gave it, the true
    object under most of its points (None for none), the label's confidence (the SVM's margin, see learning.svm_margins)
    and the centroid (x, y, z) m, rounded to 4 places."""

    label: str
    object: str | None
    confidence: float
    centroid: tuple[float, float, float]

    JSON_KEYS = ("label", "object", "confidence", "centroid")

    @classmethod
    def of(cls, label, true_name, confidence, centroid) -> SeenCluster:
        return cls(str(label), true_name, round(float(confidence), 4), tuple(round(float(v), 4) for v in centroid))

    def to_json(self) -> dict:
        return {"label": self.label, "object": self.object, "confidence": self.confidence,
                "centroid": list(self.centroid)}

    @classmethod
    def from_json(cls, data: dict) -> SeenCluster:
        d = _keys(data, cls)
        return cls(d["label"], d["object"], d["confidence"], tuple(d["centroid"]))


@dataclass(frozen=True)
class RunReport:
    """The main job's report on one world (see `sorting.run_scene`): the
    clusters seen and what was recognised, the requests' file, one
    `PickRecord` per request in the pick list's order, the order they were
    carried out in (object names), the physics' checks once everything has
    settled (objects knocked off or left on a table, the settle steps, the
    robot's deepest penetration of a table or box, metres), whether the grasp
    assist was on, the seconds taken and the snapshot's file (None until
    `sorting.run_world` draws one). `requested` and `placed_correctly` are
    counted from the rows."""

    world: str
    test_scene_num: int
    clusters: tuple[SeenCluster, ...]
    looked_around: bool
    recognised: tuple[str, ...]
    distractors_labelled: tuple[str, ...]
    requests_file: str | None
    rows: tuple[PickRecord, ...]
    not_found: tuple[str, ...]
    order: tuple[str, ...]
    reordered: bool
    knocked_off: tuple[str, ...]
    on_tables: tuple[str, ...]
    settle_steps: int
    max_penetration_m: float
    assist: bool
    seconds: float
    snapshot: str | None = None

    JSON_KEYS = ("world", "test_scene_num", "clusters", "looked_around", "recognised", "distractors_labelled",
                 "requests_file", "rows", "not_found", "order", "reordered", "requested", "placed_correctly",
                 "knocked_off", "on_tables", "settle_steps", "max_penetration_m", "assist", "seconds")

    @property
    def requested(self) -> int:
        return len(self.rows)

    @property
    def placed_correctly(self) -> int:
        return sum(r.placed for r in self.rows)

    def to_json(self) -> dict:
        """The report as the command line writes it: JSON_KEYS in that order,
        then "snapshot" when there is one; tuples as lists."""
        out = {}
        for key in self.JSON_KEYS:
            value = getattr(self, key)
            if isinstance(value, tuple):
                value = [v.to_json() if hasattr(v, "to_json") else v for v in value]
            out[key] = value
        if self.snapshot is not None:
            out["snapshot"] = self.snapshot
        return out

    @classmethod
    def from_json(cls, data: dict) -> RunReport:
        """The report of `to_json`'s dict; refused (WorkbookError) when a key is
        missing or unknown, or its counts disagree with its rows."""
        d = _keys(data, cls, optional=("snapshot",))
        kept = {f.name: d.get(f.name) for f in fields(cls)}
        kept.update(clusters=tuple(map(SeenCluster.from_json, d["clusters"])),
                    rows=tuple(map(PickRecord.from_json, d["rows"])))
        for name in ("recognised", "distractors_labelled", "not_found", "order", "knocked_off", "on_tables"):
            kept[name] = tuple(d[name])
        report = cls(**kept)
        for name in ("requested", "placed_correctly"):
            if d[name] != getattr(report, name):
                raise WorkbookError(f"{d[name]!r}, but the rows count {getattr(report, name)}", field=name)
        return report


@dataclass(frozen=True)
class RunTotals:
    """A run's totals over its worlds: objects placed in the right box and
    requested, objects knocked off the table, the deepest penetration (m) and
    the seconds the whole run took (rounded to 0.1 s)."""

    placed_correctly: int
    requested: int
    knocked_off: int
    max_penetration_m: float
    seconds: float

    JSON_KEYS = ("placed_correctly", "requested", "knocked_off", "max_penetration_m", "seconds")

    @classmethod
    def of(cls, reports, seconds: float) -> RunTotals:
        """The totals of `reports` (RunReports) for a run of `seconds`."""
        return cls(sum(r.placed_correctly for r in reports), sum(r.requested for r in reports),
                   sum(len(r.knocked_off) for r in reports), max(r.max_penetration_m for r in reports),
                   round(seconds, 1))

    def to_json(self) -> dict:
        return {key: getattr(self, key) for key in self.JSON_KEYS}

    @classmethod
    def from_json(cls, data: dict) -> RunTotals:
        d = _keys(data, cls)
        return cls(**{key: d[key] for key in cls.JSON_KEYS})
