"""Mutation fuzzing of every input file armik reads (issue 11, item 6).

The shipped files (model TOML, URDF, clips, hardware files) and files armik makes itself
(a calibration file, a skin OBJ and its weights JSON) are mutated the ways bad files come:
non-UTF-8 bytes, arrays nested hundreds deep, 400-digit integers, numbers at 1e308/inf/nan,
values of the wrong type, ``[[servo]]`` entries that are not tables, names longer than 255
characters or holding control characters, lines dropped, duplicated or truncated, bytes flipped;
plus whole-file cases (a directory, a FIFO, a sparse file far over the size cap, a name too long,
a chain of thousands of links).

Each mutated file is fed to the command that reads it. The contract: the command either runs
(exit 0) or prints exactly one line ``armik: error: ...`` on stderr and exits 2; never a
traceback, never a hang. :func:`run_inprocess` calls ``armik.cli.main`` in this process (fast);
:func:`run_subprocess` runs ``python -m armik`` / ``python -m sim`` for real.

Used by ``tests/test_fuzz_inputs.py`` (seeded, bounded) and ``benchmarks/fuzz_inputs.py``
(the big run by hand).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import random
import re
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: Commands armik runs with a port that cannot exist: every check on the files runs first
#: (the contract: all of them before any port is opened), then the port fails in one line.
NO_PORT = "/nonexistent/armik-fuzz-port"


def shipped(sub: str) -> Path:
    """A folder of shipped files (``models``, ``hardware``, ``clips``): found through the
    package data resolver."""
    from armik import data

    return data.builtin_dir(sub)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- mutations

_NUMBER = re.compile(rb"(?<![\w.\"#-])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")
_STRING = re.compile(rb'"[^"\n]*"')
_TABLE = re.compile(rb"^\[\[(\w+)\]\]$", re.M)
_KEY = re.compile(rb"^(\w+)\s*=", re.M)

EXTREME = [b"1e308", b"-1e308", b"inf", b"-inf", b"nan", b"1e300", b"-1e300", b"0", b"-1",
           b"4" * 400, b"-" + b"9" * 400, b"65536", b"1e-320", b"true", b'"x"', b"[]", b"{}",
           b"[1, 2]", b"2147483648", b"1.5"]
STRINGS = [b'"' + b"a" * 300 + b'"', b'"\\u001b[31mred\\r"', b'""', b'"a/../../../../tmp/x"',
           b'"\\n\\n"', b"1", b"[\"a\"]"]


def _pick(rng: random.Random, matches: list[re.Match[bytes]]) -> re.Match[bytes] | None:
    return rng.choice(matches) if matches else None


def _splice(data: bytes, m: re.Match[bytes], new: bytes) -> bytes:
    return data[: m.start()] + new + data[m.end():]


def m_number(rng: random.Random, data: bytes, fmt: str) -> bytes:
    m = _pick(rng, list(_NUMBER.finditer(data)))
    if m is None:
        return data
    new = rng.choice(EXTREME)
    if fmt in ("urdf", "obj"):  # attribute or OBJ tokens: numbers only, no TOML values
        new = rng.choice([b"1e308", b"-1e308", b"inf", b"nan", b"1e300", b"4" * 400, b"x",
                          b"65536", b"-0"])
    if fmt == "json":
        new = rng.choice([b"1e308", b"1e999", b"NaN", b"Infinity", b"4" * 400, b"4" * 4400,
                          b"true", b'"1"', b"[]", b"null", b"-1"])
    return _splice(data, m, new)


def m_string(rng: random.Random, data: bytes, fmt: str) -> bytes:
    m = _pick(rng, list(_STRING.finditer(data)))
    if m is None:
        return data
    new = rng.choice(STRINGS)
    if fmt == "urdf":
        new = rng.choice([b'"' + b"a" * 300 + b'"', b'"&#27;[31m&#13;"', b'""', b'"&#10;"'])
    return _splice(data, m, new)


def m_deep(rng: random.Random, data: bytes, fmt: str) -> bytes:
    k = rng.choice([40, 600, 5000])
    if fmt == "urdf":
        i = data.find(b">", data.find(b"<robot")) + 1
        return data[:i] + b"<g>" * k + b"</g>" * k + data[i:]
    m = _pick(rng, list(_NUMBER.finditer(data)))
    if m is None:
        return data
    return _splice(data, m, b"[" * k + b"1" + b"]" * k)


def m_non_utf8(rng: random.Random, data: bytes, fmt: str) -> bytes:
    i = rng.randrange(len(data) + 1)
    return data[:i] + rng.choice([b"\xff", b"\xfe\xfe", b"\xc3", b"\x80", b"\xed\xa0\x80"]) + \
        data[i:]


def m_table_to_value(rng: random.Random, data: bytes, fmt: str) -> bytes:
    m = _pick(rng, list(_TABLE.finditer(data)))
    if m is None:
        return m_number(rng, data, fmt)
    return _splice(data, m, m.group(1) + rng.choice([b" = [1]", b" = true", b" = [[1]]",
                                                     b" = \"x\""]))


def m_key(rng: random.Random, data: bytes, fmt: str) -> bytes:
    m = _pick(rng, list(_KEY.finditer(data)))
    if m is None:
        return data
    return _splice(data, m, rng.choice([m.group(1)[:-1] + b"x =", b"a" * 300 + b" =",
                                        m.group(0) + b" 1\n" + m.group(0)]))


def m_lines(rng: random.Random, data: bytes, fmt: str) -> bytes:
    lines = data.split(b"\n")
    i = rng.randrange(len(lines))
    how = rng.randrange(4)
    if how == 0:
        del lines[i]
    elif how == 1:
        lines.insert(i, lines[i])
    elif how == 2:
        j = rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    else:
        lines = lines[:i]
    return b"\n".join(lines)


def m_bytes(rng: random.Random, data: bytes, fmt: str) -> bytes:
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        if b:
            b[rng.randrange(len(b))] = rng.randrange(256)
    return bytes(b)


def m_control(rng: random.Random, data: bytes, fmt: str) -> bytes:
    i = rng.randrange(len(data) + 1)
    return data[:i] + rng.choice([b"\r", b"\x1b[31m", b"\x00", b"\x7f", b"\t"]) + data[i:]


MUTATORS: dict[str, Callable[[random.Random, bytes, str], bytes]] = {
    "number": m_number, "string": m_string, "deep": m_deep, "non_utf8": m_non_utf8,
    "table_to_value": m_table_to_value, "key": m_key, "lines": m_lines, "bytes": m_bytes,
    "control": m_control,
}


def mutate(rng: random.Random, data: bytes, fmt: str) -> tuple[str, bytes]:
    """One to three mutations of ``data``; returns their names and the result."""
    names = []
    for _ in range(rng.choice([1, 1, 1, 2, 3])):
        name = rng.choice(sorted(MUTATORS))
        data = MUTATORS[name](rng, data, fmt)
        names.append(name)
    return "+".join(names), data


# --------------------------------------------------------------------------- targets


@dataclass(frozen=True)
class Target:
    """A file kind, its seed files, and the armik argv that reads a file of that kind.

    ``argv(path, work)`` gives the command for the mutated file at ``path``; ``work`` is a folder
    with the good companions (hardware beside a calibration, a mesh beside weights)."""

    name: str
    fmt: str
    seeds: tuple[Path, ...]
    argv: Callable[[Path, Path], list[str]]
    suffix: str = ".toml"


def prepare_work(work: Path) -> None:
    """Good companion files in ``work``: a skin of planar3 (OBJ + weights JSON), and a
    hardware file with its calibration."""
    from armik.hardware.calibration import Calibration, ServoCalibration, dumps
    from armik.hardware.config import load_hardware
    from armik.hardware.registers import load_catalog

    work.mkdir(parents=True, exist_ok=True)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        from armik.cli import main

        rc = main(["skin", "export", "planar3", str(work / "skin.obj")])
    assert rc == 0, err.getvalue()
    hw_text = (shipped("hardware") / "planar3.toml").read_text(encoding="utf-8")
    (work / "hw.toml").write_text(hw_text, encoding="utf-8")
    cfg = load_hardware(work / "hw.toml", load_catalog())
    cal = Calibration("hw.toml", tuple(ServoCalibration(s.id, s.joint, s.zero_tick + 7,
                                                        s.zero_tick - 900, s.zero_tick + 900)
                                       for s in cfg.servos))
    (work / "cal_seed.toml").write_text(dumps(cal), encoding="utf-8")


def targets(work: Path) -> list[Target]:
    models = tuple(sorted(shipped("models").glob("*.toml")))
    urdfs = tuple(sorted((ROOT / "benchmarks" / "urdf").glob("*.urdf")))
    clips = tuple(sorted(shipped("clips").glob("*.toml")))
    hardware = tuple(sorted(shipped("hardware").glob("*.toml")))

    def calibrated(path: Path, work: Path) -> list[str]:
        # the mutated calibration sits beside a good copy of the hardware file it belongs to
        hw = path.parent / "hw.toml"
        if not hw.exists():
            hw.write_text((work / "hw.toml").read_text(encoding="utf-8"), encoding="utf-8")
        os.replace(path, path.parent / "hw.calibration.toml")
        return ["mirror", "--hardware", str(hw), "--no-view", "--port", NO_PORT, "--seconds",
                "0.1"]

    return [
        Target("model-info", "toml", models, lambda p, w: ["info", str(p)]),
        Target("model-skin", "toml", models,
               lambda p, w: ["skin", "export", str(p), str(p.with_suffix(".obj"))]),
        Target("urdf-info", "urdf", urdfs, lambda p, w: ["info", str(p)], ".urdf"),
        Target("clip-replay", "toml", clips,
               lambda p, w: ["replay", str(p), "--hardware", _hardware_for(p), "--port",
                             NO_PORT]),
        Target("hardware-mirror", "toml", hardware,
               lambda p, w: ["mirror", "--hardware", str(p), "--no-view", "--port", NO_PORT,
                             "--seconds", "0.1", "--no-calibration"]),
        Target("calibration-mirror", "toml", (work / "cal_seed.toml",), calibrated),
        Target("obj-check", "obj", (work / "skin.obj",),
               lambda p, w: ["skin", "check", "planar3", str(p)], ".obj"),
        Target("weights-check", "json", (work / "skin.json",),
               lambda p, w: ["skin", "check", "planar3", str(w / "skin.obj"), str(p)], ".json"),
    ]


def _hardware_for(clip: Path) -> str:
    """The shipped hardware file for a clip's model (the clips name their model)."""
    text = clip.read_bytes()
    m = re.search(rb'^model\s*=\s*"(\w+)"', text, re.M)
    name = m.group(1).decode() if m else "planar3"
    known = {f.stem for f in shipped("hardware").glob("*.toml")}
    return name if name in known else "desk_arm"


