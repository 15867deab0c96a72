import hashlib
import os
import shutil
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


def load_bench(name: str):
    """bench/NAME.py as a module, its functions callable without running it."""
    import importlib.util
    path = Path(__file__).resolve().parent.parent / "bench" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def digest(path: Path) -> str:
    """A file's SHA-256, with its size: what a test compares when it asks for
    the same file byte for byte. Comparing the bytes themselves is as strict,
    but when they differ pytest explains the failure with difflib, and with
    the CI variable set it does so in full: for two 600 kB model files that
    differed, that ran past CI's 90 minutes inside one assert."""
    data = Path(path).read_bytes()
    return f"{hashlib.sha256(data).hexdigest()} ({len(data)} bytes)"


@pytest.fixture(scope="session")
def world3():
    """World 3 built once, its torso-camera frame (noise seed 0) and cloud."""
    from workbook.sim import Camera, frame_to_cloud, build_scene
    scene = build_scene(3)
    frame = Camera.from_scene(scene).render(seed=0)
    cloud = frame_to_cloud(frame)
    yield scene, frame, cloud
    scene.close()


@pytest.fixture
def flat_floor():
    """A PyBullet client holding only a large flat floor with its top at z = 0."""
    import pybullet as pb
    client = pb.connect(pb.DIRECT)
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[20, 20, 0.01], physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[20, 20, 0.01], rgbaColor=[0.5, 0.5, 0.5, 1],
                               physicsClientId=client)
    pb.createMultiBody(0, col, vis, basePosition=[0, 0, -0.01], physicsClientId=client)
    yield client
    pb.disconnect(client)


def headless_chromium(width: int = 800, height: int = 600):
    """A Selenium driver for the system's headless Chromium. Without Chromium
    and ChromeDriver the test is skipped with the reason, except in CI, where
    it fails: CI installs them (.ci/run)."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if not (chromium and driver):
        reason = "Chromium and ChromeDriver are not installed (Debian: apt-get install chromium chromium-driver)"
        if os.environ.get("CI"):
            pytest.fail(reason + "; CI must install them")
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", f"--window-size={width},{height}", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(driver), options=options)
