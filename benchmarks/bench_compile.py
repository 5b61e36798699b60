"""First-use latency: planarm's commands on a cold JIT cache (as on a fresh install) and warm.

Each case is one real command in a new process, timed whole (wall clock,
``time.perf_counter`` around ``subprocess.run``: interpreter start, imports, numba
compilation or cache loading, the work and the output). A cold case points
``NUMBA_CACHE_DIR`` at a new empty temporary directory, so numba compiles everything
and writes its cache there; its warm case runs the same command again on that
directory. Only planarm's command line and the README's Python snippet are used, so
the numbers describe whatever planarm is installed, however its kernels are compiled.

Cases (``--cases``, comma-separated; default all):

* ``run``: ``planarm run circle --controller smc --json``, cold (goal <= 5 s) and warm;
* ``pairs``: on a copy of the cache ``run`` left (each pair on its own copy, so the
  order does not matter), experiment/law pairs not run before, each <= 5 s, then warm:
  ``setpoint`` with PD, the circle under computed torque with a 1 kHz digital
  controller (rk4), ``press`` under Cartesian impedance, the figure-eight under
  operational-space control, the set point under adaptive computed torque and
  ``hold`` under PID (rk4); implies ``run``;
* ``readme``: the Python snippet of README.md's "Using it" section, read from the
  README at run time, cold and warm;
* ``reproduce``: ``planarm reproduce --no-open --out DIR``, cold (goal <= 15 s) and
  warm (goal <= 6 s);
* ``sweep``: ``planarm sweep FILE --db DB`` of 4,000 circle scenarios (computed torque
  and sliding mode, 2,000 uniform payloads 0-2 kg each, 20 s at 1 kHz), cold, and warm
  into a new database: closed-loop steps per second = scenarios x 20 s x 1000 ticks /
  the whole process's wall time, goal >= 5,000,000 on the project's 2 cores.

For every first use (cold case or new pair) it also records the lines on stderr that
mention compiling, against the goal: whenever compiling takes more than a second
(estimated as first use minus warm), one line on stderr says what is compiled and
that it happens once.

No reference engine: first-use latency is planarm's own; goals are printed beside the
numbers, never asserted. A case that fails prints the last line of its stderr and the
others still run; the exit status is 1 when a case failed, else 0.

    python benchmarks/bench_compile.py                # all cases, ~5 min on 2 cores
    python benchmarks/bench_compile.py --quick        # run cold/warm + a 200-scenario sweep
    python benchmarks/bench_compile.py --cases reproduce,sweep --json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from _common import (circle_sweep, load_line, planarm_command, run_timed, toml_text,
                     verdict)

README = Path(__file__).resolve().parents[1] / "README.md"
CASES = ("run", "pairs", "readme", "reproduce", "sweep")
GOAL_FIRST = 5.0                       # s, a new experiment/law pair (and the first run)
GOAL_REPRODUCE = {"cold": 15.0, "warm": 6.0}
GOAL_STEPS = 5_000_000                 # closed-loop steps/s of the warm sweep on 2 cores
NOTICE_AFTER = 1.0                     # s of compiling that call for a line on stderr
NOTICE = re.compile(r"compil", re.I)
FIRST = ["run", "circle", "--controller", "smc", "--json"]
PAIRS = [
    ["run", "setpoint", "--controller", "pd", "--json"],
    ["run", "circle", "--controller", "ctc", "--method", "rk4", "--control-dt", "0.001",
     "--json"],
    ["run", "press", "--controller", "cartesian", "--json"],
    ["run", "figure8", "--controller", "osc", "--json"],
    ["run", "setpoint", "--controller", "adaptive", "--json"],
    ["run", "hold", "--controller", "pid", "--method", "rk4", "--json"],
]
SWEEP_CONTROLLERS = ("ctc", "smc")
SWEEP_T_FINAL = 20.0                   # s, at 1000 control ticks per second


@dataclass
class Row:
    """One timed process."""

    case: str
    label: str                         # what ran, in a few words
    cache: str                         # cold, warm, or "run's" (a new pair on run's cache)
    command: list[str]                 # as shown (planarm, python), not the full paths
    wall_s: float | None = None
    ok: bool = False
    error: str | None = None
    goal_s: float | None = None        # wall_s <= goal_s
    meets: bool | None = None
    compile_lines: list[str] = field(default_factory=list)
    first_use: bool = False
    compile_s: float | None = None     # first use minus warm, when both ran
    notice: str | None = None          # the stderr-notice verdict (first uses)


class Bench:
    def __init__(self, tmp: Path, planarm: list[str], log):
        self.tmp, self.planarm, self.log = tmp, planarm, log
        self.rows: list[Row] = []
        self._n = 0

    def new_dir(self, name: str) -> Path:
        self._n += 1
        d = self.tmp / f"{self._n:02d}-{name}"
        d.mkdir()
        return d

    def time(self, case: str, cache: str, args, cache_dir: Path, *, shown=None,
             goal=None, first_use=False, python=False, **kw):
        """Run ``planarm *args`` (or, with ``python``, ``args`` itself) on ``cache_dir``
        and record a :class:`Row` (``shown`` is the command as printed); return the row
        and the process (the sweep case reads its stdout)."""
        args = [str(a) for a in args]
        shown = shown or ["planarm"] + args
        self.log(f"bench_compile: {case} ({cache}): {' '.join(shown)}")
        r = run_timed(args if python else self.planarm + args, cache_dir, **kw)
        row = Row(case, _label(case, args), cache, shown, wall_s=r.wall, ok=r.ok, goal_s=goal,
                  first_use=first_use,
                  compile_lines=[ln.strip() for ln in r.stderr.splitlines()
                                 if NOTICE.search(ln)])
        if not r.ok:
            row.error = r.last_error_line()
            self.log(f"bench_compile: {case} ({cache}) FAILED: {row.error}")
        elif goal is not None:
            row.meets = r.wall <= goal
        self.rows.append(row)
        return row, r

    def pair(self, case, args, cache_dir, *, first_cache="cold", goal=None, warm_goal=None,
             **kw):
        """First use on ``cache_dir`` and then the same command warm."""
        first, _ = self.time(case, first_cache, args, cache_dir, goal=goal, first_use=True,
                             **kw)
        warm, _ = self.time(case, "warm", args, cache_dir, goal=warm_goal, **kw)
        if first.ok and warm.ok:
            first.compile_s = max(0.0, first.wall_s - warm.wall_s)
        return first, warm


def _label(case: str, args: list[str]) -> str:
    if case in ("run", "pairs") and "--controller" in args[:-1] and len(args) > 1:
        method = args[args.index("--method") + 1] if "--method" in args[:-1] else "rk45"
        return f"{args[1]}/{args[args.index('--controller') + 1]} {method}"
    return {"readme": "snippet", "reproduce": "report", "sweep": "sweep"}.get(case, case)


def readme_snippet(path: Path = README) -> str:
    """The first ```python block after the README's "## Using it" heading."""
    text = path.read_text(encoding="utf-8")
    m = re.search(r"^## Using it\s*$(.*?)(?=^## |\Z)", text, re.M | re.S)
    if not m:
        raise ValueError(f"{path}: no '## Using it' section")
    code = re.search(r"^```python\s*\n(.*?)^```", m.group(1), re.M | re.S)
    if not code:
        raise ValueError(f"{path}: no ```python block in its 'Using it' section")
    return code.group(1)


