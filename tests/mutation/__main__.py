"""``make mutation`` (``python -m tests.mutation``): the targeted mutants of
:mod:`tests.mutation.mutants`, one at a time, each against the tests meant to catch it.

The repository is never touched: the files git knows (tracked, and untracked but not
ignored) are copied to a temporary directory, and each mutant is written into that copy,
run with ``PYTHONPATH`` pointing at it, and undone there. An interrupted run (Ctrl-C,
SIGTERM) stops its tests and removes the copy; even ``kill -9`` leaves only the copy in the
temporary directory. The unmutated copy must pass every selected test first.

A mutant is *killed* when its tests fail (or do not finish within ``--timeout``), *survives*
when they pass. Prints one line per mutant and the kill rate; exits 0 when the rate reaches
``--target`` and every mutant applied, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tests.mutation.mutants import MUTANTS, Mutant

ROOT = Path(__file__).resolve().parents[2]
KILLED, SURVIVED, TIMEOUT = "killed", "survived", "timeout"


@dataclass(frozen=True)
class Outcome:
    mutant: Mutant
    verdict: str  # KILLED, SURVIVED or TIMEOUT (a kill)
    by: str  # the first failing test, or why
    seconds: float


def _sources(root: Path) -> list[Path]:
    """The files of the checkout: git's tracked and untracked-but-not-ignored ones."""
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            check=True,
            capture_output=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", ".venv", "results", "__pycache__", ".pytest_cache", ".mypy_cache", ".ruff_cache"}
        return [p.relative_to(root) for p in root.rglob("*") if p.is_file() and not skip & set(p.parts)]
    return [Path(p) for p in out.decode().split("\0") if p and (root / p).is_file()]


def copy_tree(root: Path, dest: Path) -> None:
    for rel in _sources(root):
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)


def _env(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(copy), *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONDONTWRITEBYTECODE"] = "1"  # a same-size mutant written within a second must not meet a stale .pyc
    env["MPLBACKEND"] = "Agg"
    return env


def _run(cmd: Sequence[str], copy: Path, timeout_s: float) -> tuple[int | None, str]:
    """(exit code or None on timeout, output); the whole process group goes on timeout or interrupt."""
    proc = subprocess.Popen(
        cmd,
        cwd=copy,
        env=_env(copy),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=timeout_s)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        return None, out
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise


def pytest_cmd(tests: Sequence[str], basetemp: Path) -> list[str]:
    basetemp.parent.mkdir(parents=True, exist_ok=True)  # pytest creates basetemp, not its parents
    return [
        sys.executable,
        "-m",
        "pytest",
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        "-rfE",
        f"--basetemp={basetemp}",
        *tests,
    ]


def first_failure(output: str) -> str:
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" ", 1)[1].split(" - ", 1)[0]
    tail = [line for line in output.splitlines() if line.strip()]
    return tail[-1] if tail else "no output"


def check_applicable(copy: Path, mutants: Sequence[Mutant]) -> list[str]:
    problems = []
    for m in mutants:
        path = copy / m.path
        count = path.read_text(encoding="utf-8").count(m.original) if path.is_file() else -1
        if count != 1:
            problems.append(f"{m.id}: the original snippet occurs {count} times in {m.path}")
    return problems


def check_imports(copy: Path) -> str | None:
    """The copy's packages must be the ones imported (not the installed checkout)."""
    code = "import analysis, controller, tests.mutation as t; print(controller.__file__, analysis.__file__, t.__file__)"
    rc, out = _run([sys.executable, "-c", code], copy, 60)
    files = out.split()
    if rc != 0 or len(files) != 3 or not all(Path(f).resolve().is_relative_to(copy.resolve()) for f in files):
        return f"the copy's packages are not the ones imported: {out.strip()}"
    return None


