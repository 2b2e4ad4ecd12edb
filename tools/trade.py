#!/usr/bin/env python3
"""The speed/accuracy trade of clscatter, measured (issue 4).

Sweeps every quality knob of the point method (spacing, cutoff eps, passes, march
step, iteration model, phase model) and the path tracer's samples per pixel, on the
built-in cloud and on a second scene (the bunny, when its glTF is given), and
compares each image with a high-spp path-traced reference of the same cloud.

Per run it records wall time (the sum of the stage times the CLI reports in
--stats: points, solve and render; not the OpenCL program build or the file
write), points, interactions per pass, and three errors against the reference,
computed on the linear RGB composited over the sky colour:
  rel_mse  sum (x - ref)^2 / sum ref^2
  mare     mean |x - ref| / (ref + 0.01)
  flip     mean HDR-FLIP (PyPI flip-evaluator)
It writes a CSV, draws the Pareto front of FLIP against time (one curve per
method, one panel per scene) as a PNG, and calibrates `thesis` mode's two free
scales (--mie-scale, --iso-scale) by least squares against the reference on the
first view, then checks that calibration on a second view and on the second scene.

Usage: tools/trade.sh [--bunny FILE.glb] [--out DIR] [--quick]   (see tools/trade.sh)
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import OpenImageIO as oiio
import flip_evaluator as flip

CLS = os.environ.get("CLSCATTER", "./build/clscatter")
THESIS_PASSES = [8, 1, 2]  # 8 is the default
BACKGROUND = np.array([0.08, 0.18, 0.45], dtype=np.float32)  # the PNG writer's default


def read_exr(path):
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise RuntimeError("cannot read %s: %s" % (path, oiio.geterror()))
    spec = inp.spec()
    px = inp.read_image(0, 0, 0, spec.nchannels, "float")
    names = list(spec.channelnames)
    inp.close()
    return np.asarray(px, dtype=np.float64).reshape(spec.height, spec.width, spec.nchannels), names


def layer(px, names, prefix):
    """The R, G, B channels of one layer (prefix '' for the main RGB)."""
    idx = [names.index(prefix + c) for c in ("R", "G", "B")]
    return px[:, :, idx]


def composite(px, names):
    rgb = layer(px, names, "")
    a = px[:, :, names.index("A")][:, :, None]
    return rgb + BACKGROUND * (1.0 - a)


def errors(img, ref):
    d = img - ref
    rel_mse = float(np.sum(d * d) / np.sum(ref * ref))
    mare = float(np.mean(np.abs(d) / (ref + 0.01)))
    _, f, _ = flip.evaluate(ref.astype(np.float32), img.astype(np.float32), "HDR",
                            applyMagma=False)
    return rel_mse, mare, float(f)


def stage_seconds(stats):
    t = stats.get("seconds_points", 0.0)
    for part in ("solve", "render"):
        for k, v in stats.get(part, {}).items():
            if k.startswith("seconds_") and k != "seconds_per_pass":
                t += v
    return t


def render_only_seconds(stats):
    """The cost of one more view once the light is solved: the render stage
    (for the path tracer, all of it: it has no solve)."""
    r = stats.get("render", {})
    return sum(v for k, v in r.items() if k.startswith("seconds_"))


def render(scene, out, res, args, tmp):
    """Runs the CLI once; returns (pixels, channel names, stats, wall seconds)."""
    stats_path = out + ".json"
    cmd = [CLS, "render"] + ([scene] if scene else []) + [
        "-o", out, "--res", res, "--quiet", "--stats", stats_path] + args
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.monotonic() - t0
    if r.returncode != 0:
        raise RuntimeError("%s failed (%d): %s" % (" ".join(cmd), r.returncode, r.stderr.strip()))
    with open(stats_path) as f:
        stats = json.load(f)
    px, names = read_exr(out)
    return px, names, stats, wall


def sweep(quick):
    """(method, knob, value, extra CLI arguments) for every run of one scene.
    Each point-method run changes one knob from the defaults."""
    runs = [("points-orders", "default", "", [])]
    spacings = ["0.04r", "0.033r", "0.02r"] if not quick else ["0.04r"]
    for s in spacings:
        runs.append(("points-orders", "spacing", s, ["--spacing", s]))
    for e in (["0.2", "0.1", "0.02"] if not quick else ["0.2"]):
        runs.append(("points-orders", "eps", e, ["--eps", e]))
    for p in (["1", "2", "4", "16"] if not quick else ["2"]):
        runs.append(("points-orders", "passes", p, ["--passes", p]))
    for st in (["2", "1", "0.25"] if not quick else ["1"]):
        runs.append(("points-orders", "step", st, ["--step", st]))
    for ph in (["draine:20", "hg:0.86"] if not quick else ["hg:0.86"]):
        runs.append(("points-orders", "phase", ph, ["--phase", ph]))
    # Coarse and fine together: the cheapest useful point runs.
    runs.append(("points-orders", "spacing+eps", "0.04r,0.2", ["--spacing", "0.04r", "--eps", "0.2"]))
    runs.append(("points-orders", "spacing+passes", "0.04r,4", ["--spacing", "0.04r", "--passes", "4"]))
    for spp in ([1, 4, 16, 64, 256] if not quick else [1, 4]):
        runs.append(("pathtrace", "spp", str(spp), ["--method", "pathtrace", "--spp", str(spp)]))
    return runs


def calibrate(layers_thesis, ref_minus_ambient):
    """Least squares for (mie_scale, iso_scale) >= 0: mie_scale multiplies the
    direct and Mie layers, iso_scale the isotropic layer (render.c, march.cl).
    Two unknowns: the unconstrained solution, else the better of the two
    one-scale fits (the non-negative least-squares answer)."""
    a = np.stack([(layers_thesis["direct"] + layers_thesis["mie"]).ravel(),
                  layers_thesis["iso"].ravel()], axis=1)
    y = ref_minus_ambient.ravel()
    sol, *_ = np.linalg.lstsq(a, y, rcond=None)
    if sol[0] >= 0 and sol[1] >= 0:
        return float(sol[0]), float(sol[1])
    best = None
    for k in (0, 1):
        col = a[:, k]
        x = max(float(col @ y) / max(float(col @ col), 1e-300), 0.0)
        r = float(np.sum((y - x * col) ** 2))
        if best is None or r < best[0]:
            best = (r, (x, 0.0) if k == 0 else (0.0, x))
    return best[1]


def thesis_layers(px, names):
    return {k: layer(px, names, k + ".") for k in ("direct", "mie", "iso", "ambient")}


def pareto(rows):
    """Indices of the rows on the lower-left front of (seconds, flip)."""
    order = sorted(range(len(rows)), key=lambda i: (rows[i]["seconds"], rows[i]["flip"]))
    front, best = [], float("inf")
    for i in order:
        if rows[i]["flip"] < best:
            front.append(i)
            best = rows[i]["flip"]
    return front


def time_to_reach(rows, method, level):
    ok = [r["seconds"] for r in rows if r["method"] == method and r["flip"] <= level]
    return min(ok) if ok else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bunny", help="the Stanford bunny glTF (second scene)")
    ap.add_argument("--out", default="trade", help="output folder (default trade/)")
    ap.add_argument("--res", default="160x120")
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--ref-spacing", default="0.0125r",
                    help="spacing of the reference's density field (finer than any run)")
    ap.add_argument("--quick", action="store_true", help="a few runs only (smoke test)")
    o = ap.parse_args()
    os.makedirs(o.out, exist_ok=True)
    tmp = os.path.join(o.out, "runs")
    os.makedirs(tmp, exist_ok=True)
    ref_spp = 16 if o.quick else o.ref_spp

    scenes = [("cloud", None, [])]
    if o.bunny:
        scenes.append(("bunny", o.bunny, []))
    # A second view of the built-in cloud for the calibration check: sun from
    # behind-left, camera higher and to the side.
    view2 = ["--camera", "3.2,2.6,4.4:0,0.76,0:40", "--sun-dir", "-0.5,-0.6,-0.62"]

    rows, calib, calib_fit = [], {}, {}
    for sname, scene, base in scenes:
        print("trade: %s: reference (path tracer, %d spp, spacing %s)" % (sname, ref_spp,
              o.ref_spacing), flush=True)
        rpath = os.path.join(tmp, "%s-ref.exr" % sname)
        rpx, rnames, rstats, rwall = render(scene, rpath, o.res, base + [
            "--method", "pathtrace", "--spp", str(ref_spp), "--spacing", o.ref_spacing], tmp)
        ref = composite(rpx, rnames)
        ref_ambient = layer(rpx, rnames, "ambient.")
        print("trade: %s: reference took %.1f s" % (sname, stage_seconds(rstats)), flush=True)
        for i, (method, knob, value, args) in enumerate(sweep(o.quick)):
            path = os.path.join(tmp, "%s-%02d.exr" % (sname, i))
            px, names, stats, wall = render(scene, path, o.res, base + args, tmp)
            rel_mse, mare, f = errors(composite(px, names), ref)
            solve = stats.get("solve", {})
            row = dict(scene=sname, method=method, knob=knob, value=value,
                       seconds=stage_seconds(stats), wall=wall,
                       render_seconds=render_only_seconds(stats),
                       points=solve.get("points", stats.get("render", {}).get("points", 0)),
                       interactions=solve.get("interactions_per_pass", 0),
                       passes=solve.get("passes", 0), rel_mse=rel_mse, mare=mare, flip=f)
            rows.append(row)
            print("trade: %-6s %-14s %-15s %-10s %7.2f s  relMSE %.4f  MARE %.4f  FLIP %.4f" % (
                sname, method, knob, value, row["seconds"], rel_mse, mare, f), flush=True)

        # thesis mode: light grows with every pass (each re-scatters all of Ci),
        # so each pass count gets its own scales: fitted once by least squares
        # on the first view of the first scene, then checked unchanged on the
        # second view and on the second scene.
        views = [("view1", [])] + ([("view2", view2)] if sname == "cloud" else [])
        vrefs = {"view1": ref}
        for vname, vargs in views[1:]:
            rp2 = os.path.join(tmp, "%s-ref-%s.exr" % (sname, vname))
            vpx, vnames, _, _ = render(scene, rp2, o.res, base + vargs + [
                "--method", "pathtrace", "--spp", str(ref_spp), "--spacing", o.ref_spacing], tmp)
            vrefs[vname] = composite(vpx, vnames)
        for passes in THESIS_PASSES if not o.quick else THESIS_PASSES[:1]:
            targs = ["--iteration", "thesis", "--passes", str(passes)]
            for vname, vargs in views:
                vref = vrefs[vname]
                p1 = os.path.join(tmp, "%s-%s-thesis%d-unit.exr" % (sname, vname, passes))
                px, names, stats, _ = render(scene, p1, o.res, base + vargs + targs, tmp)
                uncal = errors(composite(px, names), vref)
                if passes not in calib_fit:
                    # The target is the reference's scattered light: without the
                    # sky term and the background.
                    a = px[:, :, names.index("A")][:, :, None]
                    lay = thesis_layers(px, names)
                    target = vref - BACKGROUND * (1.0 - a) - lay["ambient"]
                    calib_fit[passes] = calibrate(lay, target)
                m, sc = calib_fit[passes]
                # A scale of 0 means "default" (1) to the CLI: pass a tiny one.
                m, sc = max(m, 1e-30), max(sc, 1e-30)
                p2 = os.path.join(tmp, "%s-%s-thesis%d-cal.exr" % (sname, vname, passes))
                px, names, stats, wall = render(scene, p2, o.res, base + vargs + targs + [
                    "--mie-scale", "%.6g" % m, "--iso-scale", "%.6g" % sc], tmp)
                cal = errors(composite(px, names), vref)
                calib["%s/%s/passes%d" % (sname, vname, passes)] = dict(
                    mie_scale=m, iso_scale=sc, uncalibrated=uncal, calibrated=cal)
                if vname == "view1":
                    solve = stats.get("solve", {})
                    rows.append(dict(scene=sname, method="points-thesis", knob="passes",
                                     value="%d (mie %.4g iso %.4g)" % (passes, m, sc),
                                     seconds=stage_seconds(stats), wall=wall,
                                     render_seconds=render_only_seconds(stats),
                                     points=solve.get("points", 0),
                                     interactions=solve.get("interactions_per_pass", 0),
                                     passes=solve.get("passes", 0), rel_mse=cal[0],
                                     mare=cal[1], flip=cal[2]))
                print("trade: %-6s thesis %d passes %s: FLIP %.4f uncalibrated, %.4f with "
                      "mie-scale %.4g iso-scale %.4g" % (sname, passes, vname, uncal[2], cal[2],
                                                         m, sc), flush=True)

    csv_path = os.path.join(o.out, "trade.csv")
    keys = ["scene", "method", "knob", "value", "seconds", "wall", "render_seconds", "points",
            "interactions",
            "passes", "rel_mse", "mare", "flip"]
    with open(csv_path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("%.6g" % r[k] if isinstance(r[k], float) else r[k]) for k in keys})
    os.replace(csv_path + ".tmp", csv_path)

    names = [s[0] for s in scenes]
    fig, axes = plt.subplots(2, len(names), figsize=(6.5 * len(names), 9.2), squeeze=False)
    colours = {"points-orders": "tab:blue", "points-thesis": "tab:orange", "pathtrace": "tab:red"}
    for row, (tkey, tlabel) in enumerate((
            ("seconds", "seconds for the image (points + solve + render)"),
            ("render_seconds", "seconds for one more view (render stage; solve reused)"))):
        for ax, sname in zip(axes[row], names):
            srows = [r for r in rows if r["scene"] == sname]
            for method, col in colours.items():
                mr = [dict(r, seconds=r[tkey]) for r in srows if r["method"] == method]
                if not mr:
                    continue
                ax.scatter([r["seconds"] for r in mr], [r["flip"] for r in mr], color=col, s=14,
                           alpha=0.6)
                fr = [mr[i] for i in pareto(mr)]
                ax.plot([r["seconds"] for r in fr], [r["flip"] for r in fr], color=col, lw=1.5,
                        marker="o", ms=4, label=method)
                for r in mr:
                    if r["knob"] == "default" or (method == "points-thesis" and
                                                  r["value"].startswith("8 ")):
                        ax.annotate("default", (r["seconds"], r["flip"]), fontsize=7, color=col)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(tlabel + ", PoCL, 2 CPU cores")
            ax.set_ylabel("mean FLIP against the path-traced reference")
            ax.set_title("%s, %s" % (sname, o.res))
            ax.grid(True, which="both", lw=0.3)
            ax.legend()
    fig.tight_layout()
    png = os.path.join(o.out, "trade.png")
    fig.savefig(png + ".tmp.png", dpi=110)
    os.replace(png + ".tmp.png", png)

    summary = {"calibration": calib, "reach": {}}
    for sname in names:
        srows = [r for r in rows if r["scene"] == sname]
        for method in colours:
            summary["reach"]["%s/%s" % (sname, method)] = {
                "flip<=0.1": time_to_reach(srows, method, 0.1),
                "flip<=0.05": time_to_reach(srows, method, 0.05)}
    with open(os.path.join(o.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print("trade: wrote %s, %s and summary.json" % (csv_path, png))
    for k, v in summary["reach"].items():
        print("trade: %-24s time to FLIP 0.1: %s   to FLIP 0.05: %s" % (
            k, "%.2f s" % v["flip<=0.1"] if v["flip<=0.1"] else "not reached",
            "%.2f s" % v["flip<=0.05"] if v["flip<=0.05"] else "not reached"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
