"""Slider change to updated spectra, measured in the browser; with ``--base``, against a previous
release in the same run.

Serves the dashboard of a source tree in a subprocess (``pn.serve`` with Panel's thread pool, as
``hypoid serve`` does), opens it in headless Chromium, and moves the Tp slider one step at a time with the
keyboard (each step is a new load, so every sweep is a cache miss).  The latency of one step runs
from the ``keydown`` in the page to two animation frames after both spectra's marker data sources
received the new sweep from the server (the frame that draws it), all timed with the page's
``performance.now()``.  Goal (issue #15): median <= 0.2 s, p90 <= 0.3 s at the default resolution
(241 frequencies x 2 branches).

Also measured per step, from the key press to the next one (the step and its aftermath: the
inspector's redraw, the jumps, the verdict): the CPU time of the server process and of the rest
of this process's descendants (Chromium and the Playwright driver).  On a shared 2-core machine
these are steadier than the latencies, and every CPU second the page or the server spends is one
the other cannot.

With ``--base REF`` (a tag or commit of this repository) the previous release is checked out into
a git worktree (``benchmarks/.release-<ref>``, as ``bench_release.py`` does) and both trees are
measured in alternating rounds, so the machine's load drifts over both alike; each round serves a
tree afresh, opens a warm-up page (its first view compiles a new tree's kernels) and then the
measured one.

    python benchmarks/bench_dashboard.py [--steps 15] [--pause 1.5] [--base REF --rounds 3] [--json out.json]

Prints one line per step and a summary per tree (median, p90, max; with ``--base`` the ratios of
the medians); exits 0 whatever it measures.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.parse
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_release import worktree  # noqa: E402
from dashboard_browser import (_wait_listening, arm_timer, browser_page, free_port, page_url,  # noqa: E402
                               slider_handle, timer_result, wait_for_spectra)
from helpers import stop_process  # noqa: E402

#: Serves one source tree's dashboard: argv = tree, port.  The tree's ``components/`` is loaded as
#: ``hypoid.components`` (what its pyproject's package-dir does when installed), bypassing the
#: editable install of the current tree, which would otherwise supply its own.
SERVER = r'''
import importlib.util, sys
from pathlib import Path

root, port = Path(sys.argv[1]), int(sys.argv[2])
sys.path.insert(0, str(root))
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__.lower()]
import hypoid
spec = importlib.util.spec_from_file_location("hypoid.components", root / "components" / "__init__.py",
                                              submodule_search_locations=[str(root / "components")])
module = importlib.util.module_from_spec(spec)
sys.modules["hypoid.components"] = module
spec.loader.exec_module(module)
assert Path(hypoid.__file__).resolve().is_relative_to(root.resolve()), hypoid.__file__

import panel as pn
from hypoid.components.dashboard import Dashboard, ensure_thread_pool

ensure_thread_pool()
pn.serve(lambda: Dashboard().template(), port=port, address="127.0.0.1", threaded=False, show=False,
         websocket_origin=[f"127.0.0.1:{port}"])  # (as `hypoid serve`: the event loop on the main thread)
'''


def cpu_seconds() -> dict[int, tuple[int, float]]:
    """{pid: (parent pid, CPU seconds so far)} of every process."""
    out, tick = {}, os.sysconf("SC_CLK_TCK")
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()
        out[int(stat.parent.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    return out


def tree_cpu(procs: dict, root: int, exclude: int | None = None) -> float:
    """CPU seconds of the descendants of ``root`` (itself excluded) minus the subtree of ``exclude``."""
    def under(pid, top):
        while pid in procs and pid != top and pid > 1:
            pid = procs[pid][0]
        return pid == top

    return sum(cpu for pid, (_, cpu) in procs.items()
               if pid != root and under(pid, root) and not (exclude and (pid == exclude or under(pid, exclude))))


def server_and_browser_cpu(server: int) -> tuple[float, float]:
    """CPU seconds so far of the server process (with any children) and of the rest of this
    process's descendants (Chromium, the Playwright driver)."""
    procs, me = cpu_seconds(), os.getpid()
    rest = tree_cpu(procs, me, exclude=server)
    return tree_cpu(procs, me) - rest, rest


