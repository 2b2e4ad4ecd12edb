#!/usr/bin/env python3
"""The speed/accuracy trade of clscatter, measured (issues 4, 11 and 13).

Sweeps every quality knob of the point method (spacing, cutoff eps, passes, march
step, iteration model, phase model) and the path tracer's samples per pixel, on the
built-in cloud and on a second scene (the bunny, when its glTF is given), at one or
more image sizes (--res 160x120,640x480), and compares each image with a path-traced
reference of the same cloud on a finer density field.

The reference is two path-traced images with independent seeds (--pt-seed 1 and 2),
each of half the --ref-spp samples: their mean is the reference, and their
difference measures its noise (the variance of the mean of the two is a quarter of
their squared difference, half the mean squared difference of two single images),
which the cloud-pixel errors below subtract, as tests/test_physics.c does.

Per run it records wall time (the sum of the stage times the CLI reports in
--stats: points, solve and render; not the OpenCL program build or the file
write), points, interactions per pass, and, on the whole frame composited over
the sky colour (as before):
  rel_mse  sum (x - ref)^2 / sum ref^2 (the reference's noise not removed)
  mare     mean |x - ref| / (ref + 0.01)
  flip     mean HDR-FLIP (PyPI flip-evaluator)
and over the cloud's pixels, those where the reference's alpha exceeds
--alpha-min (default 0.05; sky pixels otherwise dilute every error):
  flip_cloud            the same FLIP map, averaged over the cloud's pixels only
  cloud_ratio_L         ratio of means, image / reference, of layer L
  cloud_rel_mse_L       (sum (x - ref)^2 - sum noise) / sum ref^2 (noise removed)
  cloud_rel_rms_L       per-pixel relative RMS, noise removed:
                        sqrt(mean ((x - ref)^2 - noise) / max(ref, 0.01 mean ref)^2)
                        (the floor keeps a pixel with next to no light of that
                        layer from dominating; it is 1 % of the layer's mean)
  cloud_frac_mie/iso    the image's mie and iso layers / the reference's
                        multiply-scattered light (they add up to cloud_ratio_multi)
  cloud_noise_rel_rms   sqrt(sum noise / sum ref^2) of the RGB layer: how much the
                        reference's own noise was removed
for the layers L of the EXR: rgb (the RGB layer, the cloud's own light, without
the sky behind it), direct, multi and ambient. The layers correspond so: the
point method's `direct` is the sun scattered once (Cd marched to the eye) and the
path tracer's `direct` the sun after exactly one collision, the same quantity
(`--max-depth 1` renders only that, plus the sky scattered once); the point
method's multiply-scattered light is its `mie` + `iso` layers (the scattered Co
split by R into the phase's and the isotropic part) and the path tracer's is its
`mie` layer (the sun after two or more collisions; its `iso` is 0), so `multi` =
mie + iso for both; `ambient` is sky x (1 - T) for the points and the sky after
one or more collisions for the path tracer (equal at albedo 1, unlimited depth).

It writes trade.csv (all rows, with a `res` column), per image size a plot
trade-WxH.png (FLIP against time, one curve per method, one panel per scene; a
third row the cloud-pixel relative RMS against time), trade.png (the first size's
plot) and summary.json. It calibrates `thesis` mode's two free scales (--mie-scale,
--iso-scale) by least squares against the reference on the first view, then checks
that calibration on a second view and on the second scene.

Usage: tools/trade.sh [--bunny FILE.glb] [--out DIR] [--res WxH[,WxH...]] [--phase SPEC]
                      [--ref-spp N] [--alpha-min A] [--no-thesis] [--quick]
       tools/trade.py --self-test   (the scoring functions on synthetic images)
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time

import numpy as np

CLS = os.environ.get("CLSCATTER", "./build/clscatter")
THESIS_PASSES = [8, 1, 2]  # 8 is the default
BACKGROUND = np.array([0.08, 0.18, 0.45], dtype=np.float32)  # the PNG writer's default
ALPHA_MIN = 0.05        # a pixel is the cloud's where the reference's alpha exceeds this
RMS_FLOOR = 0.01        # per-pixel relative RMS: denominators at least this x the mean
LAYERS = ("rgb", "direct", "multi", "ambient")
REF_SEEDS = (1, 2)


def read_exr(path):
    import OpenImageIO as oiio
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


def layers_of(px, names):
    """The image's layers: rgb, direct, mie, iso, multi (= mie + iso), ambient
    (H x W x 3 each), alpha (H x W) and frame (composited over the sky)."""
    d = {k: layer(px, names, k + ".") for k in ("direct", "mie", "iso", "ambient")}
    d["rgb"] = layer(px, names, "")
    d["multi"] = d["mie"] + d["iso"]
    d["alpha"] = px[:, :, names.index("A")]
    d["frame"] = composite(px, names)
    return d


def make_reference(la, lb=None, alpha_min=ALPHA_MIN):
    """The reference from one or two independent path-traced images' layers: the
    mean, the variance of that mean per pixel and channel (a quarter of the
    squared difference of the two; None with one image) and the cloud's mask."""
    keys = [k for k in la]
    if lb is None:
        mean, noise = dict(la), None
    else:
        mean = {k: 0.5 * (la[k] + lb[k]) for k in keys}
        noise = {k: 0.25 * (la[k] - lb[k]) ** 2 for k in keys}
    return dict(layers=mean, noise=noise, mask=mean["alpha"] > alpha_min)


