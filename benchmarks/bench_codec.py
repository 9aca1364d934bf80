"""Codec throughput: batch API (`codes_to_symbols` / `symbols_to_codes`) vs the scalar
`encode` / `decode` of one `Message` at a time, side by side in one run.

    .venv/bin/python benchmarks/bench_codec.py [--n 200000] [--out benchmarks/results/codec.json]

The scalar run times the first `--n-scalar` messages of the batch (all of them when the batch is smaller).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
from cli_checks import at_least, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from ledcomm.codec import N_USED_CODES, code_to_message, codes_to_symbols, decode, encode, symbols_to_codes


@reports_errors
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=at_least(1), default=200_000, help="messages in the batch run")
    parser.add_argument("--n-scalar", type=at_least(1), default=20_000, help="messages in the scalar run")
    parser.add_argument("--seed", type=at_least(0), default=0)
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/codec.json"))
    args = parser.parse_args(argv)
    check_output_file(args.out, "--out", (".json",))  # before the work, not after it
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

    n_scalar = len(messages)  # what was timed: at most the batch
    result = {
        "batch_messages_per_s": args.n / batch_s,
        "scalar_messages_per_s": n_scalar / scalar_s,
        "speedup": (args.n / batch_s) / (n_scalar / scalar_s),
        "n_batch": args.n,
        "n_scalar": n_scalar,
        "cpu_count": os.cpu_count(),
    }
    for k, v in result.items():
        print(f"{k:>24}: {v:,.1f}" if isinstance(v, float) else f"{k:>24}: {v}")
    atomic_write_text(args.out, json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
