"""The report's figures drawn beside its fits, in a second process.

A report fits its laws one after the other, compares them, then draws the figures of the
best one: on two cores the figures (half of a warm report) need not wait. A
:class:`FigureStream` starts a drawing process with the report; each fit is handed to it
as it is ready, and it draws the figures of the fit leading so far (by PSIS-LOO, which the
comparison reads again, computed once) while the next law is fitted and the laws are
compared. When the comparison is done, the figures of its best law not drawn yet and the
comparison's own are drawn, and the report takes them. The figures are those the same
functions draw in one process: only where they are drawn moves.

A figure that fails is said and left out; a drawing process that dies leaves the rest to
the report's own process. With one core, or a law or observable defined outside the
package (a campaign's laws file, which the drawing process has not read), the figures are
drawn in the report's process after the comparison, as before (:class:`DrawnHere`).
"""

import dataclasses
import multiprocessing
import os
import queue
import sys
import time
import types

from .. import physics as ph
from ..base import interrupts

POLL = 0.2  # seconds between looks at the drawing process while waiting for it


def portable(fit):
    """The fit without its compiled model (rebuilt where needed, never drawn from)."""
    return dataclasses.replace(fit, problem=None, mode=None, transforms=None, sampler=None)


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def shipped(fits) -> bool:
    """Whether every law and observable of the fits is the package's own."""
    for f in fits:
        law = ph.laws.LAWS.get(f.spec.law)
        if law is None or law.origin != ph.laws.SHIPPED:
            return False
        if any(b not in ph.observables.SHIPPED for b in f.spec.observables):
            return False
    return True


class DrawnHere:
    """The figures drawn in the report's process, after the comparison."""

    def __init__(self, draw, say):
        self._draw, self._say = draw, say
        self.drawing_s = 0.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def fitted(self, name, fit, slugs):
        pass

    def finish(self, result, best, slugs) -> dict:
        self._say(f"drawing the figures of {best.spec.law} ...")
        t = time.perf_counter()
        out = {}
        for slug in slugs:
            interrupts.check()  # a Ctrl-C a drawing's callback swallowed stops the report
            out[slug] = self._draw(slug, result, best)
        interrupts.check()
        self.drawing_s = time.perf_counter() - t
        return out