def cloud_scores(img, ref):
    """Errors of image layers `img` (layers_of) against `ref` (make_reference)
    over the cloud's pixels: a flat dict of cloud_* fields."""
    mask = ref["mask"]
    out = {"cloud_pixels": int(mask.sum())}
    rl, noise = ref["layers"], ref["noise"]
    for name in LAYERS:
        x, r = img[name][mask], rl[name][mask]
        v = noise[name][mask] if noise is not None else np.zeros_like(r)
        rs, r2 = float(r.sum()), float(np.sum(r * r))
        out["cloud_ratio_" + name] = float(x.sum()) / rs if rs > 0 else float("nan")
        d2 = (x - r) ** 2
        out["cloud_rel_mse_" + name] = (float(d2.sum()) - float(v.sum())) / r2 if r2 > 0 else \
            float("nan")
        if r.size and rs > 0:
            # Each pixel divided by the (noisy) reference: for an image k times
            # the truth and a reference of relative noise sigma a pixel, the
            # RMS comes out (1 + sigma^2 (3k + 1) / (2 (k - 1))) times its
            # value (k = 0.8, sigma 0.07: 4 % low): trust it where the noise
            # (cloud_noise_rel_rms) is small against the error.
            den = np.maximum(r, RMS_FLOOR * rs / r.size)
            out["cloud_rel_rms_" + name] = float(np.sqrt(max(np.mean((d2 - v) / den ** 2), 0.0)))
        else:
            out["cloud_rel_rms_" + name] = float("nan")
    rm = float(rl["multi"][mask].sum())
    for part in ("mie", "iso"):
        out["cloud_frac_" + part] = float(img[part][mask].sum()) / rm if rm > 0 else float("nan")
    r = rl["rgb"][mask]
    out["cloud_noise_rel_rms"] = (float(np.sqrt(noise["rgb"][mask].sum() / np.sum(r * r)))
                                  if noise is not None and r.size else float("nan"))
    return out


def flip_map(ref, img):
    """Per-pixel HDR-FLIP (H x W) and its mean."""
    import flip_evaluator as flip
    m, f, _ = flip.evaluate(ref.astype(np.float32), img.astype(np.float32), "HDR",
                            applyMagma=False)
    m = np.asarray(m, dtype=np.float64)
    if m.ndim == 3:
        m = m[:, :, 0]
    return m, float(f)


