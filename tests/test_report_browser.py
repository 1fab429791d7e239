"""A real run's report.html in headless Chromium: no console error, every image decoded, every
sound's metadata loaded with its WAV's duration, metrics.json's values shown, and a target file
named like a script tag shown as text, never run. It saves a screenshot of the page.

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package. Under CI
(``CI=true``) a missing browser fails the test; elsewhere it skips, saying how to install one.
The screenshot goes to ``$MUSICIAN_TEST_ARTIFACTS`` (default: the test's temporary directory).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
import soundfile as sf

EVIL_DIR, EVIL_FILE = "<script>alert(1)<", "script>.wav"
"""A target whose path ends in ``<script>alert(1)</script>.wav`` (``/`` cannot be in a file name)."""
SMALL = {"babbling_s": 16.0, "cv_folds": 2, "augment_copies": 2}
"""The piano hand's small config (its check_overrides): about 15 s on two cores."""
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1100,1500")
INSTALL = ("install a browser and its driver: `apt-get install chromium chromium-driver` "
           "and `pip install selenium`")


def browser_paths() -> tuple[str, str]:
    """Paths of the Chromium binary and its driver; skips (fails under CI) when missing."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        selenium_missing = True
    else:
        selenium_missing = False
    binary = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)
    driver = shutil.which("chromedriver")
    if binary and driver and not selenium_missing:
        return binary, driver
    missing = ", ".join(n for n, ok in (("chromium", binary), ("chromedriver", driver),
                                         ("selenium", not selenium_missing)) if not ok)
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI: the browser test cannot run without {missing}; {INSTALL}")
    pytest.skip(f"no {missing}: {INSTALL}")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    """A small-config piano-hand run whose target is a WAV named like a script tag."""
    import numpy as np

    from musician import runner
    from musician.registry import PluginRegistry
    from musician_piano_hand.plugin import DATA

    browser_paths()
    root = tmp_path_factory.mktemp("browser")
    target = root / EVIL_DIR / EVIL_FILE
    target.parent.mkdir()
    samples, rate = sf.read(str(DATA / "m1.flac"), dtype="float32")
    sf.write(str(target), np.asarray(samples), rate)
    run_dir, _ = runner.run(PluginRegistry(), "piano_hand", [SMALL], 0, root / "run",
                            target_path=target, score_path=DATA / "m1.mid")
    return run_dir


@pytest.fixture
def chromium(tmp_path, monkeypatch):
    """A headless Chromium through chromedriver, with a fresh profile; quits afterwards."""
    binary, driver_path = browser_paths()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    monkeypatch.setenv("SE_OFFLINE", "true")  # selenium manager: never download anything
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in CHROMIUM_FLAGS + (f"--user-data-dir={tmp_path / 'profile'}",):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(executable_path=driver_path))
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def save_screenshot(driver, path: Path) -> Path:
    """The visible page as a small PNG (256 colours)."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(path))
    Image.open(path).convert("RGB").quantize(256).save(path, optimize=True)
    return path


def test_report_in_a_real_browser(small_run, chromium, tmp_path):
    from selenium.common.exceptions import NoAlertPresentException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    report = small_run / "report.html"
    chromium.get(report.resolve().as_uri())
    WebDriverWait(chromium, 30).until(lambda d: d.execute_script(
        "return [...document.images].every(i => i.complete) && "
        "[...document.querySelectorAll('audio')].every(a => a.readyState >= 1 || a.error)"))

    artifacts = Path(os.environ.get("MUSICIAN_TEST_ARTIFACTS", tmp_path))
    shot = save_screenshot(chromium, artifacts / "report_screenshot.png")
    print(f"screenshot: {shot}")

    with pytest.raises(NoAlertPresentException):
        chromium.switch_to.alert.text
    assert chromium.execute_script("return document.scripts.length") == 0
    target_cell = chromium.find_element(By.ID, "target").text
    assert target_cell.endswith("<script>alert(1)</script>.wav")

    errors = [e for e in chromium.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == []

    images = chromium.execute_script(
        "return [...document.images].map(i => [i.getAttribute('src'), i.naturalWidth])")
    wavs = sorted((small_run / "audio").glob("*.wav"))
    plots = sorted((small_run / "plots").glob("*.png"))
    assert len(images) == len(wavs) + 1 + len(plots)  # a spectrogram per sound, the piano roll
    assert all(width > 0 for _, width in images), images

    sounds = chromium.execute_script(
        "return [...document.querySelectorAll('audio')].map(a => [a.dataset.name, a.duration, "
        "a.error && a.error.code])")
    assert sorted(name for name, _, _ in sounds) == sorted(w.stem for w in wavs)
    for name, duration, error in sounds:
        expected = sf.info(str(small_run / "audio" / f"{name}.wav")).duration
        assert error is None and abs(duration - expected) <= 0.05, (name, duration, expected)

    metrics = json.loads((small_run / "metrics.json").read_text())
    shown = {row.get_attribute("data-metric"): row.find_element(By.CLASS_NAME, "value").text
             for row in chromium.find_elements(By.CSS_SELECTOR, "#metrics tr[data-metric]")}
    assert shown.keys() == metrics.keys()
    for name, value in metrics.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            assert shown[name] == str(value).lower(), name
        else:
            assert float(shown[name]) == pytest.approx(value, rel=1e-3, abs=1e-9), name
