"""Tests for sim_render.preview: the contact sheet."""

import numpy as np
import pytest

from sim_render.config import PRESETS, RenderConfig
from sim_render.preview import contact_sheet
from sim_render.sample import render_sample


class TestContactSheet:
    def test_grid_shape_and_drawing(self) -> None:
        config = RenderConfig.from_dict({"camera": {"width": 96, "height": 72}}, base=PRESETS["nominal"])
        samples = [render_sample(s, config) for s in range(5)]
        sheet = contact_sheet(samples, cols=3, scale=2)
        assert sheet.dtype == np.uint8 and sheet.shape == (2 * (144 + 2), 3 * (192 + 2), 3)
        plain = np.concatenate([np.repeat(np.repeat(s.image, 2, 0), 2, 1) for s in samples[:3]], axis=1)
        assert not np.array_equal(sheet[:144, :192], plain[:, :192])  # labels were drawn

    def test_empty(self) -> None:
        with pytest.raises(ValueError, match="at least one sample"):
            contact_sheet([], cols=2)
