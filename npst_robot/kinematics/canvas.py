"""The painting canvas: a grid of square cells on a plane in the base frame.

A cell is ``(row, col)``; ``row`` 0 is the top row (as on the painting
screen), ``col`` 0 is on the robot's left as the robot faces the screen.
(The painting screen's input port wants ``(col, row)``: convert at that
edge.) The flat index ``row * cols + col`` is the grid env's cell index.

The centre of cell ``(r, c)`` is

    centre + (c - (cols - 1) / 2) * cell * col_direction
           + (r - (rows - 1) / 2) * cell * row_direction

and a point maps back to the nearest cell by projecting onto the two
directions, rounding and clamping into the grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from npst_robot.paths import config_dir
from npst_robot.schema import CanvasFile, load_toml, validate

Cell = tuple[int, int]


def default_canvas_config_path() -> Path:
    return config_dir() / "canvas.toml"


@dataclass(frozen=True)
class CanvasHit:
    """Where a measured point lands on the canvas."""

    cell: Cell
    """The nearest cell (clamped into the grid)."""
    distance_m: float
    """Distance from the point to that cell's centre (3-D)."""
    in_plane_outside_m: float
    """How far outside the canvas border the point lies in the plane (0 inside)."""
    off_plane_m: float
    """Signed distance from the canvas plane, along ``normal``."""
    on_canvas: bool
    """Inside the border and near the plane, both within the tolerance."""


