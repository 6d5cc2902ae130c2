"""The module as a user calls it (issue 15): shapes, errors, the GIL, progress, capture."""
import json
import math
import shutil
import threading

import numpy as np
import pytest

import vlight
from conftest import run_cli


def test_package_properties(planar):
    pkg = vlight.Package(planar)
    assert len(pkg) == 128 and len(pkg.lights) == 128
    assert pkg.size == (64, 48)
    assert pkg.domain["kind"] == "planar"
    assert pkg.camera["width"] == 64 and pkg.camera["rig_to_camera"].shape == (4, 4)
    assert pkg.recommended_method is None and pkg.has_flow
    assert set(pkg.lights[0]) >= {"id", "file", "position", "direction", "intensity"}
    assert pkg.check() == []


def test_image_arrays_have_the_documented_layout(planar):
    pkg = vlight.Package(planar)
    img = pkg.image(3)
    assert img.dtype == np.float32 and img.shape == (48, 64, 3)
    assert img.flags.c_contiguous and img.strides == (64 * 12, 12, 4)
    assert np.isfinite(img).all() and img.max() > 0
    assert np.array_equal(pkg.image(-1), pkg.image(127))
    with pytest.raises(IndexError):
        pkg.image(128)
    # float16: the package's own values; with no budget a read-only view of its cache.
    nobudget = vlight.Package(planar, cache_mb=0)
    half = nobudget.image(3, dtype="float16")
    assert half.dtype == np.float16 and not half.flags.writeable
    assert np.array_equal(half.astype(np.float32), img)
    assert np.shares_memory(half, nobudget.image(3, dtype="float16"))  # views of one cache
    with pytest.raises(ValueError, match="cache_mb"):
        nobudget.cache_mb = 64  # a budget could evict the viewed image
    del nobudget
    assert float(half[0, 0, 0]) == float(img[0, 0, 0])  # the view keeps the package alive
    budget = vlight.Package(planar, cache_mb=1)
    assert budget.cache_mb == 1.0
    copy = budget.image(3, dtype="float16")
    assert copy.flags.writeable and not np.shares_memory(copy, budget.image(3, dtype="float16"))
    with pytest.raises(ValueError, match="cache_mb"):
        vlight.Package(planar, cache_mb=1e-9)  # would round to no budget at all


def test_render_and_layers(planar):
    pkg = vlight.Package(planar)
    r = vlight.Relighter(pkg, method="delaunay")
    assert r.method == "delaunay" and r.ambient == vlight.DEFAULT_AMBIENT
    img, info = r.render((0.02, 0.01, 0.3), cone=30)
    assert img.shape == (48, 64, 3) and img.dtype == np.float32 and img.flags.c_contiguous
    assert info["status"] == "ok" and info["lit"]
    assert math.isclose(sum(w["weight"] for w in info["weights"]), 1.0, rel_tol=1e-9)
    layers, info2 = r.render_layers((0.02, 0.01, 0.3), cone=30)
    assert set(layers) == {"S", "M", "K", "A", "I"}
    assert layers["K"].shape == (48, 64) and layers["S"].shape == (48, 64, 3)
    np.testing.assert_allclose(layers["I"], img, rtol=1e-6, atol=1e-7)  # fused or not: rounding
    assert info2["weights"] == info["weights"]
    out = np.zeros((48, 64, 3), np.float32)
    same, _ = r.render((0.02, 0.01, 0.3), cone=30, out=out)
    assert same is out and np.array_equal(out, img)


def test_a_path_renders_in_one_call(planar):
    r = vlight.Relighter(vlight.Package(planar), method="knn:4")
    poses = np.array([[0.01 * i, 0.0, 0.4, 0.0, 0.0, 1.0] for i in range(5)])
    frames, infos = r.render_path(poses, cone=25)
    assert frames.shape == (5, 48, 64, 3) and len(infos) == 5
    for i in range(5):
        one, info = r.render(poses[i, :3], dir=poses[i, 3:], cone=25)
        assert np.array_equal(frames[i], one) and infos[i] == info


