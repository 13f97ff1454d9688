"""Every input file armik reads, mutated: valid, or exactly one stderr line and exit 2.

Seeded and bounded (about a minute on a 2-core machine): mutated shipped files run in-process
through ``armik.cli.main``, the whole-file cases too, and a handful of real subprocesses
(``python -m armik``, ``python -m sim``). The big run is ``benchmarks/fuzz_inputs.py``.
"""

from __future__ import annotations

import pytest

from tests.helpers import fuzz_inputs as F

SEED = 11_06
PER_TARGET = 40


def _report(tally: F.Tally) -> str:
    return tally.summary() + "".join(f"\n  {label}: {o.argv}: {o.problem}"
                                     for label, o in tally.failures[:20])


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    w = tmp_path_factory.mktemp("fuzz")
    F.prepare_work(w)
    return w


@pytest.mark.timeout(600)
def test_mutated_files_are_valid_or_one_line_errors(work):
    tally = F.campaign(work, SEED, PER_TARGET)
    assert not tally.failures, _report(tally)
    assert tally.runs == PER_TARGET * len(F.targets(work))
    # the mutations reach the readers both ways: some files stay valid, most are refused
    assert tally.valid > 0 and tally.errors > tally.runs // 2, tally.summary()


@pytest.mark.timeout(600)
def test_whole_file_cases(work):
    results = {label: F.run_inprocess(argv) for label, argv in F.special_cases(work)}
    broken = {label: o.problem for label, o in results.items() if o.problem}
    assert not broken
    expect = {
        "directory: model": "is a directory, not a file",
        "fifo: hardware": "is not a regular file",
        "sparse 300 MB: clip": "is 300.0 MB, more than the 16 MB armik reads for a clip file",
        "sparse 300 MB: mesh": "more than the 32 MB armik reads for a mesh file",
        "name too long: model": "File name too long",
        "name too long: hardware": "File name too long",
        "chain of 1500 links": "link: 1501 links, more than the 1000 armik handles",
        "long name: hardware": "unknown hardware file 'aaaa",
        "escape in a name: model": "unknown model '\\x1b[2Jx\\r'",
        "origin 65536 m: skin export": "joint[1].origin: 65536 m is out of range (|value| <= "
                                       "1000 m)",
    }
    for label, text in expect.items():
        assert results[label].rc == 2 and text in results[label].stderr, (label, results[label])
    chain = results["chain of 999 links"]
    assert chain.rc == 0, chain


SUBPROCESS_CASES = [
    # (what, module, file name, content, argv before the path, the stderr line must contain)
    ("non-UTF-8 model", "armik", "m.toml", b'name = "x\xff"\n', ["info"],
     "not UTF-8 text: byte 0xff at line 1, column 10"),
    ("arrays 600 deep", "armik", "m.toml", b"name = " + b"[" * 600 + b"]" * 600 + b"\n",
     ["info"], "nested too deeply"),
    ("a [[servo]] that is not a table (sim)", "sim", "hw.toml",
     b"servo = [1]\n[bus]\nbaud = 1000000\n", ["--hardware"],
     "servo[0] must be a table [[servo]], got 1"),
    ("a non-UTF-8 hardware file (sim)", "sim", "hw.toml", b'[bus]\nport = "\xfe"\n',
     ["--hardware"], "not UTF-8 text (byte 0xfe on line 2)"),
    ("an ANSI escape in a model name", "armik", "m.toml",
     b'name = "\\u001b[31mred"\n[[link]]\nname = "a"\n', ["info"],
     "name '\\x1b[31mred' holds control characters"),
]


@pytest.mark.timeout(300)
@pytest.mark.parametrize(("what", "module", "name", "content", "argv", "needle"),
                         SUBPROCESS_CASES, ids=[c[0] for c in SUBPROCESS_CASES])
def test_subprocess_one_line(tmp_path, what, module, name, content, argv, needle):
    p = tmp_path / name
    p.write_bytes(content)
    o = F.run_subprocess([*argv, str(p)], module=module, until="serving")
    assert not o.problem and o.rc == 2, (o.problem, o.stderr)
    assert needle in o.stderr, o.stderr


def test_the_hang_alarm_counts_cpu_time_and_stops_a_blocked_run():
    import time

    def spin():
        while True:
            pass

    t0, c0 = time.monotonic(), time.process_time()
    with pytest.raises(F.Hang), F._alarm(0.3, 60.0):
        spin()
    # stopped by CPU time, however long the host made it take (the itimer's accounting and
    # process_time differ by scheduler ticks: 0.248 s was read for a 0.3 s timer at load 9)
    assert time.process_time() - c0 >= 0.15
    with pytest.raises(F.Hang), F._alarm(60.0, 0.3):
        time.sleep(30)  # blocked: no CPU time passes, the wall clock stops it
    assert time.monotonic() - t0 < 30
