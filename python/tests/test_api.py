"""The Python API against the command line and its own promises: a frame equals the CLI's
export of the same input within 2 codes, φ = 0 is the input byte for byte, a mix differs from
its parts, a sequence starts at the photo, bad input raises facefuse.Error with the CLI's
message.

The CLI binary is $FACEFUSE_BIN, or target/debug/facefuse (built by `cargo test`), or
target/release/facefuse.
"""

import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import facefuse

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests" / "fixtures" / "astronaut"
PHOTO = FIXTURE / "astronaut.png"
PTS = FIXTURE / "astronaut.pts"


def cli() -> Path:
    given = os.environ.get("FACEFUSE_BIN")
    if given:
        return Path(given)
    for profile in ("debug", "release"):
        path = ROOT / "target" / profile / "facefuse"
        if path.exists():
            return path
    pytest.fail("no facefuse binary: run `cargo build` or set FACEFUSE_BIN")


def read_pts(path: Path) -> np.ndarray:
    """A .pts file's points, converted from its 1-based pixels to numpy's 0-based ones."""
    lines = path.read_text().splitlines()
    start = lines.index("{") + 1
    end = lines.index("}")
    points = [[float(v) for v in line.split()] for line in lines[start:end]]
    return np.array(points) - 1.0


@pytest.fixture(scope="module")
def fx() -> facefuse.Synthesizer:
    return facefuse.Synthesizer()


@pytest.fixture(scope="module")
def photo() -> np.ndarray:
    return facefuse.read_image(PHOTO)


@pytest.fixture(scope="module")
def landmarks() -> np.ndarray:
    return read_pts(PTS)


def test_a_frame_equals_the_cli_export(fx, photo, landmarks, tmp_path):
    out = tmp_path / "out"
    subprocess.run(
        [
            str(cli()), "export", "--target", str(PHOTO), "--target-landmarks", str(PTS),
            "--expression", "happy", "--phi", "0.8", "--sheet", "false", "--gif", "false",
            "--out", str(out),
        ],
        check=True,
        capture_output=True,
    )
    (exported,) = out.glob("astronaut_happy_fusion_phi0.800.png")
    want = facefuse.read_image(exported)
    got = fx.synthesize(photo, "happy", phi=0.8, landmarks=landmarks)
    assert got.shape == photo.shape and got.dtype == np.uint8
    diff = np.abs(got.astype(int) - want.astype(int))
    assert diff.max() <= 2, f"max {diff.max()} codes from the CLI's frame"
    assert (diff > 0).mean() < 0.01
    # The frame is not the photo: the expression moved it.
    assert np.abs(got.astype(int) - photo.astype(int)).max() > 40


def test_phi_zero_is_the_input_byte_for_byte(fx, photo, landmarks):
    for image in (photo, photo[:, :, 0], np.dstack([photo, np.full(photo.shape[:2], 200, np.uint8)])):
        got = fx.synthesize(image, "surprise", phi=0.0, landmarks=landmarks)
        assert got.shape == image.shape
        assert np.array_equal(got, image)


def test_a_mix_differs_from_its_parts(fx, photo, landmarks):
    happy = fx.synthesize(photo, "happy", landmarks=landmarks)
    surprise = fx.synthesize(photo, "surprise", landmarks=landmarks)
    mix = fx.synthesize(photo, {"happy": 0.6, "surprise": 0.6}, landmarks=landmarks)
    for part in (happy, surprise):
        assert np.abs(mix.astype(int) - part.astype(int)).max() > 30


def test_a_sequence_starts_at_the_photo_and_ends_at_full_intensity(fx, photo, landmarks):
    seq = list(fx.sequence(photo, "happy", frames=3, landmarks=landmarks))
    assert [phi for phi, _ in seq] == [0.0, 0.5, 1.0]
    assert np.array_equal(seq[0][1], photo)
    assert np.array_equal(seq[-1][1], fx.synthesize(photo, "happy", landmarks=landmarks))


