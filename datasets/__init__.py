"""datasets: sharded, resumable dataset generation from sim_render, on-disk formats, dataset cards, loaders."""
