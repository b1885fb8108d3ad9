"""Interactive tools for the lab notebooks (ipywidgets).

- :class:`ThresholdTuner`: pick a recorded trace and move a slider for the opening detector's
  threshold; the plot (side reading, its step-to-step drop, the threshold line, detected
  against true openings) and the counts and scores (precision, recall, F1) follow the slider.
- :class:`LiveTuner`: the same idea on a running robot (simulated or serial): sliders for the
  detector threshold and the wall-following limits, applied while the robot drives.
- :class:`ReplayViewer`: a scrubbable replay of a recorded run (a mission, say): a slider and a
  play button move the robot along its path, with the event log up to that moment.

Each tool is a widget box: the last expression of a cell displays it. The counts and scores
are in an ``HTML`` widget with fixed element ids (``bard-tuner-detections``,
``bard-tuner-f1``, ...) so a browser test can read them back.

Example:
    >>> from bard_lab.detect import LabelledRun
    >>> run = LabelledRun([300, 290, 100, 300, 280, 30], [0, 5, 10, 15, 20, 25], [2, 5])
    >>> tuner = ThresholdTuner({"demo": run}, threshold=100, tolerance_mm=3)
    >>> tuner.result.score.f1
    1.0
    >>> tuner.threshold.value = 10; tuner.result.score.precision
    0.5
"""

from __future__ import annotations

import html
import io
from collections.abc import Mapping, Sequence
from typing import Any

import ipywidgets as widgets
import numpy as np

from . import detect

#: Distance (mm of travel) within which a detection counts as finding a true opening.
DEFAULT_TOLERANCE_MM = 40.0


def _figure(width_in: float, height_in: float, rows: int = 1) -> tuple[Any, Any]:
    # A plain Figure (not pyplot), so nothing is shown twice by the inline backend.
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    axes = fig.subplots(rows, 1, sharex=True) if rows > 1 else fig.subplots()
    return fig, axes


def _fig_png(fig: Any) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    return buffer.getvalue()


