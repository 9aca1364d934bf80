"""detectors: YOLO detector, CNN and classical LED decoders, training, the perception pipeline, evaluation."""
