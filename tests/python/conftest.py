"""Fixtures of the Python module's tests (issue 15): small synthetic packages made once per run.

Run by ctest (tests/python/CMakeLists.txt) with PYTHONPATH at the built module, VLIGHT_EXE the
vlight program and VLIGHT_NEURAL_TRAINER the trainer when it was built.
"""
import os
import subprocess

import pytest

import vlight

EXE = os.environ.get("VLIGHT_EXE", "vlight")
TRAINER = os.environ.get("VLIGHT_NEURAL_TRAINER", "")


def run_cli(*args, check=True):
    """Runs the vlight program; returns the CompletedProcess (text)."""
    p = subprocess.run([EXE, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"vlight {' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr}")
    return p


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("vlight")


@pytest.fixture(scope="session")
def planar(workdir):
    """The sample scene under the paper's 128 lights at 64 x 48, with flow fields."""
    path = workdir / "planar.vlight"
    vlight.synth(path, plan=vlight.plan(preset="naemura2002"), size=(64, 48))
    run_cli("prepare", path, "--flow", "-q")
    return path


@pytest.fixture(scope="session")
def dome(workdir):
    """The dome scene under the default 49-light dome at 48 x 36 (a directional package)."""
    path = workdir / "dome.vlight"
    vlight.synth(path, plan=vlight.plan(preset="dome"), scene="dome", size=(48, 36))
    return path


@pytest.fixture(scope="session")
def neural_model(workdir, planar):
    """A briefly trained neural model (with a student) of the planar package, or None when the
    trainer (libtorch) was not built."""
    if not TRAINER or not os.path.exists(TRAINER):
        return None
    out = workdir / "neural.exr"
    subprocess.run([TRAINER, str(planar), "--epochs", "2", "--samples", "300",
                    "--student-steps", "100", "-q", "-o", str(out)], check=True,
                   capture_output=True)
    return out
