"""Shared fixtures: the real trajectories in ../shared, one torch thread, hypothesis settings."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from helpers import REAL as REAL_DATA

settings.register_profile("egocp", deadline=None, max_examples=200,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("egocp")


@pytest.fixture
def real_data() -> Path:
    """Folder of the real TUM/KITTI files; skips where the shared folder is absent."""
    if not (REAL_DATA / "tum_fr1_xyz_groundtruth.txt").is_file():
        pytest.skip(f"real trajectories not found at {REAL_DATA} (only in the project workspace)")
    return REAL_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def one_torch_thread():
    """Run the test on one torch thread and restore the thread count afterwards.

    Small CPU networks run fastest on one thread, and much faster when CI shares its cores;
    a module takes it for all its tests with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``.
    """
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


PROJECT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """``egocp reproduce --profile quick`` once per test session, into a scratch project.

    The scratch folder gets copies of ``_quarto.yml``, ``index.qmd`` and ``paper/main.tex``
    so that the site check and the paper build see exactly what a clone would. LightGlue
    weights come from the default torch hub (installed there by the run when absent, as
    ``make reproduce`` does).
    """
    pytest.importorskip("papermill")
    import shutil
    import subprocess
    import sys
    import time

    out = tmp_path_factory.mktemp("quick_study")
    for name in ("_quarto.yml", "index.qmd"):
        shutil.copy(PROJECT / name, out / name)
    (out / "paper").mkdir()
    shutil.copy(PROJECT / "paper" / "main.tex", out / "paper" / "main.tex")
    cmd = [sys.executable, "-m", "egocp.cli", "reproduce", "--profile", "quick", "--project", str(PROJECT),
           "--output", str(out),
           "--no-site", "--resplits", "200"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        pytest.fail(f"egocp reproduce --profile quick exited {proc.returncode}:\n{proc.stdout[-4000:]}\n"
                    f"{proc.stderr[-4000:]}")
    return {"root": out, "results": out / "results", "tables": out / "paper" / "tables",
            "figures": out / "paper" / "figures", "pages": out / "results" / "notebooks",
            "stdout": proc.stdout, "stderr": proc.stderr, "seconds": seconds, "cmd": cmd}