def frame_scores(img, ref, use_flip=True):
    """Whole-frame errors (composited over the sky, as before) and FLIP over the
    cloud's pixels."""
    x, r = img["frame"], ref["layers"]["frame"]
    d = x - r
    out = dict(rel_mse=float(np.sum(d * d) / np.sum(r * r)),
               mare=float(np.mean(np.abs(d) / (r + 0.01))))
    if use_flip:
        m, f = flip_map(r, x)
        mask = ref["mask"]
        out["flip"] = f
        out["flip_cloud"] = float(m[mask].mean()) if mask.any() else float("nan")
    return out


def score(px, names, ref):
    img = layers_of(px, names)
    out = frame_scores(img, ref)
    out.update(cloud_scores(img, ref))
    return out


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


def render_reference(scene, path, res, args, spp, spacing, alpha_min, tmp):
    """Two path-traced images with independent seeds (spp/2 samples each, at
    least 1), combined by make_reference; also the seconds of the pair."""
    half = max(spp // 2, 1)
    lays, secs = [], 0.0
    for seed in REF_SEEDS:
        p = path.replace(".exr", "-seed%d.exr" % seed)
        px, names, stats, _ = render(scene, p, res, args + [
            "--method", "pathtrace", "--spp", str(half), "--pt-seed", str(seed),
            "--spacing", spacing], tmp)
        lays.append(layers_of(px, names))
        secs += stage_seconds(stats)
    return make_reference(lays[0], lays[1], alpha_min), secs


def sweep(quick, phase=None):
    """(method, knob, value, extra CLI arguments) for every run of one scene.
    Each point-method run changes one knob from the defaults (with --phase
    given, every run and the reference use that phase, and the phase knob is
    not swept)."""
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
    for ph in [] if phase else (["draine:20", "hg:0.86"] if not quick else ["hg:0.86"]):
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


def pareto(rows, key="flip"):
    """Indices of the rows on the lower-left front of (seconds, key)."""
    ok = [i for i in range(len(rows)) if np.isfinite(rows[i][key])]
    order = sorted(ok, key=lambda i: (rows[i]["seconds"], rows[i][key]))
    front, best = [], float("inf")
    for i in order:
        if rows[i][key] < best:
            front.append(i)
            best = rows[i][key]
    return front


def time_to_reach(rows, method, level, key="flip"):
    ok = [r["seconds"] for r in rows if r["method"] == method and r[key] <= level]
    return min(ok) if ok else None


CSV_KEYS = (["res", "scene", "method", "knob", "value", "seconds", "wall", "render_seconds",
             "points", "interactions", "passes", "rel_mse", "mare", "flip", "flip_cloud",
             "cloud_pixels"] +
            ["cloud_%s_%s" % (m, l) for m in ("ratio", "rel_mse", "rel_rms") for l in LAYERS] +
            ["cloud_frac_mie", "cloud_frac_iso", "cloud_noise_rel_rms"])
COLOURS = {"points-orders": "tab:blue", "points-thesis": "tab:orange", "pathtrace": "tab:red"}


def plot(rows, names, res, paths):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, len(names), figsize=(6.5 * len(names), 13.5), squeeze=False)
    panels = (("seconds", "flip", "seconds for the image (points + solve + render)",
               "mean FLIP against the path-traced reference"),
              ("render_seconds", "flip", "seconds for one more view (render stage; solve reused)",
               "mean FLIP against the path-traced reference"),
              ("seconds", "cloud_rel_rms_rgb", "seconds for the image (points + solve + render)",
               "per-pixel relative RMS over the cloud (alpha > %g),\nreference noise removed" %
               ALPHA_MIN))
    for row, (tkey, ykey, tlabel, ylabel) in enumerate(panels):
        for ax, sname in zip(axes[row], names):
            srows = [r for r in rows if r["scene"] == sname]
            for method, col in COLOURS.items():
                mr = [dict(r, seconds=r[tkey]) for r in srows if r["method"] == method]
                mr = [r for r in mr if np.isfinite(r[ykey]) and r[ykey] > 0]
                if not mr:
                    continue
                ax.scatter([r["seconds"] for r in mr], [r[ykey] for r in mr], color=col, s=14,
                           alpha=0.6)
                fr = [mr[i] for i in pareto(mr, ykey)]
                ax.plot([r["seconds"] for r in fr], [r[ykey] for r in fr], color=col, lw=1.5,
                        marker="o", ms=4, label=method)
                for r in mr:
                    if r["knob"] == "default" or (method == "points-thesis" and
                                                  r["value"].startswith("8 ")):
                        text = "default"
                        if ykey != "flip":
                            text += " (multi x%.2f)" % r["cloud_ratio_multi"]
                        ax.annotate(text, (r["seconds"], r[ykey]), fontsize=7, color=col)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(tlabel + ", PoCL, 2 CPU cores")
            ax.set_ylabel(ylabel)
            ax.set_title("%s, %s" % (sname, res))
            ax.grid(True, which="both", lw=0.3)
            ax.legend()
    fig.tight_layout()
    for png in paths:
        fig.savefig(png + ".tmp.png", dpi=110)
        os.replace(png + ".tmp.png", png)
    plt.close(fig)


