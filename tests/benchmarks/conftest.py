"""Shared fixtures of the benchmark scripts' tests."""

import pytest


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A finished dataset of 2 nominal renders at 160x120, both in train (its val split is empty); read-only."""
    from datasets.generate import DatasetSpec, generate
    from sim_render.config import RenderConfig, load_config

    config = RenderConfig.from_dict({"camera": {"width": 160, "height": 120}}, base=load_config("nominal"))
    out = tmp_path_factory.mktemp("benchmarks") / "tiny"
    generate(DatasetSpec(config=config, n_images=2, seed=5, train_fraction=1.0, preset="nominal"), out, workers=1)
    return out