class FigureStream(DrawnHere):
    """The figures drawn in a second process as the fits come (see the module's text).

    ``draw(slug, result, fit)`` draws one figure, in either process (a module's function,
    or a partial of one, that the drawing process is handed): (PNG, SVG or None), or a
    string saying why it could not be drawn. ``leads(fit)`` is a fit's standing before
    the comparison (higher leads).
    """

    def __init__(self, draw, say, leads):
        super().__init__(draw, say)
        ctx = multiprocessing.get_context("spawn")  # JAX's threads do not survive a fork
        self._inbox, self._outbox = ctx.Queue(), ctx.Queue()
        self._process = ctx.Process(
            target=_work,
            args=(self._inbox, self._outbox, draw),
            name="crater-infer-figures",
            daemon=True,
        )
        self._leads, self._lead = leads, None
        self._drawn: dict = {}  # (fit name, slug): the figure or why it failed
        self._started: set = set()  # (fit name, slug) being drawn, by either process
        self.beside: set = set()  # (fit name, slug) the drawing process drew
        self._busy = 0.0  # seconds the drawing process spent drawing, as it said
        self.here_s = 0.0  # seconds this process spent drawing
        self._said = False
        self._here = False  # drawn in the report's process after all
        self._lost = False  # the drawing process died

    def __enter__(self):
        # spawning runs the caller's main module again unless it is an ``-m`` package's
        # (a script without a ``__main__`` guard would fit its campaign twice): the
        # drawing process is given an empty one
        main = sys.modules["__main__"]
        sys.modules["__main__"] = types.ModuleType("__main__")
        try:
            self._process.start()
        finally:
            sys.modules["__main__"] = main
        return self

    def __exit__(self, *exc):
        if self._process.is_alive():
            try:
                self._inbox.put(("stop",))
                self._process.join(timeout=2)
            finally:
                if self._process.is_alive():
                    self._process.terminate()
                    self._process.join(timeout=2)
        for q in (self._inbox, self._outbox):
            q.cancel_join_thread()
            q.close()
        return False

    def fitted(self, name, fit, slugs):
        """Hand a fit to the drawing process; draw its figures if it leads."""
        if self._here or not shipped([fit]):  # the drawing process knows the package's alone
            self._here = True
            return
        standing = self._leads(fit)  # (its PSIS, kept with the fit, goes with it)
        self._inbox.put(("fit", name, portable(fit)))
        if self._lead is None or standing > self._lead[1]:
            self._lead = (name, standing)
            self._inbox.put(("draw", name, list(slugs)))
            if not self._said:
                self._say(f"figures: drawing those of {name} beside the fits ...")
                self._said = True

    def finish(self, result, best, slugs) -> dict:
        """The figures of ``best`` and the comparison, by slug: those the drawing process
        has not drawn yet are drawn by both processes, it from the first, this one from the
        last (each saying which it takes), until they meet."""
        if self._here:
            return super().finish(result, best, slugs)
        name = next((n for n, f in result.fits.items() if f is best), best.spec.law)
        if self._lead is None or self._lead[0] != name:
            self._say(f"figures: drawing those of {name} ...")
        self._inbox.put(("result", dataclasses.replace(result, fits={})))
        self._inbox.put(("draw", name, list(slugs)))
        self._take()
        while left := [s for s in slugs if (name, s) not in self._drawn]:
            interrupts.check()
            if not self._lost and not self._process.is_alive():  # it died: this one draws all
                self._lost = True
                self._take()
                self._say(
                    f"figures: the drawing process stopped (exit code "
                    f"{self._process.exitcode}); the figures left are drawn here ..."
                )
                self._started.clear()
                continue
            free = [s for s in left if (name, s) not in self._started]
            if free:
                slug = free[-1]
                self._started.add((name, slug))
                self._inbox.put(("skip", name, slug))
                t = time.perf_counter()
                self._drawn[name, slug] = self._draw(slug, result, best)
                self.here_s += time.perf_counter() - t
                self._take()
            else:
                self._take(wait=POLL)
        self.drawing_s = self._busy + self.here_s
        return {s: self._drawn[name, s] for s in slugs}

    def _take(self, wait=None) -> None:
        """Take what the drawing process has said (waiting up to ``wait`` s for a word)."""
        while True:
            try:
                msg = self._outbox.get(timeout=wait) if wait else self._outbox.get_nowait()
            except queue.Empty:
                return
            wait = None
            kind, name, slug, *rest = msg
            if kind == "start":
                self._started.add((name, slug))
            elif (name, slug) not in self._drawn:
                self._drawn[name, slug] = rest[0]
                self._busy += rest[1]
                self.beside.add((name, slug))


_FITS: dict = {}
_RESULT: list = [None]


def _work(inbox, outbox, draw):  # the drawing process
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the report's process decides to stop
    import matplotlib

    matplotlib.use("Agg")

    todo: list = []
    done: set = set()  # drawn, or taken by the report's process
    while True:
        try:
            msg = inbox.get(block=not todo)
        except queue.Empty:
            msg = None
        if msg is not None:
            kind, *rest = msg
            if kind == "stop":
                return
            if kind == "fit":
                _FITS[rest[0]] = rest[1]
            elif kind == "result":
                _RESULT[0] = dataclasses.replace(rest[0], fits=dict(_FITS))
            elif kind == "skip":
                done.add(tuple(rest))
            else:  # draw: these, in place of the figures of an earlier leader
                todo = [(rest[0], slug) for slug in rest[1]]
            continue
        job = todo.pop(0)
        if job in done:
            continue
        done.add(job)
        outbox.put(("start", *job))
        t = time.perf_counter()
        figure = draw(job[1], _RESULT[0], _FITS[job[0]])  # or why it could not be drawn
        outbox.put(("drawn", *job, figure, time.perf_counter() - t))
