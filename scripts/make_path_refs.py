#!/usr/bin/env python3
"""Path-traced reference for ashray's `--integrator path`, rendered with Mitsuba 3's own
`path` integrator (docs/oracle.md, "Path-traced reference").

    python3 scripts/make_path_refs.py                 # the reference: cornell_path.exr + refs.json
    python3 scripts/make_path_refs.py --max-depth 1 --spp 4096   # cornell_path_d1.exr (ashray depth 1)
    python3 scripts/make_path_refs.py --check         # the conventions, measured (writes nothing)
    python3 scripts/make_path_refs.py --check-depths --check-spp 512   # what an off-by-one depth does
    python3 scripts/make_path_refs.py --check-lamp-back 4 --check-spp 1024  # check 3 at another depth
    python3 scripts/make_path_refs.py --converge      # Mitsuba's error against run time (CSV)
    python3 scripts/make_path_refs.py --converge --rr-default   # the same with Mitsuba's roulette

It reuses make_refs.py's glTF reader and glTF → Mitsuba conversion (camera, box filter,
one-sided area emitter, Lambert walls), so the scene is the same as the Whitted
reference's; only the integrator differs. Depth: ashray's `--max-depth D` counts bounces
after the camera ray and does next-event estimation at the last vertex, so its longest
path has D + 2 segments (camera ray, D bounces, the shadow ray). Mitsuba's `max_depth`
counts segments (1: emitters seen directly, 2: direct light). ashray D ↔ Mitsuba D + 2.
Russian roulette is switched off (rr_depth above max_depth): every path runs to the
full length, so the reference holds exactly ashray's path set and no roulette noise.
The lamp's back lets rays through (BSDF `lamp_back_passes`), as ashray's traversal
culls the back of a single-sided triangle; Mitsuba's plain conversion would make it
black on both sides.
"""
import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_refs as mr  # noqa: E402  (the glTF reader and the conversion)

ROOT = mr.ROOT
OUT = mr.OUT
DOCS = ROOT / "docs"
NAME = "cornell_path"
GLTF = "cornell.gltf"
ASHRAY_MAX_DEPTH = 8
MITSUBA_MAX_DEPTH = ASHRAY_MAX_DEPTH + 2  # segments: camera ray + D bounces + shadow ray
RR_OFF = 1000  # rr_depth beyond any depth reached: roulette never applies
RR_DEFAULT = 5  # Mitsuba's default rr_depth
PASS_SPP = 128  # samples per mi.render call (16384 px × 128 lanes per kernel launch)
REF_SPP = 8192
CONVERGE_SPP = (1, 2, 4, 8, 16, 32, 64, 128, 256)
CONVERGE_SEED = 2_000_000  # apart from the reference's seeds (0… and 1000000…)

mi = dr = None


def setup(variant):
    global mi, dr
    mr.setup_mitsuba(variant)
    mi, dr = mr.mi, mr.dr


def path_integrator(mitsuba_depth=MITSUBA_MAX_DEPTH, rr_depth=RR_OFF):
    return mi.load_dict({"type": "path", "max_depth": mitsuba_depth, "rr_depth": rr_depth,
                         "hide_emitters": False})


def scene(lamp_back="passes", spp_per_pass=PASS_SPP):
    """The cornell scene in Mitsuba. lamp_back "passes": the lamp's back lets rays through,
    as ashray's traversal culls the back of a single-sided triangle for every
    closest-hit ray (src/render/cpu/traverse.rs, surface_stays); this is the reference.
    "black": Mitsuba's plain conversion, a black Lambert lamp hit from either side."""
    if lamp_back == "black":
        s, _ = mr.mitsuba_scene(OUT / GLTF, spp_per_pass)
        return s
    assert lamp_back == "passes"
    lamp_back_passes()
    orig = mr.convert_material

    def convert(doc, index, folder):
        bsdf, emission = orig(doc, index, folder)
        return ({"type": "lamp_back_passes"} if emission is not None else bsdf), emission

    mr.convert_material = convert
    try:
        s, _ = mr.mitsuba_scene(OUT / GLTF, spp_per_pass)
    finally:
        mr.convert_material = orig
    return s


