"""Contact sheet of the first samples of a dataset (`ledcomm render --preview`)."""

from __future__ import annotations

from pathlib import Path

from datasets.io import write_png
from datasets.seeds import sample_seed

PREVIEW_SAMPLES = 12
PREVIEW_COLUMNS = 4


def write_preview(config, seed: int, path: Path, n_samples: int = PREVIEW_SAMPLES,
                  cols: int = PREVIEW_COLUMNS) -> Path:
    """Render samples 0..n_samples-1 of the dataset with `seed` and write their contact sheet.

    The samples are the same ones the dataset holds (same per-sample seeds), so the sheet
    previews the first images of `ledcomm render --seed S`.

    Args:
        config: a `sim_render.config.RenderConfig`.
        seed: the dataset seed.
        path: the PNG to write (atomically).
        n_samples: samples on the sheet (>= 1).
        cols: sheet columns (>= 1).

    Returns:
        the path written.
    """
    from sim_render.preview import contact_sheet
    from sim_render.sample import render_sample

    samples = [render_sample(sample_seed(seed, i), config) for i in range(n_samples)]
    write_png(Path(path), contact_sheet(samples, cols=min(cols, n_samples)))
    return Path(path)
