"""Why a pick-and-place request failed, as data: a `FailureKind` and a detail.

    failure = Failure(FailureKind.NO_GRASP, "top: unreachable; side: approach in collision")
    failure.kind is FailureKind.NO_GRASP        # what the code and the tests look at
    str(failure)                                # the report's text: "top: unreachable; side: ..."

Code branches on the kind, never on the text; the text (the kind's template
filled with the detail) is what the run's report and its JSON show.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class FailureKind(Enum):
    """The ways a request can fail; each value is the report's text, `{detail}` filled in."""

    NOT_PERCEIVED = "could not perceive the table ({detail})"    # detail: the perception's error
    NO_CLUSTERS = "no clusters seen"
    MOVED = "object no longer where it was seen"                 # no cluster within reach of the pick pose
    NO_GRASP = "{detail}"                                        # detail: why each kind of grasp failed
    TOO_WIDE = "too wide to grasp"                               # wider than the open gripper every way
    NO_PATH_TO_OBJECT = "no path to above the object"
    CLOSED_ON_NOTHING = "closed on nothing"
    SLIPPED = "grasp slipped"
    NO_PATH_TO_BOX = "no path to the box"
    DROPPED = "dropped on the way"
    NOT_IN_BOX = "not in the box"                                # judged from the physics
    COUNTED_ELSEWHERE = "{detail} counted for another request"   # detail: the object's name
    KNOCKED_NEIGHBOUR = "knocked {detail} off the table"         # detail: the neighbours' names (judged from the physics)
    TOPPLED_NEIGHBOUR = "toppled {detail}"                       # detail: the neighbours' names (judged from the physics)

    @property
    def ends_request(self) -> bool:
        """Whether another attempt is pointless: nothing left to pick where the request says."""
        return self in (FailureKind.NO_CLUSTERS, FailureKind.MOVED)


@dataclass(frozen=True)
class Failure:
    """One failure: its `kind` and a `detail` string (empty when the kind says it all)."""

    kind: FailureKind
    detail: str = ""

    def __str__(self) -> str:
        return self.kind.value.format(detail=self.detail)