def render(sc, integ, spp, seed):
    """One mi.render, evaluated (np.array forces the lazy Dr.Jit result)."""
    return np.array(mi.render(sc, integrator=integ, spp=spp, seed=seed), np.float64)[:, :, :3]


def render_passes(sc, integ, spp, seed0):
    n = max(1, spp // PASS_SPP)
    acc = np.zeros((mr.HEIGHT, mr.WIDTH, 3))
    for k in range(n):
        acc += render(sc, integ, min(spp, PASS_SPP), seed0 + k)
    return acc / n


def mse(a, b):
    return float(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2))


def ref_name(ashray_depth):
    return NAME if ashray_depth == ASHRAY_MAX_DEPTH else f"{NAME}_d{ashray_depth}"


def ashray_args(spp, ashray_depth=ASHRAY_MAX_DEPTH):
    return ["render", f"tests/data/oracle/{GLTF}", "-o", "OUT.exr", "--width", str(mr.WIDTH),
            "--height", str(mr.HEIGHT), "--spp", str(spp), "--max-depth", str(ashray_depth),
            "--integrator", "path", "--min-throughput", "0"]


def make_reference(variant, spp, ashray_depth=ASHRAY_MAX_DEPTH):
    name, mitsuba_depth = ref_name(ashray_depth), ashray_depth + 2
    sc = scene()
    integ = path_integrator(mitsuba_depth)
    half = spp // 2
    t0 = time.time()
    halves = [render_passes(sc, integ, half, h * 1_000_000) for h in range(2)]
    seconds = time.time() - t0
    ref = 0.5 * (halves[0] + halves[1])
    mr.write_exr(OUT / f"{name}.exr", ref)
    stored = mr.read_exr(OUT / f"{name}.exr")
    ma, mb, mref = (mr.channel_means(x) for x in (*halves, ref))
    between = mr.relmse(halves[0], halves[1])
    mse_between = mse(halves[0], halves[1])
    npass = half // PASS_SPP
    ash_spp = 64
    entry = {
        "what": "the cornell scene (single-sided quad lamp, Lambert walls, two boxes), "
                f"global illumination up to ashray --max-depth {ashray_depth}: Mitsuba's own "
                "path integrator",
        "gltf": GLTF,
        "reference": f"{name}.exr",
        "reference_format": "OpenEXR, RGB half float (linear radiance)",
        "lamp_back": "passes rays (BSDF lamp_back_passes in the script), as ashray culls the back "
                     "of a single-sided triangle for closest-hit rays; front: black, emitting",
        "integrator": {"type": "path", "max_depth": mitsuba_depth, "rr_depth": RR_OFF,
                       "hide_emitters": False, "sampler": "independent", "rfilter": "box"},
        "max_depth_ashray": ashray_depth,
        "max_depth_mitsuba": mitsuba_depth,
        "max_depth_convention": "ashray --max-depth D counts bounces after the camera ray with "
                                "next-event estimation at the last vertex: at most D+2 segments; "
                                "Mitsuba's max_depth counts segments, so Mitsuba = ashray + 2",
        "russian_roulette": "off (rr_depth 1000 > max_depth): every path runs to full length",
        "spp": 2 * npass * PASS_SPP,
        "seeds": f"passes of {PASS_SPP} spp, seeds 0..{npass - 1} and 1000000..{1000000 + npass - 1}",
        "render_seconds": round(seconds, 1),
        "threads": int(dr.thread_count()),
        "channel_means": mref,
        "noise": {
            "relmse_between_halves": between,
            # E[(A − B)²] = 2σ²_half and σ²_full = σ²_half/2 (as make_refs.py).
            "relmse_reference_estimate": between / 4,
            "mse_between_halves": mse_between,
            "rmse_reference_estimate": (mse_between / 4) ** 0.5,
            "mean_rel_diff_between_halves": [(a - b) / r for a, b, r in zip(ma, mb, mref)],
            "half_float_relmse": mr.relmse(stored, ref),
        },
        "ashray": {
            "args": ashray_args(ash_spp, ashray_depth),
            "command": "ashray " + " ".join(ashray_args(ash_spp, ashray_depth)),
            "spp": ash_spp,
            "max_depth": ashray_depth,
            "integrator": "path",
            "min_throughput": 0,
        },
    }
    refs_path = OUT / "refs.json"
    refs = json.loads(refs_path.read_text())
    # Not under "scenes": tests/oracle.rs renders every "scenes" entry with the Whitted
    # integrator's settings (light_samples, no --integrator).
    refs.setdefault("path_scenes", {})[name] = entry
    refs["path_generator"] = "scripts/make_path_refs.py"
    refs_path.write_text(json.dumps(refs, indent=1) + "\n")
    print(f"{name}: {entry['spp']} spp in {seconds:.1f} s, means {np.round(mref, 5)}, "
          f"relMSE(halves) {between:.2e} (reference ≈ {between / 4:.2e}), "
          f"RMSE estimate {(mse_between / 4) ** 0.5:.2e}, mean diff "
          f"{np.round(entry['noise']['mean_rel_diff_between_halves'], 5)}", flush=True)
    return entry


