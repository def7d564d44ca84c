"""Web page benchmark: the page's API calls and page loads with N stored models.

    .venv/bin/python bench/bench_web.py [--models 200] [--rounds 5]

Stores ``--models`` models (copies of one identified dsn34 model over 50 antennas x 2 axes,
values perturbed, tests a year apart: tests/_web.py ``stored_fleet``), starts a real
``antid serve`` with a token on a free loopback port, then prints
1. the latency (median and best of ``--rounds``) of each API call a page makes;
2. with Debian's chromium on PATH (and playwright installed), each page's load: navigation to
   the page drawn (``window.antidReady``), median and best after a warm-up; the issue's
   budget is 300 ms.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _service_server import Server  # noqa: E402
from _web import drifted_logs, load_times, stored_fleet  # noqa: E402

TOKEN = "bench-token"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    from antid import load_antenna
    from antid.identification.pipeline import identify_logs

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        log = drifted_logs(tmp, factors=(1.0,), years=(2024,))[0]
        doc = identify_logs([str(log)], drive=load_antenna("dsn34")).model.to_dict()
        store = tmp / "store"
        store.mkdir()
        axis, ids = stored_fleet(store, doc, args.models)
        srv = Server(store, token=TOKEN, workers=1).start()
        try:
            antenna, axis_name = axis.removeprefix("/axes/").split("/")
            calls = {"fleet": ["/v1/antennas"], "trend": [f"/v1/antennas/{antenna}/axes/{axis_name}/trend"],
                     "model": [f"/v1/models/{ids[-1]}", f"/v1/models/{ids[-1]}/frf?n=400"],
                     "compare": [f"/v1/compare?a={ids[0]}&b={ids[1]}", f"/v1/models/{ids[0]}/frf?n=400"],
                     "logs": ["/v1/logs?limit=1000", "/v1/designs"], "(list)": ["/v1/models?limit=1000"]}
            print(f"{args.models} models stored; API latency, ms (median / best of {args.rounds}):")
            with srv.client() as c:
                for page, paths in calls.items():
                    for path in paths:
                        c.get(path).raise_for_status()
                        lat = []
                        for _ in range(args.rounds):
                            t = time.perf_counter()
                            c.get(path).raise_for_status()
                            lat.append(1000 * (time.perf_counter() - t))
                        print(f"  {page:8s} {path[:70]:72s} {statistics.median(lat):7.1f} / {min(lat):7.1f}")
            chromium = shutil.which("chromium")
            if chromium is None:
                print("no chromium on PATH: page loads not measured")
                return
            from playwright.sync_api import sync_playwright

            paths = ["/", axis, f"/models/{ids[-1]}", f"/compare?a={ids[0]}&b={ids[1]}", "/logs"]
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
                times = load_times(browser, srv.url, paths, TOKEN, rounds=args.rounds)
                browser.close()
            print(f"page load (navigation -> drawn), ms (median / best of {args.rounds}); budget 300 ms:")
            for path, t in times.items():
                print(f"  {path[:60]:62s} {statistics.median(t):7.1f} / {min(t):7.1f}")
        finally:
            srv.stop()


if __name__ == "__main__":
    main()
