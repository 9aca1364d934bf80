"""datasets: sharded, resumable dataset generation from sim_render, on-disk formats, dataset cards, loaders.

Public API (import from the modules; this file stays light, no pybullet or torch):

* `datasets.generate`: `DatasetSpec`, `generate(spec, out, workers=, overwrite=, progress=)`.
* `datasets.crops`: `CropGeometry`, `crop_tower(image, box, geometry)` (training and inference crops).
* `datasets.yolo`: `check_yolo_folder(root)`, `data_yaml_text`, `yolo_line`.
* `datasets.manifest`: `load_manifest(root)`, `verify_dataset(root)`, `SCORED_MIN_HEIGHT_PX`.
* `datasets.records`: `crop_records`, `reflection_records`, `row_labels`, `true_message`.
* `datasets.torch_loader`: `CropDataset` (imports torch).
* `datasets.layout`: `DatasetLayout` (every path of a dataset folder), `SPLITS`.
"""
