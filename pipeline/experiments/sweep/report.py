"""What a sweep hands back: the measurements of each variant at the chosen frame, a CSV table and a
labelled comparison sheet (one tile per variant, its parameter values under it).

Sag: how far the lowest mass at the chosen frame is below the lowest mass at frame 0, in metres (for a
horizontal cloth, the drop below its starting plane). Centre drop: how far the cloth's mean height fell since frame 0
(the measure for a vertical cloth, whose lowest mass starts on the ground). Max strain and kinetic energy are the solver's own
figures for that frame (schemas.log stats); wall_s is the solver's time summed over the logged frames."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

from pipeline.experiments.sweep.spec import format_value, shown_frame
from pipeline.stages.outputs import SideOutput

MEASURES = ["outcome", "frame", "sim_time", "sag_m", "centre_drop_m", "max_strain", "kinetic_energy", "frames_logged",
            "wall_s", "cached", "log", "reason"]
WALL_COLUMNS = ("wall_s",)  # differ from run to run; everything else is reproducible
SHEET_BACKGROUND = (28, 28, 28)
TEXT, BAD = (235, 235, 235), (255, 110, 90)
GAP, LINE = 6, 16


def measure(log_path: Path, frame: int) -> dict:
    """The table's figures for one finished log; the figures are blank when the log stops before `frame`."""
    from schemas.log import open_log
    log = open_log(log_path)
    status = log.run.get("status", "complete" if log.finalised else "incomplete")
    wall = sum(s["wall_time"] for s in log.iter_stats())
    row = {"outcome": status, "reason": log.run.get("reason", ""), "frames_logged": log.frame_count,
           "wall_s": wall, "log": log_path.name, "frame": frame, "shown_frame": shown_frame(frame, log.frame_count)}
    if frame < log.frame_count:
        start, now, stats = log.frame(0), log.frame(frame), log.stats(frame)
        row.update(sim_time=now.sim_time,
                   sag_m=float(start.positions[:, 1].min()) - float(now.positions[:, 1].min()),
                   centre_drop_m=float(start.positions[:, 1].mean()) - float(now.positions[:, 1].mean()),
                   max_strain=stats["max_strain"], kinetic_energy=stats["kinetic_energy"])
    return row


def measure_or_fail(log_path: Path, frame: int) -> dict:
    """measure(), or the row of a variant whose log cannot be read: that is its failure, not the sweep's."""
    try:
        return measure(log_path, frame)
    except Exception as exc:
        return {"outcome": "failed", "reason": f"cannot read {log_path.name}: {exc}"}


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def write_csv(sweep, variants, path: Path) -> None:
    names = [a.name for a in sweep.axes]
    with SideOutput(path) as out:  # two sweeps sharing an output folder each write whole files
        with out.path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["variant", *names, *MEASURES])
            for v in variants:
                r = v.result
                writer.writerow([v.index, *(format_value(v.values[n]) for n in names),
                                 *(_cell(r.get(m)) for m in MEASURES)])
        out.commit()


def read_csv(path: Path, drop=WALL_COLUMNS) -> list:
    """Rows as dicts without the wall-time columns: what two runs of one sweep must agree on."""
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(f)]


# --- the sheet ---------------------------------------------------------------------------------------------

