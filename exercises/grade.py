"""Grade a submission, or a folder of many submissions, with the course graders.

Usage::

    python exercises/grade.py [TARGET] [--results FILE]        # one submission (default: exercises/)
    python exercises/grade.py --all DIR [--out OUT] [-j N]      # one sub-folder per student

``TARGET`` is ``student`` (the release in ``exercises/``), ``solutions`` or a folder holding the
``exNN_*.py`` files or ``exNN_*.ipynb`` notebooks (in any sub-folder). One submission: the
graders are copied to a fresh read-only folder and run there by pytest; each exercise of the
submission runs in its own sandboxed child process (``graders/_sandbox.py``). The previous
``results.json`` is removed first and the new one is written atomically; if the grading itself
falls over, a ``results.json`` with score 0 says so. The grading files are checksummed before
the run and put back if a submission changed them on disk.

``--all DIR`` grades every sub-folder of ``DIR`` as one student (its name is the folder's
name), ``-j`` at a time (default 2), each in a fresh grading process: it writes
``OUT/<student>/results.json`` and ``log.txt`` (the score table), ``OUT/gradebook.csv`` (one row per student, one column per
exercise) and prints one line per student and the total time. ``OUT`` defaults to
``DIR/_grades``. The exit status is 0 whatever the scores; 2 on bad arguments.
"""
import argparse
import base64
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
GRADING_FILES = ("conftest.py", "grade.py")


