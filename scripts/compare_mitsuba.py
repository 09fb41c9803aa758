#!/usr/bin/env python3
"""ashray against Mitsuba 3 at equal error, on a Whitted scene (docs/throughput.md).

    python3 scripts/compare_mitsuba.py                    # the whole comparison
    python3 scripts/compare_mitsuba.py --ashray target/release/ashray --runs 5
    python3 scripts/compare_mitsuba.py --skip-mitsuba     # reuse the Mitsuba CSV (ashray only)
    python3 scripts/compare_mitsuba.py --mitsuba-sampler ldsampler   # Mitsuba's low-discrepancy sampler

The scene: a mirror sphere and a glass sphere (IOR 1.5) on a checker-textured Lambert
floor, one point light in a lamp shade, 256 × 256, at most 6 bounces after the camera
ray. With a point light and only delta lobes to follow, the only noise left is the pixel
filter's (edges, texels, the refracted and reflected checker): the error against run
time is the cost of anti-aliasing, which is what a renderer's throughput buys.

1. Writes the scene as glTF (make_refs.py's writer) into target/compare-mitsuba/.
2. Renders the reference with Mitsuba 3 (`llvm_ad_rgb`) and the Whitted integrator of
   make_refs.py, which computes what ashray's `whitted` integrator does (direct light at
   every non-delta hit, mirror and glass followed): 1024 spp, in two halves with
   independent seeds; their difference says how noisy the reference itself is.
3. Mitsuba's error against time: per spp one warm-up (it compiles the kernels or loads
   them from Dr.Jit's cache), then `--runs` timed renders with fresh seeds; the median
   wall time of `mi.render` plus the read-back, the RMSE against the reference
   (mitsuba.csv, the `spp,seconds,rmse` columns that `ashray converge --compare` reads).
4. `ashray converge` on the same file and reference: its GPU path (device timestamps) and
   CPU reference (wall time) over the same spp, median of `--runs`, the same RMSE. It
   prints the ratio of times to equal error; this script prints those lines again.

Needs `pip install -r scripts/refs_requirements.txt` and LLVM 19 (see make_refs.py),
and a built ashray (`cargo build --release`).
"""
import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_refs as mr  # noqa: E402  (the glTF writer, reader, conversion, Whitted integrator)

ROOT = mr.ROOT
OUT = ROOT / "target" / "compare-mitsuba"
NAME = "whitted"
SIZE = 256
MAX_DEPTH = 6
REF_SPP = 1024
SPP = (1, 2, 4, 8, 16, 32, 64, 128)
# Samples per pixel of one mi.render call: 256² pixels × 64 lanes keeps Dr.Jit's
# wavefront at 4 M lanes; more spp are rendered as several calls (and timed as such).
PASS_SPP = 64
REF_SEED = 5_000_000
CONVERGE_SEED = 6_000_000

mi = dr = None


