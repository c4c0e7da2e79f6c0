"""Grading machinery for the course exercises: a pytest plugin loaded by ``pytest exercises``.

What it adds to pytest
----------------------
1. ``@pytest.mark.points(n)``: what a grader test is worth (every grader test must carry one).
2. A time limit on every test (pytest-timeout): a test without its own ``@pytest.mark.timeout``
   gets ``--exercise-timeout`` seconds (env ``EXERCISES_TIMEOUT``, default 20), so an endless loop
   costs that test only.
3. ``--target student|solutions|DIR`` (env ``EXERCISES_TARGET``, default ``student``): which
   exercise files the graders load (the student release in ``exercises/``, the solutions, or any
   folder holding ``exNN_*.py`` files).
4. At the end: a feedback list for the failed tests, a per-exercise score table and the total,
   and a Gradescope-compatible ``results.json`` at ``--results PATH`` (env ``EXERCISES_RESULTS``,
   default ``results.json`` in pytest's rootdir: the repository root, which git ignores).
"""
import json
import os
import sys
import time
from collections import OrderedDict
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
GRADERS = HERE / "graders"
sys.path.insert(0, str(GRADERS))

import _grading  # noqa: E402  (needs the path above)

DEFAULT_TIMEOUT = 20.0


def pytest_addoption(parser):
    if any("--target" in opt.names() for opt in parser.getgroup("exercises").options):
        return  # already added by another copy of this plugin
    group = parser.getgroup("exercises", "course exercise grading")
    group.addoption("--target", default=None,
                    help="exercise files to grade: student (default, exercises/), solutions, or a directory")
    group.addoption("--results", default=None,
                    help="where to write the Gradescope results.json (default: results.json in the rootdir)")
    group.addoption("--exercise-timeout", type=float, default=None,
                    help=f"seconds each grader test may take (default {DEFAULT_TIMEOUT:g})")


def pytest_configure(config):
    config.addinivalue_line("markers", "points(n): points a grader test is worth")
    if config.pluginmanager.has_plugin("exercise-scoreboard"):
        return  # a second copy of this plugin (e.g. a handout graded inside the repository)
    target = config.getoption("--target") or os.environ.get("EXERCISES_TARGET") or "student"
    path = _grading.set_target(target)
    if not path.is_dir():
        raise pytest.UsageError(f"--target {target}: {path} is not a directory")
    timeout = config.getoption("--exercise-timeout")
    if timeout is None:
        timeout = float(os.environ.get("EXERCISES_TIMEOUT", DEFAULT_TIMEOUT))
    results = config.getoption("--results") or os.environ.get("EXERCISES_RESULTS")
    results = Path(results) if results else Path(config.rootpath) / "results.json"
    config._scoreboard = Scoreboard(path, timeout, results)
    config.pluginmanager.register(config._scoreboard, "exercise-scoreboard")


def _is_grader(item):
    """A test in a ``graders/test_exNN_*.py`` file (of this folder or of a handout copy of it)."""
    path = Path(str(getattr(item, "path", "")))
    return path.parent.name == "graders" and path.name.startswith("test_ex")


