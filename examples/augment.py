"""Data augmentation for an expression recognizer: every neutral face of a folder in every
expression at φ ∈ {0.25, 0.5, 0.75, 1}, written as PNGs with a labels.csv (file, expression,
phi, source).

    pip install .          # the facefuse package, from the repository root
    python examples/augment.py faces/ augmented/

Landmarks are found in each photo (a face mesh learnt on real photos); a photo where no face is
found, or one turned too far, is reported and skipped. One plan per face and expression, each
rendered at the four intensities.
"""

import argparse
import csv
import sys
import zlib
from pathlib import Path

import numpy as np

import facefuse

PHIS = (0.25, 0.5, 0.75, 1.0)


def write_png(path: Path, image: np.ndarray) -> None:
    """A uint8 RGB(A) or grey array as a PNG, with the standard library alone."""
    if image.ndim == 2:
        image = image[:, :, None]
    h, w, c = image.shape
    colour = {1: 0, 3: 2, 4: 6}[c]
    rows = b"".join(b"\x00" + image[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return len(data).to_bytes(4, "big") + body + zlib.crc32(body).to_bytes(4, "big")

    header = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([8, colour, 0, 0, 0])
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows, 6))
        + chunk(b"IEND", b"")
    )


def progress(done: int, total: int) -> None:
    """A progress bar on stderr: [=====     ] 12/40 frames."""
    filled = 30 * done // max(total, 1)
    bar = "=" * filled + " " * (30 - filled)
    print(f"\r[{bar}] {done}/{total} frames", end="", file=sys.stderr, flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("faces", type=Path, help="a folder of neutral face photos (PNG or JPEG)")
    parser.add_argument("out", type=Path, help="where the frames and labels.csv go")
    parser.add_argument("--method", default="fusion", choices=facefuse.METHODS)
    args = parser.parse_args()

    photos = sorted(
        p for p in args.faces.iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg")
    )
    if not photos:
        print(f"no PNG or JPEG photos in {args.faces}", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    fx = facefuse.Synthesizer()
    expressions = [e for e in fx.expressions if e != "contempt"]
    total = len(photos) * len(expressions) * len(PHIS)
    done = 0
    with open(args.out / "labels.csv", "w", newline="") as f:
        labels = csv.writer(f)
        labels.writerow(["file", "expression", "phi", "source"])
        for photo in photos:
            try:
                image = facefuse.read_image(photo)
                points = fx.landmarks(image)
            except facefuse.Error as e:
                print(f"\nskipped {photo.name}: {e}", file=sys.stderr)
                done += len(expressions) * len(PHIS)
                continue
            for expression in expressions:
                plan = fx.plan(image, expression, landmarks=points, method=args.method)
                for phi in PHIS:
                    name = f"{photo.stem}_{expression}_{phi:.2f}.png"
                    write_png(args.out / name, plan.render(phi))
                    labels.writerow([name, expression, phi, photo.name])
                    done += 1
                    progress(done, total)
    print(f"\nwrote {done} frames and labels.csv into {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