def test_errors_carry_the_command_lines_message(planar, workdir):
    missing = workdir / "missing.vlight"
    cli = run_cli("info", missing, check=False)
    with pytest.raises(vlight.Error) as e:
        vlight.Package(missing)
    assert cli.returncode == 1
    assert cli.stderr.strip() == f"vlight: error: {e.value}"
    # A damaged manifest: the message names the file and the field.
    bad = workdir / "bad.vlight"
    shutil.copytree(planar, bad)
    m = json.loads((bad / "manifest.json").read_text())
    m["lights"][3]["position"][0] = "x"
    (bad / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(vlight.Error, match=r"manifest.json: lights\[3\]\.position"):
        vlight.Package(bad)
    cli = run_cli("info", bad, check=False)
    assert cli.stderr.strip().startswith("vlight: error: ")
    # A damaged image is reported by check() and by the frame that needs it.
    broken = workdir / "broken.vlight"
    shutil.copytree(planar, broken)
    image = broken / vlight.Package(planar).lights[0]["file"]
    data = bytearray(image.read_bytes())
    data[len(data) // 2] ^= 0xFF
    image.write_bytes(bytes(data))
    pkg = vlight.Package(broken)
    problems = pkg.check()
    assert problems and problems[0].startswith(pkg.lights[0]["file"] + ": ")
    with pytest.raises(vlight.Error, match="sha256"):
        pkg.image(0)


def test_bad_arguments_raise_value_errors(planar):
    pkg = vlight.Package(planar)
    with pytest.raises(ValueError, match="method: "):
        vlight.Relighter(pkg, method="no-such-method")
    with pytest.raises(ValueError, match="ambient"):
        vlight.Relighter(pkg, ambient=1.5)
    r = vlight.Relighter(pkg)
    with pytest.raises(ValueError, match="pos: not a finite number"):
        r.render((0.0, float("nan"), 0.3))
    with pytest.raises(ValueError, match="pos: expected 3 numbers"):
        r.render((0.0, 0.3))
    with pytest.raises(ValueError, match="cone"):
        r.render((0, 0, 0.3), cone=95)
    with pytest.raises(ValueError, match="out"):
        r.render((0, 0, 0.3), out=np.zeros((48, 64, 3), np.float64))
    with pytest.raises(TypeError):
        vlight.Relighter(pkg, no_such_option=1)
    with pytest.raises(TypeError, match="method: expected a string, got int"):
        vlight.Relighter(pkg, method=3)
    with pytest.raises(TypeError, match="methods: expected a list of strings"):
        vlight.evaluate(pkg, methods="delaunay")
    assert r.render((0, 0, 0.3), intensity=np.float32(2))[1]["lit"]
    with pytest.raises(ValueError, match="protocol"):
        vlight.evaluate(pkg, protocol="nope")


def test_a_render_releases_the_gil(planar):
    """While one thread renders paths, Python code runs in another, and a second relighter
    renders there (before the paths end) the frames it renders alone."""
    pkg = vlight.Package(planar)
    r1 = vlight.Relighter(pkg, method="delaunay")
    r2 = vlight.Relighter(pkg, method="kernel")
    alone = [r2.render((0.01 * i, 0, 0.3))[0] for i in range(3)]
    poses = np.array([[0.001 * (i % 50), 0.0, 0.3, 0.0, 0.0, 1.0] for i in range(3000)])
    started, done = threading.Event(), threading.Event()

    def work():
        started.set()
        for _ in range(10):
            r1.render_path(poses)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    started.wait()
    meanwhile = [r2.render((0.01 * i, 0, 0.3))[0] for i in range(3)]
    rendered_during = not done.is_set()
    ticks = 0
    while not done.is_set():
        ticks += 1  # runs only while the renders hold no GIL (a held GIL would stop it cold)
    t.join()
    assert rendered_during and ticks > 20000
    assert all(np.array_equal(a, b) for a, b in zip(alone, meanwhile))


def test_a_path_callback_may_use_its_relighter(planar):
    """render_path's progress callback runs outside the relighter's lock: it can render and
    change the ambient term (it used to deadlock)."""
    r = vlight.Relighter(vlight.Package(planar), method="delaunay")
    poses = np.array([[0.01 * i, 0.0, 0.3, 0.0, 0.0, 1.0] for i in range(4)])
    calls = []

    def callback(label, done, total):
        calls.append(done)
        r.render((0.0, 0.0, 0.3))
        r.ambient = 0.25

    result = []
    t = threading.Thread(target=lambda: result.append(r.render_path(poses, progress=callback)))
    t.start()
    t.join(timeout=60)
    assert not t.is_alive(), "render_path deadlocked"
    assert result and calls and calls[-1] == 4
    with pytest.raises(ValueError, match="poses: no poses"):
        r.render_path(np.zeros((0, 6)))


def test_progress_reaches_a_callback(planar):
    pkg = vlight.Package(planar)
    seen = []
    vlight.Relighter(pkg, method="ptm", progress=lambda label, done, total: seen.append((label, done, total)))
    assert seen and seen[0][0].startswith("fit ") and seen[-1][1] == seen[-1][2] > 0
    assert all(a[1] <= b[1] for a, b in zip(seen, seen[1:]))

    def fail(label, done, total):
        raise KeyError("stop")

    with pytest.raises(KeyError, match="stop"):
        vlight.Relighter(pkg, method="ptm", progress=fail)
    with pytest.raises(ValueError, match="progress"):
        vlight.Relighter(pkg, method="ptm", progress="yes")


def test_evaluate_gives_the_numbers_of_vlight_eval(planar):
    pkg = vlight.Package(planar)
    report = vlight.evaluate(pkg, methods=["nearest", "delaunay"], max_queries=6, runs=1)
    cli = json.loads(run_cli("eval", planar, "--methods", "nearest,delaunay", "--max-queries", "6",
                             "--runs", "1", "--json", "-q").stdout)
    assert report["protocol"] == cli["protocol"] == "leave_one_out"
    assert [m["method"] for m in report["methods"]] == [m["method"] for m in cli["methods"]]
    for a, b in zip(report["methods"], cli["methods"]):
        assert a["mean"] == b["mean"]  # accuracy is deterministic; the times are not
    truth = vlight.evaluate(pkg, methods=["delaunay"], truth_scene="sample", sets=["midpoints"],
                            max_queries=3, runs=1)
    assert truth["protocol"] == "truth_scene" and len(truth["queries"]) == 3


def test_evaluate_against_the_dome_scene(dome):
    """truth_scene='dome': the embedded dome scene at the package's size, as it was captured."""
    report = vlight.evaluate(vlight.Package(dome), methods=["delaunay"], truth_scene="dome",
                             sets=["midpoints"], max_queries=3, runs=1)
    assert "error" not in report["methods"][0] and report["methods"][0]["mean"]["psnr_srgb8_db"] > 20


def test_auto_saves_its_choice(planar, workdir):
    copy = workdir / "auto.vlight"
    shutil.copytree(planar, copy)
    report = vlight.auto(vlight.Package(copy), methods=["nearest", "delaunay"], max_queries=4,
                         runs=1, save=True)
    chosen = report["auto"]["method"]
    assert chosen in ("nearest", "delaunay")
    pkg = vlight.Package(copy)
    assert pkg.recommended_method == chosen
    assert vlight.Relighter(pkg).method == chosen  # no method given: the recommendation


def test_compare_is_evals_metric(planar):
    pkg = vlight.Package(planar)
    a = pkg.image(0)
    q = vlight.compare(a, a)
    assert q["psnr_srgb8_db"] == 100.0 and q["ssim"] == 1.0
    b = vlight.compare(pkg.image(1), a)
    assert 0 < b["psnr_srgb8_db"] < 100


def test_capture_plan_synth_and_ingest(workdir):
    plan = vlight.plan(levels="3x3@0.1")
    assert len(plan) == 9 and plan.positions.shape == (9, 3) and not plan.directional
    plan.save(workdir / "plan.json")
    assert len(vlight.plan(file=workdir / "plan.json")) == 9
    dome = vlight.plan(preset="dome")
    assert dome.directional and dome.directions.shape == (49, 3)
    with pytest.raises(ValueError, match="levels"):
        vlight.plan(levels="3x@0.1")
    pkg = vlight.synth(workdir / "small.vlight", plan=plan, size=(32, 24))
    assert isinstance(pkg, vlight.Package) and len(pkg) == 9 and pkg.size == (32, 24)
    # Ground truth equals vlight capture synth's (its EXR: half floats).
    truth = vlight.synth(pos=(0.05, 0.0, 0.4), cone=30, size=(32, 24))
    run_cli("capture", "synth", "--pos", "0.05,0,0.4", "--cone", "30", "--size", "32x24",
            "-o", workdir / "truth.exr", "-q")
    exr = vlight.read_image(workdir / "truth.exr")
    np.testing.assert_allclose(exr, truth.astype(np.float16).astype(np.float32), rtol=0, atol=0)
    # Ingest: the package's own images as photographs (EXR, linear), in plan order.
    photos = workdir / "photos"
    photos.mkdir()
    for i in range(len(pkg)):
        vlight.write_image(photos / f"{i:03d}.exr", pkg.image(i))
    done = vlight.ingest(photos, workdir / "ingested.vlight", plan=workdir / "plan.json",
                         colorspace="linear")
    assert done["images"] == 9 and done["skipped"] == []
    again = vlight.Package(workdir / "ingested.vlight")
    assert np.array_equal(again.image(4), pkg.image(4))
    with pytest.raises(vlight.Error):
        vlight.ingest(workdir / "no-photos", workdir / "x.vlight", plan=workdir / "plan.json")
    # Writers never write inside a package (their files are its writers' alone).
    with pytest.raises(vlight.Error, match="package"):
        vlight.write_image(workdir / "small.vlight" / "images" / "extra.exr", pkg.image(0))
    with pytest.raises(vlight.Error, match="package"):
        plan.save(workdir / "small.vlight" / "manifest.json")
    assert vlight.Package(workdir / "small.vlight").check() == []


def test_help_explains_every_argument():
    doc = vlight.Relighter.__init__.__doc__
    for arg in ("method", "ambient", "space", "kernel_width", "model", "lights", "progress"):
        assert arg in doc
    assert "pos" in vlight.Relighter.render.__doc__ and "cone" in vlight.Relighter.render.__doc__
    assert "protocol" in vlight.evaluate.__doc__
