"""`mvcap report` (and `mvcap import-middlebury`) end to end: a synthetic run with ground truth
and the Middlebury dino without, every figure present and loading in headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from data_tools.capture.load import load_capture
from data_tools.cli import main
from data_tools.ingest.middlebury import load_middlebury
from data_tools.report import timings
from data_tools.report.camera_layout import ground_axes, scene_up
from data_tools.report.score_sections import reconstruction_section
from data_tools.report.zncc_meshes import RenderOptions, View, render
from recon.camera import Camera
from recon.mesh import Mesh

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
    "--dump-dom",
]
# Appended to a copy of the page: marks on <body> how many images loaded and which did not.
PROBE = """<script>
window.addEventListener("load", function () {
  var broken = [], loaded = 0;
  for (var img of document.images) {
    if (img.complete && img.naturalWidth > 0) { loaded += 1; } else { broken.push(img.src); }
  }
  document.body.setAttribute("data-loaded", String(loaded));
  document.body.setAttribute("data-broken", broken.join(" "));
});
</script>"""


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """paper-cg frames 6-8, 6 cameras at 128x96: recon, track, eval with ICP and full, report."""
    root = tmp_path_factory.mktemp("report")
    capture, out = root / "cap", root / "out"
    args = ["synth", "paper-cg", str(capture), "--frames", "6:9", "--cameras", "6"]
    assert main([*args, "--resolution", "128x96", "--quiet"]) == 0
    assert main(["recon", str(capture), str(out), "--quiet"]) == 0
    assert main(["track", str(capture), str(out), "--quiet"]) == 0
    gt = str(capture / "ground_truth")
    assert main(["eval", str(out), "--gt", gt, "--methods", "icp,full", "--quiet"]) == 0
    assert main(["report", str(out), "--frames", "2"]) == 0
    return out


@pytest.fixture(scope="module")
def dino(shared_data, tmp_path_factory):
    """The Middlebury dino as a capture, its hull at 3 mm voxels, reported without eval."""
    root = tmp_path_factory.mktemp("dino")
    capture, out = root / "cap", root / "out"
    ring = shared_data / "middlebury" / "dinoSparseRing"
    assert main(["import-middlebury", str(ring), str(capture)]) == 0
    assert (
        main(["recon", str(capture), str(out), "--voxel", "0.003", "--no-refine", "--quiet"]) == 0
    )
    assert main(["report", str(out), "--capture", str(capture)]) == 0
    return ring, capture, out


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images, self.links, self.scripts = [], [], 0

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        if "href" in attrs:
            self.links.append(attrs["href"])
        self.scripts += tag == "script"


def page_links(out: Path) -> _Links:
    parser = _Links()
    parser.feed((out / "report" / "index.html").read_text(encoding="utf-8"))
    return parser


def assert_self_contained(out: Path) -> list[str]:
    """Every image is a readable PNG beside the page; nothing remote; no script. The images."""
    links = page_links(out)
    assert links.scripts == 0
    for src in links.images + links.links:
        assert not re.match(r"^([a-z]+:)?//", src), src
    for src in links.images:
        assert src.endswith(".png") and "/" not in src, src
        image = cv2.imread(str(out / "report" / src))
        assert image is not None and min(image.shape[:2]) > 100, src
    assert all(link.startswith("#") for link in links.links)
    return links.images


def test_synthetic_report_has_every_figure_and_the_worst_frames(synthetic):
    images = assert_self_contained(synthetic)
    result = json.loads((synthetic / "eval.json").read_text())
    worst_joint = result["tracks"]["track"]["errors"]["summary_cm"]["worst_frame"]
    worst_mesh = max(result["reconstruction"], key=lambda r: r["accuracy_p90_cm"])["frame"]
    first = result["frames"][0]
    expected = {
        "joint_errors.png",
        "reconstruction.png",
        "timings.png",
        "camera_layout.png",
        f"overlay_{first}.png",
        f"mismatch_{first}.png",
        f"zncc_{worst_mesh}.png",
        f"skeleton_{worst_joint}.png",
    }
    assert expected <= set(images), expected - set(images)
    page = (synthetic / "report" / "index.html").read_text(encoding="utf-8")
    assert "ICP (c)" in page and "ρc + ρp (f)" in page and "Not shown" not in page


def test_dino_report_shows_the_reconstruction_without_ground_truth(dino):
    _, _, out = dino
    images = assert_self_contained(out)
    assert {"zncc_000000.png", "overlay_000000.png", "camera_layout.png", "timings.png"} <= set(
        images
    )
    assert not any(name.startswith(("joint_errors", "skeleton")) for name in images)
    page = (out / "report" / "index.html").read_text(encoding="utf-8")
    assert "No joint errors" in page and "need `mvcap eval" in page
    # The importer's calibration and masks agree: the hull re-projects onto them closely.
    median_iou = float(re.search(r"median IoU (\d\.\d+)", page).group(1))
    assert median_iou > 0.9


def test_import_middlebury_keeps_cameras_and_silhouettes(dino):
    ring_dir, capture_dir, _ = dino
    ring = load_middlebury(ring_dir)
    capture = load_capture(capture_dir)
    assert capture.frames == ("000000",) and len(capture.cameras) == len(ring.cameras) == 16
    # points in the dino's bounding box (Middlebury's README) project to the same pixels
    points = np.random.default_rng(0).uniform([-0.06, -0.02, -0.06], [0.01, 0.07, 0.02], (50, 3))
    for cam, image, silhouette in zip(ring.cameras, ring.images, ring.silhouettes):
        loaded = capture.camera(cam.name)
        np.testing.assert_allclose(loaded.project(points)[0], cam.project(points)[0], atol=0.01)
        np.testing.assert_array_equal(capture.image(cam.name, "000000"), image)
        np.testing.assert_array_equal(capture.mask(cam.name, "000000"), silhouette)


def test_report_without_eval_or_capture_shows_the_meshes(synthetic, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(synthetic / "meshes", out / "meshes")
    assert main(["report", str(out)]) == 0
    images = assert_self_contained(out)
    assert {"timings.png", "zncc_000006.png"} <= set(images)
    page = (out / "report" / "index.html").read_text(encoding="utf-8")
    assert "no capture (give --capture)" in page and "Needs the capture" in page
    capsys.readouterr()
    for args, message in (
        ([str(tmp_path / "nowhere")], "output directory not found"),
        ([str(out), "--frames", "0"], "--frames 0: must be a whole number in [1, 1000]"),
    ):
        assert main(["report", *args]) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    (out / "eval.json").write_text("{}")
    before = sorted(p.name for p in (out / "report").iterdir())
    assert main(["report", str(out)]) == 1
    assert "eval.json: not an eval.json" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "report").iterdir()) == before  # earlier report kept


def chromium_check(report: Path, tmp: Path) -> tuple[str, str]:
    """Open a copy of the page with the probe in headless Chromium: the DOM and the log."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip(
            "headless check of the report skipped: Chromium is not installed "
            "(apt-get install -y chromium)"
        )
    copy = tmp / "report"
    shutil.copytree(report, copy)
    probe = copy / "probe.html"
    page = (copy / "index.html").read_text(encoding="utf-8")
    probe.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run(
            [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", probe.as_uri()],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout, done.stderr


@pytest.mark.parametrize("which", ["synthetic", "dino"])
def test_report_loads_in_headless_chromium(which, request, tmp_path):
    fixture = request.getfixturevalue(which)
    out = fixture if which == "synthetic" else fixture[2]
    dom, log = chromium_check(out / "report", tmp_path)
    loaded = re.search(r'data-loaded="(\d+)"', dom)
    broken = re.search(r'data-broken="([^"]*)"', dom)
    assert loaded and broken, "the probe did not run: " + dom[:500]
    assert broken.group(1) == "", f"images that did not load: {broken.group(1)}"
    assert int(loaded.group(1)) == len(page_links(out).images)
    console = [line for line in log.splitlines() if ":CONSOLE" in line]
    assert console == [], console


# ------------------------------------------------------------------ helpers with known answers


def test_scene_up_is_the_normal_of_a_tilted_camera_ring():
    normal = np.array([0.3, -0.2, 0.93])
    normal /= np.linalg.norm(normal)
    a, _, b, _ = ground_axes(normal)
    cameras = []
    for angle in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        centre = 3 * (np.cos(angle) * a + np.sin(angle) * b) + 0.5 * normal
        forward = -centre / np.linalg.norm(centre)
        right = np.cross(forward, normal)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        R = np.stack([right, down, forward])
        K = [[100, 0, 50], [0, 100, 50], [0, 0, 1]]
        cameras.append(Camera(f"c{len(cameras)}", K, None, R, -R @ centre, 100, 100))
    np.testing.assert_allclose(scene_up(cameras), normal, atol=1e-9)
    assert ground_axes(np.array([0.0, 0.0, 1.0]))[1::2] == ("x", "y")


def test_render_of_a_square_facing_the_view():
    square = Mesh([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    colours = np.tile([0.2, 0.4, 0.8], (4, 1))
    options = RenderOptions(size=(64, 64), fov=90.0)
    image = render(square, colours, View("above", np.array([0.0, 0.0, 1.0])), np.eye(3)[1], options)
    centre = image[image.shape[0] // 2, image.shape[1] // 2]
    np.testing.assert_allclose(centre, [0.2, 0.4, 0.8], atol=1e-3)  # faces the eye: full light
    assert image.shape[0] < 64 and (image[0, 0] == 1).all()  # cropped, white around


def test_a_long_run_is_summarised_worst_frames_first(tmp_path):
    rng = np.random.default_rng(0)
    rows = [
        {
            "frame": f"{t:06d}",
            "vertices": 1000,
            "accuracy_mean_cm": float(rng.uniform(0.1, 0.3)),
            "accuracy_p90_cm": float(rng.uniform(0.2, 0.5)) + (2.0 if t in (17, 400) else 0),
            "completeness_pct": 99.0,
            "zncc_auc": None,
        }
        for t in range(600)
    ]
    result = {
        "reconstruction": rows,
        "frames": [r["frame"] for r in rows],
        "scene": {"contact_frames": [f"{t:06d}" for t in (*range(100, 140), 300)]},
        "options": {"complete_within_m": 0.01, "wrong_beyond_m": 0.02},
    }
    run = SimpleNamespace(result=result)
    html = "".join(reconstruction_section(run, tmp_path, None).blocks)
    tables = re.findall(r"<tbody>(.*?)</tbody>", html)
    summary, worst = (re.findall(r"<tr>(.*?)</tr>", t) for t in tables)
    assert [re.findall(r"<td>(.*?)</td>", r)[0] for r in summary] == ["mean", "median", "largest"]
    assert re.findall(r"<td>(.*?)</td>", summary[0])[1] == "1000.00"
    frames = [re.findall(r"<td>(.*?)</td>", r)[0] for r in worst]
    assert len(frames) == 10 and frames[:2] in (["000017", "000400"], ["000400", "000017"])
    assert (tmp_path / "reconstruction.png").is_file()


def test_timings_of_a_long_run_are_bars_of_frame_means(tmp_path, monkeypatch):
    seconds = np.random.default_rng(1).uniform(0.5, 2.0, (2, 1000))
    table = timings.stage_table(
        {f"{t:06d}": {"hull": seconds[0, t], "refine": seconds[1, t]} for t in range(1000)}, {}
    )
    drawn = []
    monkeypatch.setattr(timings, "save", lambda fig, folder, name: drawn.append(fig) or name)
    assert timings.timing_figure(table, tmp_path) == "timings.png"
    bars = drawn[0].axes[0].patches
    assert len(bars) == 2 * timings.MAX_BARS
    widths = np.array([b.get_width() for b in bars])
    heights = np.array([b.get_height() for b in bars]).reshape(2, -1)
    sizes = np.array([len(g) for g in np.array_split(np.arange(1000), timings.MAX_BARS)])
    np.testing.assert_allclose((heights * sizes).sum(axis=1), seconds.sum(axis=1))
    assert np.all(widths > 1)


def test_a_camera_named_with_a_dollar_sign_is_drawn_as_given(tmp_path, capfd):
    """Matplotlib reads the text between two "$" as mathtext: "cam$_$1" is no formula, and used
    to end the report in an internal error (issue 16, item 6). Names are now drawn as written."""
    cap, out = tmp_path / "cap", tmp_path / "out"
    args = ["synth", "paper-cg", str(cap), "--frames", "0:1", "--cameras", "3"]
    assert main([*args, "--resolution", "96x72", "--quiet"]) == 0
    images = cap / "calibration" / "images.txt"
    images.write_text(images.read_text().replace(" cam01", " cam$_$1"))
    for folder in ("images", "masks"):
        (cap / folder / "cam01").rename(cap / folder / "cam$_$1")
    argv = ["recon", str(cap), str(out), "--no-refine", "--voxel", "0.05", "--quiet"]
    assert main(argv) == 0
    capfd.readouterr()
    assert main(["report", str(out), "--capture", str(cap)]) == 0
    assert capfd.readouterr().err == ""
    assert "camera_layout.png" in assert_self_contained(out)