# --------------------------------------------------------------------------- running


class Hang(BaseException):
    """Raised by the alarm in an in-process run that took longer than its budget."""


@dataclass
class Outcome:
    """What one run did."""

    argv: list[str]
    rc: int | None
    stderr: str
    traceback: str = ""
    hang: bool = False

    @property
    def problem(self) -> str:
        """Empty when the contract held; otherwise what broke it."""
        if self.hang:
            return "hang"
        if self.traceback:
            return "traceback: " + self.traceback.strip().splitlines()[-1]
        if "Traceback (most recent call last)" in self.stderr:
            return "traceback on stderr: " + self.stderr.strip().splitlines()[-1]
        if self.rc == 0:
            return ""
        lines = [ln for ln in self.stderr.splitlines() if ln.strip()]
        if self.rc != 2:
            return f"exit status {self.rc}"
        if len(lines) != 1:
            return f"{len(lines)} stderr lines: {self.stderr[:300]!r}"
        if not re.match(r"(armik|sim): error: ", lines[0]):
            return f"not an error line: {lines[0][:200]!r}"
        if any(ord(c) < 32 for c in lines[0]):
            return f"control character in the message: {lines[0][:200]!r}"
        return ""


#: The wall-clock backstop of an in-process run, as a multiple of its CPU budget: only a run
#: that blocks (waits without computing) meets it; a loaded host slows every run alike.
WALL_PER_CPU = 6.0