@dataclass(frozen=True)
class Canvas:
    """Grid geometry. Build with :meth:`from_config` or directly."""

    rows: int = 16
    cols: int = 16
    cell_size_m: float = 0.02
    centre_m: tuple[float, float, float] = (0.40, -0.35, 0.20)
    row_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    col_direction: tuple[float, float, float] = (0.0, -1.0, 0.0)
    on_canvas_tolerance_m: float = 0.01
    ready_seed_rad: tuple[float, ...] = (0.0, 0.0, 0.0, -math.pi / 2, 0.0, 0.0)

    def __post_init__(self):
        if self.rows < 1 or self.cols < 1 or self.cell_size_m <= 0:
            raise ValueError("canvas needs at least one cell and a positive cell size")
        r = np.asarray(self.row_direction, dtype=float)
        c = np.asarray(self.col_direction, dtype=float)
        if abs(np.linalg.norm(r) - 1) > 1e-9 or abs(np.linalg.norm(c) - 1) > 1e-9 or abs(r @ c) > 1e-9:
            raise ValueError("row_direction and col_direction must be orthonormal")

    # -------------------------------------------------------------- loading

    @classmethod
    def from_dict(cls, doc: dict) -> "Canvas":
        seed = doc.get("ready_seed_deg")
        return cls(
            rows=int(doc.get("rows", 16)),
            cols=int(doc.get("cols", 16)),
            cell_size_m=float(doc["cell_size_m"]),
            centre_m=tuple(float(v) for v in doc["centre_m"]),
            row_direction=tuple(float(v) for v in doc["row_direction"]),
            col_direction=tuple(float(v) for v in doc["col_direction"]),
            on_canvas_tolerance_m=float(doc.get("on_canvas_tolerance_m", 0.01)),
            ready_seed_rad=(
                tuple(math.radians(float(v)) for v in seed) if seed is not None else cls.ready_seed_rad
            ),
        )

    @classmethod
    def from_config(cls, path: str | Path | None = None, **overrides) -> "Canvas":
        """Read ``config/canvas.toml`` (or ``path``); keyword overrides win."""
        path = Path(path) if path is not None else default_canvas_config_path()
        doc = load_toml(path, "canvas config")
        doc.update({k: v for k, v in overrides.items() if v is not None})
        validate(CanvasFile, doc, path)  # ConfigError naming the file and the key
        return cls.from_dict(doc)

    # ------------------------------------------------------------- geometry

    @property
    def centre(self) -> np.ndarray:
        return np.asarray(self.centre_m, dtype=float)

    @property
    def row_axis(self) -> np.ndarray:
        return np.asarray(self.row_direction, dtype=float)

    @property
    def col_axis(self) -> np.ndarray:
        return np.asarray(self.col_direction, dtype=float)

    @property
    def normal(self) -> np.ndarray:
        """Plane normal ``row_direction x col_direction``: toward the robot for the
        default layout (rows down, columns toward -y), so a positive
        ``off_plane_m`` means in front of the screen."""
        return np.cross(self.row_axis, self.col_axis)

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    @property
    def width_m(self) -> float:
        return self.cols * self.cell_size_m

    @property
    def height_m(self) -> float:
        return self.rows * self.cell_size_m

    def check_cell(self, cell: Sequence[int]) -> Cell:
        row, col = int(cell[0]), int(cell[1])
        if not (0 <= row < self.rows and 0 <= col < self.cols):
            raise ValueError(f"cell {(row, col)} is outside the {self.rows}x{self.cols} canvas")
        return row, col

    def cell_index(self, cell: Sequence[int]) -> int:
        row, col = self.check_cell(cell)
        return row * self.cols + col

    def cell_from_index(self, index: int) -> Cell:
        if not 0 <= index < self.n_cells:
            raise ValueError(f"cell index {index} outside 0..{self.n_cells - 1}")
        return divmod(int(index), self.cols)

    def cell_centre(self, cell: Sequence[int]) -> np.ndarray:
        """Centre of a cell in the base frame (m)."""
        row, col = self.check_cell(cell)
        u = (col - (self.cols - 1) / 2.0) * self.cell_size_m
        v = (row - (self.rows - 1) / 2.0) * self.cell_size_m
        return self.centre + u * self.col_axis + v * self.row_axis

    def nearest_cell(self, point_m) -> CanvasHit:
        """The cell nearest to a point (e.g. the measured TCP); off-canvas points clamp."""
        p = np.asarray(point_m, dtype=float).reshape(3)
        rel = p - self.centre
        u = float(rel @ self.col_axis) / self.cell_size_m + (self.cols - 1) / 2.0
        v = float(rel @ self.row_axis) / self.cell_size_m + (self.rows - 1) / 2.0
        col = min(max(int(math.floor(u + 0.5)), 0), self.cols - 1)
        row = min(max(int(math.floor(v + 0.5)), 0), self.rows - 1)
        # Distance outside the border, in the plane (cell units -> metres).
        du = max(-0.5 - u, 0.0, u - (self.cols - 0.5))
        dv = max(-0.5 - v, 0.0, v - (self.rows - 0.5))
        outside = math.hypot(du, dv) * self.cell_size_m
        off_plane = float(rel @ self.normal)
        tol = self.on_canvas_tolerance_m
        return CanvasHit(
            cell=(row, col),
            distance_m=float(np.linalg.norm(p - self.cell_centre((row, col)))),
            in_plane_outside_m=outside,
            off_plane_m=off_plane,
            on_canvas=outside <= tol and abs(off_plane) <= tol,
        )

    def bounds_m(self, margin_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box (lower, upper) around the cell centres, grown by ``margin_m``."""
        corners = np.array(
            [self.cell_centre(c) for c in ((0, 0), (0, self.cols - 1), (self.rows - 1, 0), (self.rows - 1, self.cols - 1))]
        )
        return corners.min(axis=0) - margin_m, corners.max(axis=0) + margin_m

    # ---------------------------------------------------------------- walks

    def raster(self) -> Iterator[Cell]:
        """Every cell, row by row from the top, columns left to right."""
        for r in range(self.rows):
            for c in range(self.cols):
                yield r, c

    def corners_and_centre(self) -> list[Cell]:
        r, c = self.rows - 1, self.cols - 1
        return [(0, 0), (0, c), (r, c), (r, 0), (self.rows // 2, self.cols // 2)]
