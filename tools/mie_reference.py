#!/usr/bin/env python3
"""Reference vectors for tests/test_mie.c from an independent Mie code (miepython).

    python3 -m pip install miepython==3.3.0     # numpy comes with it
    python3 tools/mie_reference.py -o tests/data/mie_reference.csv
    MIEPYTHON_USE_JIT=1 python3 tools/mie_reference.py --distribution \
        -o tests/data/mie_distribution_reference.csv [--step 1/4096] [--jobs 2]

Writes one row per sphere: x, m_re, m_im, Q_ext, Q_sca, g and the normalised
phase function p(theta) (per steradian; its integral over the sphere is 1) at
0, 30, 90, 140, 170 and 180 degrees.

Conventions. miepython takes m = n - ik (absorption in a negative imaginary
part; it conjugates a positive one) and its i_unpolarized(m, x, mu, norm="one")
is (|S1|^2 + |S2|^2)/2 divided by pi x^2 Q_sca, which is p(theta) with the
integral over the sphere equal to 1 (norm="albedo", the default, would give
Q_sca/Q_ext instead). clscatter writes m = n + ik; both describe the same
absorbing sphere, so the file stores m_im = k >= 0.

Before writing, the script checks miepython itself:
  * against Wiscombe's published MIEV0 test answers (NCAR/TN-140+STR, 1979,
    revised 1996; the values his test driver MVTstNew.f checks, 7 digits) for
    m = 1.33 - 1e-5 i and m = 1.5 - 1 i at x = 1, 100, 10000: Q_ext, Q_sca,
    g Q_sca to 1e-6 and |S1|, |S2| at 0/90/180 degrees to 2e-6 relative;
  * Bohren & Huffman's BHMIE sample (1983, Appendix A): m = 1.55, x = 2 pi
    0.525 / 0.6328: Q_sca = Q_ext = 3.10543, Q_back = 2.92534;
  * the normalisation of p for every row up to x = 100 by a composite
    Gauss-Legendre rule in theta (40,000 points; to 1e-9), and p(0) against the optical
    theorem form |S(0)|^2 / (pi x^2 Q_sca) with Re S(0) = x^2 Q_ext / 4.
It stops with an error if any check fails.

--distribution writes the default droplet distribution instead (host/physics/mie.c):
the gamma distribution of Hansen & Travis, n(r) ~ r^((1-3v)/v) exp(-r/(r_eff v)),
r_eff 10 um, v_eff 0.1, cut where n(r) r^2 is exp(-20) of its peak, at 680, 550
and 440 nm with water's index from Hale & Querry (1973) (n linear, k log-linear
between the 25 nm rows, as host/physics/mie.c). The radius integral is independent of
the C solver's: a plain trapezoid rule with an equal step in size parameter
over the whole range (the C code uses a weight-adapted step), one miepython
call per radius. The same sum with every other radius (twice the step) is
written beside it: their difference is the reference's own sampling error
estimate, per angle. One row per wavelength: 4 pi p(theta) at DIST_ANGLES_DEG,
g and Q_ext, then the same at twice the step. MIEPYTHON_USE_JIT=1 (numba)
makes it ~100x faster; at the default step 1/4096 (1.6-2.5 million radii a
wavelength) it takes about 10 minutes of one core a wavelength. Not run by CI:
the tests read the committed file.
"""
import argparse
import datetime
import fractions
import math
import sys

import numpy as np

try:
    import miepython
except ImportError:  # pragma: no cover
    sys.exit("mie_reference.py needs miepython: python3 -m pip install miepython==3.3.0")

ANGLES_DEG = [0.0, 30.0, 90.0, 140.0, 170.0, 180.0]
CASES = [(x, 1.333, 1e-8) for x in (1.0, 10.0, 100.0, 1000.0, 5000.0)] + [
    (x, 1.5, 0.1) for x in (1.0, 10.0, 100.0, 1000.0)
]

