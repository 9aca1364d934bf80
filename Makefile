# ledcomm — two commands on a fresh machine: `make run` and `make test`.
# Both create .venv when missing and install the `all` and `dev` extras with the pinned
# constraints (torch and torchvision come from this platform's local wheels).

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export OMP_NUM_THREADS ?= 2
export YOLO_OFFLINE := true
export YOLO_AUTOINSTALL := false
export YOLO_CONFIG_DIR := $(CURDIR)/.yolo
export MPLBACKEND := Agg

.PHONY: run test lint install weights row-confidence bench sightings benchmarks clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/pip install -q torch==2.14.1 torchvision==0.29.1
	$(BIN)/pip install -q -c constraints.txt -e ".[all,dev]"
	touch $(STAMP)

install: $(STAMP)

# The main job: 5 robots, 4 rats, camera mode with the shipped weights, egoistic vs empathetic
# on the same seed; writes runs/<time>/ (metrics.json, events.jsonl, trajectories.png, episode.mp4).
run: $(STAMP)
	$(BIN)/ledcomm run

# Reproduces detectors/weights/ (see its README.md, the model card). Hours on a CPU.
# Six detector stages (each continues the last, without warm-up), thirteen decoder stages and the
# mirror-image filter (on the shipped detector's boxes; it stands behind that detector by default).
# The detector stages ran with ultralytics' own CPU settings on a 2-core machine (one torch thread,
# images loaded in the main process); --threads 1 --workers 0 keeps them so. train-detector's
# defaults (every core) train short runs 1.55x faster on free cores, 1.6x slower beside another job:
# BENCHMARKS.md, "Detector training on a CPU".
SETS2 = data/train_nominal data/train_hard
SETS4 = $(SETS2) data/train_nominal2 data/train_hard2
SETS6 = $(SETS4) data/train_nominal3 data/train_hard3
SETS9 = $(SETS6) data/train_hard4 data/train_nominal4 data/train_hard5
SETS12 = $(SETS9) data/train_hard6 data/train_nominal5 data/train_hard7
SETS14 = $(SETS12) data/train_close_nominal data/train_close_hard
SETS16 = $(SETS14) data/train_close_nominal2 data/train_close_hard2
SETS18 = $(SETS16) data/train_close_nominal3 data/train_close_hard3
weights: $(STAMP)
	$(BIN)/ledcomm render --out data/train_nominal  --images 2000 --seed 1001 --preset nominal
	$(BIN)/ledcomm render --out data/train_hard     --images 2000 --seed 1002 --preset hard
	$(BIN)/ledcomm render --out data/train_nominal2 --images 1500 --seed 1003 --preset nominal
	$(BIN)/ledcomm render --out data/train_hard2    --images 1500 --seed 1004 --preset hard
	$(BIN)/ledcomm render --out data/train_nominal3 --images 1500 --seed 1005 --preset nominal
	$(BIN)/ledcomm render --out data/train_hard3    --images 2500 --seed 1006 --preset hard
	$(BIN)/ledcomm render --out data/train_hard4    --images 3000 --seed 1007 --preset hard
	$(BIN)/ledcomm render --out data/train_nominal4 --images 1500 --seed 1008 --preset nominal
	$(BIN)/ledcomm render --out data/train_hard5    --images 3000 --seed 1009 --preset hard
	$(BIN)/ledcomm render --out data/train_hard6    --images 4000 --seed 1010 --preset hard
	$(BIN)/ledcomm render --out data/train_nominal5 --images 3000 --seed 1011 --preset nominal
	$(BIN)/ledcomm render --out data/train_hard7    --images 4000 --seed 1012 --preset hard
	$(BIN)/ledcomm render --out data/train_close_nominal --images 2500 --seed 1013 --preset configs/render/close_nominal.yaml
	$(BIN)/ledcomm render --out data/train_close_hard    --images 2500 --seed 1014 --preset configs/render/close_hard.yaml
	$(BIN)/ledcomm render --out data/train_close_nominal2 --images 2000 --seed 1015 --preset configs/render/close_nominal.yaml
	$(BIN)/ledcomm render --out data/train_close_hard2    --images 3000 --seed 1016 --preset configs/render/close_hard.yaml
	$(BIN)/ledcomm render --out data/train_close_nominal3 --images 2000 --seed 1025 --preset configs/render/close_nominal.yaml
	$(BIN)/ledcomm render --out data/train_close_hard3    --images 3000 --seed 1026 --preset configs/render/close_hard.yaml
	$(BIN)/ledcomm train-detector --data $(SETS2) --out data/weights/yolo_stage1.pt \
	    --imgsz 320 --hours 1.55 --batch 16 --workers 0 --threads 1 --seed 0
	$(BIN)/ledcomm train-detector --data $(SETS4) --out data/weights/yolo_stage2.pt --init data/weights/yolo_stage1.pt \
	    --imgsz 320 --hours 1.25 --batch 16 --workers 0 --threads 1 --seed 1
	$(BIN)/ledcomm train-detector --data $(SETS4) --out data/weights/yolo_stage3.pt --init data/weights/yolo_stage2.pt \
	    --imgsz 320 --hours 1.7 --batch 16 --workers 0 --threads 1 --seed 2
	$(BIN)/ledcomm train-detector --data $(SETS6) --out data/weights/yolo_stage4.pt --init data/weights/yolo_stage3.pt \
	    --imgsz 320 --hours 2.0 --batch 16 --workers 0 --threads 1 --seed 3
	$(BIN)/ledcomm train-detector --data $(SETS6) --out data/weights/yolo_stage5.pt --init data/weights/yolo_stage4.pt \
	    --imgsz 320 --hours 2.0 --batch 16 --workers 0 --threads 1 --seed 4
	$(BIN)/ledcomm train-detector --data $(SETS6) --out detectors/weights/yolo.pt --init data/weights/yolo_stage5.pt \
	    --imgsz 320 --hours 1.4 --batch 16 --workers 0 --threads 1 --seed 5 --export onnx --half-onnx
	$(BIN)/ledcomm train-decoder --data $(SETS2) --out data/weights/cnn_stage1.safetensors --epochs 30 --seed 0
	$(BIN)/ledcomm train-decoder --data $(SETS4) --out data/weights/cnn_stage2.safetensors \
	    --init data/weights/cnn_stage1.safetensors --epochs 15 --lr 1.5e-3 --seed 1
	$(BIN)/ledcomm train-decoder --data $(SETS4) --out data/weights/cnn_stage3a.safetensors \
	    --init data/weights/cnn_stage2.safetensors --epochs 30 --lr 2e-3 --patience 8 --seed 2
	$(BIN)/ledcomm train-decoder --data $(SETS4) --out data/weights/cnn_stage3.safetensors \
	    --init data/weights/cnn_stage3a.safetensors --epochs 30 --lr 1e-3 --patience 30 --seed 2
	$(BIN)/ledcomm train-decoder --data $(SETS4) --out data/weights/cnn_stage4.safetensors \
	    --init data/weights/cnn_stage3.safetensors --epochs 30 --lr 1e-3 --patience 30 --seed 3
	$(BIN)/ledcomm train-decoder --data $(SETS6) --out data/weights/cnn_stage5.safetensors \
	    --init data/weights/cnn_stage4.safetensors --epochs 30 --lr 1e-3 --patience 30 --seed 4
	$(BIN)/ledcomm train-decoder --data $(SETS6) --out data/weights/cnn_stage6.safetensors \
	    --init data/weights/cnn_stage5.safetensors --epochs 30 --lr 1e-3 --patience 30 --seed 5
	$(BIN)/ledcomm train-decoder --data $(SETS9) --out data/weights/cnn_stage7.safetensors \
	    --init data/weights/cnn_stage6.safetensors --epochs 30 --lr 1e-3 --patience 30 --seed 6
	$(BIN)/ledcomm train-decoder --data $(SETS12) --out data/weights/cnn_stage8.safetensors \
	    --init data/weights/cnn_stage7.safetensors --epochs 30 --lr 1e-3 --patience 30 --seed 7
	$(BIN)/ledcomm train-decoder --data $(SETS14) --out data/weights/cnn_stage9.safetensors \
	    --init data/weights/cnn_stage8.safetensors --epochs 15 --lr 5e-4 --patience 15 --seed 8
	$(BIN)/ledcomm train-decoder --data $(SETS14) --out data/weights/cnn_stage10.safetensors --crops corners \
	    --init data/weights/cnn_stage9.safetensors --epochs 15 --lr 5e-4 --patience 15 --seed 9
	$(BIN)/ledcomm train-decoder --data $(SETS16) --out data/weights/cnn_stage11.safetensors --crops corners \
	    --init data/weights/cnn_stage10.safetensors --epochs 10 --lr 5e-4 --patience 10 --seed 10
	$(BIN)/ledcomm train-decoder --data $(SETS18) --out detectors/weights/cnn.safetensors --crops corners \
	    --init data/weights/cnn_stage11.safetensors --epochs 10 --lr 5e-4 --patience 10 --seed 11 --export onnx --half-onnx
	$(BIN)/ledcomm render --out data/refl_hard    --images 3000 --seed 1023 --preset hard    --workers 2
	$(BIN)/ledcomm render --out data/refl_nominal --images 1000 --seed 1024 --preset nominal --workers 2
	$(BIN)/ledcomm train-mirror-filter --data data/refl_hard data/refl_nominal \
	    --out detectors/weights/mirror.safetensors --tau 0.35 --export onnx

