"""Time reading a whole MERL .binary file (1.46 M cells per channel): medians of repeats.

python bench/merl_read.py [--repeats 5]
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import brdffit
from brdffit._data._io._merl import DIMS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n = int(np.prod(DIMS))
    tables = np.random.default_rng(0).random((3, n))
    tables[:, ::7] = -1.0  # some cells not measured
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "full.binary"
        path.write_bytes(np.array(DIMS, "<i4").tobytes() + tables.astype("<f8").tobytes())
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            m = brdffit.load(path)
            times.append(time.perf_counter() - t0)
    print(f"MERL read: {len(m)} samples ({len(m) // 3} per channel), median {statistics.median(times):.2f} s, "
          f"first {times[0]:.2f} s, over {args.repeats} repeats")


if __name__ == "__main__":
    main()