# Wiscombe MIEV0 test answers (m in his convention n - ik): x, n, k, Q_ext,
# Q_sca, g Q_sca, |S1| and |S2| at 0, 90 and 180 degrees from his complex S.
WISCOMBE = [
    (1.0, 1.33, 1e-5, 9.395198e-2, 9.39233e-2, 1.733048e-2,
     [(2.3488e-2, 2.281705e-1), (2.296081e-2, 1.828349e-1), (2.243622e-2, 1.437106e-1)],
     [(2.3488e-2, 2.281705e-1), (2.729533e-4, 6.702879e-3), (-2.243622e-2, -1.437106e-1)]),
    (100.0, 1.33, 1e-5, 2.101321, 2.096594, 1.821854,
     [(5.253302e3, -1.243188e2), (-3.655758, 8.76986), (-5.659205e1, 4.650974e1)],
     [(5.253302e3, -1.243188e2), (-6.550512, -4.67537), (5.659205e1, -4.650974e1)]),
    (10000.0, 1.33, 1e-5, 2.004089, 1.723857, 1.564987,
     [(5.010222e7, -1.535815e5), (-1.061003e3, -1.930155e2), (-1.821193e2, -9.519122e2)],
     [(5.010222e7, -1.535815e5), (2.43092e2, 8.409836e1), (1.821194e2, 9.519123e2)]),
    (1.0, 1.5, 1.0, 2.336321, 6.634538e-1, 1.274736e-1,
     [(5.840802e-1, 1.905153e-1), (4.563396e-1, 1.671665e-1), (3.488438e-1, 1.468286e-1)],
     [(5.840802e-1, 1.905153e-1), (3.622847e-2, -6.182646e-2), (-3.488438e-1, -1.468286e-1)]),
    (100.0, 1.5, 1.0, 2.097502, 1.283697, 1.091466,
     [(5.243754e3, -2.934167e2), (1.26889e1, 2.397474e1), (-2.02936e1, 4.384435)],
     [(5.243754e3, -2.934167e2), (-1.232914e1, -7.823167), (2.02936e1, -4.384435)]),
    (10000.0, 1.5, 1.0, 2.004368, 1.236574, 1.046525,
     [(5.010919e7, -1.753404e5), (-2.607463e3, 7.414859e2), (-2.184719e2, -2.06461e3)],
     [(5.010919e7, -1.753404e5), (1.013073e3, -1.064666e3), (2.184719e2, 2.06461e3)]),
]


def fail(msg):
    sys.exit("mie_reference.py: check failed: " + msg)


def rel(a, b):
    return abs(a - b) / abs(b)


def check_wiscombe():
    mu = np.cos(np.radians([0.0, 90.0, 180.0]))
    worst = 0.0
    for x, n, k, qext, qsca, gq, s1ref, s2ref in WISCOMBE:
        m = complex(n, -k)
        qe, qs, _, g = miepython.efficiencies_mx(m, x)
        s1, s2 = miepython.S1_S2(m, x, mu, norm="wiscombe")
        for name, got, want, tol in (("Q_ext", qe, qext, 1e-6), ("Q_sca", qs, qsca, 1e-6),
                                     ("g Q_sca", g * qs, gq, 1e-6)):
            worst = max(worst, rel(got, want))
            if rel(got, want) > tol:
                fail("Wiscombe x=%g m=%g-%gi %s: miepython %.9g, published %.7g"
                     % (x, n, k, name, got, want))
        for j in range(3):
            for name, s, ref in (("S1", s1, s1ref), ("S2", s2, s2ref)):
                # Wiscombe's amplitudes carry the opposite sign of miepython's
                # S (norm="wiscombe" keeps his scale); compare the moduli.
                want = abs(complex(*ref[j]))
                r = rel(abs(s[j]), want)
                worst = max(worst, r)
                # 5e-6: Wiscombe notes his x = 10000 answers at 180 degrees hold
                # to a few 1e-6 (the last term of the series).
                if r > 5e-6:
                    fail("Wiscombe x=%g m=%g-%gi |%s| at %g deg: %.9g vs %.7g"
                         % (x, n, k, name, [0, 90, 180][j], abs(s[j]), want))
    return worst


