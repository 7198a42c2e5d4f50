"""The report writes the headline tables from their data and its check fails on a table that differs."""

import csv
import dataclasses

import pytest

from quadsbs.evaluate import EpisodeRow
from quadsbs.report import DATA, MANIFEST, ReportError, main, run, write_tables

_MANIFEST = """
seeds:
  fresh: {start: 100, count: 4, role: report}
experiments:
  pushes:
    overrides: [scenario=random_wrench_20]
    controllers: [a, b]
    seeds: fresh
tables:
  headline:
    files: [README.md]
    columns: {"+-20": pushes}
    rows: [a, b]
  by_experiment:
    files: [README.md]
    rows: {"random wrenches": pushes}
    columns: [a, b]
"""


def _row(controller, seed, success, version="1.0+abc", settings="s1", cost=None):
    return EpisodeRow(controller, seed, success, None if success else 3.0 + seed, None, 10.0,
                      cost if cost is not None else float(seed), 0.1, 0.1, 1.0, 2.0, 0, 0.0, 0, 5.0,
                      settings=settings, code_version=version)


def _checkout(tmp_path, rows):
    (tmp_path / MANIFEST).parent.mkdir(parents=True)
    (tmp_path / MANIFEST).write_text(_MANIFEST)
    (tmp_path / DATA / "pushes").mkdir(parents=True)
    with open(tmp_path / DATA / "pushes" / "episodes.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[field.name for field in dataclasses.fields(EpisodeRow)])
        writer.writeheader()
        writer.writerows(dataclasses.asdict(r) for r in rows)
    (tmp_path / "README.md").write_text("# x\n\n<!-- report:headline -->\nold\n<!-- /report:headline -->\n\nrest\n"
                                        "<!-- report:by_experiment --><!-- /report:by_experiment -->\n")
    return tmp_path


def test_the_tables_come_from_the_data_and_a_changed_cell_fails_the_check(tmp_path):
    rows = [_row("a", s, True) for s in range(100, 104)] + [_row("b", s, s < 101) for s in range(100, 104)]
    root = _checkout(tmp_path, rows)
    both = ["README.md: table headline", "README.md: table by_experiment"]
    assert write_tables(root, check=True) == both  # the placeholders differ
    assert write_tables(root) == both
    text = (root / "README.md").read_text()
    assert "| a | 4/4 (51-100 %) |" in text and "| b | 1/4 (5-70 %) |" in text and "seeds 100-103 (report)" in text
    assert "| random wrenches | 4/4 (51-100 %) | 1/4 (5-70 %) |" in text  # experiments as rows
    assert "\n\nrest\n" in text and write_tables(root, check=True) == []
    (root / "README.md").write_text(text.replace("| a | 4/4 (51-100 %)", "| a | 3/4 (30-95 %)"))  # a hand edit
    assert write_tables(root, check=True) == ["README.md: table headline"]


def test_repeated_episodes_count_once_and_mixed_versions_or_settings_are_refused(tmp_path):
    rows = [_row("a", s, True, cost=1.0) for s in range(100, 104)] + [_row("b", s, True) for s in range(100, 104)]
    root = _checkout(tmp_path, rows)
    write_tables(root)
    assert "| a | 1/1 (21-100 %) [4 episodes, 3 repeating another] |" in (root / "README.md").read_text()
    for changed in ({"version": "1.0+def"}, {"settings": "s2"}, {"version": "1.0+abc.dirty"}):
        _checkout(tmp_path / str(len(changed)) / next(iter(changed.values())),
                  [*rows[:-1], _row("b", 103, True, **changed)])
        with pytest.raises(ReportError):
            write_tables(tmp_path / str(len(changed)) / next(iter(changed.values())))


def test_the_checkouts_tables_match_their_data():
    """What CI runs: ``python -m quadsbs.report --check`` on the committed docs and data."""
    main(["--check"])


def test_an_unknown_experiment_is_refused_with_the_names(tmp_path):
    with pytest.raises(ReportError, match="pushes"):
        run(["nosuch"], workers=1, root=_checkout(tmp_path, []))


@pytest.mark.slow
def test_a_run_at_a_commit_runs_in_a_clean_worktree_of_it_and_hands_the_data_back(tmp_path):
    import subprocess

    from quadsbs.report import ROOT, WORK, run_at

    clone = tmp_path / "clone"  # a checkout of this commit, so that the worktree is made beside it, not here
    subprocess.run(["git", "clone", "--quiet", "--shared", str(ROOT), str(clone)], check=True)
    data = DATA / "paper_table1"
    (clone / data / "here.txt").write_text("this checkout's")  # data the commit does not have
    run_at("HEAD", ["paper_table1"], 1, root=clone)  # every episode is there: nothing to run
    tree = next((clone / WORK).glob("at-*"))
    assert (tree / data / "here.txt").read_text() == "this checkout's"  # copied in
    (tree / data / "there.txt").write_text("the worktree's")  # as a finished experiment's data would be
    run_at("HEAD", ["paper_table1"], 1, root=clone)  # the same worktree again (a resumed run)
    assert (clone / data / "there.txt").read_text() == "the worktree's"  # copied back
    status = subprocess.run(["git", "-C", str(tree), "status", "--porcelain", "--untracked-files=no"],
                            capture_output=True, text=True, check=True).stdout
    assert status == ""  # a clean checkout of the commit: its episodes record it, not a .dirty version
    with pytest.raises(ReportError, match="not a commit"):
        run_at("no-such-commit", [], 1, root=clone)


@pytest.mark.slow
def test_verify_reruns_the_first_seeds_and_names_the_episodes_that_end_otherwise_than_the_data(tmp_path, capsys):
    from quadsbs.report import WORK, verify

    root = _checkout(tmp_path, [])
    (root / MANIFEST).write_text(_MANIFEST.replace("overrides: [scenario=random_wrench_20]",
                                                   "overrides: [scenario=random_wrench_20, duration=0.3]")
                                 .replace("[a, b]", "[convex_mpc]"))
    run(["pushes"], workers=1, root=root)  # the committed data, as the report writes it
    data = root / DATA / "pushes" / "episodes.csv"
    with open(data, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["seed"]) for r in rows] == [100, 101, 102, 103]
    rows[1]["mean_cost"] = str(float(rows[1]["mean_cost"]) * (1 + 1e-12))  # seed 101 ended otherwise
    with open(data, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows[:3])  # and seed 103 has no row
    with pytest.raises(ReportError, match="--episodes must be positive"):
        verify(["pushes"], 0, 1, root=root)
    differ = verify(["pushes"], 4, 1, root=root)
    assert len(differ) == 2, differ
    assert differ[0].startswith("pushes convex_mpc seed 101: mean_cost ") and "today: code" in differ[0]
    assert differ[1] == "pushes convex_mpc seed 103: no committed row"
    printed = capsys.readouterr().out
    assert "pushes convex_mpc seed 100: the same (data: code " in printed and "seed 102: the same" in printed
    assert (root / WORK / "verify" / "pushes" / "episodes.csv").exists()


def test_the_command_takes_its_options_before_the_names():
    with pytest.raises(SystemExit, match="--at no-such-commit: not a commit"):  # not argparse's refusal of the names
        main(["run", "--at", "no-such-commit", "robustness_bound_10"])
