"""Codec throughput: batch API (`codes_to_symbols` / `symbols_to_codes`) vs the scalar
`encode` / `decode` of one `Message` at a time, side by side in one run.

    .venv/bin/python benchmarks/bench_codec.py [--n 200000] [--out benchmarks/results/codec.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from ledcomm.atomic import atomic_write_text
from ledcomm.codec import N_USED_CODES, code_to_message, codes_to_symbols, decode, encode, symbols_to_codes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=200_000, help="messages in the batch run")
    parser.add_argument("--n-scalar", type=int, default=20_000, help="messages in the scalar run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/codec.json"))
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)

    codes = rng.integers(N_USED_CODES, size=args.n)
    t = time.perf_counter()
    frames = codes_to_symbols(codes)
    back, _ = symbols_to_codes(frames)
    batch_s = time.perf_counter() - t
    assert (back == codes).all()

    messages = [code_to_message(int(c)) for c in codes[: args.n_scalar]]
    t = time.perf_counter()
    for m in messages:
        assert decode(encode(m)) == m
    scalar_s = time.perf_counter() - t

    result = {
        "batch_messages_per_s": args.n / batch_s,
        "scalar_messages_per_s": args.n_scalar / scalar_s,
        "speedup": (args.n / batch_s) / (args.n_scalar / scalar_s),
        "n_batch": args.n,
        "n_scalar": args.n_scalar,
        "cpu_count": os.cpu_count(),
    }
    for k, v in result.items():
        print(f"{k:>24}: {v:,.1f}" if isinstance(v, float) else f"{k:>24}: {v}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out, json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
