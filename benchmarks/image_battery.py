"""Bit identity across refactors: a battery of scenes, hashed pixel by pixel.

Run: ``python benchmarks/image_battery.py write [FILE]`` before a change that must not change any
image, then ``python benchmarks/image_battery.py compare [FILE]`` after it (``FILE`` defaults to
``benchmarks/results/image_battery.json``). The 38 scenes (fixed noise, unless named adaptive)
cover every culling mode, empty-space structure, integrator, texture and noise format, exact
interpolation, lighting, importance volumes, sparse noise, both kernels, orthographic and inside
cameras, explicit steps, no jitter, low early termination, a wall right past an empty brick, a
precomputed LIC volume, a ray split into passes, probes, gradient probes, traces, the reference
and adaptive noise (far, lit, orthographic). Hashes are of the float32
pixels, so they hold for one driver build only (the file records the GL renderer); ``compare``
names every scene that differs.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import lic3d
from lic3d import Camera, TransferFunction
from lic3d.transfer import piecewise

DEFAULT = Path(__file__).parent / "results" / "image_battery.json"


def scenes():
    t = lic3d.datasets.tornado((24, 24, 24))
    rot = lic3d.datasets.rotation((16, 16, 16), axis=(1, 1, 0))
    semi = TransferFunction(opacity=piecewise([(0, 0), (0.3, 0), (1, 0.7)]))
    base = dict()
    yield "default", t, base
    for culling in ("none", "ert", "full"):
        yield f"cull-{culling}", t, dict(culling=culling, transfer=semi, counters=True)
    for es in ("none", "bricks", "layers"):
        yield f"es-{es}", t, dict(empty_space=es, transfer=semi, counters=True)
    for integ in ("euler", "midpoint", "rk4"):
        yield f"int-{integ}", rot, dict(integrator=integ, texture_format="rgba8")
    for fmt in ("rgba8", "rgba16f", "rgba32f"):
        yield f"fmt-{fmt}-exact", t, dict(texture_format=fmt, interpolation="exact")
    for nf in ("unorm8", "float16"):
        yield f"noise-{nf}", t, dict(noise_format=nf)
    yield "lit", t, dict(lighting="gradient")
    yield "lit-dir", t, dict(lighting="gradient", light=lic3d.Light(direction=(1, 2, 3)))
    yield "lambda2", t, dict(importance="lambda2", transfer=semi)
    yield "array-imp", t, dict(importance=np.asarray(t.magnitude()) ** 2)
    yield "sparse", t, dict(noise=lic3d.noise.sparse(32, rng=1))
    yield "box-kernel", t, dict(kernel="box", lic_steps=7)
    yield (
        "ortho",
        t,
        dict(camera=Camera.orbit(t, azimuth=70, elevation=-30, projection="orthographic")),
    )
    yield "inside", t, dict(camera=Camera((0.5, 0.45, 0.5), (0.5, 0.9, 0.6)))
    yield "steps", t, dict(ray_step=0.013, lic_step=0.007, noise_scale=0.01, transfer=semi)
    yield "nojitter", t, dict(jitter=False, background="white")
    yield "ert-low", t, dict(early_termination=0.5)
    v = np.zeros((33, 33, 33, 3), np.float32)
    v[:, :, 10:] = (0, 1, 0.3)
    wall = lic3d.VectorField(v)
    wtf = TransferFunction(opacity=piecewise([(0, 0), (0.002, 1)]), density_opacity=[1, 1])
    cam = Camera(
        (-40.0, 4.0, 9.0), (16.0, 16.0, 16.0), projection="orthographic", parallel_scale=12.0
    )
    for es in ("bricks", "layers"):
        yield (
            f"wall-{es}",
            wall,
            dict(
                camera=cam, transfer=wtf, ray_step=1.7, noise_scale=0.5, lic_steps=3, empty_space=es
            ),
        )
    yield "lic-volume", t, dict(lic_volume="compute")
    far = Camera.orbit(t, distance=5.0)
    flat = Camera.orbit(t, distance=5.0, projection="orthographic")
    yield "adaptive", t, dict(noise_mode="adaptive", camera=far, counters=True)
    yield "adaptive-lit", t, dict(noise_mode="adaptive", camera=far, lighting="gradient")
    yield "adaptive-ortho", t, dict(noise_mode="adaptive", camera=flat)


def run() -> dict:
    out = {}
    with lic3d.Renderer(size=(40, 32)) as r:
        out["gl_renderer"] = r.info["GL_RENDERER"]
        for name, field, opts in scenes():
            opts = {"noise_mode": "fixed", **opts}  # the fixed noise stays bit for bit
            if opts.get("lic_volume") == "compute":
                opts["lic_volume"] = r.lic_volume(field, lic_steps=5)
            f = r.render(field, **opts)
            h = hashlib.sha1(f.pixels.tobytes()).hexdigest()
            stats = {
                k: f.stats[k]
                for k in ("ray_samples", "lic_evaluations", "lic_steps", "passes")
                if k in f.stats
            }
            out[name] = [h, stats]
        # multi-pass
        budget = r.loop_budget
        r.loop_budget = 21 * 7
        f = r.render(
            lic3d.datasets.tornado((24, 24, 24)), lic_steps=10, counters=True, noise_mode="fixed"
        )
        out["multipass"] = [hashlib.sha1(f.pixels.tobytes()).hexdigest(), f.stats["passes"]]
        r.loop_budget = budget
        pts = np.random.default_rng(0).random((500, 3))
        t = lic3d.datasets.tornado((24, 24, 24))
        fixed = dict(noise_mode="fixed")
        out["probe"] = hashlib.sha1(r.probe(t, pts, **fixed).tobytes()).hexdigest()
        out["probe-grad"] = hashlib.sha1(
            r.probe(t, pts, gradient=True, **fixed).tobytes()
        ).hexdigest()
        e, s = r.trace(t, pts, integrator="rk4", **fixed)
        out["trace"] = hashlib.sha1(e.tobytes() + s.tobytes()).hexdigest()
    ref = lic3d.reference.render(
        t,
        size=(12, 10),
        transfer=TransferFunction(opacity=piecewise([(0, 0), (0.3, 0), (1, 0.7)])),
        noise_mode="fixed",
    )
    out["reference"] = hashlib.sha1(ref.pixels.tobytes()).hexdigest()
    out["reference-probe"] = hashlib.sha1(
        lic3d.reference.probe(t, pts, gradient=True, noise_mode="fixed").tobytes()
    ).hexdigest()
    return out


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ("write", "compare"):
        print("usage: image_battery.py write|compare [FILE]", file=sys.stderr)
        return 2
    path = Path(argv[1]) if len(argv) > 1 else DEFAULT
    result = run()
    if argv[0] == "write":
        path.write_text(json.dumps(result, indent=1) + "\n")
        print(f"{len(result) - 1} scenes written to {path}")
        return 0
    base = json.loads(path.read_text())
    if base.get("gl_renderer") != result["gl_renderer"]:
        print(f"note: written on {base.get('gl_renderer')}, compared on {result['gl_renderer']}")
    bad = [
        k for k in base if k != "gl_renderer" and json.loads(json.dumps(result.get(k))) != base[k]
    ]
    print(f"differ: {', '.join(bad) if bad else 'none'} ({len(base) - 1} scenes compared)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
