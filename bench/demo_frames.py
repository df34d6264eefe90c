"""A still of a run's video: chosen frames of ``recover.mp4`` (or any repho video) stacked top to bottom.

README's demo figure is made this way from the run folder ``repho demo`` writes:

    python bench/demo_frames.py runs/demo/run/recover.mp4 docs/img/demo_frames.png --frames 12 60 120
"""

from __future__ import annotations

import argparse

import imageio.v2 as imageio
import numpy as np


def read_frames(video: str, frames: list[int]) -> list[np.ndarray]:
    """The RGB images of ``frames`` (0-based) of ``video``; a frame past the end is an error."""
    wanted, out = set(frames), {}
    reader = imageio.get_reader(video)
    try:
        for i, image in enumerate(reader):
            if i in wanted:
                out[i] = np.asarray(image)
            if len(out) == len(wanted):
                break
    finally:
        reader.close()
    missing = sorted(wanted - set(out))
    if missing:
        raise SystemExit(f"{video}: has no frame {missing[0]} (it ended first)")
    return [out[i] for i in frames]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("video")
    parser.add_argument("out")
    parser.add_argument("--frames", type=int, nargs="+", required=True, help="0-based frame indices, top to bottom.")
    parser.add_argument("--scale", type=float, default=1.0, help="Resize factor: 1, 0.5 (every other pixel), 0.33, ...")
    args = parser.parse_args()
    step = max(1, int(round(1 / args.scale)))
    images = [image[::step, ::step] for image in read_frames(args.video, args.frames)]
    imageio.imwrite(args.out, np.concatenate(images, axis=0))
    print(f"wrote {args.out} ({len(images)} frames of {args.video})")


if __name__ == "__main__":
    main()
