"""Every lighting model on one view (paper sec. 5, fig. 6).

Run ``python examples/lighting_models.py [out.png]`` (default ``lighting_models.png``). You
should see the tornado six times, lit from the upper left: unlit; ``"gradient"`` (normals from
the LIC of precomputed noise gradients) and ``"central"`` (normals from central differences of
rho: nearly the same picture at several times the cost); and the line models ``"zoeckler"``,
``"banks"`` (dimmer flanks: the diffuse term raised to 4.8) and ``"mallo"`` (softer highlights:
Phong averaged over a thin cylinder). Line lighting shades by the flow direction alone, so
streaks running the same way share a shade, and its highlights stay on the dense cores of the
streaks (the transfer function's ``illumination`` table). The script prints each render's time.
"""

import sys

import lic3d

MODELS = ("none", "gradient", "central", "zoeckler", "banks", "mallo")


def main(path: str = "lighting_models.png") -> None:
    field = lic3d.datasets.tornado((128, 128, 128))
    light = lic3d.Light(direction=(-1.0, 1.0, 1.0), specular=0.4)
    frames, labels = [], []
    with lic3d.Renderer(size=(288, 288)) as renderer:
        for model in MODELS:
            frame = renderer.render(field, lighting=model, light=light, background="black")
            label = f"lighting={model!r}"
            print(f"{label:<24} {frame.stats['render_ms']:6.0f} ms")
            frames.append(frame)
            labels.append(label)
    lic3d.frame.montage(frames, columns=3, labels=labels).save(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main(*sys.argv[1:])