class Scoreboard:
    """Collects points per test and reports them at the end of the run."""

    def __init__(self, target, timeout, results_path):
        self.target = target
        self.timeout = timeout
        self.results_path = results_path
        self.tests = OrderedDict()  # nodeid -> record
        self.start = time.time()

    # collection: points and time limits
    @pytest.hookimpl(trylast=True)
    def pytest_collection_modifyitems(self, config, items):
        for item in items:
            if not _is_grader(item):
                continue
            marker = item.get_closest_marker("points")
            if marker is None or not marker.args:
                raise pytest.UsageError(f"grader test {item.nodeid} has no @pytest.mark.points(n)")
            if item.get_closest_marker("timeout") is None:
                item.add_marker(pytest.mark.timeout(self.timeout))
            limit = item.get_closest_marker("timeout").args[0]
            doc = (getattr(item.function, "__doc__", None) or "").strip().splitlines()
            exercise_name = Path(str(item.path)).stem.removeprefix("test_")
            self.tests[item.nodeid] = {
                "exercise": exercise_name,
                "test": item.name,
                "description": doc[0] if doc else item.name,
                "max_score": float(marker.args[0]),
                "score": 0.0,
                "passed": None,
                "output": "not run",
                "timeout": float(limit),
            }

    # running: one record per test, failed if any phase failed
    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_makereport(self, item, call):
        outcome = yield
        report = outcome.get_result()
        record = self.tests.get(item.nodeid)
        if record is None:
            return
        if report.failed and call.excinfo is not None:
            report.feedback = _grading.feedback(call.excinfo, record["timeout"])
            if report.when != "call":
                report.feedback = f"(during {report.when}) " + report.feedback

    def pytest_runtest_logreport(self, report):
        record = self.tests.get(report.nodeid)
        if record is None:
            return
        if report.failed:
            record["passed"] = False
            record["output"] = getattr(report, "feedback", None) or "failed"
        elif report.skipped and record["passed"] is None:
            record["passed"] = False
            reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
            record["output"] = f"skipped: {reason}"
        elif report.when == "call" and report.passed and record["passed"] is None:
            record["passed"] = True
            record["output"] = "passed"
        record["score"] = record["max_score"] if record["passed"] else 0.0

    # the end: feedback, table, results.json (after pytest's own summary, so the table ends the output)
    @pytest.hookimpl(wrapper=True, tryfirst=True)
    def pytest_terminal_summary(self, terminalreporter, exitstatus, config):
        result = yield
        if self.tests:
            self.report(terminalreporter)
        return result

    def report(self, terminalreporter):
        tr = terminalreporter
        failed = [r for r in self.tests.values() if not r["passed"]]
        if failed:
            tr.write_sep("=", "feedback")
            for r in failed:
                tr.write_line(f"{r['exercise']}::{r['test']} (-{r['max_score']:g}): {r['output']}")
        tr.write_sep("=", f"exercise scores ({self._target_label()})")
        rows = self.per_exercise()
        width = max(len("exercise"), *(len(name) for name in rows))
        tr.write_line(f"{'exercise':<{width}}  {'tests':>7}  {'points':>11}")
        for name, (npass, ntests, score, max_score) in rows.items():
            tr.write_line(f"{name:<{width}}  {npass:>3}/{ntests:<3}  {score:>5g} / {max_score:<3g}")
        total = sum(r[2] for r in rows.values())
        max_total = sum(r[3] for r in rows.values())
        npass = sum(r[0] for r in rows.values())
        ntests = sum(r[1] for r in rows.values())
        tr.write_line("-" * (width + 24))
        tr.write_line(f"{'TOTAL':<{width}}  {npass:>3}/{ntests:<3}  {total:>5g} / {max_total:<3g}")
        path = self.write_results()
        tr.write_line(f"Gradescope results written to {path}")

    def _target_label(self):
        if self.target == _grading.EXERCISES:
            return "student release"
        if self.target == _grading.EXERCISES / "solutions":
            return "solutions"
        return str(self.target)

    def per_exercise(self):
        rows = OrderedDict()
        for r in sorted(self.tests.values(), key=lambda r: r["exercise"]):
            npass, ntests, score, max_score = rows.get(r["exercise"], (0, 0, 0.0, 0.0))
            rows[r["exercise"]] = (npass + bool(r["passed"]), ntests + 1,
                                   score + r["score"], max_score + r["max_score"])
        return rows

    def write_results(self):
        tests = []
        counters = {}
        for r in self.tests.values():
            counters[r["exercise"]] = number = counters.get(r["exercise"], 0) + 1
            tests.append({
                "name": f"{r['exercise']}: {r['description']}",
                "number": f"{r['exercise'][2:4].lstrip('0')}.{number}",
                "score": r["score"],
                "max_score": r["max_score"],
                "status": "passed" if r["passed"] else "failed",
                "output": r["output"],
                "tags": [r["exercise"], r["test"]],
                "visibility": "visible",
            })
        total = sum(t["score"] for t in tests)
        max_total = sum(t["max_score"] for t in tests)
        results = {
            "score": total,
            "execution_time": round(time.time() - self.start, 3),
            "output": f"{total:g} / {max_total:g} points",
            "visibility": "visible",
            "stdout_visibility": "visible",
            "tests": tests,
        }
        path = self.results_path
        path.parent.mkdir(parents=True, exist_ok=True)
        from scooter.atomic import write_text
        write_text(path, json.dumps(results, indent=2) + "\n")
        return path
