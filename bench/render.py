"""Collect the benchmark's outputs into bench/results.json and render bench/RESULTS.md and the
SVG plots (cost against the number of poses and of rows).

    python render.py OUT_DIR BENCH_DIR
"""

from __future__ import annotations

import datetime as dt
import importlib.metadata as md
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt  # noqa: E402

ARMS = {"arm6": "ROMER Infinite 2.0, 6 axes (`machines/romer-infinite-2.0.toml`)",
        "arm7": "7-axis arm with errors in every parameter (`examples/truth/arm7-errors.toml`)"}
FK_GOAL_RATIO = 20.0
FLOOR_GOAL = 2.0
PY_GOAL = 1.5
IDENT_GOAL_RATIO = 20.0

# ---------------------------------------------------------------- the FK floor (see RESULTS.md)
# Vector instructions per pose of armcal's kernel (crates/armcal/src/kinematics/fk.rs), by the
# execution pipes of AMD Zen 3 (2 FMA/multiply pipes, 2 add pipes, 256 bits = 4 f64 each):
SINCOS_FMA_PIPE = 15 + 4  # 15 FMAs (reduction 3, sine 6, cosine 6) + 4 multiplies (z, r z, z/2, z z)
SINCOS_ADD_PIPE = 1 + 5  # theta + theta0, then n, 1 - hz, (1 - w), - hz, w + ...
SINCOS_LOGIC = 11  # quadrant: and / compare / blend / sign flips on the integer bits
LINK_FMA_PIPE = 8  # RotX with + (b, d) folded in: 4 fma; RotZ: 2 mul + 2 fma
LINK_ADD_PIPE = 1  # x + a
BASE_FMA_PIPE, BASE_ADD_PIPE = 9, 0  # each coordinate: 3 fma with the translation folded in
FMA_PIPES, ALL_PIPES, LANES = 2, 4, 4


def floor_cycles_per_pose(dof: int) -> dict:
    fma = dof * (SINCOS_FMA_PIPE + LINK_FMA_PIPE) + BASE_FMA_PIPE
    add = dof * (SINCOS_ADD_PIPE + LINK_ADD_PIPE) + BASE_ADD_PIPE
    logic = dof * SINCOS_LOGIC
    flops = dof * (2 * 15 + 4 + 6) + dof * (2 * 4 + 4 + 3) + (2 * 6 + 3 + 3)
    by_fma = fma / FMA_PIPES / LANES
    by_all = (fma + add + logic) / ALL_PIPES / LANES
    return {"fma_pipe_ops": fma, "add_pipe_ops": add, "logic_ops": logic, "flops": flops,
            "cycles_by_fma_pipes": by_fma, "cycles_by_all_pipes": by_all,
            "cycles_per_pose": max(by_fma, by_all)}


def load(path: Path):
    return json.loads(path.read_text()) if path.exists() else None