# The published robustness figures and the shipped channel model: the shipped decoder behind the
# shipped detector, as camera mode reads towers (about 6 minutes on 2 cores).
bench: $(STAMP)
	$(BIN)/ledcomm bench --out runs/bench_shipped --samples 80 --workers 2
	cp runs/bench_shipped/channel.json detectors/weights/.channel.json.tmp  # then a rename: never half a file
	mv detectors/weights/.channel.json.tmp detectors/weights/channel.json
	cp runs/bench_shipped/plots/overview.png docs/images/.robustness.png.tmp
	mv docs/images/.robustness.png.tmp docs/images/robustness.png

# The row-confidence threshold (detectors.led_decoder.MIN_ROW_CONFIDENCE): the shipped decoder's
# messages at thresholds 0.3-0.9 on four sets rendered for it alone (12,000 images, seeds
# 1019-1022; about 10 minutes on 2 cores); it prints the smallest that meets 0.1 % per preset.
row-confidence: $(STAMP)
	$(BIN)/ledcomm render --out data/val_nominal7 --images 2000 --seed 1019 --preset nominal --split 1.0 --workers 2
	$(BIN)/ledcomm render --out data/val_hard9    --images 4000 --seed 1020 --preset hard    --split 1.0 --workers 2
	$(BIN)/ledcomm render --out data/val_hard10   --images 4000 --seed 1021 --preset hard    --split 1.0 --workers 2
	$(BIN)/ledcomm render --out data/val_nominal8 --images 2000 --seed 1022 --preset nominal --split 1.0 --workers 2
	$(BIN)/python -m detectors.row_confidence --data data/val_nominal7 data/val_nominal8 \
	    --data data/val_hard9 data/val_hard10 --split train --out benchmarks/results/row_confidence.json

