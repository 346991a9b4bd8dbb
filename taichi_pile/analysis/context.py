"""PileContext: what the measures of one snapshot share (the pile and its surface), computed
once and handed to each measure instead of each measure finding the pile again."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..io.snapshot import Snapshot
from .envelope import Surface
from .pile import pile_mask
from .surface import surface


@dataclass
class PileContext:
    """One snapshot with its pile (`pile_mask`); the surface (default column width) is
    computed on first use."""

    snap: Snapshot
    pile: np.ndarray

    @classmethod
    def of(cls, snap: Snapshot) -> "PileContext":
        return cls(snap, pile_mask(snap))

    @cached_property
    def surface(self) -> Surface:
        return surface(self.snap, pile=self.pile)

    @property
    def mean_disc_area(self) -> float:
        """The mean area of the pile's discs (m^2): the unit of the void sizes."""
        if not self.pile.any():
            return math.nan
        return float(np.mean(np.pi * self.snap.radius[self.pile] ** 2))
