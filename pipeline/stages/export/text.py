"""Numbers as text, formatted by numpy a whole array at a time: no Python formatting per vertex.

Each byte position of a line is one numpy row across all the lines (the sign, each digit, '.', each
separator), filled from three-digit tables; a place that a shorter number does not use holds a 0 byte. The
rows are transposed into lines and the 0 bytes taken out. A 50x50 frame's `v` lines take about 0.3 ms,
several times less than Python's own formatting of the same numbers."""
from __future__ import annotations

import numpy as np

PAD = 0  # a byte that no number or separator uses; dropped at the end
_TABLES = np.array([list(f"{i:03d}".encode()) for i in range(1000)], dtype=np.uint8).T.copy()  # (3, 1000)


def _digit_rows(values: np.ndarray, width: int, out: np.ndarray, pad_leading: bool) -> None:
    """Write the `width` digits of whole numbers held as float64 (exact below 2**53) into out's rows, most
    significant first; leading zeros become PAD unless kept (decimals keep theirs); a zero keeps one '0'."""
    rest = values
    for low in range(width - 1, -1, -3):  # the row of each group's last digit, from the right
        above = np.floor(rest / 1000.0)
        part = (rest - above * 1000.0).astype(np.intp)
        for k in range(3):
            row = low - 2 + k
            if row >= 0:
                out[row] = _TABLES[k][part]
        rest = above
    if pad_leading:
        for row in range(width - 1):
            out[row][values < 10.0 ** (width - 1 - row)] = PAD


def number_rows(values, decimals: int) -> np.ndarray:
    """(width, N) bytes of a column of numbers: [-]digits[.decimals], fixed decimals, rounded half to even."""
    v = np.asarray(values, dtype=np.float64)
    scale = 10.0 ** decimals
    scaled = np.rint(np.abs(v) * scale)
    whole = np.floor(scaled / scale)
    digits = max(1, len(str(int(whole.max())))) if len(v) else 1
    rows = np.empty((1 + digits + (1 + decimals if decimals else 0), len(v)), dtype=np.uint8)
    rows[0] = np.where((v < 0) & (scaled != 0), ord("-"), PAD)
    _digit_rows(whole, digits, rows[1:1 + digits], pad_leading=True)
    if decimals:
        rows[1 + digits] = ord(".")
        _digit_rows(scaled - whole * scale, decimals, rows[2 + digits:], pad_leading=False)
    return rows


def lines(prefix: str, columns: list, separator: str = " ", end: str = "\n") -> bytes:
    """One line per entry: prefix, the columns joined by separator, end. `columns` are number_rows() results,
    or strings put as they are."""
    count = next(c.shape[1] for c in columns if not isinstance(c, str))
    pieces = [prefix.encode()]
    for i, column in enumerate(columns):
        if i:
            pieces.append(separator.encode())
        pieces.append(column.encode() if isinstance(column, str) else column)
    pieces.append(end.encode())
    height = sum(len(p) if isinstance(p, bytes) else p.shape[0] for p in pieces)
    grid = np.empty((height, count), dtype=np.uint8)
    row = 0
    for piece in pieces:
        if isinstance(piece, bytes):
            grid[row:row + len(piece)] = np.frombuffer(piece, np.uint8)[:, None]
            row += len(piece)
        else:
            grid[row:row + piece.shape[0]] = piece
            row += piece.shape[0]
    flat = grid.T.ravel()
    return flat[flat != PAD].tobytes()


def vectors(prefix: str, a: np.ndarray, decimals: int) -> bytes:
    """`prefix x y z` lines of an (N, K) array."""
    return lines(prefix, [number_rows(a[:, k], decimals) for k in range(a.shape[1])])