def write_scene():
    """The scene as glTF: make_refs' writer, its checker texture and sphere mesh."""
    g = mr.Gltf(NAME)
    tex = g.texture("checker.png")  # NEAREST, no mipmaps, REPEAT
    floor = g.material("checker_floor", (1, 1, 1), base_texture=tex, **mr.LAMBERT)
    mirror = g.material("mirror", (0.95, 0.93, 0.9), metallic=1.0, roughness=0.0)
    glass = g.material("glass", (1, 1, 1), metallic=0.0, roughness=0.0, transmission=1.0,
                       ior=1.5)
    # Black: lit from so near, a grey shade would be the brightest thing in the image,
    # and its small reflections in the spheres would dominate the error of both.
    shade = g.material("shade", (0.0, 0.0, 0.0), **mr.LAMBERT)
    p, i, uv = mr.floor_quad(5.0)
    g.add("floor", p, i, floor, uvs=uv * 5.0)
    # The light hangs in a four-walled shade, open below (a square cone of half-angle
    # atan 0.5, 4 m × 4 m lit on the floor) and above. The spheres stand outside the
    # cone: no direct light reaches them, so neither shows the light's glint, where
    # ashray's smooth-surface lobe and a delta BSDF differ by design (docs/oracle.md,
    # "Known differences"); they show the lit floor, the checker and each other.
    for k, (c, u) in enumerate([((0.3, 3.85, 0), (0, 0, 0.3)), ((-0.3, 3.85, 0), (0, 0, -0.3)),
                                ((0, 3.85, 0.3), (-0.3, 0, 0)), ((0, 3.85, -0.3), (0.3, 0, 0))]):
        p, i, _ = mr.quad(c, u, (0, 0.45, 0))
        g.add(f"shade{k}", p, i, shade)
    g.light("point", (1.0, 0.97, 0.9), 60.0, translation=(0.0, 4.0, 0.0))
    pos, idx, nrm, _ = mr.uv_sphere(0.8, 96, 48)
    g.add("mirror_sphere", pos, idx, mirror, normals=nrm, translation=(-2.9, 0.8, -0.2))
    g.add("glass_sphere", pos, idx, glass, normals=nrm, translation=(2.9, 0.8, 0.2))
    g.camera((0.0, 2.2, 7.0), (0.0, 0.7, 0.0), 50)
    OUT.mkdir(parents=True, exist_ok=True)
    mr.checker_png(OUT / "checker.png")
    return g.write(OUT)


def integrator(lights):
    integ = mr.Whitted(mi.Properties())
    integ.max_depth = MAX_DEPTH
    integ.light_samples = 1
    integ.lights = lights
    return integ


def render(scene, integ, spp, seed):
    """`spp` samples per pixel in passes of at most PASS_SPP, averaged (numpy)."""
    acc, done, k = None, 0, 0
    while done < spp:
        n = min(PASS_SPP, spp - done)
        img = np.array(mi.render(scene, integrator=integ, spp=n, seed=seed + k), np.float64)
        img = img[:, :, :3] * n
        acc = img if acc is None else acc + img
        done, k = done + n, k + 1
    return acc / spp


def rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def scene_key():
    """What the reference depends on: the scene's files and the render settings."""
    h = hashlib.sha256(f"{SIZE} {MAX_DEPTH} {REF_SPP} {REF_SEED} {mi.variant()}".encode())
    for f in (f"{NAME}.gltf", f"{NAME}.bin", "checker.png"):
        h.update((OUT / f).read_bytes())
    return h.hexdigest()