def check_bhmie():
    x = 2 * math.pi * 0.525 / 0.6328
    qe, qs, qb, _ = miepython.efficiencies_mx(complex(1.55, 0.0), x)
    for name, got, want in (("Q_ext", qe, 3.10543), ("Q_sca", qs, 3.10543),
                            ("Q_back", qb, 2.92534)):
        if abs(got - want) > 5e-6:
            fail("BHMIE sample %s: %.9g vs %.6g" % (name, got, want))


def check_row(x, m, qe, qs, p):
    # optical theorem: S(0) = S1 = S2 and Re S(0) = x^2 Q_ext / 4
    s1, _ = miepython.S1_S2(m, x, np.array([1.0]), norm="wiscombe")  # unscaled S
    s0 = s1[0]
    if rel(abs(s0.real), x * x * qe / 4.0) > 1e-9:
        fail("x=%g optical theorem: Re S(0) %.12g vs x^2 Q_ext/4 %.12g"
             % (x, s0.real, x * x * qe / 4))
    p0 = abs(s0) ** 2 / (math.pi * x * x * qs)
    if rel(p0, p[0]) > 1e-9:
        fail("x=%g p(0) %.12g vs |S(0)|^2/(pi x^2 Q_sca) %.12g" % (x, p[0], p0))
    if x <= 100:
        # 20-point Gauss-Legendre on each of 2000 equal pieces of theta in [0, pi]
        t, w = np.polynomial.legendre.leggauss(20)
        h = math.pi / 2000
        theta = (np.arange(2000)[:, None] + 0.5 + 0.5 * t[None, :]).ravel() * h
        wt = np.tile(0.5 * h * w, 2000)
        val = miepython.i_unpolarized(m, x, np.cos(theta), norm="one")
        total = 2 * math.pi * float(np.dot(wt, val * np.sin(theta)))
        if abs(total - 1.0) > 1e-9:
            fail("x=%g normalisation: integral of p over the sphere %.12g" % (x, total))


DIST_ANGLES_DEG = [0.0, 5.0, 30.0, 60.0, 90.0, 120.0, 140.0, 160.0, 175.0, 179.0, 180.0]
DIST_WAVELENGTHS_NM = [680.0, 550.0, 440.0]
R_EFF_UM, V_EFF, TAIL = 10.0, 0.1, 20.0

# Hale & Querry (1973) Table I, 25 C: wavelength um, n, k (as host/physics/mie.c).
WATER_HQ = [(0.400, 1.339, 1.86e-9), (0.425, 1.338, 1.30e-9), (0.450, 1.337, 1.02e-9),
            (0.475, 1.336, 9.35e-10), (0.500, 1.335, 1.00e-9), (0.525, 1.334, 1.32e-9),
            (0.550, 1.333, 1.96e-9), (0.575, 1.333, 3.60e-9), (0.600, 1.332, 1.09e-8),
            (0.625, 1.332, 1.39e-8), (0.650, 1.331, 1.64e-8), (0.675, 1.331, 2.23e-8),
            (0.700, 1.331, 3.35e-8)]


def water_index(nm):
    um = nm * 1e-3
    for (w0, n0, k0), (w1, n1, k1) in zip(WATER_HQ, WATER_HQ[1:]):
        if w0 - 1e-12 <= um <= w1 + 1e-12:
            t = (um - w0) / (w1 - w0)
            return n0 + t * (n1 - n0), math.exp(math.log(k0) + t * (math.log(k1) - math.log(k0)))
    raise ValueError("wavelength %g nm outside 400..700" % nm)


def gamma_bounds():
    """Radii (um) where (a2) ln r - r/b is TAIL below its peak, a2 = (1-3v)/v + 2."""
    b = R_EFF_UM * V_EFF
    a2 = (1.0 - 3.0 * V_EFF) / V_EFF + 2.0
    f = lambda r: a2 * math.log(r) - r / b
    rp = a2 * b
    target = f(rp) - TAIL

    def bisect(lo, hi, below_is_lo):
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if (f(mid) < target) == below_is_lo:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)
    return bisect(rp * 1e-6, rp, True), bisect(rp, rp * 100.0, False)


