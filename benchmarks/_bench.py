"""Shared helpers of the benchmark scripts: machine and version record, JSON output, timing."""

from __future__ import annotations

import json
import os
import platform
import time


def machine() -> dict:
    """CPU model, core count, platform and the versions of the numerical stack."""
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = {}
    for name in ("jax", "jaxlib", "diffrax", "equinox", "numpy", "railjax"):
        try:
            versions[name] = __import__(name).__version__
        except Exception:  # noqa: BLE001 - optional packages
            versions[name] = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }


def best_time(fn, repeats: int = 3) -> float:
    """Smallest wall time of `repeats` calls of fn() (fn blocks until its result is ready), s."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def write_json(path: str | None, payload: dict) -> None:
    if path:
        with open(path, "w") as fh:
            json.dump(payload, fh, indent=2, default=float)
        print(f"wrote {path}")


def print_table(rows: list[dict], columns: list[tuple[str, str, str]]) -> None:
    """rows of dicts; columns: (key, header, format)."""
    widths = [max(len(h), 10) for _, h, _ in columns]
    print("  ".join(h.rjust(w) if i else h.ljust(28) for i, ((_, h, _), w) in enumerate(zip(columns, widths))))
    for r in rows:
        cells = []
        for i, ((k, _, f), w) in enumerate(zip(columns, widths)):
            v = r.get(k)
            s = "-" if v is None else (format(v, f) if f else str(v))
            cells.append(s.ljust(28) if i == 0 else s.rjust(w))
        print("  ".join(cells), flush=True)


def run_child(cmd: list[str], label: str) -> dict | None:
    """Run a benchmark's child process (its own peak memory, its own JAX state) and return the
    JSON it prints on a line starting with "RESULT ", or None (printing its stderr) on failure."""
    import json
    import subprocess

    proc = subprocess.run(cmd, capture_output=True, text=True)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode != 0 or not line:
        print(f"{label}: failed\n{proc.stderr[-3000:]}")
        return None
    return json.loads(line[0][len("RESULT "):])