class ThresholdTuner(widgets.VBox):
    """The opening detector's threshold, tuned by hand on recorded runs.

    ``runs`` maps a name to a :class:`bard_lab.detect.LabelledRun` (side readings, distance
    travelled, true opening starts), e.g. from ``trace.labelled_run("right")``; see
    :meth:`from_traces`. ``detector`` is the function to try (default: the kit's
    :func:`bard_lab.detect.detect_openings`; a student's own works the same way).

    Attributes: ``threshold`` (IntSlider, counts), ``trace`` (Dropdown), ``scores`` (HTML),
    ``image`` (the plot), ``result`` (the last :class:`bard_lab.detect.MatchResult`),
    ``detected`` (indices), ``renders`` (how many times the plot was drawn).
    """

    def __init__(self, runs: Mapping[str, detect.LabelledRun], threshold: int = 150, *,
                 tolerance_mm: float = DEFAULT_TOLERANCE_MM, max_threshold: int = 600,
                 step: int = 10, detector: Any = None, width_in: float = 9.0) -> None:
        if not isinstance(runs, Mapping) or not runs:
            raise ValueError("ThresholdTuner needs a non-empty mapping name -> LabelledRun")
        for name, run in runs.items():
            if not isinstance(run, detect.LabelledRun):
                raise TypeError(f"run {name!r} must be a bard_lab.detect.LabelledRun, got "
                                f"{type(run).__name__}")
        if not 0 <= threshold <= max_threshold:
            raise ValueError(f"threshold {threshold} is outside 0..{max_threshold}")
        if tolerance_mm < 0:
            raise ValueError(f"tolerance_mm must be >= 0, got {tolerance_mm}")
        self.runs = dict(runs)
        self.tolerance_mm = float(tolerance_mm)
        self.detector = detector or detect.detect_openings
        self.width_in = width_in
        self.renders = 0
        self.trace = widgets.Dropdown(options=list(self.runs), description="trace")
        self.threshold = widgets.IntSlider(
            value=int(threshold), min=0, max=int(max_threshold), step=int(step),
            description="threshold", continuous_update=False,
            layout=widgets.Layout(width="420px"))
        self.scores = widgets.HTML()
        self.image = widgets.Image(format="png")
        self.image.add_class("bard-tuner-plot")
        super().__init__([widgets.HBox([self.trace, self.threshold]), self.scores, self.image])
        self.add_class("bard-tuner")
        self.threshold.observe(self._changed, names="value")
        self.trace.observe(self._changed, names="value")
        self.update()

    @classmethod
    def from_traces(cls, traces: Mapping[str, Any] | Sequence[Any], side: str | None = None,
                    **options: Any) -> ThresholdTuner:
        """A tuner over loaded simulator traces (:class:`bard_lab.traces.Trace`) or paths.

        ``side`` is the side sensor to tune ("left"/"right"); by default each trace's own
        ``side`` metadata, else "right".
        """
        from .traces import Trace, load_trace

        items = traces.items() if isinstance(traces, Mapping) else (
            (None, t) for t in traces)
        runs = {}
        for name, item in items:
            trace = item if isinstance(item, Trace) else load_trace(item)
            which = side or trace.meta.get("side") or "right"
            label = name or str(trace.meta.get("name") or trace.path or f"trace {len(runs)}")
            runs[label] = trace.labelled_run(which)
        return cls(runs, **options)

    # ---- state ---------------------------------------------------------------------------
    @property
    def run(self) -> detect.LabelledRun:
        """The run currently chosen."""
        return self.runs[self.trace.value]

    def _changed(self, change: Any) -> None:
        self.update()

    def update(self) -> None:
        """Run the detector at the slider's threshold; redraw the scores and the plot."""
        run = self.run
        self.detected = list(self.detector(list(run.readings), self.threshold.value))
        self.result = detect.match_openings(self.detected, run.truth, self.tolerance_mm,
                                            run.distance_mm)
        self.scores.value = self._scores_html()
        self.image.value = _fig_png(self.figure())
        self.renders += 1

    def _scores_html(self) -> str:
        r, s = self.result, self.result.score
        cells = [
            ("detections", "detections", len(self.detected)),
            ("truth", "true openings", len(self.run.truth)),
            ("tp", "right", len(r.matches)),
            ("fp", "false alarms", len(r.false_positives)),
            ("missed", "missed", len(r.missed)),
            ("precision", "precision", f"{s.precision:.3f}"),
            ("recall", "recall", f"{s.recall:.3f}"),
            ("f1", "F1", f"{s.f1:.3f}"),
        ]
        parts = " &nbsp; ".join(
            f"{label}: <b><span id='bard-tuner-{key}'>{html.escape(str(value))}</span></b>"
            for key, label, value in cells)
        return (f"<div id='bard-tuner-scores'>threshold <span id='bard-tuner-threshold'>"
                f"{self.threshold.value}</span> counts, "
                f"{html.escape(str(self.trace.value))}: {parts}</div>")

    def figure(self) -> Any:
        """The current plot: reading and openings above, the step-to-step drop below."""
        run = self.run
        x = np.asarray(run.distance_mm, dtype=float)
        y = np.asarray(run.readings, dtype=float)
        drop = np.concatenate([[0.0], y[:-1] - y[1:]]) if len(y) else y
        fig, (top, bottom) = _figure(self.width_in, 5.0, rows=2)
        top.plot(x, y, color="tab:blue", lw=1, label="side reading")
        for k, i in enumerate(run.truth):
            top.axvline(x[i], color="tab:green", lw=3, alpha=0.35,
                        label="true opening" if k == 0 else None)
        false_at = {float(d) for d in self.result.false_positives}
        right = [i for i in self.detected if float(x[i]) not in false_at]
        wrong = [i for i in self.detected if float(x[i]) in false_at]
        top.plot(x[right], y[right], "v", color="black", ms=9, ls="none", label="detected")
        top.plot(x[wrong], y[wrong], "v", color="tab:red", ms=9, ls="none",
                 label="false alarm")
        top.set_ylabel("counts")
        top.set_title(f"threshold {self.threshold.value}: precision "
                      f"{self.result.score.precision:.2f}, recall {self.result.score.recall:.2f},"
                      f" F1 {self.result.score.f1:.2f}")
        top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        bottom.plot(x, drop, color="tab:purple", lw=1, label="drop since last sample")
        bottom.axhline(self.threshold.value, color="tab:red", ls="--", label="threshold")
        bottom.set_ylabel("counts")
        bottom.set_xlabel("distance travelled (mm)")
        bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        fig.tight_layout()
        return fig
