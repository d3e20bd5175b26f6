"""The `towfish` command line: a lazy parser (no heavy import to describe a command), one-line
errors for bad arguments, the animate defaults and --version."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "stable_baselines3", "casadi", "optuna", "numba")


def _imported_after(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; which heavy modules it imported (and what it printed)."""
    probe = f"import contextlib, io, json, sys\n{code}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n"
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_building_the_parser_imports_no_heavy_module():
    assert _imported_after("from towfish_agents.commands.cli import build_parser; build_parser()") == []


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["--version"],
        ["trian"],
        ["demo", "--speed", "7"],
        ["train", "--help"],
        ["demo", "--help"],
        ["animate", "--help"],
        ["paper-figures", "--help"],
        ["zoo-config", "--help"],
        ["train", "x.yaml", "--n-timesteps", "1.5"],
        ["evaluate", "--help"],
        ["tune", "--help"],
        ["optimum", "--help"],
        ["dataset", "--help"],
        ["evaluate", "--speed", "fast"],
        ["optimum", "--actuators", "wings"],
        ["dataset", "--episodes", "many"],
    ],
)
def test_help_and_argument_errors_import_no_heavy_module(argv):
    """`towfish --help`, a typo, a command's --help and a refused argument answer without torch & co."""
    code = (
        "from towfish_agents.commands.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
        f"    try: main({argv!r})\n"
        "    except SystemExit: pass"
    )
    assert _imported_after(code) == []


def test_every_command_module_describes_its_options_without_heavy_modules():
    """Importing each subcommand's module and adding its options loads neither torch, SB3, Optuna, CasADi nor numba."""
    code = (
        "from towfish_agents.commands.cli import SUBCOMMANDS, build_parser, subcommand_parser\n"
        "parser = build_parser()\n"
        "for name in SUBCOMMANDS: subcommand_parser(parser, name)\n"
        "assert all(m in sys.modules for m, _ in SUBCOMMANDS.values())"
    )
    assert _imported_after(code) == []


def test_only_the_chosen_command_is_imported():
    code = (
        "import contextlib, io, json, sys\n"
        "from towfish_agents.commands.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try: main(['train', '--help'])\n"
        "    except SystemExit: pass\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('towfish_agents.'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    loaded = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "towfish_agents.training.train" in loaded
    assert not loaded & {
        "towfish_agents.commands.evaluate",
        "towfish_agents.tuning.tune",
        "towfish_agents.commands.optimum",
    }


def test_every_command_still_has_its_options():
    from towfish_agents.commands.cli import SUBCOMMANDS, build_parser, subcommand_parser

    parser = build_parser()
    for name in SUBCOMMANDS:
        options = {o for a in subcommand_parser(parser, name)._actions for o in a.option_strings}
        assert "--help" in options and len(options) > 1, name


def test_version_is_the_package_metadata(capsys):
    from towfish_agents.commands.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"towfish {importlib.metadata.version('towfish')}"


def _one_line_error(capsys, argv) -> str:
    from towfish_agents.commands.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("usage:") and "Traceback" not in "".join(err)
    assert err[-1].startswith(f"towfish {argv[0]}: error: argument ")  # argparse's usage, then one line
    return err[-1]


def test_demo_speed_outside_the_range_is_a_one_line_error(capsys):
    line = _one_line_error(capsys, ["demo", "--speed", "7"])
    assert "--speed" in line and "[0.5, 3.0]" in line


@pytest.mark.parametrize("bad", ["1.5", "-3", "0", "1e4.5", "many"])
def test_n_timesteps_refuses_non_integer_counts(capsys, bad):
    line = _one_line_error(capsys, ["train", "configs/ppo_smoke.yaml", "--n-timesteps", bad])
    assert "--n-timesteps" in line and "whole number" in line


@pytest.mark.parametrize(("text", "value"), [("1e4", 10_000), ("2e6", 2_000_000), ("2000", 2000), ("3.0e3", 3000)])
def test_n_timesteps_takes_float_notation_of_whole_numbers(text, value):
    from towfish_agents.commands.cli import build_parser

    assert build_parser().parse_args(["train", "c.yaml", "--n-timesteps", text]).n_timesteps == value


def test_animate_refuses_existing_file_folder_and_file_parent(tmp_path, capsys):
    from towfish_agents.commands.cli import main

    existing = tmp_path / "fish.gif"
    existing.write_bytes(b"keep me")
    for out in (existing, tmp_path, existing / "x.gif"):
        assert main(["animate", "--out", str(out), "--seconds", "1"]) == 2
        lines = capsys.readouterr().out.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("towfish animate: error: --out"), lines
    assert existing.read_bytes() == b"keep me"


def test_paper_figures_outdir_onto_a_file_is_a_one_line_error(tmp_path, capsys):
    from towfish_agents.commands.cli import main

    afile = tmp_path / "figures"
    afile.write_text("x")
    for outdir in (afile, afile / "sub"):
        assert main(["paper-figures", "--outdir", str(outdir), "--no-limits"]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and "is a file, not a folder" in lines[0]
    assert afile.read_text() == "x"


def test_animate_writes_to_the_user_folder_by_default(tmp_path, monkeypatch, capsys):
    """Without --out the GIF goes under runs/figures/ of the working directory, not the repo's docs/."""
    from towfish_agents.commands import animate
    from towfish_agents.commands.cli import main

    assert animate.default_out("lqr", 0.5) == Path("runs/figures/lqr_vs_passive_0.5ms.gif")
    assert animate.default_out("pretrained:ppo_search", 3.0) == Path(
        "runs/figures/pretrained_ppo_search_vs_passive_3ms.gif"
    )
    monkeypatch.chdir(tmp_path)
    docs_gif = ROOT / "docs/figures/lqr_vs_passive_0.5ms.gif"
    before = docs_gif.stat().st_mtime_ns
    assert main(["animate", "--seconds", "1", "--every", "5"]) == 0
    assert (tmp_path / "runs/figures/lqr_vs_passive_0.5ms.gif").stat().st_size > 0
    assert docs_gif.stat().st_mtime_ns == before
    assert "wrote runs/figures/lqr_vs_passive_0.5ms.gif" in capsys.readouterr().out


def test_animate_takes_a_policy_spec(tmp_path, capsys):
    from towfish_agents.commands.cli import main

    out = tmp_path / "fins.gif"
    assert main(["animate", "--policy", "lqr:fins", "--seconds", "1", "--every", "5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert out.stat().st_size > 0 and "lqr:fins" in text