def run_mutant(copy: Path, m: Mutant, timeout_s: float) -> Outcome:
    path = copy / m.path
    original = path.read_text(encoding="utf-8")
    t0 = time.perf_counter()
    try:
        path.write_text(original.replace(m.original, m.mutated, 1), encoding="utf-8")
        rc, out = _run(pytest_cmd(m.tests, copy / ".mutation-tmp" / m.id), copy, timeout_s)
    finally:
        path.write_text(original, encoding="utf-8")
    seconds = time.perf_counter() - t0
    if rc is None:
        return Outcome(m, TIMEOUT, f"no result within {timeout_s:g} s", seconds)
    if rc == 0:
        return Outcome(m, SURVIVED, "tests passed", seconds)
    if rc in (1, 2):  # tests failed, or collection/import failed
        return Outcome(m, KILLED, first_failure(out), seconds)
    raise RuntimeError(f"{m.id}: pytest exited {rc} (usage error or no tests?):\n{out[-2000:]}")


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # run the cleanup of main()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m tests.mutation", description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="*", default=[], metavar="ID", help="run these mutants only")
    p.add_argument("--list", action="store_true", help="list the mutants and exit")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds per mutant (default 300)")
    p.add_argument("--target", type=float, default=90.0, help="kill rate to reach, %% (default 90)")
    p.add_argument("--keep", action="store_true", help="keep the temporary copy (its path is printed)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    a = build_parser().parse_args(argv)
    known = {m.id: m for m in MUTANTS}
    unknown = [i for i in a.only if i not in known]
    if unknown:
        print(f"mutation: unknown mutant {unknown[0]!r}", file=sys.stderr)
        return 2
    mutants = [known[i] for i in a.only] if a.only else list(MUTANTS)
    if a.list:
        for m in mutants:
            print(f"{m.id:40s} {m.path:38s} {m.breaks}{'  [issue 16]' if m.issue else ''}")
        return 0
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # even when started with SIGINT ignored (a background job)
    copy = Path(tempfile.mkdtemp(prefix="ramp-mutation-"))
    t_start = time.perf_counter()
    try:
        copy_tree(ROOT, copy)
        problems = check_applicable(copy, mutants)
        if (bad_imports := check_imports(copy)) is not None:
            problems.append(bad_imports)
        if problems:
            print("mutation: cannot run:\n  " + "\n  ".join(problems), file=sys.stderr)
            return 2
        selected = list(dict.fromkeys(t for m in mutants for t in m.tests))
        print(f"mutation: {len(mutants)} mutants; baseline of {len(selected)} test selections on the copy {copy}")
        rc, out = _run(pytest_cmd(selected, copy / ".mutation-tmp" / "baseline"), copy, 4 * a.timeout)
        if rc != 0:
            print(f"mutation: the unmutated code fails its tests ({first_failure(out)}); nothing to measure")
            return 2
        outcomes = []
        for i, m in enumerate(mutants, 1):
            o = run_mutant(copy, m, a.timeout)
            outcomes.append(o)
            print(f"[{i:2d}/{len(mutants)}] {o.verdict:8s} {m.id:40s} {o.seconds:6.1f} s  {o.by}", flush=True)
        return report(outcomes, a.target, time.perf_counter() - t_start)
    except KeyboardInterrupt:
        print("mutation: interrupted; the repository was not touched", file=sys.stderr)
        return 130
    finally:
        if a.keep:
            print(f"mutation: kept {copy}")
        else:
            shutil.rmtree(copy, ignore_errors=True)


def report(outcomes: Sequence[Outcome], target_pct: float, wall_s: float) -> int:
    killed = [o for o in outcomes if o.verdict in (KILLED, TIMEOUT)]
    survived = [o for o in outcomes if o.verdict == SURVIVED]
    rate = 100.0 * len(killed) / len(outcomes) if outcomes else 0.0
    issue = [o for o in outcomes if o.mutant.issue]
    print(
        f"\nmutation: {len(outcomes)} mutants, {len(killed)} killed, {len(survived)} survived: "
        f"kill rate {rate:.1f} % (target {target_pct:g} %) in {wall_s / 60:.1f} min"
    )
    if issue:
        print(f"the six bugs of issue 16: {sum(o.verdict != SURVIVED for o in issue)} of {len(issue)} killed")
    for o in survived:
        print(f"  survived: {o.mutant.id} ({o.mutant.path}): {o.mutant.breaks}")
    return 0 if rate >= target_pct else 1


if __name__ == "__main__":
    sys.exit(main())