@contextlib.contextmanager
def _alarm(cpu_s: float, wall_s: float) -> Iterator[None]:
    """Raise :class:`Hang` after ``cpu_s`` of this process's CPU time (a run that computes
    forever) or ``wall_s`` of wall clock (a run that blocks), whichever comes first. CPU time
    does not stretch when other processes share the cores; wall clock does."""

    def fire(signum: int, frame: object) -> None:
        raise Hang()

    old = {sig: signal.signal(sig, fire) for sig in (signal.SIGPROF, signal.SIGALRM)}
    t0 = time.monotonic()
    signal.setitimer(signal.ITIMER_PROF, cpu_s)
    outer, _ = signal.setitimer(signal.ITIMER_REAL, wall_s)  # pytest-timeout's, if running
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.setitimer(signal.ITIMER_PROF, 0)
        for sig, handler in old.items():
            signal.signal(sig, handler)
        if outer > 0:  # the test's own timeout goes on with what is left of it
            signal.setitimer(signal.ITIMER_REAL, max(1e-3, outer - (time.monotonic() - t0)))


def run_inprocess(argv: list[str], budget_s: float = 20.0) -> Outcome:
    """``armik.cli.main(argv)`` here, stdout/stderr captured, at most ``budget_s`` of CPU time
    (and ``WALL_PER_CPU`` times that of wall clock)."""
    from armik.cli import main

    err, out = io.StringIO(), io.StringIO()
    root = logging.getLogger()
    handlers = root.handlers[:]
    root.handlers.clear()  # main's basicConfig then logs to this run's stderr
    try:
        with _alarm(budget_s, WALL_PER_CPU * budget_s), contextlib.redirect_stdout(out), \
                contextlib.redirect_stderr(err):
            try:
                rc = main(argv)
            except SystemExit as e:
                rc = e.code if isinstance(e.code, int) else 1
        return Outcome(argv, rc, err.getvalue())
    except Hang:
        return Outcome(argv, None, err.getvalue(), hang=True)
    except Exception:  # the failure this harness looks for
        return Outcome(argv, None, err.getvalue(), traceback=traceback.format_exc())
    finally:
        for h in root.handlers[:]:
            root.removeHandler(h)
        root.handlers[:] = handlers