def notice_verdict(row: Row) -> str:
    lines = len(row.compile_lines)
    if row.compile_s is None:
        return "unknown (no warm time)" if lines != 1 else "line present"
    if row.compile_s <= NOTICE_AFTER:
        return "not needed" if lines <= 1 else f"NOT met ({lines} lines)"
    return "met" if lines == 1 else ("NOT met (none)" if lines == 0
                                     else f"NOT met ({lines} lines)")


def case_run(b: Bench):
    cache = b.new_dir("run-cache")
    b.pair("run", FIRST, cache, goal=GOAL_FIRST, cwd=b.new_dir("run"))
    return cache


def case_pairs(b: Bench, run_cache: Path):
    for args in PAIRS:
        cache = b.new_dir("pair-cache")
        shutil.rmtree(cache)
        shutil.copytree(run_cache, cache)
        b.pair("pairs", args, cache, first_cache="run's", goal=GOAL_FIRST,
               cwd=b.new_dir("pair"))


def case_readme(b: Bench):
    shown = ["python", "-c", '<README.md "Using it" snippet>']
    try:
        code = readme_snippet()
    except (OSError, ValueError) as exc:
        b.rows.append(Row("readme", "snippet", "cold", shown, error=str(exc), first_use=True))
        b.log(f"bench_compile: readme FAILED: {exc}")
        return
    env = dict(os.environ, MPLBACKEND="Agg")
    b.pair("readme", [sys.executable, "-c", code], b.new_dir("readme-cache"), shown=shown,
           python=True, env=env, cwd=b.new_dir("readme"))


