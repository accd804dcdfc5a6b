"""What a frame costs from Python against Rust, in one run on one machine: a 512² built-in face
(s080, the face the model never saw, written by `facefuse synth`), its plan built once, then
`Plan.render(phi)` timed (the render and readback, and the copy into a numpy array) against the
export's render and readback of the same photo, landmarks and plan without PNG encoding
(`examples/frame_time.rs`). The two are run alternately, seven times each; lavapipe's frame
times jump between two levels from one run to the next, so both the median and the fastest of
the runs' medians are reported.

    pip install .   # an optimized build
    cargo build --release --example frame_time
    python examples/python_speed.py target/release
"""

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import facefuse

SIZE = 512
FRAMES = 41


def pts(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    rows = lines[lines.index("{") + 1 : lines.index("}")]
    return np.array([[float(v) for v in r.split()] for r in rows]) - 1.0  # 1-based → 0-based


def python_ms(fx, image, points) -> float:
    plan = fx.plan(image, "happy", landmarks=points)
    plan.render(0.5)  # the first frame warms the pipeline
    times = []
    for i in range(FRAMES):
        t = time.perf_counter()
        plan.render(i / (FRAMES - 1))
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def rust_ms(build: Path, face: Path) -> float:
    out = subprocess.run(
        [str(build / "examples" / "frame_time"), str(face / "neutral.png"), str(face / "neutral.pts")],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return float(out.strip())


def main() -> int:
    build = Path(sys.argv[1] if len(sys.argv) > 1 else "target/release")
    fx = facefuse.Synthesizer()
    if not fx.gpu:
        print("no GPU adapter: the comparison is of the GPU path", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "faces"
        subprocess.run(
            [str(build / "facefuse"), "synth", "--subjects", "81", "--size", str(SIZE), "--out", str(data)],
            check=True,
            capture_output=True,
        )
        face = data / "s080"
        image = facefuse.read_image(face / "neutral.png")
        points = pts(face / "neutral.pts")
        py, cli = [], []
        for _ in range(7):
            py.append(python_ms(fx, image, points))
            cli.append(rust_ms(build, face))
    for name, runs in (("Python Plan.render", py), ("Rust render + readback", cli)):
        listed = ", ".join(f"{v:.2f}" for v in runs)
        print(f"{SIZE}² frame, {name}: median {statistics.median(runs):.2f} ms, fastest {min(runs):.2f} ms (runs {listed})")
    for what, f in (("median", statistics.median), ("fastest", min)):
        p, c = f(py), f(cli)
        print(f"Python / Rust by the {what}: {p / c:.2f} ({p - c:+.2f} ms a frame: the call and the numpy copy)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
