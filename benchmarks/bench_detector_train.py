"""Detector training speed on the CPU: one torch thread (what ultralytics alone takes on a 2-core
machine) against every core (train-detector's default), side by side.

ultralytics sets `torch.set_num_threads(cpu_count - 1)` for CPU training; `train-detector` sets the
threads back to every core this process may use (`--threads`). This trains the same short run
(`yolo11n.yaml`, seed 0, the dataset's own validation after each epoch) at each thread count,
alternating for `--repeats` rounds, and reports each run's wall time, the time ultralytics logs
for its epochs (`results.csv`), and the ratio of the medians.

    .venv/bin/ledcomm render --out data/bench_train --images 300 --seed 1100 --preset hard --workers 2
    .venv/bin/python benchmarks/bench_detector_train.py --data data/bench_train \\
        --out benchmarks/results/bench_detector_train.json
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import tempfile
import time
from pathlib import Path

from ledcomm.atomic import atomic_write_text
from ledcomm.cores import available_cores


def one_run(data: Path, threads: int, epochs: int, imgsz: int, batch: int) -> dict:
    """Train once in a scratch folder; its wall time and the epoch time ultralytics logged."""
    from detectors.detector import train_detector

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "yolo.pt"
        t0 = time.perf_counter()
        train_detector(data, out, imgsz=imgsz, epochs=epochs, batch=batch, workers=0, device="cpu", seed=0,
                       patience=epochs, threads=threads)
        wall = time.perf_counter() - t0
        with out.with_suffix(".results.csv").open() as fh:
            rows = list(csv.DictReader(fh, skipinitialspace=True))
    return {"threads": threads, "wall_s": wall, "epochs_s": float(rows[-1]["time"]), "epochs": len(rows),
            "map50": float(rows[-1]["metrics/mAP50(B)"])}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a rendered dataset (ledcomm render)")
    parser.add_argument("--epochs", type=int, default=2, help="epochs a run (default 2)")
    parser.add_argument("--imgsz", type=int, default=320, help="image size (default 320, as make weights)")
    parser.add_argument("--batch", type=int, default=16, help="batch size (default 16, as make weights)")
    parser.add_argument("--repeats", type=int, default=2, help="rounds, each one run at each thread count")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_detector_train.json"))
    args = parser.parse_args(argv)
    if args.epochs < 1 or args.repeats < 1:
        parser.error("--epochs and --repeats must be >= 1")
    cores = available_cores()
    counts = [1, cores] if cores > 1 else [1]
    runs: dict[int, list[dict]] = {n: [] for n in counts}
    for r in range(args.repeats):
        for n in counts:
            run = one_run(args.data, n, args.epochs, args.imgsz, args.batch)
            runs[n].append(run)
            print(f"round {r + 1}: {n} thread(s): {run['wall_s']:.1f} s wall, {run['epochs_s']:.1f} s in "
                  f"{run['epochs']} epoch(s), val mAP50 {run['map50']:.3f}", flush=True)
    median = {n: statistics.median(x["epochs_s"] for x in runs[n]) for n in counts}
    report = {"benchmark": "bench_detector_train", "data": str(args.data), "cores": cores, "epochs": args.epochs,
              "imgsz": args.imgsz, "batch": args.batch, "runs": {str(n): runs[n] for n in counts},
              "median_epochs_s": {str(n): median[n] for n in counts},
              "speedup": median[1] / median[cores] if cores > 1 else 1.0}
    print(f"median epoch time: {', '.join(f'{n} thread(s) {median[n]:.1f} s' for n in counts)}; "
          f"every core is {report['speedup']:.2f}x faster")
    atomic_write_text(args.out, json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
