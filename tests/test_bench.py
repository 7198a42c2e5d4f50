import json
import subprocess

import pytest

from quadsbs.bench import main


def test_bench_writes_a_row_per_case(tmp_path, capsys):
    out = tmp_path / "bench.json"
    main(["--samples", "64", "128", "--controllers", "naive", "--ticks", "3", "--warmup", "1", "--devices", "cpu",
          "--paths", "eager", "--out", str(out)])
    data = json.loads(out.read_text())
    rows = data["results"]
    assert [(r["controller"], r["num_samples"]) for r in rows] == [("convex_mpc", None), ("naive", 64), ("naive", 128)]
    for row in rows:
        assert 0 < row["median_ms"] <= row["p90_ms"] <= row["max_ms"]
        assert row["fallbacks"] == 0
    assert "cpu" in data["machine"]
    assert "median ms" in capsys.readouterr().out


def test_bench_fails_when_every_case_fails(tmp_path, monkeypatch):
    failed = subprocess.CompletedProcess([], returncode=1, stdout="", stderr="boom")
    monkeypatch.setattr(subprocess, "run", lambda *args, **kwargs: failed)
    out = tmp_path / "bench.json"
    with pytest.raises(SystemExit, match="all 2 cases failed"):
        main(["--samples", "64", "--controllers", "naive", "--devices", "cpu", "--paths", "eager", "--out", str(out)])
    assert not out.exists()
