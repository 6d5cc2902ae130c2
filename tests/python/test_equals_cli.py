"""The module renders what `vlight render` writes, for every method of the registry (issue 15):
the same frame, up to the EXR's half-float rounding."""
import numpy as np
import pytest

import vlight
from conftest import run_cli

POS = (0.03, -0.02, 0.35)
CONE = 30


def method_cases():
    return [m["name"] for m in vlight.methods()]


@pytest.mark.parametrize("method", method_cases())
def test_render_equals_the_command_line(method, planar, dome, neural_model, workdir):
    entry = next(m for m in vlight.methods() if m["name"] == method)
    package = planar if entry["planar"] else dome
    extra = []
    kwargs = {}
    if entry["trained"]:
        if neural_model is None:
            pytest.skip("vlight-neural-train (libtorch) was not built: no model to render")
        extra = ["--model", neural_model]
        kwargs["model"] = neural_model
    out = workdir / f"cli-{method.replace(':', '_')}.exr"
    run_cli("render", package, "--pos", ",".join(map(str, POS)), "--cone", CONE, "--method",
            method, "-o", out, "-q", *extra)
    r = vlight.Relighter(vlight.Package(package), method=method, **kwargs)
    image, info = r.render(POS, cone=CONE)
    exr = vlight.read_image(out)
    assert exr.shape == image.shape
    # The EXR holds half floats: the module's frame rounded to half is the file, bit for bit.
    assert np.array_equal(image.astype(np.float16).astype(np.float32), exr), method
    assert np.isfinite(image).all()
