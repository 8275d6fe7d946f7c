"""CPU per frame of Frame.encode / Frame.decode against the field-by-field codec.

    .venv/bin/python bench/frame_codec.py [--sizes 6,100,1000] [--reps 300]

Reference, in the same run: `Frame._decode_checked` (the msgpack + per-field
decode that Frame.decode falls back to, and was before msgspec) and codec.pack
of the pose rows (the encode before). Seeded poses inside a 1000 cm arena.
docs/benchmarks.md "Scale" records one run. Run by hand, with `nice`.
"""

from __future__ import annotations

import argparse
import json
import random
import time
from collections.abc import Callable
from functools import partial

from agents.messages import Frame, Limits, Pose, Target, codec


def per_call_us(f: Callable[[], object], reps: int) -> float:
    t = time.process_time()
    for _ in range(reps):
        f()
    return (time.process_time() - t) / reps * 1e6


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="6,100,1000")
    p.add_argument("--reps", type=int, default=300)
    a = p.parse_args()
    rng = random.Random(13)
    for n in [int(x) for x in a.sizes.split(",")]:
        lim = Limits(1000.0, 1000.0, n)
        poses = tuple(Pose(i, rng.uniform(0, 1000), rng.uniform(0, 1000), rng.uniform(-3, 3), 1.0) for i in range(n))
        f = Frame(5, 1.0, poses, (Target(0, 100.0, 100.0, 25.0),), 7)
        data = f.encode()
        assert Frame.decode(data, lim) == Frame._decode_checked(data, lim) == f
        rows = {"seq": f.seq, "stamp": f.stamp, "epoch": f.epoch, "poses": [p.row() for p in f.poses],
                "targets": [t.row() for t in f.targets]}
        r = {"robots": n,
             "decode_us": per_call_us(partial(Frame.decode, data, lim), a.reps),
             "ref_decode_us": per_call_us(partial(Frame._decode_checked, data, lim), a.reps),
             "encode_us": per_call_us(f.encode, a.reps),
             "ref_encode_us": per_call_us(partial(codec.pack, rows), a.reps)}
        r["decode_ratio"] = r["ref_decode_us"] / r["decode_us"]
        r["encode_ratio"] = r["ref_encode_us"] / r["encode_us"]
        print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}), flush=True)


if __name__ == "__main__":
    main()
