"""What a frame costs from Python against the command line, in one run on one machine: a 512²
built-in face (s080, the face the model never saw, as `facefuse bench` draws it), its plan
built once, then `Plan.render(phi)` timed (the render and readback, and the copy into a numpy
array) against `facefuse bench`'s per-frame render and readback of the same face and size, the
export's frame without PNG encoding. The two are run alternately, three times each.

    pip install .   # an optimized build
    cargo build --release
    python examples/python_speed.py target/release/facefuse
"""

import json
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


def cli_ms(binary: str) -> float:
    out = subprocess.run(
        [binary, "bench", "--sizes", str(SIZE), "--photo", "0x0", "--repeats", str(FRAMES), "--json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    report = json.loads(out)
    (row,) = [r for r in report["sizes"] if r["size"] == SIZE]
    return row["gpu_ms"]


def main() -> int:
    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/facefuse"
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "faces"
        subprocess.run(
            [binary, "synth", "--subjects", "81", "--size", str(SIZE), "--out", str(data)],
            check=True,
            capture_output=True,
        )
        face = data / "s080"
        image = facefuse.read_image(next(face.glob("*neutral*.png")))
        points = pts(next(face.glob("*neutral*.pts")))
    fx = facefuse.Synthesizer()
    if not fx.gpu:
        print("no GPU adapter: the comparison is of the GPU path", file=sys.stderr)
        return 1
    py, cli = [], []
    for _ in range(3):
        py.append(python_ms(fx, image, points))
        cli.append(cli_ms(binary))
    p, c = statistics.median(py), statistics.median(cli)
    print(f"{SIZE}² frame: Python Plan.render {p:.2f} ms (runs {', '.join(f'{v:.2f}' for v in py)})")
    print(f"{SIZE}² frame: CLI render + readback {c:.2f} ms (runs {', '.join(f'{v:.2f}' for v in cli)})")
    print(f"Python / CLI = {p / c:.2f}; crossing into Python and the numpy copy: {p - c:.2f} ms a frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
