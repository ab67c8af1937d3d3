"""The paper's equal-area partition of the city: rows x cols cells over a bounding box.

Regions are numbered row-major from the south-west corner: region ``j = row * cols + col``,
row 0 being the southernmost (smallest y) row and col 0 the westernmost (smallest x) column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridPartition:
    xmin: float
    ymin: float
    xmax: float
    ymax: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"rows and cols must be >= 1 (got {self.rows}x{self.cols})")
        if not (self.xmax > self.xmin and self.ymax > self.ymin):
            raise ValueError("the bounding box must have positive width and height")

    @property
    def n(self) -> int:
        return self.rows * self.cols

    def region_of(self, xy: np.ndarray) -> np.ndarray:
        """Region index of each point of an (m, 2) array; points outside are clipped inwards."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.xmin) / (self.xmax - self.xmin) * self.cols)
        row = np.floor((xy[:, 1] - self.ymin) / (self.ymax - self.ymin) * self.rows)
        col = np.clip(col, 0, self.cols - 1).astype(np.int64)
        row = np.clip(row, 0, self.rows - 1).astype(np.int64)
        return row * self.cols + col

    def centres(self) -> np.ndarray:
        """(n, 2) array of cell centres in region order."""
        width = (self.xmax - self.xmin) / self.cols
        height = (self.ymax - self.ymin) / self.rows
        j = np.arange(self.n)
        return np.column_stack(
            [self.xmin + (j % self.cols + 0.5) * width, self.ymin + (j // self.cols + 0.5) * height]
        )