def converge(variant, rr_depth, out_csv, reps=3):
    """Mitsuba's error against time: per spp one warm-up render (it traces the kernel and
    compiles it or loads it from Dr.Jit's cache), then `reps` timed renders with fresh
    seeds. seconds = the median wall time of mi.render plus the read-back to numpy (the
    CSV); the CPU time of the process (all threads) is printed beside it, as it depends
    less on what else runs on a shared machine;
    rmse = sqrt of the MSE averaged over the timed renders, against cornell_path.exr."""
    ref = mr.read_exr(OUT / f"{NAME}.exr")
    sc = scene()
    integ = path_integrator(rr_depth=rr_depth)
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    # The machine may be shared: the load average says how much it was.
    print(f"Dr.Jit threads {dr.thread_count()}, load average {os.getloadavg()}", flush=True)
    rows = []
    for spp in CONVERGE_SPP:
        dr.kernel_history()  # clear
        t0 = time.perf_counter()
        render(sc, integ, spp, CONVERGE_SEED + 999)
        warm = time.perf_counter() - t0
        hist = dr.kernel_history()
        compile_s = sum(h.get("codegen_time", 0) + h.get("backend_time", 0) for h in hist) / 1e3
        cached = all(h.get("cache_hit", False) for h in hist if "cache_hit" in h)
        ts, cpus, mses, rels = [], [], [], []
        for k in range(reps):
            t0, c0 = time.perf_counter(), time.process_time()
            img = render(sc, integ, spp, CONVERGE_SEED + 10 * spp + k)
            ts.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)  # all of Dr.Jit's threads (in-process)
            mses.append(mse(img, ref))
            rels.append(mr.relmse(img, ref))
        row = dict(spp=spp, seconds=statistics.median(ts), cpu_seconds=statistics.median(cpus), rmse=float(np.mean(mses)) ** 0.5,
                   relmse=float(np.mean(rels)), times=ts, warmup=warm, compile=compile_s,
                   cache=cached)
        rows.append(row)
        print(f"spp {spp:5d}: {row['seconds']:7.3f} s (runs {', '.join(f'{t:.3f}' for t in ts)}; "
              f"warm-up {warm:.2f} s, of it codegen+compile {compile_s:.3f} s, "
              f"{'cache' if cached else 'compiled'}), CPU {row['cpu_seconds']:.3f} s, RMSE {row['rmse']:.4e}, relMSE {row['relmse']:.3e}",
              flush=True)
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    print(f"load average {os.getloadavg()}", flush=True)
    with open(out_csv, "w") as f:
        f.write("spp,seconds,rmse\n")
        for r in rows:
            f.write(f"{r['spp']},{r['seconds']:.4f},{r['rmse']:.6e}\n")
    print(f"wrote {out_csv}")
    return rows


