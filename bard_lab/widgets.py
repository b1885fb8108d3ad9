"""Interactive tools for the lab notebooks (ipywidgets).

- :class:`ThresholdTuner`: pick a recorded trace and move a slider for the opening detector's
  threshold; the plot (side reading, its step-to-step drop, the threshold line, detected
  against true openings) and the counts and scores (precision, recall, F1) follow the slider.
- :class:`LiveTuner`: the same idea on a running robot (simulated or serial): sliders for the
  detector threshold and the wall-following limits, applied while the robot drives.
- :class:`ReplayViewer`: a scrubbable replay of a recorded run (a mission, say): a slider (in
  seconds of the mission's time) and a play button move the robot along its path, with the
  event log up to that moment.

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

import bisect
import html
import io
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import ipywidgets as widgets
import numpy as np

from . import detect
from .errors import BardLabError, RobotClosedError

#: Distance (mm of travel) within which a detection counts as finding a true opening.
DEFAULT_TOLERANCE_MM = 40.0


def _figure(width_in: float, height_in: float, rows: int = 1) -> tuple[Any, Any]:
    # A plain Figure (not pyplot), so nothing is shown twice by the inline backend.
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in))
    axes = fig.subplots(rows, 1, sharex=True) if rows > 1 else fig.subplots()
    return fig, axes


def grid_slider(value: int, lo: int, hi: int, step: int, **options: Any) -> widgets.IntSlider:
    """An IntSlider whose steps pass through ``value``, within ``lo..hi``.

    The slider's keys (and drags) move by ``step`` from its ``min``; a value off that grid
    (275 on a 0, 10, 20, ... slider) could be shown but never returned to. So ``min`` is the
    lowest value ``>= lo`` on ``value``'s grid, and ``max`` the highest ``<= hi``.

    Example:
        >>> s = grid_slider(275, 0, 600, 10)
        >>> (s.min, s.value, s.max, s.step)
        (5, 275, 595, 10)
    """
    value, lo, hi, step = int(value), int(lo), int(hi), int(step)
    if step < 1:
        raise ValueError(f"a slider's step must be a whole number >= 1, got {step}")
    if not lo <= value <= hi:
        raise ValueError(f"value {value} is outside {lo}..{hi}")
    first = lo + (value - lo) % step
    last = first + (hi - first) // step * step
    return widgets.IntSlider(value=value, min=first, max=last, step=step, **options)


def _fig_png(fig: Any) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    return buffer.getvalue()


class ThresholdTuner(widgets.VBox):
    """The opening detector's threshold, tuned by hand on recorded runs.

    ``runs`` maps a name to a :class:`bard_lab.detect.LabelledRun` (side readings, distance
    travelled, true opening starts), e.g. from ``trace.labelled_run("right")``; see
    :meth:`from_traces`. ``detector`` is the function to try (default: the kit's
    :func:`bard_lab.detect.detect_openings`; a student's own works the same way). It is run
    afresh on each stretch between turns on the spot (``run.stretches``), as the scorer does.

    The slider moves in ``step`` counts through ``threshold`` (see :func:`grid_slider`), so
    its keys can always come back to the starting value.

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
        self.threshold = grid_slider(
            int(threshold), 0, int(max_threshold), int(step),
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
        # afresh on each stretch between turns on the spot, as the benchmark scores it
        self.detected = detect.detect_in_stretches(run.readings, self.threshold.value,
                                                   starts=run.stretches,
                                                   detector=self.detector)
        self.result = detect.match_openings(self.detected, run.truth, self.tolerance_mm,
                                            run.distance_mm)
        # the plot first, then the scores: a page that shows the new scores has the new plot
        self.image.value = _fig_png(self.figure())
        self.scores.value = self._scores_html()
        self.renders += 1

    def _scores_html(self) -> str:
        r, s = self.result, self.result.score
        cells = [
            ("detections", "detections", len(self.detected)),
            ("truth", "true openings", len(self.run.truth)),
            ("tp", "right", len(r.matches)),
            ("fp", "false alarms", len(r.false_positives)),
            ("missed", "missed", len(r.missed)),
            # "–" for a score that is undefined (no detections, no true openings)
            ("precision", "precision", detect.format_score(s.precision)),
            ("recall", "recall", detect.format_score(s.recall)),
            ("f1", "F1", detect.format_score(s.f1)),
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
        score = self.result.score
        top.set_title(f"threshold {self.threshold.value}: precision "
                      f"{detect.format_score(score.precision, 2)}, recall "
                      f"{detect.format_score(score.recall, 2)}, F1 "
                      f"{detect.format_score(score.f1, 2)}")
        top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        bottom.plot(x, drop, color="tab:purple", lw=1, label="drop since last sample")
        bottom.axhline(self.threshold.value, color="tab:red", ls="--", label="threshold")
        bottom.set_ylabel("counts")
        bottom.set_xlabel("distance travelled (mm)")
        bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        fig.tight_layout()
        return fig


class LiveTuner(widgets.VBox):
    """Tune the wall follower and the opening detector on a running robot.

    Sliders set the detector's ``opening_threshold_counts`` and the wall-following limits
    ``too_close_counts`` and ``too_far_counts`` (:class:`bard_lab.behaviors.WallFollowParams`).
    The robot goes round the office block one *place* (door or corner) at a time with
    :func:`bard_lab.behaviors.follow_block`; each stretch uses the sliders' values at its start,
    so a change takes effect from the next place on. "Next place" drives one stretch; the play
    button drives one stretch per tick until paused. The robot is stopped at the end of every
    stretch, so closing the page never leaves it driving.

    Works on any robot (simulator, virtual or real Khepera); on the simulator the status also
    shows what was really beside the robot and how often it touched a wall.

    If the robot is closed (a later cell ran ``robot.close()``), the status line says so and,
    when the tuner knows how to open it again, a "Reopen robot" button appears: it connects a
    new robot with the same settings (:meth:`reopen`) and starts the tuner's run afresh.
    ``reopen`` is that recipe, a function of no arguments returning a new robot; by default
    the one :func:`bard_lab.lesson.open_robot` recorded for ``robot``, if it opened it.

    Example::

        live = LiveTuner(robot, side="right")
        live.drive(places=3)        # the same as pressing "Next place" three times
        live                        # show it
    """

    def __init__(self, robot: Any, side: str = "right", params: Any = None, *,
                 stretch_s: float = 30.0, window: int = 400, width_in: float = 9.0,
                 reopen: Callable[[], Any] | None = None) -> None:
        from . import lesson
        from .behaviors import WallFollowParams

        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        if stretch_s <= 0:
            raise ValueError(f"stretch_s must be positive, got {stretch_s}")
        if reopen is not None and not callable(reopen):
            raise TypeError(f"reopen must be a function returning a new robot, got {reopen!r}")
        self.robot = robot
        self.reopener = reopen if reopen is not None else lesson.reopener(robot)
        self.side = side
        self.params = params if params is not None else WallFollowParams()
        self.stretch_s = float(stretch_s)
        self.window = int(window)
        self.width_in = width_in
        self._start_run()
        p = self.params
        # each slider's steps pass through its starting value (275 by default), so the keys
        # can always come back to it
        self.threshold = grid_slider(
            round(p.opening_threshold_counts), 20, 800, 10,
            description="opening", continuous_update=False)
        self.too_close = grid_slider(
            int(p.too_close_counts), 100, 1000, 10,
            description="too close", continuous_update=False)
        self.too_far = grid_slider(
            int(p.too_far_counts), 20, 900, 10,
            description="too far", continuous_update=False)
        self.next_button = widgets.Button(description="Next place", icon="step-forward")
        self.play = widgets.Play(interval=300, min=0, max=10**6, step=1, description="drive")
        # shown only while the robot is closed and the tuner knows how to open it again
        self.reopen_button = widgets.Button(description="Reopen robot", icon="plug",
                                            button_style="warning",
                                            layout=widgets.Layout(display="none"))
        self.reopen_button.add_class("bard-live-reopen")
        self.status = widgets.HTML()
        self.image = widgets.Image(format="png")
        self.image.add_class("bard-live-plot")
        self.next_button.on_click(self._next_clicked)
        self.reopen_button.on_click(lambda _: self.reopen())
        self.play.observe(self._tick, names="value")
        self.too_close.observe(self._limits_changed, names="value")
        self.too_far.observe(self._limits_changed, names="value")
        super().__init__([
            widgets.HBox([self.threshold, self.too_close, self.too_far]),
            widgets.HBox([self.next_button, self.play, self.reopen_button]), self.status,
            self.image])
        self.add_class("bard-live")
        self._redraw()

    def _start_run(self) -> None:
        """Forget the run so far (a new robot starts a new one)."""
        self.samples: list[Any] = []
        self.places: list[tuple[str, float]] = []  # (kind, odometer mm)
        self.detections: list[int] = []  # indices into samples
        self.contacts = 0
        self.stretches = 0
        self.odometer_mm = 0.0
        self.last_reason = ""
        self.problem = ""  # what stopped the last stretch, if it failed
        self._last_time_s = 0.0

    @property
    def robot_closed(self) -> bool:
        """True when the robot has been closed (``robot.close()``): it cannot drive."""
        return bool(getattr(self.robot, "closed", False))

    def reopen(self) -> Any:
        """Connect a new robot with the same settings as the closed one, and start afresh
        (the sliders keep their values). Returns the new robot.

        RuntimeError if the tuner has no recipe for it (the robot was not opened with
        :func:`bard_lab.lesson.open_robot` and no ``reopen`` was given).
        """
        if self.reopener is None:
            raise RuntimeError("this tuner does not know how the robot was opened: connect a "
                               "robot again and make a new LiveTuner")
        self.robot = self.reopener()
        self._start_run()
        self._redraw()
        return self.robot

    def _next_clicked(self, _button: Any) -> None:
        try:
            self.drive(1)
        except RobotClosedError:
            pass  # the status line says so, with the way out

    def _limits_changed(self, change: Any) -> None:
        # keep the band the right way round (too far below too close): the slider just moved
        # keeps its value and pushes the other one along (the ranges leave room for that)
        if self.too_far.value >= self.too_close.value:
            if change["owner"] is self.too_far:
                self.too_close.value = self.too_far.value + 10
            else:
                self.too_far.value = self.too_close.value - 10

    def current_params(self) -> Any:
        """The WallFollowParams the next stretch will use (the sliders' values)."""
        from dataclasses import replace

        return replace(self.params, opening_threshold_counts=float(self.threshold.value),
                       too_close_counts=int(self.too_close.value),
                       too_far_counts=int(self.too_far.value))

    def _tick(self, change: Any) -> None:
        try:
            self.drive(1)
        except RobotClosedError:
            self.play.playing = False  # the status line says so
        except Exception:
            self.play.playing = False
            raise

    def drive(self, places: int = 1) -> None:
        """Drive on round the block until ``places`` more doors/corners have been met.

        RobotClosedError (after the status line has said so) if the robot is closed.
        """
        from .behaviors import follow_block

        if isinstance(places, bool) or not isinstance(places, int) or places < 1:
            raise ValueError(f"places must be a whole number >= 1, got {places!r}")
        if self.robot_closed:
            self.play.playing = False
            self._redraw()
            raise RobotClosedError(f"the robot is closed ({self.robot!r}): "
                                   + self._closed_advice())
        truth = getattr(self.robot, "truth", None)

        def on_step(sample: Any) -> None:
            if truth is not None and truth().contact:
                self.contacts += 1

        for _ in range(places):
            first = len(self.samples)
            try:
                run = follow_block(self.robot, self.side, max_s=self.stretch_s, max_places=1,
                                   params=self.current_params(), on_step=on_step)
            except BardLabError as exc:  # stuck against a wall, link lost, ...: say so
                self.problem = f"{type(exc).__name__}: {exc}"
                self.play.playing = False
                break
            finally:
                if not self.robot_closed:
                    self.robot.stop()
            base = self.odometer_mm
            for sample in run.samples:
                self.samples.append(sample)
                if sample.opening:
                    self.detections.append(len(self.samples) - 1)
            for place in run.places:
                self.places.append((place.kind, base + place.at_mm))
            if len(self.samples) > first:
                self.odometer_mm = base + max(
                    (s.distance_mm for s in run.samples), default=0.0)
            self.stretches += 1
            self.last_reason = run.reason
            if run.reason == "lost":
                self.play.playing = False
                break
        self._redraw()

    def _closed_advice(self) -> str:
        if self.reopener is not None:
            return "press Reopen robot (or call .reopen()) to connect it again"
        return "connect a robot again and make a new LiveTuner"

    def _redraw(self) -> None:
        from .khepera import LEFT_SIDE, RIGHT_SIDE

        sensor = RIGHT_SIDE if self.side == "right" else LEFT_SIDE
        kinds = ", ".join(k for k, _ in self.places[-6:]) or "none yet"
        closed = self.robot_closed
        beside = ""
        if hasattr(self.robot, "truth") and not closed:
            t = self.robot.truth()
            beside = (f" &nbsp; really beside it: <span id='bard-live-beside'>"
                      f"{html.escape(getattr(t, self.side))}</span>; wall contacts: "
                      f"<span id='bard-live-contacts'>{self.contacts}</span> steps")
        trouble = (f"<br><b>stopped</b>: <span id='bard-live-problem'>"
                   f"{html.escape(self.problem)}</span>") if self.problem else ""
        if closed:
            trouble += (f"<br><b>the robot is closed</b> (a later cell ran robot.close()?): "
                        f"<span id='bard-live-closed'>{html.escape(self._closed_advice())}"
                        f"</span>")
        else:
            self._last_time_s = float(self.robot.time)
        self.reopen_button.layout.display = (
            "" if closed and self.reopener is not None else "none")
        self.next_button.disabled = closed
        self.status.value = (
            f"<div id='bard-live-status'>t = {self._last_time_s:.1f} s; stretches: "
            f"<span id='bard-live-stretches'>{self.stretches}</span>; places met: "
            f"<span id='bard-live-places'>{len(self.places)}</span> (last: {kinds}); "
            f"openings detected: <span id='bard-live-detections'>{len(self.detections)}"
            f"</span>{beside}{trouble}</div>")
        fig, ax = _figure(self.width_in, 3.2)
        recent = self.samples[-self.window:]
        offset = len(self.samples) - len(recent)
        if recent:
            xs = list(range(offset, len(self.samples)))
            ax.plot(xs, [s.proximity[sensor] for s in recent], lw=1, label="side reading")
            ax.axhline(self.too_close.value, color="tab:red", ls=":", label="too close")
            ax.axhline(self.too_far.value, color="tab:orange", ls=":", label="too far")
            hits = [i for i in self.detections if i >= offset]
            ax.plot(hits, [self.samples[i].proximity[sensor] for i in hits], "v",
                    color="black", ms=8, label="opening detected")
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        else:
            ax.text(0.5, 0.5, "press Next place (or play) to drive", ha="center",
                    va="center", transform=ax.transAxes)
        ax.set_xlabel("control step")
        ax.set_ylabel("counts")
        ax.set_ylim(-20, 1043)
        fig.tight_layout()
        self.image.value = _fig_png(fig)


def _round_step(at_least_s: float) -> float:
    """The smallest of 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, ... that is >= ``at_least_s``.

    Example:
        >>> _round_step(1.95), _round_step(0.01), _round_step(30)
        (2.0, 0.1, 50.0)
    """
    decade = 0.1
    while True:
        for m in (1, 2, 5):
            if m * decade >= at_least_s - 1e-12:
                return round(m * decade, 6)
        decade *= 10


class ReplayViewer(widgets.VBox):
    """A scrubbable replay of a mission: move the slider (or press play) to move the robot
    along its recorded path; the event log up to that moment is shown beside it.

    The slider ``time`` is in seconds of the mission's time (the events' clock, 0 at the
    start), in about ``frames`` steps, and its readout says so ("12.3 s"); the picture shows
    the last recorded position at or before that time (:attr:`sample`).

    ``log`` is a :class:`bard_lab.mission.MissionLog` with a trajectory (simulator runs), or
    anything with ``events``, ``trajectory_mm`` (``(t_s, x_mm, y_mm)`` triples) and ``world``.

    The two have different clocks: an event's ``t_s`` counts from the start of the mission,
    a trajectory point's from when the robot was connected (``robot.time``), so a robot that
    slept or drove before ``deliver()`` has trajectory times far ahead of the events'. The
    viewer puts the mission's start at the first trajectory point (``origin_s``, the first
    point's time less the first event's ``t_s``); pass ``t0_s`` (the ``robot.time`` at which
    the mission started) to set it yourself, e.g. for a trajectory of several missions.

    Example::

        log = bard_lab.deliver(robot, {102: 1, 104: 2}, 101, "cw")
        ReplayViewer(log)
    """

    def __init__(self, log: Any, *, frames: int = 120, width_in: float = 6.5,
                 t0_s: float | None = None) -> None:
        trajectory = list(getattr(log, "trajectory_mm", []) or [])
        if not trajectory:
            raise ValueError("this run has no trajectory to replay (only simulator runs "
                             "record one); print the event log instead: print(log)")
        events = list(getattr(log, "events", []) or [])
        self.mission_log = log
        self.trajectory = trajectory
        if t0_s is None:
            t0_s = trajectory[0][0] - (events[0].t_s if events else 0.0)
        elif isinstance(t0_s, bool) or not isinstance(t0_s, (int, float)):
            raise TypeError(f"t0_s must be a number of seconds, got {t0_s!r}")
        #: the trajectory time (robot clock) of the mission's t_s = 0
        self.origin_s = float(t0_s)
        self.width_in = width_in
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
            raise ValueError(f"frames must be a whole number >= 1, got {frames!r}")
        #: mission time (s) of each trajectory point, in order
        self.times_s = [float(p[0]) - self.origin_s for p in trajectory]
        first_s, span_s = self.times_s[0], self.times_s[-1] - self.times_s[0]
        # a round step (0.1, 0.2, 0.5, 1, 2, 5, 10 ... s) giving at most about `frames` steps,
        # and a whole number of them to the end
        step_s = _round_step(span_s / frames)
        steps = max(1, math.ceil(span_s / step_s - 1e-9))
        self.step_s = step_s
        self.time = widgets.FloatSlider(
            value=round(first_s + steps * step_s, 6), min=round(first_s, 6),
            max=round(first_s + steps * step_s, 6), step=step_s, description="time",
            readout=False, continuous_update=False, layout=widgets.Layout(width="460px"))
        self.readout = widgets.HTML()
        # the play button counts steps of the slider (Play takes whole numbers only)
        self.play = widgets.Play(value=steps, min=0, max=steps, step=1, interval=150,
                                 description="replay")
        self._syncing = False
        self.play.observe(self._played, names="value")
        self.image = widgets.Image(format="png")
        self.image.add_class("bard-replay-plot")
        self.events = widgets.HTML(layout=widgets.Layout(width="380px"))
        self.time.observe(self._moved, names="value")
        super().__init__([widgets.HBox([self.play, self.time, self.readout]),
                          widgets.HBox([self.image, self.events])])
        self.add_class("bard-replay")
        self.update()

    def _played(self, change: Any) -> None:
        if not self._syncing:
            self.time.value = round(self.time.min + change["new"] * self.step_s, 6)

    def _moved(self, change: Any) -> None:
        self._syncing = True
        try:
            self.play.value = round((change["new"] - self.time.min) / self.step_s)
        finally:
            self._syncing = False
        self.update()

    @property
    def sample(self) -> int:
        """The trajectory point shown: the last one at or before the slider's time."""
        return max(0, bisect.bisect_right(self.times_s, self.time.value + 1e-9) - 1)

    def mission_t_s(self, sample: int) -> float:
        """The mission time (the events' clock) of trajectory point ``sample``."""
        return self.trajectory[sample][0] - self.origin_s

    def shown_events(self) -> list[Any]:
        """The events in the log beside the plot: those before the next recorded position
        (so the first sample shows the start and the plan, and the last one every line,
        "done" included)."""
        i = self.sample
        if i >= len(self.trajectory) - 1:
            return list(self.mission_log.events)
        until_s = self.mission_t_s(i + 1)
        return [e for e in self.mission_log.events if e.t_s < until_s]

    def update(self) -> None:
        """Redraw for the slider's time."""
        from .plots import plot_world

        i = self.sample
        _, x, y = self.trajectory[i][:3]
        t_s = self.mission_t_s(i)
        self.readout.value = (f"<span id='bard-replay-time'>{self.time.value:.1f} s</span>"
                              f" of {self.time.max:.1f} s")
        xs = [p[1] for p in self.trajectory[: i + 1]]
        ys = [p[2] for p in self.trajectory[: i + 1]]
        done = self.shown_events()
        delivered = [e for e in done if e.kind == "deliver" and e.xy_mm is not None]
        fig, ax = _figure(self.width_in, self.width_in * 0.85)
        plot_world(self.mission_log.world, xs, ys, markers=[e.xy_mm[:2] for e in delivered],
                   title=f"t = {t_s:.1f} s: {len(delivered)} deliveries", robot=(x, y), ax=ax)
        fig.tight_layout()
        self.image.value = _fig_png(fig)
        lines = [html.escape(str(e)) for e in done[-14:]]
        # wrapped between words only (the notebook's CSS would break words anywhere)
        self.events.value = ("<pre id='bard-replay-log' style='font-size:11px;"
                             "white-space:pre-wrap;word-break:normal;overflow-wrap:normal;"
                             "overflow-x:auto'>" + "\n".join(lines) + "</pre>")