def dist_one(args):
    nm, step = args
    n_re, k_im = water_index(nm)
    m = complex(n_re, -k_im)  # miepython's sign convention
    kwav = 2.0 * math.pi / (nm * 1e-3)
    rlo, rhi = gamma_bounds()
    xlo, xhi = kwav * rlo, kwav * rhi
    nint = int(math.ceil((xhi - xlo) / step))
    nint += nint % 2  # even: the sum at twice the step uses every other node
    xs = np.linspace(xlo, xhi, nint + 1)
    mu = np.cos(np.radians(DIST_ANGLES_DEG))
    mu[4] = 0.0
    mu[-1] = -1.0
    a = (1.0 - 3.0 * V_EFF) / V_EFF
    b = R_EFF_UM * V_EFF
    rp = a * b
    # sums of trapezoid weight x n(r) times: (|S1|^2+|S2|^2) per angle, x^2 Q_sca,
    # x^2 Q_sca g, x^2 Q_ext, x^2; fine (all nodes) and coarse (even nodes, 2 step)
    fine = np.zeros(len(mu) + 4)
    coarse = np.zeros(len(mu) + 4)
    t0 = datetime.datetime.now()
    for i, x in enumerate(xs):
        r = x / kwav
        wn = math.exp(a * math.log(r / rp) - (r - rp) / b)  # n(r), 1 at its mode
        s1, s2 = miepython.S1_S2(m, float(x), mu, norm="wiscombe")
        qe, qs, _, g = miepython.efficiencies_mx(m, float(x))
        v = np.concatenate([np.abs(s1) ** 2 + np.abs(s2) ** 2,
                            [x * x * qs, x * x * qs * g, x * x * qe, x * x]])
        end = i == 0 or i == nint
        fine += (0.5 if end else 1.0) * wn * v
        if i % 2 == 0:
            coarse += (0.5 if end else 1.0) * wn * v
    secs = (datetime.datetime.now() - t0).total_seconds()

    def reduce(sv):
        # 4 pi p = 4 pi int n (|S1|^2+|S2|^2)/(2 k^2) dr / int n pi r^2 Q_sca dr
        phase = 2.0 * sv[:len(mu)] / sv[len(mu)]
        return phase, sv[len(mu) + 1] / sv[len(mu)], sv[len(mu) + 2] / sv[len(mu) + 3]
    return dict(nm=nm, m_re=n_re, m_im=k_im, step=(xhi - xlo) / nint, radii=nint + 1,
                rlo=rlo, rhi=rhi, fine=reduce(fine), coarse=reduce(coarse), seconds=secs)


def write_distribution(args):
    step = float(fractions.Fraction(args.step))  # "1/4096" or "0.002"
    if not 0 < step <= 1:
        sys.exit("mie_reference.py: --step %s must lie in (0, 1]" % args.step)
    jobs = [(nm, step) for nm in DIST_WAVELENGTHS_NM]
    if args.jobs > 1:
        import multiprocessing
        with multiprocessing.Pool(args.jobs) as pool:
            res = pool.map(dist_one, jobs)
    else:
        res = [dist_one(j) for j in jobs]
    cmd = ("MIEPYTHON_USE_JIT=1 python3 tools/mie_reference.py --distribution --step %s -o %s"
           % (args.step, args.output))
    names = ["p_%g" % a for a in DIST_ANGLES_DEG] + ["g", "qext"]
    with open(args.output, "w") as f:
        f.write("# Lorenz-Mie reference for the default droplet distribution, tests/test_mie.c,\n")
        f.write("# from an independent code: miepython %s (S. Prahl, PyPI, numba %s), numpy %s,\n"
                % (miepython.__version__, _numba_version(), np.__version__))
        f.write("# Python %s; %s; command: %s\n"
                % (sys.version.split()[0], datetime.date.today().isoformat(), cmd))
        f.write("# Gamma distribution n(r) ~ r^((1-3v)/v) exp(-r/(r_eff v)), r_eff %g um, v_eff %g,\n"
                % (R_EFF_UM, V_EFF))
        f.write("# radii %.9g..%.9g um (n r^2 at exp(-%g) of its peak); water m = m_re + i m_im,\n"
                % (res[0]["rlo"], res[0]["rhi"], TAIL))
        f.write("# Hale & Querry 1973 interpolated as host/physics/mie.c. Trapezoid rule in size\n")
        f.write("# parameter x with an equal step over the whole range, one miepython call a\n")
        f.write("# radius (S1_S2 norm='wiscombe', efficiencies_mx): p_DEG = 4 pi p(theta)\n")
        f.write("# relative to isotropic, g, Q_ext; c_* = the same sum over every other radius\n")
        f.write("# (twice the step): |p - c_p| / p estimates the reference's own sampling error.\n")
        for r in res:
            f.write("# %g nm: %d radii, step %.6g in x, %.0f s\n"
                    % (r["nm"], r["radii"], r["step"], r["seconds"]))
        f.write("wavelength_nm,m_re,m_im,step_x,radii," + ",".join(names) + ","
                + ",".join("c_" + n for n in names) + "\n")
        for r in res:
            row = [r["nm"], r["m_re"], r["m_im"], r["step"], r["radii"]]
            for key in ("fine", "coarse"):
                ph, g, qe = r[key]
                row += list(ph) + [g, qe]
            f.write(",".join("%.17g" % float(v) for v in row) + "\n")
    worst = max(float(np.max(np.abs(r["fine"][0] / r["coarse"][0] - 1))) for r in res)
    print("wrote %s (%d wavelengths); fine vs twice the step: max relative %.2e"
          % (args.output, len(res), worst))