# Channel mode's rat sightings: how often camera mode's shipped detector spots a rat in view, by
# distance, over 8 camera episodes (seeds 100-107, not bench_modes' 0-7; about 5 minutes on 2 cores).
sightings: $(STAMP)
	$(BIN)/python -m swarm.sightings --out detectors/weights/rat_sightings.json

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint
	$(BIN)/pytest

# The figures of BENCHMARKS.md: speed, channel / oracle vs camera mode on the same seeds, and the
# policies compared over 100 seeds in channel mode (in the warehouse and in arenas twice as wide).
benchmarks: $(STAMP)
	$(BIN)/python benchmarks/bench_codec.py
	$(BIN)/python benchmarks/bench_reward.py
	$(BIN)/python benchmarks/bench_render.py --samples 100 --repeats 3
	$(BIN)/python benchmarks/bench_generate.py
	$(BIN)/ledcomm render --out data/bench_train --images 300 --seed 1100 --preset hard --workers 2
	$(BIN)/python benchmarks/bench_detector_train.py --data data/bench_train --repeats 3 \
	    --out benchmarks/results/bench_detector_train.json
	$(BIN)/python benchmarks/bench_perception.py --frames 12 --repeats 3 --temporal-trials 10 \
	    --out benchmarks/results/perception_temporal.json
	$(BIN)/python benchmarks/bench_swarm.py --out benchmarks/results/bench_swarm.json --sim-s 120 \
	    --camera-sim-s 10 --render-workers 2 0 --repeats 3
	$(BIN)/python benchmarks/bench_scenarios.py --out benchmarks/results/bench_scenarios.json
	$(BIN)/python benchmarks/bench_scenarios.py --seeds 32 --camera-seeds 4 \
	    --out benchmarks/results/bench_scenarios_32x4.json
	$(BIN)/python benchmarks/bench_modes.py --plot docs/images/mode_gap.png
	$(BIN)/python benchmarks/bench_policies.py --plot docs/images/policies.png
	$(BIN)/python benchmarks/bench_policies.py --robots 5 --arena 6 --duration 600 \
	    --out benchmarks/results/bench_policies_6m.json --plot benchmarks/results/bench_policies_6m.png
	$(BIN)/python benchmarks/bench_policies.py --robots 10 --arena 8 --duration 600 \
	    --out benchmarks/results/bench_policies_8m.json --plot benchmarks/results/bench_policies_8m.png

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