def run_res(o, res, scenes, tmp, ref_spp):
    """The sweep at one image size: rows, the thesis calibration, the references."""
    # A second view of the built-in cloud for the calibration check: sun from
    # behind-left, camera higher and to the side.
    view2 = ["--camera", "3.2,2.6,4.4:0,0.76,0:40", "--sun-dir", "-0.5,-0.6,-0.62"]
    rows, calib, calib_fit, refinfo = [], {}, {}, {}
    tag = res.replace("x", "_")
    for sname, scene, base in scenes:
        print("trade: %s %s: reference (path tracer, 2 x %d spp, seeds %s, spacing %s)" % (
            res, sname, max(ref_spp // 2, 1), REF_SEEDS, o.ref_spacing), flush=True)
        rpath = os.path.join(tmp, "%s-%s-ref.exr" % (tag, sname))
        ref, rsec = render_reference(scene, rpath, res, base, ref_spp, o.ref_spacing,
                                     o.alpha_min, tmp)
        rl = ref["layers"]
        m = ref["mask"]
        refinfo[sname] = dict(
            seconds=rsec, spp=2 * max(ref_spp // 2, 1), cloud_pixels=int(m.sum()),
            noise_rel_rms_rgb=float(np.sqrt(ref["noise"]["rgb"][m].sum() /
                                            np.sum(rl["rgb"][m] ** 2))) if m.any() else None,
            cloud_mean={k: float(rl[k][m].mean()) if m.any() else None for k in LAYERS})
        print("trade: %s %s: reference took %.1f s, %d cloud pixels (alpha > %g), its noise "
              "%.4f relative RMS" % (res, sname, rsec, m.sum(), o.alpha_min,
                                     refinfo[sname]["noise_rel_rms_rgb"] or 0), flush=True)
        for i, (method, knob, value, args) in enumerate(sweep(o.quick, o.phase)):
            path = os.path.join(tmp, "%s-%s-%02d.exr" % (tag, sname, i))
            px, names, stats, wall = render(scene, path, res, base + args, tmp)
            sc = score(px, names, ref)
            solve = stats.get("solve", {})
            row = dict(res=res, scene=sname, method=method, knob=knob, value=value,
                       seconds=stage_seconds(stats), wall=wall,
                       render_seconds=render_only_seconds(stats),
                       points=solve.get("points", stats.get("render", {}).get("points", 0)),
                       interactions=solve.get("interactions_per_pass", 0),
                       passes=solve.get("passes", 0), **sc)
            rows.append(row)
            print("trade: %-7s %-6s %-13s %-14s %-9s %7.2f s  relMSE %.4f  FLIP %.4f (cloud "
                  "%.4f)  cloud: ratio rgb %.3f direct %.3f multi %.3f, relRMS %.3f" % (
                      res, sname, method, knob, value, row["seconds"], sc["rel_mse"], sc["flip"],
                      sc["flip_cloud"], sc["cloud_ratio_rgb"], sc["cloud_ratio_direct"],
                      sc["cloud_ratio_multi"], sc["cloud_rel_rms_rgb"]), flush=True)

        # thesis mode: light grows with every pass (each re-scatters all of Ci),
        # so each pass count gets its own scales: fitted once by least squares
        # on the first view of the first scene, then checked unchanged on the
        # second view and on the second scene.
        if o.no_thesis:
            continue
        views = [("view1", [])] + ([("view2", view2)] if sname == "cloud" else [])
        vrefs = {"view1": ref}
        for vname, vargs in views[1:]:
            rp2 = os.path.join(tmp, "%s-%s-ref-%s.exr" % (tag, sname, vname))
            vrefs[vname], _ = render_reference(scene, rp2, res, base + vargs, ref_spp,
                                               o.ref_spacing, o.alpha_min, tmp)
        for passes in THESIS_PASSES if not o.quick else THESIS_PASSES[:1]:
            targs = ["--iteration", "thesis", "--passes", str(passes)]
            for vname, vargs in views:
                vref = vrefs[vname]
                p1 = os.path.join(tmp, "%s-%s-%s-thesis%d-unit.exr" % (tag, sname, vname, passes))
                px, names, stats, _ = render(scene, p1, res, base + vargs + targs, tmp)
                uncal = frame_scores(layers_of(px, names), vref)
                if passes not in calib_fit:
                    # The target is the reference's scattered light: without the
                    # sky term and the background.
                    lay = layers_of(px, names)
                    target = (vref["layers"]["frame"] - BACKGROUND * (1.0 - lay["alpha"][:, :, None])
                              - lay["ambient"])
                    calib_fit[passes] = calibrate(lay, target)
                mcal, scal = calib_fit[passes]
                # A scale of 0 means "default" (1) to the CLI: pass a tiny one.
                mcal, scal = max(mcal, 1e-30), max(scal, 1e-30)
                p2 = os.path.join(tmp, "%s-%s-%s-thesis%d-cal.exr" % (tag, sname, vname, passes))
                px, names, stats, wall = render(scene, p2, res, base + vargs + targs + [
                    "--mie-scale", "%.6g" % mcal, "--iso-scale", "%.6g" % scal], tmp)
                cal = score(px, names, vref)
                triple = lambda e: (e["rel_mse"], e["mare"], e["flip"])
                calib["%s/%s/passes%d" % (sname, vname, passes)] = dict(
                    mie_scale=mcal, iso_scale=scal, uncalibrated=triple(uncal),
                    calibrated=triple(cal))
                if vname == "view1":
                    solve = stats.get("solve", {})
                    rows.append(dict(res=res, scene=sname, method="points-thesis", knob="passes",
                                     value="%d (mie %.4g iso %.4g)" % (passes, mcal, scal),
                                     seconds=stage_seconds(stats), wall=wall,
                                     render_seconds=render_only_seconds(stats),
                                     points=solve.get("points", 0),
                                     interactions=solve.get("interactions_per_pass", 0),
                                     passes=solve.get("passes", 0), **cal))
                print("trade: %-7s %-6s thesis %d passes %s: FLIP %.4f uncalibrated, %.4f with "
                      "mie-scale %.4g iso-scale %.4g" % (res, sname, passes, vname, uncal["flip"],
                                                         cal["flip"], mcal, scal), flush=True)
    return rows, calib, refinfo


def summarise(rows, names, calib, refinfo):
    reach, reach_cloud, cloud = {}, {}, {}
    cloud_keys = ["flip", "flip_cloud", "rel_mse", "cloud_pixels"] + \
        [k for k in CSV_KEYS if k.startswith("cloud_")]
    for sname in names:
        srows = [r for r in rows if r["scene"] == sname]
        for method in COLOURS:
            key = "%s/%s" % (sname, method)
            reach[key] = {"flip<=0.1": time_to_reach(srows, method, 0.1),
                          "flip<=0.05": time_to_reach(srows, method, 0.05)}
            reach_cloud[key] = {
                "flip_cloud<=0.1": time_to_reach(srows, method, 0.1, "flip_cloud"),
                "flip_cloud<=0.05": time_to_reach(srows, method, 0.05, "flip_cloud"),
                "cloud_rel_rms_rgb<=0.1": time_to_reach(srows, method, 0.1, "cloud_rel_rms_rgb")}
        # the point method at its defaults and the path tracer at its most samples
        picks = [r for r in srows if r["method"] == "points-orders" and r["knob"] == "default"]
        pt = [r for r in srows if r["method"] == "pathtrace"]
        if pt:
            picks.append(max(pt, key=lambda r: int(r["value"])))
        for r in picks:
            label = "%s/%s/%s" % (sname, r["method"], r["knob"] if r["knob"] == "default" else
                                  "%s %s" % (r["value"], r["knob"]))
            cloud[label] = dict({k: r[k] for k in cloud_keys}, seconds=r["seconds"])
    return dict(calibration=calib, reach=reach, reach_cloud=reach_cloud, cloud=cloud,
                reference=refinfo)


def fmt(v):
    if isinstance(v, float):
        return "%.6g" % v
    return v


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bunny", help="the Stanford bunny glTF (second scene)")
    ap.add_argument("--out", default="trade", help="output folder (default trade/)")
    ap.add_argument("--res", default="160x120",
                    help="image size WxH, or several separated by commas (a plot each; "
                         "default 160x120)")
    ap.add_argument("--ref-spp", type=int,
                    help="the reference's samples per pixel, split over two seeds (default "
                         "1024; 16 with --quick)")
    ap.add_argument("--ref-spacing", default="0.0125r",
                    help="spacing of the reference's density field (finer than any run)")
    ap.add_argument("--alpha-min", type=float, default=ALPHA_MIN,
                    help="a pixel is the cloud's where the reference's alpha exceeds this "
                         "(default %g)" % ALPHA_MIN)
    ap.add_argument("--phase", help="the phase function of every run and of the reference "
                                    "(e.g. hg:0.85, isotropic; default: the CLI's, the Mie "
                                    "table, with the phase models swept against it)")
    ap.add_argument("--no-thesis", action="store_true",
                    help="leave out the calibrated `thesis` runs and the second view's "
                         "reference they need (the points against the path tracer only)")
    ap.add_argument("--quick", action="store_true", help="a few runs only (smoke test)")
    ap.add_argument("--self-test", action="store_true",
                    help="check the scoring functions on synthetic images, then exit")
    o = ap.parse_args()
    if o.self_test:
        return self_test()
    resolutions = [r.strip() for r in o.res.split(",") if r.strip()]
    for r in resolutions:
        w, _, h = r.partition("x")
        if not (w.isdigit() and h.isdigit() and int(w) > 0 and int(h) > 0):
            ap.error("--res: \"%s\" is not WxH (e.g. 640x480)" % r)
    if not (0 <= o.alpha_min < 1):
        ap.error("--alpha-min: %g must lie in [0, 1)" % o.alpha_min)
    ref_spp = o.ref_spp if o.ref_spp is not None else 16 if o.quick else 1024
    if ref_spp < 2:
        ap.error("--ref-spp: %d: the reference needs at least 2 samples (two seeds)" % ref_spp)
    os.makedirs(o.out, exist_ok=True)
    tmp = os.path.join(o.out, "runs")
    os.makedirs(tmp, exist_ok=True)

    base = ["--phase", o.phase] if o.phase else []
    scenes = [("cloud", None, base)]
    if o.bunny:
        scenes.append(("bunny", o.bunny, base))
    names = [s[0] for s in scenes]

    rows, by_res = [], {}
    for res in resolutions:
        rrows, calib, refinfo = run_res(o, res, scenes, tmp, ref_spp)
        rows += rrows
        by_res[res] = summarise(rrows, names, calib, refinfo)
        png = os.path.join(o.out, "trade-%s.png" % res)
        plot(rrows, names, res, [png] + ([os.path.join(o.out, "trade.png")]
                                         if res == resolutions[0] else []))

    csv_path = os.path.join(o.out, "trade.csv")
    with open(csv_path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_KEYS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: fmt(r.get(k, "")) for k in CSV_KEYS})
    os.replace(csv_path + ".tmp", csv_path)

    first = by_res[resolutions[0]]
    summary = {"alpha_min": o.alpha_min, "rms_floor": RMS_FLOOR, "resolutions": resolutions,
               "phase": o.phase or "default",
               "calibration": first["calibration"], "reach": first["reach"], "by_res": by_res}
    with open(os.path.join(o.out, "summary.json") + ".tmp", "w") as f:
        json.dump(summary, f, indent=2)
    os.replace(os.path.join(o.out, "summary.json") + ".tmp", os.path.join(o.out, "summary.json"))
    print("trade: wrote %s, %s and summary.json" % (csv_path, ", ".join(
        "trade-%s.png" % r for r in resolutions)))
    for res in resolutions:
        for k, v in by_res[res]["reach"].items():
            print("trade: %-7s %-24s time to FLIP 0.1: %s   to FLIP 0.05: %s" % (
                res, k, "%.2f s" % v["flip<=0.1"] if v["flip<=0.1"] else "not reached",
                "%.2f s" % v["flip<=0.05"] if v["flip<=0.05"] else "not reached"))
        for k, v in by_res[res]["cloud"].items():
            print("trade: %-7s %-34s cloud: ratio rgb %.3f direct %.3f multi %.3f (mie %.3f iso "
                  "%.3f) ambient %.3f; relMSE rgb %.4f multi %.4f; relRMS rgb %.3f; FLIP %.4f, "
                  "cloud %.4f" % (res, k, v["cloud_ratio_rgb"], v["cloud_ratio_direct"],
                                  v["cloud_ratio_multi"], v["cloud_frac_mie"], v["cloud_frac_iso"],
                                  v["cloud_ratio_ambient"], v["cloud_rel_mse_rgb"],
                                  v["cloud_rel_mse_multi"], v["cloud_rel_rms_rgb"], v["flip"],
                                  v["flip_cloud"]))
    return 0


def self_test():
    """The scoring functions on synthetic images whose errors are known."""
    rng = np.random.default_rng(1)
    H, W = 60, 80
    yy, xx = np.mgrid[0:H, 0:W]
    rad = np.hypot((xx - 40) / 25.0, (yy - 30) / 20.0)
    alpha = np.where(rad < 1, 0.9 * (1 - rad ** 2) + 0.1, 0.0)
    alpha[alpha < 0.02] = 0.0
    inside = alpha > ALPHA_MIN
    shade = (1.0 + 0.5 * np.sin(xx / 7.0) * np.cos(yy / 5.0))[:, :, None] * alpha[:, :, None]
    tint = np.array([1.0, 0.9, 0.8])
    sky = np.array([0.035, 0.05, 0.08])

    def image(direct, mie, iso, a):
        amb = sky * a[:, :, None]
        rgb = direct + mie + iso + amb
        frame = rgb + BACKGROUND * (1 - a[:, :, None])
        return dict(direct=direct, mie=mie, iso=iso, multi=mie + iso, ambient=amb, rgb=rgb,
                    alpha=a, frame=frame)

    t_direct, t_multi = 0.3 * shade * tint, 0.5 * shade * tint
    truth = image(t_direct, t_multi, np.zeros_like(t_multi), alpha)
    # two noisy path-traced references: relative noise s per pixel and channel
    s = 0.1

    def noisy(seed_rng):
        k = {}
        for name in ("direct", "mie"):
            k[name] = truth[name] * (1 + s * seed_rng.standard_normal(truth[name].shape))
        return image(k["direct"], k["mie"], np.zeros_like(t_multi), alpha)

    ref = make_reference(noisy(rng), noisy(rng))
    fails = []

    def check(what, value, lo, hi):
        ok = lo <= value <= hi
        print("trade self-test: %-46s %.5f  (expected %.4g..%.4g)%s" % (what, value, lo, hi,
              "" if ok else "  FAILED"))
        if not ok:
            fails.append(what)

    check("cloud pixels", ref["mask"].sum(), inside.sum(), inside.sum())
    # the point method: direct right, multi 0.8 of the truth split 0.6 / 0.4,
    # and a gross error on the sky pixels, which the cloud scores ignore
    cand = image(t_direct, 0.6 * 0.8 * t_multi, 0.4 * 0.8 * t_multi, alpha)
    cand["frame"] = np.where(inside[:, :, None], cand["frame"], 5.0 * cand["frame"] + 1.0)
    sc = cloud_scores(cand, ref)
    n = inside.sum() * 3
    se = s / np.sqrt(2 * n) * 1.5  # the mean ratio's standard error, with margin for the shading
    check("ratio direct", sc["cloud_ratio_direct"], 1 - 4 * se, 1 + 4 * se)
    check("ratio multi", sc["cloud_ratio_multi"], 0.8 * (1 - 4 * se), 0.8 * (1 + 4 * se))
    check("frac mie + frac iso = ratio multi", sc["cloud_frac_mie"] + sc["cloud_frac_iso"] -
          sc["cloud_ratio_multi"], -1e-12, 1e-12)
    check("frac iso / frac mie", sc["cloud_frac_iso"] / sc["cloud_frac_mie"], 0.4 / 0.6 - 1e-9,
          0.4 / 0.6 + 1e-9)
    # relative MSE of multi: 0.2^2 = 0.04 once the noise (s^2 / 2 = 0.005) is removed
    check("rel MSE multi, noise removed", sc["cloud_rel_mse_multi"], 0.04 * 0.9, 0.04 * 1.1)
    raw = dict(ref, noise=None)
    check("rel MSE multi, noise kept", cloud_scores(cand, raw)["cloud_rel_mse_multi"],
          0.045 * 0.9, 0.045 * 1.1)
    # per pixel 0.2; dividing by the noisy reference biases it low by about
    # 4 % at this noise (see cloud_scores)
    check("per-pixel rel RMS multi, noise removed", sc["cloud_rel_rms_multi"], 0.2 * 0.92,
          0.2 * 1.04)
    check("rel MSE direct (exact), noise removed", sc["cloud_rel_mse_direct"], -0.002, 0.002)
    check("ratio ambient (exact)", sc["cloud_ratio_ambient"], 1 - 1e-12, 1 + 1e-12)
    check("reference noise rel RMS", sc["cloud_noise_rel_rms"], 0.6 * s / np.sqrt(2),
          s / np.sqrt(2) * 1.05)
    # the mask: scores over the whole frame would see the sky pixels' error
    fs = frame_scores(cand, ref, use_flip=False)
    check("whole-frame rel MSE sees the sky error", fs["rel_mse"], 1.0, float("inf"))
    try:
        import flip_evaluator  # noqa: F401
        have_flip = True
    except ImportError:
        have_flip = False
        print("trade self-test: flip_evaluator missing: FLIP checks skipped")
    if have_flip:
        same = frame_scores(ref["layers"], ref)
        check("FLIP of the reference itself", same["flip"] + same["flip_cloud"], 0.0, 1e-6)
        sky_only = dict(ref["layers"])
        far = (rad > 1.6)[:, :, None]
        sky_only["frame"] = np.where(far, ref["layers"]["frame"] * 3.0, ref["layers"]["frame"])
        fo = frame_scores(sky_only, ref)
        check("FLIP frame, error far out in the sky", fo["flip"], 0.01, 1.0)
        check("FLIP cloud, error far out in the sky", fo["flip_cloud"], 0.0, 0.2 * fo["flip"])
    print("trade self-test: %s" % ("all passed" if not fails else "FAILED: " + ", ".join(fails)))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
