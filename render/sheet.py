"""Contact sheets: labelled tiles in a grid, like the write-up's side-by-side comparison tables."""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

LABEL_HEIGHT = 18
GAP = 4
SHEET_BACKGROUND = (24, 24, 24)


def _font():
    try:
        return ImageFont.load_default(size=12)
    except TypeError:  # Pillow before 10.1 has one fixed bitmap font
        return ImageFont.load_default()


def contact_sheet(tiles, labels, columns: int, max_tile_width: int = 320) -> Image.Image:
    """tiles: (H, W, 3) uint8 images of one size, placed row by row under their labels."""
    if not tiles:
        raise ValueError("a contact sheet needs at least one tile")
    h, w = tiles[0].shape[:2]
    scale = min(1.0, max_tile_width / w)
    tw, th = max(1, round(w * scale)), max(1, round(h * scale))
    columns = max(1, min(columns, len(tiles)))
    rows = -(-len(tiles) // columns)
    sheet = Image.new("RGB", (columns * tw + (columns + 1) * GAP, rows * (th + LABEL_HEIGHT) + (rows + 1) * GAP),
                      SHEET_BACKGROUND)
    draw, font = ImageDraw.Draw(sheet), _font()
    for i, (tile, label) in enumerate(zip(tiles, labels)):
        x = GAP + (i % columns) * (tw + GAP)
        y = GAP + (i // columns) * (th + LABEL_HEIGHT + GAP)
        image = Image.fromarray(np.asarray(tile, dtype=np.uint8))
        if scale < 1.0:
            image = image.resize((tw, th), Image.LANCZOS)
        sheet.paste(image, (x, y + LABEL_HEIGHT))
        draw.text((x + 2, y + 3), label, fill=(235, 235, 235), font=font)
    return sheet
