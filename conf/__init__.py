"""The Hydra configs, shipped inside the wheel as quadsbs.conf (pyproject.toml maps it to conf/)."""