def run_subprocess(argv: list[str], module: str = "armik", timeout_s: float = 30.0,
                   until: str | None = None) -> Outcome:
    """``python -m module argv`` for real, stdin closed. With ``until``, a run that prints that
    text on stderr is a valid start (a server): it is stopped and counted as exit 0."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", module, *argv], cwd=ROOT, env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, errors="replace")
    assert proc.stderr is not None
    if until is not None:
        first = proc.stderr.readline()  # a server announces itself, an error is its one line
        if until in first:
            proc.terminate()
            proc.communicate(timeout=timeout_s)
            return Outcome(argv, 0, first)
    try:
        _, rest = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return Outcome(argv, None, "", hang=True)
    return Outcome(argv, proc.returncode, (first if until is not None else "") + rest)


# --------------------------------------------------------------------------- whole files


def special_cases(work: Path) -> list[tuple[str, list[str]]]:
    """Files that are wrong as a whole: (label, argv) for each reader."""
    d = work / "special"
    d.mkdir(parents=True, exist_ok=True)
    (d / "dir.toml").mkdir(exist_ok=True)
    fifo = d / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    sparse = d / "sparse.toml"
    with open(sparse, "wb") as fh:  # 300 MB that takes no disk: over every size cap
        fh.truncate(300 << 20)
    (d / "empty.toml").write_bytes(b"")
    long_name = str(d / ("a" * 300 + ".toml"))
    chain = d / "chain.toml"
    chain.write_text(_chain(1500), encoding="utf-8")
    chain_ok = d / "chain999.toml"
    chain_ok.write_text(_chain(999), encoding="utf-8")
    far = d / "far.toml"
    far.write_text((shipped("models") / "planar3.toml").read_text(encoding="utf-8")
                   .replace("origin = [0.4, 0, 0]", "origin = [65536, 0, 0]"), encoding="utf-8")
    cases: list[tuple[str, list[str]]] = []
    for label, p in (("directory", d / "dir.toml"), ("fifo", fifo), ("sparse 300 MB", sparse),
                     ("empty", d / "empty.toml"), ("name too long", Path(long_name))):
        cases += [(f"{label}: model", ["info", str(p)]),
                  (f"{label}: hardware", ["mirror", "--hardware", str(p), "--no-view",
                                          "--port", NO_PORT]),
                  (f"{label}: clip", ["replay", str(p), "--hardware", "planar3", "--port",
                                      NO_PORT]),
                  (f"{label}: mesh", ["skin", "check", "planar3", str(p)])]
    bare = "a" * 300  # a name, not a path: looked up in the user and shipped folders
    cases += [("long name: model", ["info", bare]),
              ("long name: hardware", ["mirror", "--hardware", bare, "--no-view"]),
              ("long name: clip", ["replay", bare, "--hardware", "planar3"]),
              ("escape in a name: model", ["info", "\x1b[2Jx\r"])]
    cases += [("chain of 1500 links", ["info", str(chain)]),
              ("chain of 999 links", ["info", str(chain_ok)]),
              ("origin 65536 m: skin export", ["skin", "export", str(far), str(d / "far.obj")])]
    return cases


def _chain(n: int) -> str:
    out = ['name = "chain"']
    out += [f'[[link]]\nname = "l{i}"' for i in range(n + 1)]
    out += [f'[[joint]]\nname = "j{i}"\nparent = "l{i}"\nchild = "l{i + 1}"\n'
            f"origin = [0.01, 0, 0]\nmin_deg = -90\nmax_deg = 90" for i in range(n)]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- campaign


@dataclass
class Tally:
    runs: int = 0
    valid: int = 0
    errors: int = 0
    failures: list[tuple[str, Outcome]] = field(default_factory=list)
    by_target: dict[str, list[int]] = field(default_factory=dict)  # runs, valid, errors, broken

    def add(self, label: str, o: Outcome) -> None:
        # valid: ran, or passed every check and stopped at the port that cannot exist
        valid = not o.problem and (o.rc == 0 or f"port {NO_PORT} does not exist" in o.stderr)
        row = self.by_target.setdefault(label.split(" ", 1)[0], [0, 0, 0, 0])
        row[0] += 1
        row[3 if o.problem else 1 if valid else 2] += 1
        self.runs += 1
        if o.problem:
            self.failures.append((label, o))
        elif valid:
            self.valid += 1
        else:
            self.errors += 1

    @property
    def tracebacks(self) -> int:
        return sum(1 for _, o in self.failures if o.traceback or "Traceback" in o.stderr)

    @property
    def hangs(self) -> int:
        return sum(1 for _, o in self.failures if o.hang)

    def summary(self) -> str:
        return (f"{self.runs} runs: {self.valid} valid, {self.errors} one-line errors, "
                f"{len(self.failures)} broke the contract ({self.tracebacks} tracebacks, "
                f"{self.hangs} hangs)")


def campaign(work: Path, seed: int, per_target: int, *, budget_s: float = 20.0,
             tally: Tally | None = None) -> Tally:
    """``per_target`` mutated files per target, run in-process; returns the tally."""
    rng = random.Random(seed)
    tally = tally or Tally()
    for t in targets(work):
        for k in range(per_target):
            seed_file = rng.choice(t.seeds)
            how, data = mutate(rng, seed_file.read_bytes(), t.fmt)
            case = work / "cases" / f"{t.name}-{k}"
            case.mkdir(parents=True, exist_ok=True)
            path = case / (seed_file.stem + t.suffix)
            path.write_bytes(data)
            argv = t.argv(path, work)
            tally.add(f"{t.name} {seed_file.name} {how}", run_inprocess(argv, budget_s))
    return tally
