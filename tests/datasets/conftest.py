"""Shared fixtures of the datasets tests: one small dataset of real renders, made once per session."""

import pytest

from datasets.generate import DatasetSpec, generate
from sim_render.config import RenderConfig, load_config

SMALL_SIZE = (160, 120)


def small_config(preset: str = "nominal") -> RenderConfig:
    """A preset at a small resolution, so that tests render fast."""
    w, h = SMALL_SIZE
    return RenderConfig.from_dict({"camera": {"width": w, "height": h}}, base=load_config(preset))


def small_spec(**kwargs) -> DatasetSpec:
    """The spec of the session dataset (12 images, seed 5, 3/4 train), with overrides."""
    values = {"config": small_config(), "n_images": 12, "seed": 5, "train_fraction": 0.75, "preset": "nominal"}
    values.update(kwargs)
    return DatasetSpec(**values)


@pytest.fixture(scope="session")
def make_spec():
    """Factory of specs: `make_spec(**overrides)` is `small_spec(**overrides)`."""
    return small_spec


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    """A finished dataset of `small_spec()`, rendered in this process; treat it as read-only."""
    out = tmp_path_factory.mktemp("datasets") / "reference"
    generate(small_spec(), out, workers=1, shard_size=4)
    return out