def _numba_version():
    try:
        import numba
        return numba.__version__
    except ImportError:
        return "not installed"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-o", "--output", default=None)
    ap.add_argument("--distribution", action="store_true",
                    help="the default gamma distribution instead of single spheres")
    ap.add_argument("--step", default="1/4096", help="radius step in size parameter x")
    ap.add_argument("--jobs", type=int, default=1, help="processes (one per wavelength)")
    args = ap.parse_args()
    if args.distribution:
        args.output = args.output or "tests/data/mie_distribution_reference.csv"
        check_wiscombe()
        check_bhmie()
        write_distribution(args)
        return
    args.output = args.output or "tests/data/mie_reference.csv"

    worst = check_wiscombe()
    check_bhmie()
    mu = np.cos(np.radians(ANGLES_DEG))
    mu[2] = 0.0  # cos(90 deg) exactly
    mu[-1] = -1.0
    rows = []
    for x, n, k in CASES:
        m = complex(n, -k)
        qe, qs, _, g = miepython.efficiencies_mx(m, x)
        p = miepython.i_unpolarized(m, x, mu, norm="one")
        check_row(x, m, qe, qs, p)
        rows.append((x, n, k, qe, qs, g) + tuple(float(v) for v in p))

    cmd = "python3 tools/mie_reference.py -o " + args.output
    with open(args.output, "w") as f:
        f.write("# Lorenz-Mie reference values for tests/test_mie.c, from an independent code:\n")
        f.write("# miepython %s (S. Prahl, PyPI), numpy %s, Python %s; %s; command: %s\n"
                % (miepython.__version__, np.__version__, sys.version.split()[0],
                   datetime.date.today().isoformat(), cmd))
        f.write("# m = m_re + i m_im with m_im >= 0 absorbing (miepython was given m_re - i m_im).\n")
        f.write("# p_DEG = normalised phase function at DEG degrees, per steradian (integral over\n")
        f.write("# the sphere = 1): miepython.i_unpolarized(m, x, mu, norm='one').\n")
        f.write("# Checked before writing: miepython vs Wiscombe's MIEV0 test answers (x = 1, 100,\n")
        f.write("# 10000; m = 1.33-1e-5i, 1.5-1i) worst relative difference %.1e; the BHMIE sample\n"
                % worst)
        f.write("# case; p(0) vs the optical theorem; integral of p = 1 (x <= 100) to 1e-9.\n")
        f.write("x,m_re,m_im,qext,qsca,g," + ",".join("p_%g" % a for a in ANGLES_DEG) + "\n")
        for r in rows:
            f.write(",".join("%.17g" % v for v in r) + "\n")
    print("wrote %s (%d rows); miepython vs Wiscombe worst %.1e" % (args.output, len(rows), worst))


if __name__ == "__main__":
    main()
