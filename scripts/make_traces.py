"""Regenerate every recorded trace in data/ and the figures table in data/README.md.

    python scripts/make_traces.py            # record them all again, rewrite the table
    python scripts/make_traces.py --check    # only recompute the table from the files; exit 1
                                             # if data/README.md does not match

Each trace is one ``bard-lab record`` command (listed in TRACES below and in data/README.md);
they all run in the simulator, seeded, so the same library versions give the same files.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "data"
README = DATA / "README.md"
BEGIN, END = "<!-- figures:begin -->", "<!-- figures:end -->"
LIST_BEGIN, LIST_END = "<!-- traces:begin -->", "<!-- traces:end -->"
#: A detection counts when it is within this distance of travel of a true opening's start.
TOLERANCE_MM = 40.0
#: Gaps (mm) at which the calibration table reports the front sensors' mean reading.
CALIBRATION_GAPS_MM = (5, 10, 15, 20, 25, 30, 40)


@dataclass(frozen=True)
class Spec:
    """One shipped trace: file name, the record options, and what it shows."""

    name: str
    args: str
    shows: str
    kind: str = "follow"  # "follow": scored for openings; "sweep": IR calibration; "still"

    @property
    def world(self) -> str:
        """The --world argument (a shipped name or a path relative to the repository)."""
        words = shlex.split(self.args)
        return words[words.index("--world") + 1]

    @property
    def command(self) -> str:
        return f"bard-lab record {self.args} --out data/{self.name}"


TRACES = (
    Spec("follow_right_bard.csv",
         "--robot sim --behavior follow-wall --side right --world bard --seed 0 --seconds 120",
         "Wall following clockwise round the office block of the default world (the block on "
         "the robot's right, sensor prox5), noise on, 120 simulated seconds: between two and "
         "three laps. Each door (101-104) and corner (A-D) shows as a sudden collapse of the "
         "right reading; between them the reading holds near the set-point."),
    Spec("follow_left_bard.csv",
         "--robot sim --behavior follow-wall --side left --world bard --seed 0 --seconds 120",
         "The same counter-clockwise (the block on the left, sensor prox0): the mirror image, "
         "the places met in the reverse order."),
    Spec("follow_right_bard_nonoise.csv",
         "--robot sim --behavior follow-wall --side right --world bard --seed 0 --seconds 60 "
         "--no-noise",
         "The clockwise run with noise off (perfect motors, exact sensors): a clean reference "
         "to hold against the noisy runs."),
    Spec("noise_still_lshape.csv",
         "--robot sim --behavior manual --side right --world lshape --seed 0 --seconds 10 "
         "--pose 685 570 0 --speed 0 0 --period 0.05 --ambient",
         "A noisy run: the robot stands still in the open area of the L-shaped world, every "
         "wall more than 150 mm away, so what its proximity and ambient sensors report is "
         "noise alone (ambient logged too, near the dark level of about 500). Its largest "
         "step-to-step drop (`max_drop`) is the least a detector threshold must exceed.",
         kind="still"),
    Spec("drift_bard.csv",
         "--robot sim --behavior manual --side right --world bard --seed 1 --seconds 7 "
         "--pose 827.5 620 270 --speed 5 5 --period 0.05",
         "Drift: both wheels commanded at 5 units (40 mm/s), no steering, along the block's "
         "east wall from corner A towards office 102's door (stopping short of it). The "
         "imperfect motors curve the robot slowly away from the wall, so the right reading "
         "slides down from saturation over seconds while the truth stays `wall`: every "
         "step's drop stays far below a door's."),
    Spec("find_wall_bard.csv",
         "--robot sim --behavior find-wall --side right --world bard --seed 2 --seconds 60 "
         "--pose 455 65 180",
         "The paper's search for a wall (turn right, move forward, until a wall is in view) "
         "from the middle of the south corridor, facing west; then wall following on the "
         "right for the rest of the minute. The search moves are logged one proximity read "
         "per step."),
    Spec("follow_right_bard8.csv",
         "--robot sim --behavior follow-wall --side right --world bard8 --seed 0 --seconds 120",
         "Another world: bard8, eight offices, so two doors on each side of the block."),
    Spec("follow_right_lshape.csv",
         "--robot sim --behavior follow-wall --side right --world lshape --seed 0 "
         "--seconds 120",
         "An L-shaped block: outside corners, and an inside corner (B) where a wall comes up "
         "ahead instead of ending. The wall follower reports every place in order. At an "
         "inside corner the side wall runs on to the wall ahead, so the side reading does not "
         "fall and the truth shows no opening there (`beside_right` stays `wall`): the front "
         "sensors find B, not the opening detector."),
    Spec("follow_left_tblock.csv",
         "--robot sim --behavior follow-wall --side left --world tblock --seed 0 "
         "--seconds 150",
         "A T-shaped block followed counter-clockwise (the block on the left, sensor prox0) "
         "for 150 s, two laps: two inside corners (C and F) each lap. At each the robot "
         "creeps up to the wall ahead and spins on the spot to the right; the left reading "
         "is lower after the spin "
         "(the new wall is a little further than the old one was), a fall that one detector "
         "fed across the spin would report. The scorer runs the detector afresh after each "
         "turn on the spot (`Trace.stretch_starts()`), so the figures count only falls "
         "within a stretch."),
    Spec("ir_sweep_front.csv",
         "--robot sim --behavior manual --side right --world data/worlds/calibration_wall.json "
         "--seed 0 --seconds 7 --pose 28.5 500 180 --speed -1 -1 --period 0.02",
         "IR calibration sweep: the robot faces a lone wall (data/worlds/calibration_wall.json) "
         "from 1 mm and backs away at 1 unit (8 mm/s) to about 57 mm; the front sensors "
         "(prox2, prox3) give reading against distance, the distance being the true gap "
         "between body and wall from the simulator's pose. Noise is on.", kind="sweep"),
)


def record_all(only: set[str] | None = None) -> None:
    """Run every record command (from the repository root, so the paths above hold)."""
    import os

    from bard_lab.cli import main

    here = os.getcwd()
    os.chdir(REPO)
    try:
        for spec in TRACES:
            if only and spec.name not in only:
                continue
            print(f"== {spec.command}", flush=True)
            argv = ["record", *shlex.split(spec.args), "--out", f"data/{spec.name}", "--quiet"]
            status = main(argv)
            if status != 0:
                raise SystemExit(f"recording {spec.name} failed (exit {status})")
    finally:
        os.chdir(here)


def _side(trace: Any) -> str:
    return str(trace.meta.get("side") or "right")


def figures(spec: Spec, trace: Any, threshold: float | None = None) -> dict[str, Any]:
    """The figures data/README.md reports for one trace (also recomputed by the tests).

    ``threshold``: the detector's threshold (counts); default: the behaviours' default."""
    from bard_lab import khepera
    from bard_lab.behaviors import WallFollowParams
    from bard_lab.traces import score_trace

    side = _side(trace)
    out: dict[str, Any] = {
        "file": spec.name,
        "samples": len(trace),
        "seconds": float(trace.t_s[-1] - trace.t_s[0]),
        "travel_mm": float(trace.travel_mm()[-1]),
        "contact": int(trace["contact"].sum()),
        "places": len((trace.end or {}).get("places", [])),
    }
    if threshold is None:
        threshold = float(WallFollowParams().opening_threshold_counts)
    # the door a run starts beside is left out: it is in view at sample 0, where no drop can
    # show it
    s = score_trace(trace, side, threshold, TOLERANCE_MM, skip_initial=True)
    drops = np.diff(trace.side_readings(side).astype(float))
    out.update(side=side, threshold=threshold, true=s["true"], detected=s["detected"],
               matched=s["matched"], precision=s["precision"], recall=s["recall"],
               f1=s["f1"], max_drop=float(-drops.min()) if len(drops) else 0.0)
    if spec.kind == "sweep":
        from bard_lab.sim import World

        world = World.load(str(REPO / spec.world))
        gap = np.array([world.clearance_mm(x, y) for x, y in zip(trace["x_mm"], trace["y_mm"],
                                                                  strict=True)])
        gap -= khepera.RADIUS_MM
        front = trace.proximity[:, 2:4].mean(axis=1)
        out["gap_min_mm"] = float(gap.min())
        out["gap_max_mm"] = float(gap.max())
        for g in CALIBRATION_GAPS_MM:
            near = np.abs(gap - g) <= 1.0
            out[f"front_at_{g}mm"] = float(front[near].mean()) if near.any() else math.nan
    return out


COLUMNS = (
    ("file", "{}"), ("samples", "{:d}"), ("seconds", "{:.1f}"), ("travel_mm", "{:.0f}"),
    ("contact", "{:d}"), ("places", "{:d}"), ("side", "{}"), ("threshold", "{:g}"),
    ("true", "{:d}"), ("detected", "{:d}"), ("matched", "{:d}"), ("precision", "{:.3f}"),
    ("recall", "{:.3f}"), ("f1", "{:.3f}"), ("max_drop", "{:.0f}"),
)


def table(rows: list[dict[str, Any]]) -> str:
    """The markdown tables of figures written into data/README.md."""
    names = [c for c, _ in COLUMNS]
    lines = ["| " + " | ".join(names) + " |", "|" + "---|" * len(names)]
    for r in rows:
        # an undefined score (None: no detections, no true openings) is shown as "–"
        lines.append("| " + " | ".join("–" if r[c] is None else fmt.format(r[c])
                                       for c, fmt in COLUMNS) + " |")
    sweeps = [r for r in rows if "gap_min_mm" in r]
    if sweeps:
        gcols = [f"front_at_{g}mm" for g in CALIBRATION_GAPS_MM]
        lines += ["", "IR calibration sweep: mean front reading ((prox2 + prox3) / 2) within "
                  "1 mm of each gap:", "",
                  "| file | gap_min_mm | gap_max_mm | " + " | ".join(gcols) + " |",
                  "|" + "---|" * (3 + len(gcols))]
        for r in sweeps:
            lines.append(f"| {r['file']} | {r['gap_min_mm']:.1f} | {r['gap_max_mm']:.1f} | "
                         + " | ".join(f"{r[c]:.0f}" for c in gcols) + " |")
    return "\n".join(lines)


def all_figures() -> list[dict[str, Any]]:
    from bard_lab.traces import load_trace

    return [figures(spec, load_trace(DATA / spec.name)) for spec in TRACES]


def listing() -> str:
    """The list of traces (file, exact command, what it shows) for data/README.md."""
    parts = []
    for spec in TRACES:
        parts.append(f"### `{spec.name}`\n\n{spec.shows}\n\n```sh\n{spec.command}\n```\n")
    return "\n".join(parts)


def _between(text: str, begin: str, end: str, body: str) -> str:
    if begin not in text or end not in text:
        raise SystemExit(f"{README} lacks the {begin} ... {end} markers")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{body}\n{end}{tail}"


def write_table(rows: list[dict[str, Any]]) -> bool:
    """Put the listing and the figures between their markers in data/README.md; True if the
    file changed."""
    text = README.read_text(encoding="utf-8")
    new = _between(text, LIST_BEGIN, LIST_END, listing())
    new = _between(new, BEGIN, END, table(rows))
    if new != text:
        README.write_text(new, encoding="utf-8")
        return True
    return False


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="do not record; exit 1 if data/README.md's table is out of date")
    parser.add_argument("--only", nargs="*", default=None, help="record only these files")
    args = parser.parse_args(argv)
    if args.check:
        text = README.read_text(encoding="utf-8")
        if table(all_figures()) not in text or listing() not in text:
            print("data/README.md's figures do not match the traces; run "
                  "python scripts/make_traces.py", file=sys.stderr)
            return 1
        print("data/README.md matches the traces")
        return 0
    record_all(set(args.only) if args.only else None)
    changed = write_table(all_figures())
    total = sum((DATA / s.name).stat().st_size for s in TRACES)
    print(f"{len(TRACES)} traces, {total / 1024:.0f} KiB in all; "
          f"data/README.md {'updated' if changed else 'unchanged'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
