"""meshcat helpers, and a real browser showing a cloud."""
import os
import shutil
import time

import numpy as np
import pytest

from workbook.viewer import (scene_paths, show_cloud, show_clusters, show_labels, show_points, show_scene,
                             start_viewer)

MAGENTA, CYAN = (1.0, 0.0, 1.0), (0.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def vis():
    return start_viewer(new=True)


def test_helpers_put_their_objects_in_the_scene_tree(vis, world3):
    scene, frame, cloud = world3
    show_scene(vis, scene)
    show_cloud(vis, cloud.select(slice(0, 2000)), path="demo/cloud")
    show_clusters(vis, [cloud.of_object(n) for n in scene.labels[:3]], path="demo/clusters")
    show_labels(vis, ["soap", "glue"], [[0.6, 0, 0.7], [0.6, 0.1, 0.7]], path="demo/labels")
    paths = scene_paths(vis)
    for path in ("scene/tables/main", "scene/boxes/left/bottom", "scene/objects/glue", "demo/cloud",
                 "demo/clusters/2", "demo/labels/1"):
        assert f"/meshcat/{path}" in paths, path


def test_each_helper_clears_its_path_first(vis):
    show_clusters(vis, [np.zeros((3, 3)) + i for i in range(4)], path="again")
    show_clusters(vis, [np.zeros((3, 3))], path="again")
    paths = scene_paths(vis)
    assert "/meshcat/again/0" in paths and "/meshcat/again/3" not in paths


def _browser():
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
                 "--enable-unsafe-swiftshader", "--window-size=800,600", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(driver), options=options)


def test_headless_chromium_shows_the_cloud_in_its_colours(vis, tmp_path):
    from PIL import Image
    browser = _browser()
    try:
        vis.delete()
        g = np.mgrid[-1.5:1.5:200j, -1.5:1.5:200j].reshape(2, -1).T
        points = np.column_stack([g, np.zeros(len(g))])
        colours = np.where(points[:, :1] > 0, MAGENTA, CYAN)
        show_points(vis, points, colours, path="browser/cloud", point_size=0.05)
        browser.get(vis.url())
        found = {}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            shot = tmp_path / "meshcat.png"
            browser.save_screenshot(str(shot))
            rgb = np.asarray(Image.open(shot).convert("RGB")).astype(int)
            for name, c in (("magenta", MAGENTA), ("cyan", CYAN)):
                found[name] = np.mean(np.abs(rgb - np.array(c) * 255).max(axis=2) < 40)
            if min(found.values()) > 0.005:
                break
            time.sleep(0.5)
        assert min(found.values()) > 0.005, f"cloud colours not on the page: {found}"
    finally:
        browser.quit()