def _write_json(path, data):
    """Write ``data`` to ``path`` whole or not at all: a temporary file, then a rename.

    A write that fails (a full disk) leaves the old file and no temporary behind.
    (conftest.py has the same few lines: each file ships on its own in the autograder.)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(data, indent=2) + "\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def failure_results(message, elapsed=0.0):
    """A Gradescope results.json for a run that could not grade: zero points and the reason."""
    return {"score": 0.0, "execution_time": round(elapsed, 3),
            "output": f"The grading did not complete: {message}"[:2000],
            "visibility": "visible", "stdout_visibility": "visible", "tests": []}


def resolve_target(value):
    if value in (None, "", "student"):
        return HERE
    if value == "solutions":
        return HERE / "solutions"
    return Path(value).expanduser().resolve()


# --- integrity of the grading files ----------------------------------------------------------

def snapshot(root=HERE):
    """{relative path: bytes} of the grading machinery: conftest, grade.py, every grader file."""
    files = {name: (root / name).read_bytes() for name in GRADING_FILES if (root / name).is_file()}
    for path in sorted((root / "graders").rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            files[str(path.relative_to(root))] = path.read_bytes()
    return files


def restore(files, root=HERE):
    """Put back grading files a submission changed, deleted or added; return what was repaired."""
    repaired = []
    now = snapshot(root)
    for rel, data in files.items():
        if now.get(rel) != data:
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.restore")
            tmp.write_bytes(data)
            os.replace(tmp, path)
            repaired.append(rel)
    for rel in now.keys() - files.keys():
        (root / rel).unlink(missing_ok=True)
        repaired.append(rel)
    for cache in (root / "graders").rglob("__pycache__"):
        shutil.rmtree(cache, ignore_errors=True)
    return repaired


def read_only_copy(files, where):
    """Write the snapshot to ``where`` and make it read-only; return the folder."""
    where = Path(where)
    for rel, data in files.items():
        path = where / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    for path in sorted(where.rglob("*"), reverse=True):
        path.chmod(0o555 if path.is_dir() else 0o444)
    return where


def _make_writable(folder):
    for path in Path(folder).rglob("*"):
        try:
            path.chmod(0o755 if path.is_dir() else 0o644)
        except OSError:
            pass


# --- one submission ------------------------------------------------------------------------------

def grade_one(target, results, extra_args=(), files=None):
    """Grade ``target`` into ``results``; return pytest's exit status (0/1 are scores).

    ``files`` is the snapshot of the grading files to run (default: read from disk now, before
    any submission has run in this process).
    """
    results = Path(results).resolve()
    results.unlink(missing_ok=True)
    start = time.monotonic()
    if not target.is_dir():
        _write_json(results, failure_results(f"{target} is not a folder"))
        print(f"error: --target {target} is not a folder", file=sys.stderr)
        return 2
    files = files if files is not None else snapshot()
    copy = Path(tempfile.mkdtemp(prefix="graders-"))
    status = 3
    sys.dont_write_bytecode = True
    try:
        read_only_copy(files, copy / "exercises")
        import pytest
        status = pytest.main([str(copy / "exercises"), "-q", "--tb=no", "-rN",
                              "-p", "no:cacheprovider", f"--rootdir={copy}",
                              f"--target={target}", f"--results={results}", *extra_args])
    except BaseException as exc:  # noqa: B036 - the run must end with a results file
        _write_json(results, failure_results(f"{type(exc).__name__}: {exc}", time.monotonic() - start))
        raise
    finally:
        repaired = restore(files)
        if repaired:
            print(f"warning: the grading files {', '.join(repaired)} were changed during the run "
                  "(by a submission?) and have been restored", file=sys.stderr)
        _make_writable(copy)
        shutil.rmtree(copy, ignore_errors=True)
        if not results.is_file():
            _write_json(results, failure_results(f"pytest ended with status {status} without a "
                                                 "score", time.monotonic() - start))
    return int(status)


# --- many submissions ----------------------------------------------------------------------------

def _exercise_totals(results):
    totals = {}
    for t in results.get("tests", []):
        name = t.get("tags", ["?"])[0]
        score, best = totals.get(name, (0.0, 0.0))
        totals[name] = (score + float(t["score"]), best + float(t["max_score"]))
    return totals


def class_references():
    """Reference results the graders compute without any submission, once for the whole class.

    Today: exercise 11's reference simulation (about 10-20 s), passed to every grading process in
    ``EXERCISES_EX11_REFERENCE``. Computed here, before any submission runs.
    """
    if os.environ.get("EXERCISES_EX11_REFERENCE"):
        return {}
    sys.path.insert(0, str(HERE / "graders"))
    try:
        import importlib.util
        spec = importlib.util.spec_from_file_location("_reference_ex11", HERE / "graders" / "test_ex11_motor_estimate.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        dv, dx, source = module.reference_gain()
    except Exception as exc:  # the graders will compute it themselves
        print(f"note: exercise 11's reference computed per student ({type(exc).__name__}: {exc})")
        return {}
    finally:
        sys.path.remove(str(HERE / "graders"))
    return {"EXERCISES_EX11_REFERENCE": f"{float(dv)!r},{float(dx)!r},{source}"}


def grade_all(folder, out, jobs=2, timeout=1800):
    """Grade each sub-folder of ``folder``; write results and the gradebook to ``out``.

    The grading files are read once, here, and handed to each grading process through its stdin,
    so that a submission that edits them on disk cannot change how the others are graded.
    """
    files = snapshot()
    payload = json.dumps({rel: base64.b64encode(data).decode() for rel, data in files.items()})
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", **class_references()}
    students = sorted(p for p in folder.iterdir()
                      if p.is_dir() and not p.name.startswith((".", "_")) and p.resolve() != out.resolve())
    if not students:
        print(f"error: {folder} has no sub-folders (one per student)", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    print(f"grading {len(students)} submissions in {folder}, {jobs} at a time")

    def one(student):
        results = out / student.name / "results.json"
        t0 = time.monotonic()
        try:
            proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), str(student),
                                   f"--results={results}", "--graders-from-stdin"], input=payload,
                                  capture_output=True, text=True, timeout=timeout, env=env)
            error = None if proc.returncode in (0, 1) else f"exit status {proc.returncode}: {proc.stderr[-300:]}"
            log = proc.stdout + proc.stderr
        except subprocess.TimeoutExpired:
            error = f"the grading process took longer than {timeout} s"
            log = error + "\n"
        results.parent.mkdir(parents=True, exist_ok=True)
        (results.parent / "log.txt").write_text(log)
        elapsed = time.monotonic() - t0
        try:
            data = json.loads(results.read_text())
        except (OSError, ValueError):
            data = failure_results(error or "no results.json", elapsed)
            _write_json(results, data)
        totals = _exercise_totals(data)
        score = sum(s for s, _ in totals.values())
        best = sum(b for _, b in totals.values())
        tests = data.get("tests", [])
        npass = sum(t["score"] == t["max_score"] for t in tests)
        line = (f"{student.name:<20} {score:>6g} / {best:<4g} points  {npass:>3}/{len(tests):<3} tests  "
                f"{elapsed:6.1f} s" + (f"  ({error})" if error else ""))
        print(line, flush=True)
        return student.name, totals, score, best, elapsed, error

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        rows = list(pool.map(one, students))
    exercises = sorted({name for _, totals, *_ in rows for name in totals})
    tmp = out / ".gradebook.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["student", *exercises, "total", "max", "seconds", "error"])
        for name, totals, score, best, elapsed, error in rows:
            writer.writerow([name, *(f"{totals.get(e, (0.0, 0.0))[0]:g}" for e in exercises),
                             f"{score:g}", f"{best:g}", f"{elapsed:.1f}", error or ""])
    os.replace(tmp, out / "gradebook.csv")
    total = time.monotonic() - start
    print(f"gradebook written to {out / 'gradebook.csv'}; {len(rows)} submissions graded in "
          f"{total:.1f} s")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target", nargs="?", default=None,
                        help="student (default), solutions, or a folder holding the exercise files")
    parser.add_argument("--results", default=None, help="where to write results.json "
                        "(default: results.json in the current folder)")
    parser.add_argument("--all", metavar="DIR", default=None, help="grade every sub-folder of DIR")
    parser.add_argument("--out", default=None, help="with --all: output folder (default DIR/_grades)")
    parser.add_argument("-j", "--jobs", type=int, default=2, help="with --all: submissions at a time")
    parser.add_argument("--graders-from-stdin", action="store_true", help=argparse.SUPPRESS)
    args, extra = parser.parse_known_args(argv)
    if args.jobs < 1:
        parser.error("-j/--jobs must be at least 1")
    if args.all:
        folder = Path(args.all).expanduser().resolve()
        if not folder.is_dir():
            parser.error(f"--all {args.all}: not a folder")
        out = Path(args.out).resolve() if args.out else folder / "_grades"
        return grade_all(folder, out, args.jobs)
    target = resolve_target(args.target or os.environ.get("EXERCISES_TARGET"))
    results = args.results or os.environ.get("EXERCISES_RESULTS") or "results.json"
    files = None
    if args.graders_from_stdin:  # from grade_all: the snapshot it took before any submission ran
        files = {rel: base64.b64decode(data) for rel, data in json.loads(sys.stdin.read()).items()}
    status = grade_one(target, results, extra, files)
    return 0 if status in (0, 1) else status


if __name__ == "__main__":
    sys.exit(main())
