"""ASCII layouts of planar mazes (seed A.3 §4.1, Fig. 5/6) and their true task graphs.

A layout file is a rectangular grid, one character a cell, first line at the top (+y up)::

    #  wall            .  corridor
    S  start           G  goal
    K  key cell        L  gate cell: locked until the key cell was visited

Corridors are one cell wide and the grid is enclosed by walls. Cell ``(row, col)`` (0-based,
row 0 the first line) has its centre at ``origin + ((col + ½) c, (rows − row − ½) c)`` for
cell size ``c`` (m).

The *true graph* is what graph discovery (seed A.3 §3.3) should find: a node wherever the
robot following the corridor with a probing force must stop or decide —

* a **junction** (three or more open neighbours): the passes with opposite probing wrenches
  diverge there (decision node, degree 2);
* a **dead end** (one open neighbour): the motion can only turn back (degree 0);
* a **corner** (two open neighbours, not opposite): the motion must change direction; the pass
  whose probing force points away from the turn stalls there (degree 1);
* the **start**, the **goal** and the **key** cell wherever they are.

A straight corridor cell is never a node, so each true edge is a straight corridor. The gate is
a corridor cell next to a node: while locked it only removes that node's direction into the
corridor, so the locked and unlocked variants have the same nodes (seed A.3 §4.1: "to unlock it,
the robot must first visit state four").

Errors are one-line :class:`~tactile_skills.errors.ConfigError` messages naming the file, the
line and the column.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import networkx as nx
import numpy as np

from tactile_skills.config import read_text
from tactile_skills.errors import ConfigError
from tactile_skills.geometry.rotations import FloatArray

#: A cell ``(row, column)``, 0-based, row 0 the first line of the file.
Cell = tuple[int, int]

WALL, CORRIDOR, START, GOAL, KEY, GATE = "#", ".", "S", "G", "K", "L"
_OPEN = frozenset(CORRIDOR + START + GOAL + KEY + GATE)
_STEPS: tuple[Cell, ...] = ((-1, 0), (0, 1), (1, 0), (0, -1))


class MazeNode(enum.Enum):
    """Why a cell is a node of the true graph (see the module docstring)."""

    START = "start"
    GOAL = "goal"
    KEY = "key"
    JUNCTION = "junction"
    DEAD_END = "dead_end"
    CORNER = "corner"


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle (m) in the maze plane."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    @property
    def center(self) -> FloatArray:
        return np.array([(self.x_min + self.x_max) / 2.0, (self.y_min + self.y_max) / 2.0])

    @property
    def half_size(self) -> FloatArray:
        return np.array([(self.x_max - self.x_min) / 2.0, (self.y_max - self.y_min) / 2.0])


@dataclass(frozen=True)
class MazeLayout:
    """A validated maze layout; build one with :meth:`parse` or :meth:`load`.

    Attributes:
        rows: the grid, one string a row, all of equal width.
        cell_size: edge length of a cell (m).
        origin: position (m) of the grid's lower-left corner in the maze plane.
        source: where the layout came from (used in messages).
        start, goal: the ``S`` and ``G`` cells.
        key, gate: the ``K`` and ``L`` cells, or None in a maze without a lock.
    """

    rows: tuple[str, ...]
    cell_size: float
    origin: tuple[float, float]
    source: str
    start: Cell
    goal: Cell
    key: Cell | None
    gate: Cell | None

    @classmethod
    def load(cls, path: str | Path, cell_size: float = 0.05,
             origin: tuple[float, float] = (0.0, 0.0)) -> MazeLayout:
        """Read and validate a layout file."""
        p = Path(path)
        return cls.parse(read_text(p, "a maze layout (.txt)"), cell_size, str(p), origin)

    @classmethod
    def parse(cls, text: str, cell_size: float = 0.05, source: str = "<string>",
              origin: tuple[float, float] = (0.0, 0.0)) -> MazeLayout:
        """Validate ``text`` (the file's content) and return the layout."""
        if not cell_size > 0.0:
            raise ConfigError(f"{source}: cell_size must be positive (m), got {cell_size}")
        lines = [line.rstrip() for line in text.splitlines()]
        numbered = [(i + 1, line) for i, line in enumerate(lines)]
        while numbered and not numbered[0][1]:
            numbered.pop(0)
        while numbered and not numbered[-1][1]:
            numbered.pop()
        if not numbered:
            raise ConfigError(f"{source}: line 1, column 1: the maze layout is empty")
        grid = _Grid(source, [n for n, _ in numbered], [row for _, row in numbered])
        grid.check_characters()
        starts, goals = grid.find(START), grid.find(GOAL)
        keys, gates = grid.find(KEY), grid.find(GATE)
        for symbol, found in ((START, starts), (GOAL, goals), (KEY, keys), (GATE, gates)):
            if len(found) > 1:
                grid.fail(found[1], f"a second '{symbol}' cell; a maze has at most one")
        if not starts:
            grid.fail(None, "no start cell 'S'")
        if not goals:
            grid.fail(None, "no goal cell 'G'")
        if gates and not keys:
            grid.fail(gates[0], "gate 'L' without a key cell 'K' that unlocks it")
        if keys and not gates:
            grid.fail(keys[0], "key 'K' without a gate cell 'L' to unlock")
        grid.check_topology(starts[0], goals[0], keys[0] if keys else None,
                            gates[0] if gates else None)
        return cls(tuple(grid.rows), float(cell_size), (float(origin[0]), float(origin[1])),
                   source, starts[0], goals[0], keys[0] if keys else None,
                   gates[0] if gates else None)

    # -- geometry -------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, columns)`` of the grid."""
        return len(self.rows), len(self.rows[0])

    @property
    def size(self) -> tuple[float, float]:
        """Width and height of the grid (m)."""
        n_rows, n_cols = self.shape
        return n_cols * self.cell_size, n_rows * self.cell_size

    def is_open(self, cell: Cell) -> bool:
        r, c = cell
        n_rows, n_cols = self.shape
        return 0 <= r < n_rows and 0 <= c < n_cols and self.rows[r][c] in _OPEN

    def open_cells(self) -> list[Cell]:
        n_rows, n_cols = self.shape
        return [(r, c) for r in range(n_rows) for c in range(n_cols) if self.is_open((r, c))]

    def neighbours(self, cell: Cell) -> list[Cell]:
        """Open cells next to ``cell`` (up, right, down, left order)."""
        return [(cell[0] + dr, cell[1] + dc) for dr, dc in _STEPS
                if self.is_open((cell[0] + dr, cell[1] + dc))]

    def center(self, cell: Cell) -> FloatArray:
        """Centre (m) of ``cell`` in the maze plane, ``(2,)``."""
        n_rows = self.shape[0]
        return np.array([self.origin[0] + (cell[1] + 0.5) * self.cell_size,
                         self.origin[1] + (n_rows - cell[0] - 0.5) * self.cell_size])

    @property
    def start_xy(self) -> FloatArray:
        return self.center(self.start)

    @property
    def goal_xy(self) -> FloatArray:
        return self.center(self.goal)

    @property
    def key_xy(self) -> FloatArray | None:
        return None if self.key is None else self.center(self.key)

    @property
    def gate_xy(self) -> FloatArray | None:
        return None if self.gate is None else self.center(self.gate)

    def wall_rectangles(self) -> tuple[Rect, ...]:
        """The wall cells as few rectangles (m): row runs, merged with equal runs below."""
        n_rows, n_cols = self.shape
        runs: dict[tuple[int, int], int] = {}
        merged: list[list[int]] = []
        for r in range(n_rows):
            c = 0
            while c < n_cols:
                if self.rows[r][c] != WALL:
                    c += 1
                    continue
                c0 = c
                while c < n_cols and self.rows[r][c] == WALL:
                    c += 1
                above = runs.pop((c0, c), None)
                if above is not None and merged[above][3] == r - 1:
                    merged[above][3] = r
                    runs[(c0, c)] = above
                else:
                    runs[(c0, c)] = len(merged)
                    merged.append([c0, c, r, r])
        s, (x0, y0) = self.cell_size, self.origin
        return tuple(Rect(x0 + c0 * s, y0 + (n_rows - r1 - 1) * s, x0 + c1 * s, y0 + (n_rows - r0) * s)
                     for c0, c1, r0, r1 in merged)

    # -- the true graph -------------------------------------------------------------------

    def node_kind(self, cell: Cell) -> MazeNode | None:
        """Why ``cell`` is a node of the true graph, or None for a straight corridor cell."""
        special = {self.start: MazeNode.START, self.goal: MazeNode.GOAL}
        if self.key is not None:
            special[self.key] = MazeNode.KEY
        if cell in special:
            return special[cell]
        return _shape_kind(self.neighbours(cell), cell)

    def true_graph(self) -> nx.Graph:
        """The graph discovery should find (see the module docstring).

        Nodes are cells with attributes ``kind`` (:class:`MazeNode`) and ``xy`` (m, ``(2,)``);
        edges are straight corridors with ``cells`` (from one node to the other), ``points``
        (their centres, m, ``(n, 2)``), ``length`` (m) and ``gated`` (the gate lies on it).
        """
        g = nx.Graph()
        nodes = [cell for cell in self.open_cells() if self.node_kind(cell) is not None]
        for cell in nodes:
            g.add_node(cell, kind=self.node_kind(cell), xy=self.center(cell))
        for cell in nodes:
            for nxt in self.neighbours(cell):
                cells = [cell, nxt]
                while self.node_kind(cells[-1]) is None:
                    cells.append(next(n for n in self.neighbours(cells[-1]) if n != cells[-2]))
                if not g.has_edge(cell, cells[-1]):
                    points = np.array([self.center(c) for c in cells])
                    g.add_edge(cell, cells[-1], cells=cells, points=points,
                               length=(len(cells) - 1) * self.cell_size,
                               gated=self.gate in cells)
        return g

    @property
    def nodes_true(self) -> int:
        """Number of nodes of :meth:`true_graph`."""
        return self.true_graph().number_of_nodes()


def _shape_kind(neighbours: list[Cell], cell: Cell) -> MazeNode | None:
    if len(neighbours) == 1:
        return MazeNode.DEAD_END
    if len(neighbours) >= 3:
        return MazeNode.JUNCTION
    (r0, c0), (r1, c1) = neighbours
    straight = r0 == r1 == cell[0] or c0 == c1 == cell[1]
    return None if straight else MazeNode.CORNER


class _Grid:
    """The checks of :meth:`MazeLayout.parse`, with file positions for the messages."""

    def __init__(self, source: str, line_numbers: list[int], rows: list[str]) -> None:
        self.source = source
        self.line_numbers = line_numbers
        self.rows = rows

    def fail(self, cell: Cell | None, message: str) -> NoReturn:
        line, col = (1, 1) if cell is None else (self.line_numbers[cell[0]], cell[1] + 1)
        raise ConfigError(f"{self.source}: line {line}, column {col}: {message}")

    def find(self, symbol: str) -> list[Cell]:
        return [(r, c) for r, row in enumerate(self.rows) for c, ch in enumerate(row) if ch == symbol]

    def is_open(self, cell: Cell) -> bool:
        r, c = cell
        return 0 <= r < len(self.rows) and 0 <= c < len(self.rows[r]) and self.rows[r][c] in _OPEN

    def check_characters(self) -> None:
        width = len(self.rows[0])
        for r, row in enumerate(self.rows):
            for c, ch in enumerate(row):
                if ch != WALL and ch not in _OPEN:
                    self.fail((r, c), f"unknown character {ch!r}; use one of '#.SGKL'")
            if len(row) != width:
                self.fail((r, min(len(row), width)),
                          f"row has {len(row)} cells but the first row has {width}; "
                          "the grid must be rectangular")
        n_rows = len(self.rows)
        for r, row in enumerate(self.rows):
            for c, ch in enumerate(row):
                if ch != WALL and (r in (0, n_rows - 1) or c in (0, width - 1)):
                    self.fail((r, c), f"{ch!r} on the border; the maze must be enclosed by '#'")
        for r in range(n_rows - 1):
            for c in range(width - 1):
                if all(self.is_open((r + dr, c + dc)) for dr in (0, 1) for dc in (0, 1)):
                    self.fail((r, c), "a 2x2 block of open cells; corridors must be one cell wide")

    def neighbours(self, cell: Cell) -> list[Cell]:
        return [(cell[0] + dr, cell[1] + dc) for dr, dc in _STEPS
                if self.is_open((cell[0] + dr, cell[1] + dc))]

    def reachable(self, start: Cell, blocked: Cell | None) -> set[Cell]:
        seen = {start}
        todo = deque([start])
        while todo:
            for n in self.neighbours(todo.popleft()):
                if n not in seen and n != blocked:
                    seen.add(n)
                    todo.append(n)
        return seen

    def check_topology(self, start: Cell, goal: Cell, key: Cell | None, gate: Cell | None) -> None:
        everywhere = self.reachable(start, None)
        if goal not in everywhere:
            self.fail(goal, "the goal 'G' cannot be reached from the start 'S', even with the key")
        for r, row in enumerate(self.rows):
            for c, _ in enumerate(row):
                if self.is_open((r, c)) and (r, c) not in everywhere:
                    self.fail((r, c), "corridor cell not connected to the start 'S'")
        if key is None or gate is None:
            return
        if key not in self.reachable(start, gate):
            self.fail(key, "the key 'K' can only be reached through its own gate 'L'")
        if _shape_kind(self.neighbours(gate), gate) is not None:
            self.fail(gate, "the gate 'L' must be a straight corridor cell, not a junction, "
                      "corner or dead end")
        specials = {start, goal, key}
        if not any(n in specials or _shape_kind(self.neighbours(n), n) is not None
                   for n in self.neighbours(gate)):
            self.fail(gate, "the gate 'L' must be next to a node cell (junction, corner, dead end, "
                      "S, G or K) so that locking it only removes that node's direction")