def lamp_back_passes():
    """A BSDF for ashray's single-sided lamp: its front (the emitting side) absorbs, as
    ashray's black Lambert does; its back lets rays through, as ashray's traversal culls
    the back of a single-sided triangle (src/render/cpu/traverse.rs, surface_stays).
    Mitsuba's own lamp is black on both sides."""

    class LampBackPasses(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            front = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            # A straight pass as a delta transmission with η = 1: reported as Null, the
            # sample made Mitsuba 3.9's path integrator drop the lamp's own emission
            # for camera rays (measured: a black lamp at max_depth 1).
            back = mi.BSDFFlags.DeltaTransmission | mi.BSDFFlags.BackSide
            self.m_components = [front, back]
            self.m_flags = front | back

        def sample(self, ctx, si, sample1, sample2, active=True):
            bs = dr.zeros(mi.BSDFSample3f)
            back = active & (mi.Frame3f.cos_theta(si.wi) < 0)
            bs.wo = -si.wi
            bs.pdf = dr.select(back, 1.0, 0.0)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(int(mi.BSDFFlags.DeltaTransmission))
            bs.sampled_component = mi.UInt32(1)
            return bs, dr.select(back, mi.Spectrum(1.0), mi.Spectrum(0.0))

        def eval(self, ctx, si, wo, active=True):
            return dr.zeros(mi.Spectrum, dr.width(si.wi))

        def pdf(self, ctx, si, wo, active=True):
            return dr.zeros(mi.Float, dr.width(si.wi))

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def to_string(self):
            return "LampBackPasses[]"

    mi.register_bsdf("lamp_back_passes", lambda props: LampBackPasses(props))


def check(spp):
    """The conventions, measured against what is already known (prints; writes nothing):
    1. Mitsuba max_depth 2 (direct light) against the Whitted reference cornell.exr: the
       same scene, the same lamp side and the same direct light, through a different
       integrator. This is ashray --max-depth 0 ↔ Mitsuba 2.
    2. max_depth 1: only the lamp, seen from below (the front), nothing else.
    (1 and 2 use the plain conversion, as make_refs.py does: direct light never reaches
    the lamp's back.)
    3. ashray's pass-through lamp back (lamp_back_passes) against Mitsuba's black back,
       at max_depth 10 with the same seeds (correlated: the difference is less noisy)."""
    whitted = mr.read_exr(OUT / "cornell.exr")
    sc = scene("black")
    halves = [render_passes(sc, path_integrator(2), spp // 2, h * 1_000_000) for h in range(2)]
    d2 = 0.5 * (halves[0] + halves[1])
    own = mr.relmse(halves[0], halves[1]) / 4
    wref = json.loads((OUT / "refs.json").read_text())["scenes"]["cornell"]["noise"]["relmse_reference_estimate"]
    ratio = np.array(mr.channel_means(d2)) / np.array(mr.channel_means(whitted))
    print(f"1. path max_depth 2 ({spp} spp) vs Whitted cornell.exr: mean ratio {np.round(ratio, 5)}, "
          f"relMSE {mr.relmse(d2, whitted):.2e} (noise: this {own:.2e} + Whitted {wref:.2e})", flush=True)
    d1 = render(sc, path_integrator(1), 16, 5)
    lamp = d1.max(axis=2) > 0
    print(f"2. path max_depth 1: {int(lamp.sum())} non-black pixels, max {d1.max(axis=(0, 1))}, "
          f"pixels equal to the lamp radiance 12·(1, 0.85, 0.6): "
          f"{int(np.sum(np.all(np.abs(d1 - [12, 10.2, 7.2]) < 1e-3, axis=2)))}; "
          f"Whitted pixels > 1.5: {int(np.sum(whitted.max(axis=2) > 1.5))}", flush=True)
    lamp_back_difference(spp, MITSUBA_MAX_DEPTH)


def lamp_back_difference(spp, mitsuba_depth):
    """The lamp's back passing rays (ashray, the references) against a black back
    (Mitsuba's plain conversion), with the same seeds (correlated: the difference is
    less noisy)."""
    integ = path_integrator(mitsuba_depth)
    std = render_passes(scene("black"), integ, spp, 7_000_000)
    ash = render_passes(scene("passes"), integ, spp, 7_000_000)
    ratio = np.array(mr.channel_means(ash)) / np.array(mr.channel_means(std))
    diff = np.abs(ash - std).max(axis=2)
    print(f"3. max_depth {mitsuba_depth}: lamp back passes rays (ashray) vs black both sides (Mitsuba), "
          f"{spp} spp, same seeds: mean ratio {np.round(ratio, 5)}, relMSE {mr.relmse(ash, std):.2e}, "
          f"pixels differing by > 0.01: {int(np.sum(diff > 0.01))}, max |diff| {diff.max():.3f}", flush=True)
    ys, xs = np.nonzero(diff > 0.01)
    if len(ys):
        print(f"   rows {ys.min()}..{ys.max()}, columns {xs.min()}..{xs.max()}")


def check_depths(spp, depths=(8, 9, 10, 11, 12)):
    """How far an off-by-one in the depth count moves the image: Mitsuba max_depth 8 … 12
    (ashray 6 … 10) with the same seeds (the difference is then nearly noise-free),
    against max_depth 10 (ashray 8)."""
    sc = scene()
    imgs = {d: render_passes(sc, path_integrator(d), spp, 8_000_000) for d in depths}
    base = imgs[MITSUBA_MAX_DEPTH]
    for d in depths:
        ratio = np.array(mr.channel_means(imgs[d])) / np.array(mr.channel_means(base))
        print(f"4. Mitsuba max_depth {d:2d} (ashray {d - 2:2d}), {spp} spp: mean ratio to max_depth "
              f"{MITSUBA_MAX_DEPTH} {np.round(ratio, 5)}, relMSE {mr.relmse(imgs[d], base):.2e}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--spp", type=int, default=REF_SPP, help="reference spp (both halves)")
    ap.add_argument("--max-depth", type=int, default=ASHRAY_MAX_DEPTH,
                    help="ashray's --max-depth of the reference (Mitsuba's is 2 more); other than "
                         f"{ASHRAY_MAX_DEPTH} it is written as {NAME}_dD")
    ap.add_argument("--check", action="store_true", help="measure the conventions")
    ap.add_argument("--check-spp", type=int, default=2048)
    ap.add_argument("--check-depths", action="store_true", help="what an off-by-one depth does")
    ap.add_argument("--check-lamp-back", type=int, metavar="MITSUBA_DEPTH",
                    help="check 3 alone, at this Mitsuba max_depth")
    ap.add_argument("--converge", action="store_true", help="Mitsuba's error against time")
    ap.add_argument("--rr-default", action="store_true",
                    help="--converge with Mitsuba's default Russian roulette (rr_depth 5)")
    ap.add_argument("--csv", help="--converge output (default docs/converge-cornell-path-mitsuba[-rr].csv)")
    a = ap.parse_args()
    t0 = time.time()
    setup(a.variant)
    if a.check:
        check(a.check_spp)
    elif a.check_lamp_back:
        lamp_back_difference(a.check_spp, a.check_lamp_back)
    elif a.check_depths:
        check_depths(a.check_spp)
    elif a.converge:
        rr = RR_DEFAULT if a.rr_default else RR_OFF
        csv = a.csv or DOCS / f"converge-cornell-path-mitsuba{'-rr' if a.rr_default else ''}.csv"
        converge(a.variant, rr, csv)
    else:
        make_reference(a.variant, a.spp, a.max_depth)
    print(f"done in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