def sh(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip()
    except OSError:
        return ""


def machine_info(out: Path) -> dict:
    lscpu = dict(line.split(":", 1) for line in sh(["lscpu"]).splitlines() if ":" in line)
    lscpu = {k.strip(): v.strip() for k, v in lscpu.items()}
    flags = lscpu.get("Flags", "").split()
    versions = {}
    for pkg in ["pin", "roboticstoolbox-python", "pybotics", "scipy", "numpy", "matplotlib", "armcal"]:
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    start, end = load(out / "run_start.json") or {}, load(out / "run_end.json") or {}
    return {
        "date_utc": start.get("utc") or dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "run_end_utc": end.get("utc"),
        "load_at_start": start.get("load_1_5_15"), "load_at_end": end.get("load_1_5_15"),
        "cpu_model": lscpu.get("Model name"),
        "cpu_family_model": f"{lscpu.get('CPU family')}/{lscpu.get('Model')}",
        "cpus": lscpu.get("CPU(s)"), "threads_per_core": lscpu.get("Thread(s) per core"),
        "hypervisor": lscpu.get("Hypervisor vendor"),
        "avx2": "avx2" in flags, "fma": "fma" in flags, "avx512f": "avx512f" in flags,
        "load_average_1_5_15": list(os.getloadavg()),
        "kernel": platform.release(), "python": sys.version.split()[0],
        "rustc": sh(["rustc", "--version"]), "gxx": sh(["g++", "--version"]).splitlines()[0:1],
        "versions": versions,
        "clock_ghz_measured": (load(out / "clock.json") or {}).get("clock_ghz"),
        "tsc_ghz": float(lscpu.get("BogoMIPS", "0") or 0) / 2000.0,
        # AMD family 25 models 0-15 are Zen 3 (Milan): the pipes the floor counts on
        "core": "Zen 3" if lscpu.get("CPU family") == "25" and int(lscpu.get("Model", "99")) < 16
        else "not Zen 3: the floor below assumes Zen 3's pipes",
    }


def ns(seconds: float, poses: int) -> float:
    return 1e9 * seconds / poses


def fk_row(label: str, call: str, kind: str, pts: list[tuple[int, float]]) -> dict:
    """One implementation: its figure at the largest count timed and at its best count."""
    largest = max(pts, key=lambda p: p[0])
    best = min(pts, key=lambda p: p[1])
    return {"label": label, "call": call, "kind": kind, "largest": largest, "best": best}


def fk_rows(out: Path, key: str) -> dict:
    """Every FK figure of one arm (rows of `fk_row`), and the plot series (poses, ns per pose)."""
    rust = load(out / f"fk_armcal_{key}.json")
    pincpp = load(out / f"fk_pincpp_{key}.json")
    peers = load(out / f"fk_peers_{key}.json") or {"peers": {}, "checks": {}}
    rows, series = [], {}
    if rust:
        rows.append(fk_row("armcal (Rust)", "`Chain::fk`, one pose per call", "single",
                           [(t["calls"], t["ns_per_pose"]) for t in rust["single"]]))
        series["armcal fk_batch, one core"] = [(b["poses"], ns(b["one_core_s"], b["poses"])) for b in rust["batch"]]
        series[f"armcal fk_batch_par, {rust['threads']} threads"] = [
            (b["poses"], ns(b["parallel_s"], b["poses"])) for b in rust["batch"]]
        rows.append(fk_row("armcal (Rust)", "`Chain::fk_batch`, one core", "batch", series["armcal fk_batch, one core"]))
        rows.append(fk_row("armcal (Rust)", f"`Chain::fk_batch_par`, {rust['threads']} threads", "par",
                           series[f"armcal fk_batch_par, {rust['threads']} threads"]))
    p = peers["peers"]
    if "armcal_py" in p:
        series["armcal Python Machine.fk"] = [(b["poses"], ns(b["s"], b["poses"])) for b in p["armcal_py"]["batch"]]
        rows.append(fk_row("armcal (Python)", "`Machine.fk` on the (n, dof) array (deg)", "py",
                           series["armcal Python Machine.fk"]))
        rows.append(fk_row("armcal (Python)", "`Machine.fk`, one pose per call", "py1",
                           [(t["poses"], ns(t["s"], t["poses"])) for t in p["armcal_py"]["one_pose_per_call"]]))
    if pincpp:
        series["Pinocchio C++"] = [(b["poses"], ns(b["one_core_s"], b["poses"])) for b in pincpp["batch"]]
        rows.append(fk_row(f"Pinocchio {pincpp['pinocchio_version']} C++",
                           "`forwardKinematics` + `oMi.act` in a loop, g++ -O3 -march=native", "peer",
                           series["Pinocchio C++"]))
    for name, short in [("pinocchio_py", "Pinocchio Python"), ("rtb", "rtb"), ("pybotics", "pybotics")]:
        if name not in p:
            continue
        for variant, timings in p[name]["variants"].items():
            series[f"{short}: {variant}"] = [(t["poses"], ns(t["s"], t["poses"])) for t in timings]
            rows.append(fk_row(p[name]["label"], variant, "peer", series[f"{short}: {variant}"]))
    return {"rows": rows, "series": series, "checks": peers.get("checks", {}), "rust": rust}


def pin_cpp_check(out: Path, key: str) -> float | None:
    rust, pincpp = load(out / f"fk_armcal_{key}.json"), load(out / f"fk_pincpp_{key}.json")
    if not (rust and pincpp):
        return None
    return max(abs(a - b) for ra, rb in zip(rust["check_xyz_mm"], pincpp["check_xyz_mm"]) for a, b in zip(ra, rb))


def fmt_ns(v: float) -> str:
    return f"{v:,.1f}" if v < 100 else f"{v:,.0f}"


def plot_fk(fk: dict, path: Path) -> None:
    fig, axes = plt.subplots(1, len(fk), figsize=(6.2 * len(fk), 4.6), sharey=True)
    axes = axes if len(fk) > 1 else [axes]
    for ax, (key, f) in zip(axes, fk.items()):
        for label, pts in f["series"].items():
            xs, ys = zip(*pts)
            style = "-o" if label.startswith("armcal") else "--s"
            ax.loglog(xs, ys, style, ms=4, label=label)
        ax.set_title(ARMS[key].split(" (")[0], fontsize=10)
        ax.set_xlabel("poses per call (or per loop)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("ns per pose")
    axes[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.suptitle("Forward kinematics: cost per pose against the number of poses", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, format=path.suffix[1:], **({"metadata": {"Date": None}} if path.suffix == ".svg" else {}))
    plt.close(fig)


def plot_identify(ident: list[dict], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    rows = [r["rows"] for r in ident]
    series = {
        "armcal identify, one thread": [r["armcal_one_s"] for r in ident],
        "armcal identify, 2 threads": [r["armcal_pool_s"] for r in ident],
        "armcal identify given scipy's unknowns, 2 threads": [(r.get("given") or {}).get("pool_s") for r in ident],
        "scipy least_squares lm, analytic Jacobian": [r.get("lm") for r in ident],
        "scipy least_squares trf, analytic Jacobian": [r.get("trf") for r in ident],
        "scipy least_squares lm, 2-point differences": [r.get("lm_2point") for r in ident],
    }
    for label, ys in series.items():
        pts = [(x, y) for x, y in zip(rows, ys) if y is not None]
        if pts:
            xs, yv = zip(*pts)
            ax.loglog(xs, yv, "-o" if label.startswith("armcal") else "--s", ms=4, label=label)
    ax.set_xlabel("rows (nest and sphere seatings)")
    ax.set_ylabel("seconds per identification")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Identification of the 7-axis arm: cost against the number of rows", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, format=path.suffix[1:], **({"metadata": {"Date": None}} if path.suffix == ".svg" else {}))
    plt.close(fig)


def main() -> None:
    out, bench = Path(sys.argv[1]), Path(sys.argv[2])
    machine = machine_info(out)
    clock = machine["clock_ghz_measured"] or 0.0
    fk = {key: fk_rows(out, key) for key in ARMS if (out / f"fk_armcal_{key}.json").exists()}

    ident = []
    for path in sorted(out.glob("identify_armcal_*.json"), key=lambda p: int(p.stem.split("_")[-1])):
        a = load(path)
        s = load(out / path.name.replace("armcal", "scipy")) or {}
        entry = {"rows": a["rows"], "residuals": s.get("residuals"), "free": s.get("free"),
                 "armcal_one_s": a["timing"]["one_thread_s"], "armcal_pool_s": a["timing"]["pool_s"],
                 "pool_threads": a["timing"]["pool_threads"],
                 "given": a["timing"].get("given"),
                 "armcal_iterations": a["armcal"]["iterations"], "armcal_rms_mm": a["armcal"]["residual_rms_mm"],
                 "rms_at_armcal_solution_mm": s.get("rms_at_armcal_solution_mm"),
                 "jacobian_check_rel": s.get("jacobian_check_rel")}
        for m in ("lm", "trf", "lm_2point"):
            if m in s:
                entry[m] = s[m]["s"]
                entry[f"{m}_agreement"] = s[m]["agreement"]
                entry[f"{m}_nfev"] = s[m]["nfev"]
                entry[f"{m}_rms_mm"] = s[m]["rms_mm"]
        ident.append(entry)
    blas_all = load(out / "scipy_blas_all_3000.json")
    if blas_all and "lm" in blas_all:
        for e in ident:
            if e["rows"] == blas_all["rows"]:
                e["lm_blas_all"] = blas_all["lm"]["s"]
                e["blas_all_threads"] = blas_all.get("blas_threads")
    mc_a, mc_s = load(out / "mc_armcal.json"), load(out / "mc_scipy.json")
    pyb = load(out / "points_pybotics.json")

    results = {"machine": machine, "fk": {k: {"rows": v["rows"], "series": v["series"], "checks": v["checks"],
                                              "pinocchio_cpp_check_max_mm": pin_cpp_check(out, k)} for k, v in fk.items()},
               "identify": ident,
               "monte_carlo": {"armcal": mc_a and mc_a["timing"], "scipy": mc_s and mc_s.get("monte_carlo")},
               "pybotics_calibration": pyb,
               "floor": {k: floor_cycles_per_pose(v["rust"]["dof"]) for k, v in fk.items()}}
    (bench / "results.json").write_text(json.dumps(results, indent=1))
    if fk:
        plot_fk(fk, bench / "fk_cost.svg")
    if ident:
        plot_identify(ident, bench / "identify_cost.svg")

    md_lines = render_md(machine, clock, fk, ident, mc_a, mc_s, results, out, pyb)
    (bench / "RESULTS.md").write_text("\n".join(md_lines) + "\n")


def render_md(machine, clock, fk, ident, mc_a, mc_s, results, out, pyb) -> list[str]:
    L = []
    v = machine["versions"]
    load1, load5, _ = machine["load_average_1_5_15"]
    load_text = (f"{machine['load_at_start']} at the start and {machine['load_at_end']} at the end of the timings"
                 if machine.get("load_at_start") else f"{load1:.1f} / {load5:.1f} when rendered")
    L += ["# armcal against its peers", "",
          "Produced by `bash bench/run.sh` (issue 10); every figure below is in `bench/results.json`.",
          "One machine, one run, the same arms, poses and rows for everyone.", "",
          "## The machine", "",
          f"* {machine['date_utc']} (timings until {machine.get('run_end_utc') or '?'}); CPU `{machine['cpu_model']}` (family/model {machine['cpu_family_model']}, "
          f"{machine['core']}), {machine['cpus']} CPUs, {machine['threads_per_core']} thread per core, "
          f"{machine['hypervisor'] or 'no'} hypervisor; AVX2 {'yes' if machine['avx2'] else 'no'}, "
          f"FMA {'yes' if machine['fma'] else 'no'}, AVX-512 {'yes' if machine['avx512f'] else 'no'}.",
          f"* Clock while busy, measured by the harness (`clock`: a chain of dependent f64 additions at "
          f"3 cycles each, best of 400 runs of 10^6 additions): **{clock:.2f} GHz**.",
          f"* **Shared machine**: two cores shared with other engineers' builds (load average 1 / 5 / 15 min "
          f"{load_text}). Every figure is the best of several "
          "repetitions, which removes most but not all of the interference; ratios are taken within "
          "the same run.",
          f"* {machine['rustc']}; {' '.join(machine['gxx'])}; Python {machine['python']}; "
          f"pin {v['pin']}, roboticstoolbox-python {v['roboticstoolbox-python']}, pybotics {v['pybotics']}, "
          f"scipy {v['scipy']}, numpy {v['numpy']}; peers' BLAS on one thread (`OPENBLAS_NUM_THREADS=1`).", ""]

    head_at = len(L)
    head: list[str] = []
    L += ["## Forward kinematics", "",
          "The probe-ball centre of 10^6 poses drawn uniformly within the joint ranges (`bench/poses.py`, "
          "seed 1, written once to `bench/out/poses_*.f64` and read by every implementation). "
          "Each peer's model of the arm is checked against armcal's coordinates before it is timed "
          "(the check is printed by the run and listed below). Peers without a batch call are timed in "
          "a loop over fewer poses (the count is in the table): for a loop the cost per pose does not "
          "depend on the count, and per-pose times are what is compared. "
          "Ratio = the peer's time per pose / armcal's (`fk_batch` on one core; the last column against "
          "`Chain::fk`, one pose per call).", ""]
    for key, f in fk.items():
        rows = f["rows"]
        by_kind = {r["kind"]: r for r in rows if r["kind"] != "peer"}
        batch, single = by_kind["batch"], by_kind["single"]
        L += [f"### {ARMS[key]}", "",
              "| implementation | call | ns per pose, best count (poses per call) | ns per pose, largest count (poses) "
              "| peer / armcal batch, best | peer / armcal batch, largest | peer / armcal one pose |",
              "|---|---|---:|---:|---:|---:|---:|"]
        for r in rows:
            (nb, tb), (nl, tl) = r["best"], r["largest"]
            L.append(f"| {r['label']} | {r['call']} | {fmt_ns(tb)} ({nb:,}) | {fmt_ns(tl)} ({nl:,}) | "
                     f"{tb / batch['best'][1]:,.1f} | {tl / batch['largest'][1]:,.1f} | {tb / single['best'][1]:,.2f} |")
        peer_rows = [r for r in rows if r["kind"] == "peer"]
        fl = results["floor"][key]
        floor_ns = fl["cycles_per_pose"] / clock if clock else float("nan")
        if peer_rows:
            fastest = min(peer_rows, key=lambda r: r["best"][1])
            fastest_l = min(peer_rows, key=lambda r: r["largest"][1])
            ratio_b = fastest["best"][1] / batch["best"][1]
            ratio_l = fastest_l["largest"][1] / batch["largest"][1]
            head.append(f"* FK, {ARMS[key].split(' (')[0]}: `fk_batch` on one core {fmt_ns(batch['best'][1])} ns "
                        f"per pose, **{ratio_b:.1f}x faster** than the fastest peer ({fastest['label']}, "
                        f"{fmt_ns(fastest['best'][1])} ns; goal 20x: {'met' if min(ratio_b, ratio_l) >= FK_GOAL_RATIO else 'not met'}), "
                        f"at **{batch['best'][1] / floor_ns:.1f}x** the floor of {floor_ns:.2f} ns (goal 2x: "
                        f"{'met' if batch['best'][1] / floor_ns <= FLOOR_GOAL else 'not met'}).")
            L += ["", f"* Fastest peer call: {fastest['label']} ({fastest['call']}), {fmt_ns(fastest['best'][1])} ns "
                      f"per pose; armcal's `fk_batch` on one core is **{ratio_b:.1f} times faster** per pose at the "
                      f"best counts ({ratio_l:.1f} times at 10^6 poses against the peers' largest counts); goal "
                      f"{FK_GOAL_RATIO:.0f}: **{'met' if min(ratio_b, ratio_l) >= FK_GOAL_RATIO else 'NOT met'}**."]
        L.append(f"* Floor (below): {fl['cycles_per_pose']:.2f} cycles = {floor_ns:.2f} ns per pose at {clock:.2f} GHz; "
                 f"armcal's `fk_batch` on one core takes **{batch['best'][1] / floor_ns:.2f} x the floor** at its best "
                 f"count ({batch['largest'][1] / floor_ns:.2f} x at 10^6 poses); goal within {FLOOR_GOAL:.0f}x: "
                 f"**{'met' if batch['best'][1] / floor_ns <= FLOOR_GOAL else 'NOT met'}**.")
        if "py" in by_kind:
            py, par = by_kind["py"], by_kind["par"]
            r_l = py["largest"][1] / par["largest"][1]
            # the same count and the same path: the package runs fk_batch on one thread below
            # 10,000 poses and fk_batch_par from there on
            rust_one = dict(f["series"]["armcal fk_batch, one core"])
            rust_par = dict(next(v for k, v in f["series"].items() if k.startswith("armcal fk_batch_par")))
            per_count = [(n, t / (rust_one[n] if n < 10_000 else rust_par[n]))
                         for n, t in f["series"]["armcal Python Machine.fk"] if n in rust_one]
            head.append(f"  Python `Machine.fk` on 10^6 poses takes **{r_l:.2f}x** the time of the Rust batch call (goal 1.5x: "
                        f"{'met' if r_l <= PY_GOAL else 'not met'}).")
            L.append(f"* armcal's Python call on 10^6 poses takes **{r_l:.2f} x** the Rust batch call it wraps "
                     f"(`fk_batch_par`, same threads, same count); goal within {PY_GOAL}x: "
                     f"**{'met' if r_l <= PY_GOAL else 'NOT met'}**. Python / Rust at each count (one-core "
                     "`fk_batch` below 10,000 poses, `fk_batch_par` from there, as the package does): "
                     + ", ".join(f"{n:,}: {r:.2f}" for n, r in per_count)
                     + ". The degrees-to-radians conversion is inside the Python call.")
        checks = f["checks"]
        cpp = results["fk"][key]["pinocchio_cpp_check_max_mm"]
        L.append("* Checks against armcal before timing (tolerance 1e-9 mm): "
                 + "; ".join(f"{name} {c['max_error_mm']:.1e} mm over {c['poses']} poses"
                             + ("" if c["ok"] else " FAILED") for name, c in checks.items())
                 + (f"; Pinocchio C++ {cpp:.1e} mm over 16 poses." if cpp is not None else "."))
        L.append("")
    L += ["Why two counts: on this shared machine a call longer than a scheduler time slice (a few ms) "
          "is interrupted by the other processes, so every implementation's cost per pose rises from about "
          "10^4 poses per call on (the plot); the short calls, repeated and the best kept, are the "
          "figures of an undisturbed core. On a quiet machine both columns agree.", ""]

    L += ["![FK cost per pose against the number of poses](fk_cost.svg)", "",
          "### The floor", "",
          "armcal's kernel (`crates/armcal/src/kinematics/fk.rs`) per pose: for each joint one sine/cosine "
          "pair (Cody-Waite reduction by pi/2 and the fdlibm degree-6 polynomials, branch-free) and the "
          "link (`RotX(beta)` on (y, z), `+ (a, b, d)`, `RotZ(theta)` on (x, y)), then the base rotation "
          "and translation. Counted as AVX2 instructions, each doing 4 poses, by the Zen 3 pipe "
          "they need (2 FMA/multiply pipes, 2 add pipes, all 256 bits wide; integer and blend ops for the "
          "quadrant can issue on any of the four):", "",
          "| operations per pose (= AVX2 instructions per 4 poses) | FMA/mul pipe | add pipe | logic | flops (FMA = 2) |", "|---|---:|---:|---:|---:|",
          f"| one sine/cosine pair (with theta + theta0) | {SINCOS_FMA_PIPE} | {SINCOS_ADD_PIPE} | {SINCOS_LOGIC} | 40 |",
          f"| one link | {LINK_FMA_PIPE} | {LINK_ADD_PIPE} | 0 | 15 |",
          f"| base pose | {BASE_FMA_PIPE} | {BASE_ADD_PIPE} | 0 | 18 |"]
    for key in fk:
        fl = results["floor"][key]
        dof = fk[key]["rust"]["dof"]
        L.append(f"| **{dof} axes** | {fl['fma_pipe_ops']} | {fl['add_pipe_ops']} | {fl['logic_ops']} | {fl['flops']} |")
    L += ["",
          "The FMA/multiply pipes bind: floor = FMA-pipe instructions / (2 pipes x 4 lanes) cycles per "
          "pose (the bound over all four pipes, (FMA + add + logic) / (4 x 4), is lower). "
          + "; ".join(f"{fk[k]['rust']['dof']} axes: {results['floor'][k]['cycles_per_pose']:.2f} cycles "
                      f"(all pipes: {results['floor'][k]['cycles_by_all_pipes']:.2f})" for k in fk)
          + f". In ns at the measured clock ({clock:.2f} GHz; the TSC runs at "
          f"{machine['tsc_ghz']:.2f} GHz (BogoMIPS / 2), the boost clock of this virtual CPU is not "
          "visible). Assumptions: one core, no SMT; loads and stores free (72 bytes per pose for 6 axes, "
          "80 for 7: about 11 GB/s at the floor's rate, below the ~20 GB/s one Zen 3 core streams; "
          "assumed, not measured); the 4-lane vectors kept full. A kernel with a cheaper sine/cosine (fewer polynomial "
          "terms) would have a lower floor; this is the floor of the kernel armcal has.", ""]

    L += ["## Identification", "",
          "The problem of `crates/armcal/benches/identify.rs`: the 7-axis arm of the bench (`common::arm7`, "
          "nominal) and its truth with errors in every parameter (`common::with_errors`), four nests, a "
          "25 mm sphere and two calibrated lengths, `rows / 5` postures per target, 2 arcsec encoder and "
          "5 um probing noise, seed 7; every parameter a candidate (`IdentifyOptions::all(7)`), unweighted. "
          "The harness (`bench/harness`, which repeats the bench's setup) times `armcal::identify::identify` "
          "(the whole run: start values, the choice of what the data see, the solution, the statistics) "
          "on a one-thread pool and on the default pool, and exports the rows, the start and armcal's "
          "unknowns. `bench/identify_scipy.py` is a Python reference model of the same residuals "
          "(`identify/model.rs`: nest `FK - c`, sphere `|FK - c| - (D + ball)/2`, length "
          "`|c_a - c_b| - L`) with an analytic Jacobian (checked against central differences), over the "
          "unknowns armcal left free, from the same start (nominal machine, armcal's start centres), "
          "solved by `scipy.optimize.least_squares`: `lm` (MINPACK) and `trf` with the analytic Jacobian, "
          "and `lm` with scipy's default 2-point differences (what a user who writes no Jacobian gets). "
          "A second run, `given`, passes armcal exactly the machine parameters scipy solves for "
          "(`ParamSelection::of`, the free ones of the first run): the same unknowns, so its choice has "
          "nothing to hold, but it still confirms them, and computes the covariance and the point and "
          "length uncertainties, which scipy does not. "
          "Ratio = scipy's time / armcal's. scipy's MINPACK solver runs on one core whatever the machine "
          "has; armcal's default pool uses every core (here 2), and its one-thread figure is given too.", "",
          "| rows | residuals | free | armcal 1 thread (s) | armcal 2 threads (s) | armcal given, 2 threads (s) | scipy lm (s) | scipy trf (s) | scipy lm 2-point (s) | lm / armcal 1 thread | lm / armcal 2 threads | lm / armcal given, 2 threads | lm 2-point / armcal 2 threads |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for e in ident:
        def cell(k):
            return f"{e[k]:.4f}" if e.get(k) is not None else "-"
        given = (e.get("given") or {}).get("pool_s")

        def ratio(num, den):
            return f"{e[num] / den:.1f}" if e.get(num) and den else "-"
        given_cell = f"{given:.4f}" if given else "-"
        L.append(f"| {e['rows']:,} | {e['residuals']:,} | {e['free']} | {e['armcal_one_s']:.4f} | "
                 f"{e['armcal_pool_s']:.4f} | {given_cell} | {cell('lm')} | {cell('trf')} | {cell('lm_2point')} | "
                 f"{ratio('lm', e['armcal_one_s'])} | {ratio('lm', e['armcal_pool_s'])} | {ratio('lm', given)} | "
                 f"{ratio('lm_2point', e['armcal_pool_s'])} |")
    blas = [e for e in ident if e.get("lm_blas_all") and int(e.get("blas_all_threads") or 1) > 1]
    for e in blas:
        gain = e["lm"] / e["lm_blas_all"]
        L += ["", f"scipy with its BLAS on {e['blas_all_threads']} threads ({e['rows']:,} rows, `lm`): "
              f"{e['lm_blas_all']:.4f} s against {e['lm']:.4f} s on one ({gain:.2f} times as fast). "
              "MINPACK's solver is sequential Fortran and the reference model's numpy work is elementwise: "
              "the ratios above are against scipy's one-thread figure."]
    given_rows = [e for e in ident if e.get("given")]
    if given_rows:
        L += ["", "The `given` runs end at armcal's first solution: the largest difference of a value, in its "
              "standard uncertainty, is " + ", ".join(f"{e['given']['max_diff_over_std']:.1e} ({e['rows']:,} rows)"
                                                     for e in given_rows) + "."]
    L += ["", "Agreement of the solutions (free unknowns; std = armcal's standard uncertainty of each):", "",
          "| rows | RMS, armcal (mm) | RMS of the reference at armcal's solution (mm) | scipy lm: max diff mm / rad / in std | scipy trf | scipy lm 2-point | Jacobian vs differences |",
          "|---:|---:|---:|---|---|---|---:|"]
    for e in ident:
        def agree(m):
            a = e.get(f"{m}_agreement")
            return (f"{a['max_abs_diff_mm']:.1e} / {a['max_abs_diff_rad']:.1e} / {a['max_diff_over_std']:.1e}"
                    if a else "-")
        jc = f"{e['jacobian_check_rel']:.1e}" if e.get("jacobian_check_rel") is not None else "-"
        L.append(f"| {e['rows']:,} | {e['armcal_rms_mm']:.6e} | {e['rms_at_armcal_solution_mm']:.6e} | {agree('lm')} | "
                 f"{agree('trf')} | {agree('lm_2point')} | {jc} |")
    goal_rows = [e for e in ident if e["rows"] in (3000, 30000) and e.get("lm")]
    if goal_rows:
        def verdict(key):
            return all(e["lm"] / e[key] >= IDENT_GOAL_RATIO for e in goal_rows)
        threads = goal_rows[0]["pool_threads"]
        head.append("* Identification (7 axes, same residuals, same solution to "
                    + ", ".join(f"{e['lm_agreement']['max_abs_diff_mm']:.0e} mm at {e['rows']:,} rows" for e in goal_rows)
                    + f"): scipy `lm` with the analytic Jacobian / armcal on the machine's {threads} threads = "
                    + ", ".join(f"**{e['lm'] / e['armcal_pool_s']:.1f}x** ({e['rows']:,} rows)" for e in goal_rows)
                    + f" (goal 20x: {'met' if verdict('armcal_pool_s') else 'not met'}); on one thread "
                    + ", ".join(f"{e['lm'] / e['armcal_one_s']:.1f}x" for e in goal_rows)
                    + "; with scipy's default differences "
                    + ", ".join(f"{e['lm_2point'] / e['armcal_pool_s']:.1f}x" for e in goal_rows if e.get("lm_2point"))
                    + ".")
        L += ["", "Goal (issue 10): identification at least 20 times faster than scipy on the same problem. "
              + "; ".join(f"{e['rows']:,} rows: scipy lm with the analytic Jacobian / armcal = "
                          f"{e['lm'] / e['armcal_pool_s']:.1f} on {threads} threads, {e['lm'] / e['armcal_one_s']:.1f} on one"
                          for e in goal_rows)
              + f": **{'met' if verdict('armcal_pool_s') else 'NOT met'}** on the machine's {threads} threads, "
              f"**{'met' if verdict('armcal_one_s') else 'not met'}** on one. "
              "armcal's figure is its whole identification (the choice of the free unknowns among every "
              "candidate at the start and its confirmation at the solution, covariance, and the uncertainty "
              "of points and lengths); scipy's is one solve of the already-chosen unknowns."]
    L += ["", "![Identification cost against the number of rows](identify_cost.svg)", ""]
    if pyb:
        L += ["### pybotics' calibration, where it fits", "",
              "pybotics calibrates from tool positions measured in the arm's frame; it has no nests, "
              "spheres or lengths, so it gets the variant it can take: the same arm and truth, "
              f"{pyb['rows']} reference-instrument points (harness `identify-points`: 5 um and 2 arcsec "
              "noise, seed 7), armcal identifying every parameter from them (instrument frame = arm "
              "frame), pybotics fitting its MDH model of the nominal arm (every MDH parameter, tool "
              f"position, world frame: {pyb['unknowns']} unknowns) with `optimize_accuracy` through "
              "`least_squares(method='lm')` and finite differences, as its example does. The models "
              "differ, so the fit is compared, not the parameters.", "",
              "| | time | RMS point distance after (mm) |", "|---|---:|---:|",
              f"| armcal `identify`, one thread | {pyb['armcal_one_thread_s'] * 1e3:.1f} ms | {pyb['armcal_rms_mm']:.5f} |",
              f"| pybotics `optimize_accuracy` + `least_squares` | {pyb['s']:.1f} s ({pyb['cpu_s']:.1f} s CPU) | {pyb['rms_mm']:.5f} |",
              "", f"pybotics / armcal: **{pyb['cpu_s'] / pyb['armcal_one_thread_s']:,.0f} times** (pybotics' CPU "
              f"time, which the shared machine does not inflate, against armcal's best wall time); from "
              f"{pyb['start_rms_mm']:.3f} mm at the nominal model, pybotics ends "
              f"{100 * (pyb['rms_mm'] / pyb['armcal_rms_mm'] - 1):.1f} % above armcal's RMS, after "
              f"{pyb['nfev']} evaluations of its model (finite differences included). Its path, and so "
              "its time, varies between runs: in the run of 16 December (the same points but for "
              "rounding, as armcal's FK did not yet fuse multiply-adds) it stopped after 38 "
              "evaluations, 14.5 s CPU, 0.09 % above armcal.", ""]

    if pyb:
        head.append(f"* pybotics' calibration on {pyb['rows']} instrument points: {pyb['cpu_s']:.1f} s CPU against "
                    f"armcal's {pyb['armcal_one_thread_s'] * 1e3:.1f} ms; pybotics' RMS "
                    f"{100 * (pyb['rms_mm'] / pyb['armcal_rms_mm'] - 1):.1f} % above armcal's.")
    L += ["## Monte Carlo", ""]
    if mc_a:
        t = mc_a["timing"]
        L.append(f"armcal: the bench's 300-row problem with the noise model and {t['trials']:,} Monte Carlo "
                 f"trials, {t['pool_threads']} threads: **{t['with_monte_carlo_s']:.2f} s** "
                 f"({t['without_monte_carlo_s'] * 1e3:.1f} ms of it the identification itself, "
                 f"{t['per_trial_s'] * 1e3:.2f} ms per trial).")
        if mc_s and mc_s.get("monte_carlo"):
            s = mc_s["monte_carlo"]
            head.append(f"* Monte Carlo, {t['trials']:,} trials of the 300-row problem: armcal {t['with_monte_carlo_s']:.2f} s "
                        f"on {t['pool_threads']} threads; scipy about {s['per_trial_s'] * t['trials']:.0f} s "
                        f"(**{s['per_trial_s'] / t['per_trial_s']:.1f}x**, extrapolated from {s['trials_timed']} trials).")
            L.append(f"scipy (the reference model, `lm`, analytic Jacobian, one thread): {s['trials_timed']} trials "
                     f"timed, {s['per_trial_s'] * 1e3:.1f} ms per trial, so {t['trials']:,} trials would take "
                     f"about {s['per_trial_s'] * t['trials']:.0f} s: **{s['per_trial_s'] / t['per_trial_s']:.1f} "
                     f"times armcal's per trial** (armcal on {t['pool_threads']} threads; per core about "
                     f"{s['per_trial_s'] / (t['per_trial_s'] * t['pool_threads']):.1f} times). A scipy trial "
                     "perturbs the rows' joint angles by the encoder noise and solves again from the solution; "
                     "armcal's re-simulates every row (inverse kinematics to the nests and sphere, both noises) "
                     "and solves the weighted problem: armcal's trial does more.")
    L += ["", "## How each peer is called, and what is missing", "",
          "* **Pinocchio** (`pin` from PyPI): a chain of revolute-Z joints whose placements are armcal's "
          "constant link transforms (`bench/model.py`, `joint_placements`), the tip a point of the last "
          "joint's frame. Python: `pin.forwardKinematics` then `data.oMi[last].act(tip)` per pose (the "
          "bindings have no batch call); `framesForwardKinematics` with an operational frame was timed "
          "too (in results.json). C++ (`bench/pin_fk.cpp`): the same model read from a text file, "
          "`pinocchio::forwardKinematics` + `oMi.act` in a loop, built with g++ -O3 -march=native "
          "header-only against the wheel's headers (`site-packages/cmeel.prefix/include`); boost comes "
          "from `cmeel-boost` (a dependency of pin), but the pin wheel does not depend on Eigen's headers, "
          "so `cmeel-eigen` is installed explicitly (bench/requirements.txt).",
          "* **roboticstoolbox-python**: the product of the link transforms as an `ETS` (`rtb_ets`: "
          "`tx ty tz Rz Ry Rx` of the base, then per link `Rz(theta0) Rz(q) tz(d) ty(b) tx(a) Rx(beta)`, "
          "zero elements left out), evaluated by its C extension: `ETS.eval(q)` per pose and "
          "`ETS.fkine(Q)` on the whole (m, n) array; both are listed.",
          "* **pybotics**: modified DH cannot hold the extra Y offset link by link, so each joint frame is "
          "turned about and moved along its axis until its X axis is the common normal to the next axis "
          "(`to_mdh`): an exact MDH model with the same number of links, world frame and tool position. "
          "`Robot.fk(q)` per pose (no batch call). pybotics 3.1.2's metadata asks numpy < 2 while pin needs "
          "numpy 2, so it is installed with `--no-deps`; its FK checks to 1e-12 mm on numpy 2.",
          "* **pybotics' calibration** does not fit the nest/sphere/length problem: `pybotics.optimization` "
          "fits MDH, tool and world parameters to measured tool positions (reference-instrument points); "
          "it is timed on that variant (above).",
          "* **armcal Python** (`crates/armcal-py`, built by `maturin build --release`): `Machine.fk` on "
          "the (n, dof) array in degrees; it releases the GIL and runs `fk_batch` in parallel chunks from "
          "10,000 poses.",
          "* The Rust harness calls only the public API (`Chain::fk`, `fk_batch`, `fk_batch_par`, "
          "`identify`), so a faster kernel behind them is measured by running `bash bench/run.sh` again.",
          ""]
    L[head_at:head_at] = ["## Headline (best counts; details below)", ""] + head + [""]
    return L


if __name__ == "__main__":
    main()