def _font(size: int):
    for name in ("DejaVuSans.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            continue
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow before 10.1
        return ImageFont.load_default()


def tile_caption(sweep, v) -> list:
    """Lines under a tile: the values, then the outcome (text, bad?)."""
    values = "  ".join(f"{a.name} {v.labels[a.name]}" for a in sweep.axes) or sweep.scene
    r = v.result
    outcome = r.get("outcome", "")
    if outcome == "complete":
        second = (f"sag {r['sag_m']:.3f} m  strain {r['max_strain']:.3f}  KE {r['kinetic_energy']:.3g} J"
                  if "sag_m" in r else "complete")
        return [(values, False), (second, False)] + ([(r["render_error"], True)] if r.get("render_error") else [])
    if outcome == "diverged":
        shown = r.get("shown_frame")
        first_bad = r.get("frames_logged", 0)
        return [(values, False), (f"DIVERGED at frame {first_bad}"
                                  + (f" (frame {shown} shown)" if shown is not None and shown != sweep.frame else ""),
                                  True)]
    reason = r.get("reason", "")
    if ".json: " in reason:  # a scene error names the scene file first: the sheet has room for the key only
        reason = reason.split(".json: ", 1)[1]
    return [(values, False), (f"{outcome.upper() or 'NOT RUN'}: {reason}", True)]


def _placeholder(size, text: str) -> Image.Image:
    image = Image.new("RGB", size, (60, 60, 60))
    draw = ImageDraw.Draw(image)
    draw.line([(0, 0), size], fill=(90, 90, 90), width=2)
    draw.line([(0, size[1]), (size[0], 0)], fill=(90, 90, 90), width=2)
    draw.text((size[0] // 2, size[1] // 2), text, fill=BAD, font=_font(18), anchor="mm")
    return image


def fit_text(draw, text: str, font, width: float) -> str:
    """Cut a caption to the tile's width, marking the cut."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "...", font=font) > width:
        text = text[:-1]
    return text + "..."


def sheet_columns(sweep, count: int) -> int:
    """The write-up's tables: the last axis across, the others down; a single axis wraps at four."""
    if len(sweep.axes) >= 2:
        return len(sweep.axes[-1].values)
    return max(1, min(count, 4))


def write_sheet(sweep, variants, tile_dir: Path, path: Path) -> None:
    width, height = (int(s) for s in sweep.size.lower().split("x"))
    scale = min(1.0, 480 / width)
    tw, th = max(1, round(width * scale)), max(1, round(height * scale))
    font, title_font = _font(12), _font(15)
    captions = [tile_caption(sweep, v) for v in variants]
    caption_height = LINE * max(len(c) for c in captions) + 4
    columns = sheet_columns(sweep, len(variants))
    rows = -(-len(variants) // columns)
    title_height = 26 + (LINE + 2 if sweep.description else 0)
    sheet = Image.new("RGB", (columns * tw + (columns + 1) * GAP,
                              title_height + rows * (th + caption_height) + (rows + 1) * GAP), SHEET_BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    varied = {k for a in sweep.axes for k in a.keys}
    named = sweep.name if sweep.name == str(sweep.scene) else f"{sweep.name}: {sweep.scene}"  # once, not twice
    title = f"{named}, frame {sweep.frame}" + \
        ("" if "render.shader" in varied else f", {sweep.shader} shader")
    draw.text((GAP, 6), fit_text(draw, title, title_font, sheet.width - 2 * GAP), fill=TEXT, font=title_font)
    if sweep.description:
        draw.text((GAP, 26), fit_text(draw, sweep.description, font, sheet.width - 2 * GAP), fill=TEXT, font=font)
    for i, (v, caption) in enumerate(zip(variants, captions)):
        x = GAP + (i % columns) * (tw + GAP)
        y = title_height + GAP + (i // columns) * (th + caption_height + GAP)
        tile_path = tile_dir / v.tile_name if v.tile_name else None
        if tile_path is not None and tile_path.exists():
            image = Image.open(tile_path).convert("RGB")
        else:
            image = _placeholder((width, height), v.result.get("outcome", "not run").upper())
        if image.size != (tw, th):
            image = image.resize((tw, th), Image.LANCZOS)
        sheet.paste(image, (x, y))
        if v.result.get("outcome") in ("diverged", "failed"):  # a red frame marks what did not finish
            draw.rectangle([x, y, x + tw - 1, y + th - 1], outline=BAD, width=3)
        for j, (text, bad) in enumerate(caption):
            draw.text((x + 2, y + th + 3 + j * LINE), fit_text(draw, text, font, tw - 4), fill=BAD if bad else TEXT,
                      font=font)
    path.parent.mkdir(parents=True, exist_ok=True)
    with SideOutput(path) as out:
        sheet.save(out.path, format="PNG")
        out.commit()