def case_reproduce(b: Bench):
    cache, work = b.new_dir("reproduce-cache"), b.new_dir("reproduce")
    for cache_state in ("cold", "warm"):
        out = work / f"report-{cache_state}"
        b.time("reproduce", cache_state, ["reproduce", "--no-open", "--out", out], cache,
               shown=["planarm", "reproduce", "--no-open", "--out", "DIR"],
               goal=GOAL_REPRODUCE[cache_state], first_use=cache_state == "cold", cwd=work)
    cold, warm = b.rows[-2:]
    if cold.ok and warm.ok:
        cold.compile_s = max(0.0, cold.wall_s - warm.wall_s)


def case_sweep(b: Bench, scenarios: int) -> dict:
    samples = -(-scenarios // len(SWEEP_CONTROLLERS))
    scenarios = samples * len(SWEEP_CONTROLLERS)
    work, cache = b.new_dir("sweep"), b.new_dir("sweep-cache")
    spec = circle_sweep(samples, t_final=SWEEP_T_FINAL, controllers=SWEEP_CONTROLLERS,
                        name="bench_compile",
                        parameters={"payload": {"distribution": "uniform", "low": 0.0,
                                                "high": 2.0}})
    toml = work / "bench_compile.toml"
    toml.write_text(toml_text(spec), encoding="utf-8")
    steps = scenarios * round(SWEEP_T_FINAL * 1000)       # control ticks at 1 kHz
    info = {"scenarios": scenarios, "t_final_s": SWEEP_T_FINAL, "steps": steps,
            "controllers": list(SWEEP_CONTROLLERS), "goal_steps_per_second": GOAL_STEPS,
            "steps_per_second": None, "meets": None, "in_process": None}
    for cache_state in ("cold", "warm"):
        db = work / f"{cache_state}.sqlite"
        row, proc = b.time("sweep", cache_state, ["sweep", toml, "--db", db, "--json"],
                           cache, shown=["planarm", "sweep", "FILE", "--db", "DB", "--json"],
                           first_use=cache_state == "cold", cwd=work)
        row.label = f"{scenarios} scenarios x {SWEEP_T_FINAL:g} s"
        if not row.ok:
            continue
        try:
            out = json.loads(proc.stdout)
            done = out["computed"] + out["existing"]
        except (ValueError, KeyError, TypeError):
            row.ok, row.error = False, f"unexpected output: {proc.stdout.strip()[-200:]!r}"
            continue
        if done != scenarios:
            row.ok, row.error = False, f"{done} scenarios in the database, expected {scenarios}"
        elif cache_state == "warm":
            info["steps_per_second"] = steps / row.wall_s
            info["meets"] = info["steps_per_second"] >= GOAL_STEPS
            info["in_process"] = {k: out.get(k) for k in
                                  ("elapsed", "steps_per_second", "failed", "computed")}
    cold, warm = b.rows[-2:]
    if cold.ok and warm.ok:
        cold.compile_s = max(0.0, cold.wall_s - warm.wall_s)
    return info


def _version(planarm: list[str], cache_dir: Path) -> str:
    r = run_timed(planarm + ["--version"], cache_dir, timeout=120)
    return r.stdout.strip() if r.ok else f"planarm version unknown ({r.last_error_line()})"


def print_table(head: dict, rows: list[Row], sweep: dict | None) -> None:
    print(f"bench_compile: {head['planarm']} ({' '.join(head['command'])}), Python "
          f"{head['python']}, {head['load_start']} at the start")
    print("each case a new process, timed whole; cold: an empty NUMBA_CACHE_DIR; warm: "
          "the same directory again; run's: a copy of the cache `run` left")
    print()
    print(f"{'case':<10} {'what':<22} {'cache':<6} {'wall [s]':>9}  {'goal':<9} "
          f"{'verdict':<8} command")
    for r in rows:
        wall = f"{r.wall_s:9.2f}" if r.ok else f"{'FAILED':>9}"
        goal = f"<= {r.goal_s:g} s" if r.goal_s is not None else "-"
        ver = ("met" if r.meets else "NOT met") if r.meets is not None else "-"
        print(f"{r.case:<10} {r.label:<22} {r.cache:<6} {wall}  {goal:<9} {ver:<8} "
              f"{' '.join(r.command)}")
        if r.error:
            print(f"{'':<10} error: {r.error}")
    if sweep is not None:
        print()
        rate = sweep["steps_per_second"]
        rate_s = f"{rate:.3g}" if rate is not None else "n/a (the warm sweep failed)"
        ver = verdict(rate, GOAL_STEPS, at_least=True) if rate is not None else "-"
        print(f"sweep: {sweep['scenarios']} circle scenarios x {sweep['t_final_s']:g} s at "
              f"1 kHz ({'/'.join(sweep['controllers'])}, uniform payload 0-2 kg) = "
              f"{sweep['steps']:.3g} closed-loop steps")
        print(f"sweep: closed-loop steps/s, whole process on the warm cache: {rate_s}   "
              f"goal >= {GOAL_STEPS:,}: {ver}")
        inner = sweep["in_process"]
        if inner and inner.get("steps_per_second") and inner.get("elapsed") is not None:
            print(f"sweep: as planarm reports it (chunks only, no start-up): "
                  f"{inner['steps_per_second']:.3g} steps/s in {inner['elapsed']:.2f} s")
    first = [r for r in rows if r.first_use]
    if first:
        print()
        print(f"compilation notice on stderr (goal: whenever compiling takes more than "
              f"{NOTICE_AFTER:g} s, one line says what is compiled and that it happens once);")
        print("compiling estimated as first use minus warm:")
        print(f"{'case':<10} {'what':<22} {'cache':<6} {'compiling':>10}  {'verdict':<15} "
              f"stderr line")
        for r in first:
            comp = f"{r.compile_s:8.2f} s" if r.compile_s is not None else f"{'n/a':>10}"
            line = r.compile_lines[0] if r.compile_lines else "none"
            more = f" (+{len(r.compile_lines) - 1} more)" if len(r.compile_lines) > 1 else ""
            print(f"{r.case:<10} {r.label:<22} {r.cache:<6} {comp}  {r.notice:<15} "
                  f"{line}{more}")
    print()
    print(f"{head['load_end']} at the end")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="only run (cold and warm) and a 200-scenario sweep (a smoke test)")
    ap.add_argument("--cases", default=None,
                    help=f"comma-separated, of {', '.join(CASES)} (default all; with "
                         f"--quick run,sweep)")
    ap.add_argument("--scenarios", type=int, default=None,
                    help="sweep scenarios (default 4000; 200 with --quick)")
    ap.add_argument("--json", action="store_true", help="print one JSON object only")
    ap.add_argument("--keep", action="store_true", help="keep the temporary directory")
    args = ap.parse_args(argv)
    names = args.cases.split(",") if args.cases else (["run", "sweep"] if args.quick
                                                      else list(CASES))
    names = [n.strip() for n in names if n.strip()]
    unknown = [n for n in names if n not in CASES]
    if unknown:
        ap.error(f"--cases: unknown {', '.join(unknown)}; expected some of {', '.join(CASES)}")
    if "pairs" in names and "run" not in names:
        names.insert(0, "run")         # the pairs run on the cache the first run leaves
    scenarios = args.scenarios or (200 if args.quick else 4000)
    if scenarios < 1:
        ap.error(f"--scenarios: expected >= 1, got {scenarios}")

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    planarm = planarm_command()
    tmp = Path(tempfile.mkdtemp(prefix="bench_compile-"))
    b = Bench(tmp, planarm, log)
    head = {"planarm": _version(planarm, b.new_dir("version-cache")), "command": planarm,
            "python": platform.python_version(), "cores": os.cpu_count(),
            "load_start": load_line()}
    sweep = None
    try:
        run_cache = case_run(b) if "run" in names else None
        if "pairs" in names:
            case_pairs(b, run_cache)
        if "readme" in names:
            case_readme(b)
        if "reproduce" in names:
            case_reproduce(b)
        if "sweep" in names:
            sweep = case_sweep(b, scenarios)
    finally:
        if args.keep:
            log(f"bench_compile: kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    for r in b.rows:
        if r.first_use:
            r.notice = notice_verdict(r) if r.ok else "-"
    head["load_end"] = load_line()
    failed = sum(not r.ok for r in b.rows)
    if args.json:
        print(json.dumps({**head, "quick": args.quick, "cases": names,
                          "goals": {"first_use_s": GOAL_FIRST,
                                    "reproduce_s": GOAL_REPRODUCE,
                                    "sweep_steps_per_second": GOAL_STEPS,
                                    "notice_after_s": NOTICE_AFTER},
                          "rows": [asdict(r) for r in b.rows], "sweep": sweep,
                          "failed": failed}, indent=1, allow_nan=False))
    else:
        print_table(head, b.rows, sweep)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
