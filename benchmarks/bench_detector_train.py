"""Detector training speed on the CPU: ultralytics' own CPU settings against train-detector's, side by side.

For CPU training ultralytics sets `torch.set_num_threads(cpu_count - 1)` (one thread on a 2-core
machine) and loads the images in the main process (`workers = 0`, whatever was asked);
`train-detector` sets every core this process may use (`--threads`) and honours an explicit
`--workers` (on a CPU its default is none, which this measured faster on 2 cores). This trains
the same short run (`yolo11n.yaml`, seed 0, the dataset's own validation after each epoch) as
ultralytics would (1 thread, no workers), with every core and no workers, and with every core and
`--workers` workers, alternating for `--repeats` rounds after one untimed epoch; it reports each
run's wall time, the time ultralytics logs for its epochs (`results.csv`), and each variant's
median against the first. `--busy N` keeps N more processes spinning on the CPU meanwhile, as
another job on a shared machine would.

    .venv/bin/ledcomm render --out data/bench_train --images 300 --seed 1100 --preset hard --workers 2
    .venv/bin/python benchmarks/bench_detector_train.py --data data/bench_train --repeats 3 \\
        --out benchmarks/results/bench_detector_train.json
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import multiprocessing
import statistics
import sys
import tempfile
import time
from pathlib import Path

from cli_checks import at_least, check_datasets, reports_errors  # beside the script

from ledcomm.atomic import atomic_write_text, check_output_file, output_path
from ledcomm.cores import available_cores


def one_run(data: Path, threads: int, workers: int, epochs: int, imgsz: int, batch: int) -> dict:
    """Train once in a scratch folder; its wall time and the epoch time ultralytics logged."""
    from detectors.detector import train_detector

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "yolo.pt"
        t0 = time.perf_counter()
        train_detector(data, out, imgsz=imgsz, epochs=epochs, batch=batch, workers=workers, device="cpu", seed=0,
                       patience=epochs, threads=threads)
        wall = time.perf_counter() - t0
        with out.with_suffix(".results.csv").open() as fh:
            rows = list(csv.DictReader(fh, skipinitialspace=True))
    return {"threads": threads, "workers": workers, "wall_s": wall, "epochs_s": float(rows[-1]["time"]),
            "epochs": len(rows), "map50": float(rows[-1]["metrics/mAP50(B)"])}


def _spin() -> None:
    while True:
        pass


@contextlib.contextmanager
def busy_cores(n: int):
    """`n` processes spinning on the CPU for the block (another job on the machine)."""
    spinners = [multiprocessing.get_context("fork").Process(target=_spin, daemon=True) for _ in range(n)]
    for p in spinners:
        p.start()
    try:
        yield
    finally:
        for p in spinners:
            p.terminate()
            p.join()


@reports_errors
def main(argv: list[str] | None = None) -> int:
    from detectors.detector import check_imgsz

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a rendered dataset (ledcomm render)")
    parser.add_argument("--epochs", type=at_least(1), default=2, help="epochs a run (default 2)")
    parser.add_argument("--imgsz", type=int, default=320, help="image size (default 320, as make weights)")
    parser.add_argument("--batch", type=at_least(1), default=16, help="batch size (default 16, as make weights)")
    parser.add_argument("--workers", type=at_least(0), default=2, help="loader workers of the last variant (default 2)")
    parser.add_argument("--repeats", type=at_least(1), default=2, help="rounds, each one run of every variant")
    parser.add_argument("--busy", type=at_least(0), default=0,
                        help="processes kept spinning meanwhile, each on a core: another job (default 0)")
    parser.add_argument("--out", type=output_path, default=Path("benchmarks/results/bench_detector_train.json"))
    args = parser.parse_args(argv)
    check_imgsz(args.imgsz)  # everything before the training, not after it
    check_datasets([args.data], "--data")
    check_output_file(args.out, "--out", (".json",))
    cores = available_cores()
    variants = {"ultralytics (1 thread, no workers)": (1, 0), f"{cores} threads, no workers": (cores, 0),
                f"{cores} threads, {args.workers} workers": (cores, args.workers)}
    runs: dict[str, list[dict]] = {name: [] for name in variants}
    # an untimed epoch first: the process's one-time costs (imports, first calls, the file cache) are not timed
    one_run(args.data, 1, 0, 1, args.imgsz, args.batch)
    with busy_cores(args.busy):
        for r in range(args.repeats):
            for name, (threads, workers) in variants.items():
                run = one_run(args.data, threads, workers, args.epochs, args.imgsz, args.batch)
                runs[name].append(run)
                print(f"round {r + 1}: {name}: {run['wall_s']:.1f} s wall, {run['epochs_s']:.1f} s in "
                      f"{run['epochs']} epoch(s), val mAP50 {run['map50']:.3f}", flush=True)
    median = {name: statistics.median(x["epochs_s"] for x in runs[name]) for name in variants}
    base = next(iter(variants))
    speedup = {name: median[base] / median[name] for name in variants}
    report = {"benchmark": "bench_detector_train", "data": str(args.data), "cores": cores, "busy": args.busy,
              "epochs": args.epochs,
              "imgsz": args.imgsz, "batch": args.batch, "runs": runs, "median_epochs_s": median,
              "speedup": speedup}
    for name in variants:
        print(f"{name}: median {median[name]:.1f} s, {speedup[name]:.2f}x ultralytics' own")
    atomic_write_text(args.out, json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