def test_a_plan_renders_any_phi_as_one_call_does(fx, photo, landmarks):
    plan = fx.plan(photo, "fear", landmarks=landmarks, method="eri")
    assert plan.info[0]["method"] == "eri" and plan.info[0]["expression"] == "fear"
    for phi in (0.25, 1.0):
        assert np.array_equal(
            plan.render(phi), fx.synthesize(photo, "fear", phi, landmarks=landmarks, method="eri")
        )


def test_a_timeline_plays_its_keyframes(fx, photo, landmarks):
    keys = [{"t": 0, "mix": {}}, {"t": 0.2, "mix": {"happy": 1.0}}]
    frames = list(fx.timeline(photo, {"fps": 10, "keyframes": keys}, landmarks=landmarks))
    assert len(frames) == 3
    assert [round(t, 3) for t, _ in frames] == [0.0, 0.1, 0.2]
    assert np.array_equal(frames[0][1], photo)
    assert np.array_equal(frames[-1][1], fx.synthesize(photo, "happy", landmarks=landmarks))


def test_landmarks_are_found_on_the_photo(fx, photo, landmarks):
    found = fx.landmarks(photo)
    assert found.shape == (68, 2) and found.dtype == np.float64
    # Within 8 % of the eye-corner distance of the hand-placed points (the finder's tests
    # measure about 5 %).
    scale = np.linalg.norm(landmarks[45] - landmarks[36])
    nme = np.linalg.norm(found - landmarks, axis=1).mean() / scale
    assert nme < 0.08, nme
    # A path works as the array does.
    assert np.allclose(fx.landmarks(str(PHOTO)), found)


def test_bad_input_raises_facefuse_errors_with_the_cli_messages(fx, photo, landmarks):
    cases = [
        (np.zeros((0, 5, 3), np.uint8), "happy", None, facefuse.InputError, "it has no pixels"),
        (photo.astype(np.float32), "happy", None, facefuse.InputError, "must be a uint8 array"),
        (photo[:, :, :2], "happy", None, facefuse.InputError, "(H, W, 3) or (H, W, 4)"),
        (photo, "happy", np.full((68, 2), np.nan), facefuse.InputError, "not a finite number"),
        (photo, "happy", landmarks[:30], facefuse.InputError, "must be a 68×2 array"),
        (photo, "smug", landmarks, facefuse.InputError, "unknown expression 'smug'"),
        (np.zeros((64, 64, 3), np.uint8), "happy", None, facefuse.Error, "no face found in the image"),
        ("/no/such/photo.png", "happy", None, facefuse.NotFoundError, "no such file"),
    ]
    for image, expression, points, kind, message in cases:
        with pytest.raises(kind) as caught:
            fx.synthesize(image, expression, landmarks=points)
        assert message in str(caught.value), str(caught.value)
        assert isinstance(caught.value, facefuse.Error)
    with pytest.raises(ValueError, match="phi must be in"):
        fx.synthesize(photo, "happy", phi=1.5, landmarks=landmarks)
    with pytest.raises(FileNotFoundError):
        facefuse.Synthesizer(model="/no/such/model.json")
    with pytest.raises(facefuse.InputError, match="backend must be one of"):
        facefuse.Synthesizer(backend="tpu")


def test_the_unknown_expression_message_is_the_clis(tmp_path):
    out = subprocess.run(
        [str(cli()), "export", "--expression", "smug", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert out.returncode != 0
    with pytest.raises(facefuse.InputError) as caught:
        facefuse.Synthesizer().synthesize(facefuse.read_image(PHOTO), "smug", landmarks=read_pts(PTS))
    assert str(caught.value) in out.stderr, (str(caught.value), out.stderr)


def test_plans_render_on_two_threads_at_once_as_on_one(fx, photo, landmarks):
    plans = [fx.plan(photo, e, landmarks=landmarks) for e in ("happy", "sadness")]
    alone = [p.render(0.7) for p in plans]
    results = [None, None]

    def work(k):
        results[k] = plans[k].render(0.7)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(alone, results):
        assert np.array_equal(a, b)