def reference(scene, integ):
    path, stamp = OUT / "reference.exr", OUT / "reference.key"
    if path.exists() and stamp.exists() and stamp.read_text() == scene_key():
        print(f"reference: {path} (cached for this scene; delete it to render it again)")
        return mr.read_exr(path)
    t0 = time.perf_counter()
    halves = [render(scene, integ, REF_SPP // 2, REF_SEED + h * 100_000) for h in range(2)]
    ref = 0.5 * (halves[0] + halves[1])
    mr.write_exr(path, ref, half=False)
    stamp.write_text(scene_key())
    # E[(A − B)²] = 2σ²_half and σ²_ref = σ²_half / 2: the reference's own RMSE against
    # the noise-free image is half the RMSE between its halves.
    own = rmse(halves[0], halves[1]) / 2
    print(f"reference: {REF_SPP} spp in {time.perf_counter() - t0:.1f} s, its own RMSE ≈ "
          f"{own:.2e}, wrote {path}", flush=True)
    return ref


def exact_spp(sampler):
    """The points of SPP that `sampler` renders as asked. Mitsuba rounds some counts
    (ldsampler up to a power of four, stratified up to a square), and a point labelled
    with a count it did not render would misplace nothing on the error-time curve but
    mislead whoever reads the CSV; passes above PASS_SPP render PASS_SPP each."""
    def renders(n):
        return mi.load_dict({"type": sampler, "sample_count": n}).sample_count() == n
    return [n for n in SPP if renders(min(n, PASS_SPP)) and (n <= PASS_SPP or n % PASS_SPP == 0)]


def converge(scene, integ, ref, runs, csv, sampler):
    print(f"Mitsuba {mi.__version__} ({mi.variant()}, {sampler}), Dr.Jit threads "
          f"{dr.thread_count()}, load average {os.getloadavg()}", flush=True)
    rows = []
    for spp in exact_spp(sampler):
        render(scene, integ, spp, CONVERGE_SEED + 999)  # warm-up: kernels compiled/loaded
        ts, errs = [], []
        for k in range(runs):
            t0 = time.perf_counter()
            img = render(scene, integ, spp, CONVERGE_SEED + 1000 * spp + 10 * k)
            ts.append(time.perf_counter() - t0)
            errs.append(rmse(img, ref) ** 2)
        row = (spp, statistics.median(ts), float(np.mean(errs)) ** 0.5)
        rows.append(row)
        print(f"  Mitsuba spp {spp:4d}: {row[1]:7.3f} s, RMSE {row[2]:.4e}", flush=True)
    with open(csv, "w") as f:
        f.write("spp,seconds,rmse\n")
        for spp, s, e in rows:
            f.write(f"{spp},{s:.5f},{e:.6e}\n")
    print(f"wrote {csv}")


def run_ashray(exe, gltf, runs, csv, sampler):
    args = [exe, "converge", str(gltf), "--ref", str(OUT / "reference.exr"),
            "--width", str(SIZE), "--height", str(SIZE),
            "--spp-list", ",".join(map(str, SPP)), "--depth-list", str(MAX_DEPTH),
            "--depth-spp", "1", "--light-samples", "1", "--runs", str(runs),
            "--out", str(OUT / "ashray"),
            "--compare", f"Mitsuba 3 {mi.variant()} {sampler}, Whitted={csv}"]
    print("$ " + " ".join(args), flush=True)
    out = subprocess.run(args, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    sys.stdout.write(out.stdout)
    if out.returncode != 0:
        sys.exit(f"ashray converge failed ({out.returncode})")
    print("\nTime to equal error (ashray / Mitsuba):")
    for line in out.stdout.splitlines():
        if "the time to equal RMSE" in line or "no RMSE that both" in line:
            print("  " + line)


def main():
    global mi, dr
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ashray", default=str(ROOT / "target" / "release" / "ashray"))
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--runs", type=int, default=3, help="timed runs per point (median)")
    ap.add_argument("--skip-mitsuba", action="store_true",
                    help="reuse target/compare-mitsuba/mitsuba.csv and the reference")
    ap.add_argument("--mitsuba-sampler", default="independent",
                    choices=["independent", "ldsampler", "stratified", "multijitter"],
                    help="Mitsuba's sampler for its curve (the reference is rendered with "
                         "independent samples either way). ldsampler, its low-discrepancy "
                         "(0,2)-sequence, is the fair match for ashray's pixel samples; it "
                         "renders only powers of four, so its curve has fewer points.")
    a = ap.parse_args()
    if not Path(a.ashray).exists():
        sys.exit(f"{a.ashray}: no ashray binary (cargo build --release, or --ashray PATH)")
    gltf = write_scene()
    mr.setup_mitsuba(a.variant)
    mi, dr = mr.mi, mr.dr
    sampler = a.mitsuba_sampler
    csv = OUT / ("mitsuba.csv" if sampler == "independent" else f"mitsuba-{sampler}.csv")
    if not a.skip_mitsuba:
        scene, lights = mr.mitsuba_scene(gltf, PASS_SPP, SIZE, SIZE)
        integ = integrator(lights)
        ref = reference(scene, integ)
        if sampler != "independent":
            scene, lights = mr.mitsuba_scene(gltf, PASS_SPP, SIZE, SIZE, sampler=sampler)
            integ = integrator(lights)
        converge(scene, integ, ref, a.runs, csv, sampler)
    else:
        for f in (csv, OUT / "reference.exr"):
            if not f.exists():
                sys.exit(f"{f}: not there yet (run without --skip-mitsuba)")
    run_ashray(a.ashray, gltf, a.runs, csv, sampler)


if __name__ == "__main__":
    main()