@contextmanager
def served(tree: Path, log_path: Path):
    """The dashboard of ``tree`` served in a subprocess; yields (url, process)."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("HYPOID_MAX_WORK", "PYTHONPATH")}
    with open(log_path, "w") as log:
        proc = subprocess.Popen([sys.executable, "-c", SERVER, str(tree), str(port)], cwd=str(tree), env=env,
                                stdout=log, stderr=subprocess.STDOUT)
    try:
        _wait_listening(port, timeout=120)
        yield f"http://127.0.0.1:{port}/", proc
    except TimeoutError:
        raise RuntimeError(f"the server of {tree} did not start: {log_path.read_text()[-2000:]}") from None
    finally:
        stop_process(proc, 20)


def page_tp(page) -> float | None:
    query = urllib.parse.parse_qs(urllib.parse.urlparse(page_url(page)).query)
    return float(query["tp"][0]) if "tp" in query else None


def open_page(page, url: str) -> float:
    t0 = time.perf_counter()
    page.goto(url, timeout=600_000)  # a new tree's first view compiles its kernels (minutes)
    wait_for_spectra(page, timeout=600)
    return time.perf_counter() - t0


def steps_on(page, server: int, steps: int, pause: float, label: str, key: str = "ArrowRight") -> dict:
    handle = slider_handle(page, "tp-slider")
    handle.focus()
    lat, arrivals, server_cpu, browser_cpu = [], [], [], []
    for i in range(steps):
        s0, b0 = server_and_browser_cpu(server)
        arm_timer(page)
        page.keyboard.press(key)
        dt, arrived = timer_result(page, split=True)
        time.sleep(pause)  # a person looks before moving again; the inspector and jumps finish meanwhile
        s1, b1 = server_and_browser_cpu(server)
        lat.append(dt)
        arrivals.append(arrived)
        server_cpu.append(s1 - s0)
        browser_cpu.append(b1 - b0)
        tp = page_tp(page)
        print(f"{label} step {i + 1:2d}: Tp -> {tp if tp is None else f'{tp:.2f}'}  slider-to-spectra "
              f"{dt * 1000:6.0f} ms (data in page at {arrived * 1000:4.0f} ms); CPU of the step: server "
              f"{server_cpu[-1]:.2f} s, browser {browser_cpu[-1]:.2f} s", flush=True)
    return {"latencies_s": lat, "arrivals_s": arrivals, "server_cpu_s": server_cpu, "browser_cpu_s": browser_cpu}


def measure_tree(tree: Path, steps: int, pause: float, label: str, log_dir: Path, warmup: int = 2) -> dict:
    """One round of one tree: serve it, a warm-up page (``warmup`` steps), then ``steps`` measured."""
    with served(tree, log_dir / f"{label}.log") as (url, proc), browser_page() as page:
        first = open_page(page, url)
        steps_on(page, proc.pid, warmup, pause, f"{label} (warm-up)")
        page.goto("about:blank")
        second = open_page(page, url)
        time.sleep(pause)  # let the first page settle (inspector, verdict)
        r = steps_on(page, proc.pid, steps, pause, label)
        r.update(first_view_s=first, warm_view_s=second, console_errors=list(page.errors))
    return r


def summary(r: dict) -> dict:
    lat = sorted(r["latencies_s"])
    return {"median_s": statistics.median(lat), "p90_s": lat[int(0.9 * (len(lat) - 1))], "max_s": lat[-1],
            "median_arrival_s": statistics.median(r["arrivals_s"]),
            "median_server_cpu_s": statistics.median(r["server_cpu_s"]),
            "median_browser_cpu_s": statistics.median(r["browser_cpu_s"]), "steps": len(lat)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=15)
    ap.add_argument("--pause", type=float, default=1.5, help="seconds between slider steps")
    ap.add_argument("--base", metavar="REF", help="also measure this git ref (previous release), alternating")
    ap.add_argument("--rounds", type=int, default=1, help="rounds per tree (alternating with --base)")
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    trees = {"current": ROOT}
    if args.base:
        trees = {f"base {args.base}": worktree(args.base), "current": ROOT}
    runs: dict[str, dict] = {name: {} for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for rnd in range(args.rounds):
            order = list(trees) if rnd % 2 == 0 else list(trees)[::-1]
            for name in order:
                r = measure_tree(trees[name], args.steps, args.pause, f"[{name}, round {rnd + 1}]", Path(tmp))
                for k, v in r.items():
                    runs[name].setdefault(k, []).extend(v if isinstance(v, list) else [v])
    load = os.getloadavg()
    print()
    results = {}
    for name, r in runs.items():
        s = results[name] = {**summary(r), **r}
        print(f"{name}: slider-to-spectra over {s['steps']} steps: median {s['median_s'] * 1000:.0f} ms, "
              f"p90 {s['p90_s'] * 1000:.0f} ms, max {s['max_s'] * 1000:.0f} ms (new data in the page at median "
              f"{s['median_arrival_s'] * 1000:.0f} ms, the rest is painting); CPU per step ({args.pause:g} s "
              f"aftermath included): server {s['median_server_cpu_s']:.2f} s, browser "
              f"{s['median_browser_cpu_s']:.2f} s; warm first view {statistics.median(r['warm_view_s']):.2f} s")
        if r["console_errors"]:
            print(f"  console errors: {r['console_errors']}")
    if args.base:
        b, c = (results[n] for n in trees)
        print(f"ratios base/current (same run): median {b['median_s'] / c['median_s']:.2f}x, p90 "
              f"{b['p90_s'] / c['p90_s']:.2f}x, data in the page {b['median_arrival_s'] / c['median_arrival_s']:.2f}x, "
              f"server CPU {b['median_server_cpu_s'] / c['median_server_cpu_s']:.2f}x, browser CPU "
              f"{b['median_browser_cpu_s'] / c['median_browser_cpu_s']:.2f}x")
    print(f"goal: median <= 200 ms, p90 <= 300 ms; load average {load[0]:.1f} on {os.cpu_count()} cores")
    if args.json:
        Path(args.json).write_text(json.dumps({"runs": results, "loadavg": load, "cpus": os.cpu_count()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
