"""The cloud between two stages of the pipeline, and what the stages share.

Every stage of `perception.perceive` (see stages.py) receives a
`Neighbourhood` and returns a new one. It is the one place where what makes
the pipeline fast is kept:

* **copying less**: a crop only notes which points it keeps (`index`) and
  copies their positions (`points`); RANSAC reads those, and the points off
  the table are then copied once, all their attributes together
  (`select`). A stage that needs the whole cloud reads `cloud`, which makes
  the copy then;
* **neighbours found once**: the image neighbours of an organised cloud
  (organised.ImageNeighbours) are found by the first stage that needs them
  (the grid outlier filter, or grid clustering) and kept for the next ones:
  the clustering and the features' normals (features.GridNormals). After
  the outlier filter they have its rejects dropped;
* **clusters found before the voxel grid**: grid clustering's component of
  each raw point (`components`), which the voxel grid keeps apart, and the
  raw points the voxel grid's points stand for (`fine`), where the features'
  normals are estimated.

A stage that changes the points any other way (`with_cloud`) forgets the
neighbours and the components, which describe the old points.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from ..geometry import Cloud
from ._organised import ImageNeighbours, is_organised
from ._plane import PlaneResult

GRID_PAD = 2  # pixels of margin around the image grid: room for the features' normals 2 pixels away (their default)


@dataclass(frozen=True, eq=False)
class Neighbourhood:
    """The pipeline's state after a stage.

    source: a Cloud (world frame, metres); index: (M,) int, the points of
        `source` still in play (None: all of them), not yet copied.
    checked: False while NaN points may remain (a finite pass-through drops
        them; see stages.start).
    neighbours: organised.ImageNeighbours of the raw points (`fine`, or the
        cloud itself before the voxel grid), numbered as in
        `neighbours.cloud`, with the points no longer in play dropped; None
        until a stage finds them.
    components: (M,) int, grid clustering's component of each point (None:
        not clustered yet, or not on the image grid).
    fine: after the voxel grid, the cloud it down-sampled (each new point
        keeps the pixel of its cube's first raw point); None before.
    table: segmentation.PlaneResult, RANSAC's table (None before or without it).
    labels: (M,) int, each point's cluster 0..K-1 or -1 once clustered (None before).
    """

    source: Cloud
    index: np.ndarray | None = None
    checked: bool = True
    neighbours: ImageNeighbours | None = None
    components: np.ndarray | None = None
    fine: Cloud | None = None
    table: PlaneResult | None = None
    labels: np.ndarray | None = None

    @functools.cached_property
    def cloud(self) -> Cloud:
        """The points in play as a Cloud (copies them from `source` on first use, after a crop)."""
        return self.source if self.index is None else self.source.select(self.index)

    @functools.cached_property
    def points(self) -> np.ndarray:
        """(M, 3) metres, world frame: the positions only (what RANSAC and a crop read)."""
        if self.index is None or "cloud" in self.__dict__:
            return self.cloud.points
        return np.take(self.source.points, self.index, axis=0)

    def __len__(self) -> int:
        return len(self.source) if self.index is None else len(self.index)

    def count(self) -> int:
        """The points the last stage left: all of them, or once clustered, those in a cluster."""
        return len(self) if self.labels is None else int((self.labels >= 0).sum())

    def select(self, which) -> Cloud:
        """The points `which` (mask or indices into the M points) as a Cloud,
        every attribute copied from `source` once."""
        if self.index is None:
            return self.source.select(which)
        return self.source.select(self.index[which])

    def take(self, which: np.ndarray) -> "Neighbourhood":
        """Only the points `which` (M',) int indices of the M stay in play,
        not copied yet (a crop)."""
        index = which if self.index is None else self.index[which]
        return Neighbourhood(self.source, index, self.checked, table=self.table)

    def with_cloud(self, cloud: Cloud, **changes) -> "Neighbourhood":
        """`cloud` in play instead, the neighbours and components forgotten
        (they describe the old points), the table kept; `changes` set other fields."""
        return Neighbourhood(cloud, None, True, table=self.table).but(**changes)

    def but(self, **changes) -> "Neighbourhood":
        """A copy with `changes` (field name -> value)."""
        return replace(self, **changes) if changes else self

    @property
    def raw(self) -> Cloud:
        """The raw (not down-sampled) cloud the points in play stand for."""
        return self.fine if self.fine is not None else self.cloud

    def image_neighbours(self, pad: int = GRID_PAD) -> ImageNeighbours:
        """The image neighbours of `raw` (organised), looking at least `pad`
        pixels away: those found already, else found now."""
        if self.neighbours is not None:
            return self.neighbours.reaching(pad)
        return ImageNeighbours(self.raw, max(pad, GRID_PAD))

    def on_grid(self) -> bool:
        """True if the points in play are organised (one per pixel: before the voxel grid)."""
        return is_organised(self.cloud)


class NormalsStage(Protocol):
    """A stage the pipeline runs after the voxel grid for a later part of the
    package (the features' normals: features.GridNormals): `applies(work)`
    says whether it has anything to do, and calling it returns the new
    Neighbourhood."""

    def applies(self, work: Neighbourhood) -> bool: ...

    def __call__(self, work: Neighbourhood) -> Neighbourhood: ...
