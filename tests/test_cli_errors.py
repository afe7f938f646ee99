"""Every option of every subcommand of both command lines, given a bad value, ends in one line
on stderr and a non-zero exit -- never a traceback. The walk reads the parsers themselves, so
an option added later is walked too."""
from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from c2ftp_runtime.cli import nonneg_int, positive_float, positive_int

NUMERIC = (positive_int, nonneg_int, positive_float)
# where a command writes: any new path is a good value there (an unwritable one is refused
# only once the work is done, which the runtime's atomic writes test elsewhere)
OUTPUTS = {"--out", "--json", "--plot", "--markdown"}


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _base_argv(name: str, sub: argparse.ArgumentParser, missing: str) -> list[str]:
    """The subcommand with every required argument given a harmless value (missing files)."""
    argv = [name]
    for a in sub._actions:
        if a.option_strings or a.dest == "help":
            continue
        if a.choices:
            argv.append(next(iter(a.choices)))
        elif a.nargs in ("*", "?"):
            continue
        else:
            argv.append(missing)
    for a in sub._actions:
        if a.option_strings and a.required:
            argv += [a.option_strings[0], next(iter(a.choices)) if a.choices else missing]
    for g in sub._mutually_exclusive_groups:
        if g.required:
            argv += [g._group_actions[-1].option_strings[0], missing]
    return argv


def _bad_value(a: argparse.Action, missing: str) -> str:
    if a.choices:
        return "bogus-choice"
    if a.type in NUMERIC:
        return "-7"
    return missing


def _cases():
    from c2ftp.cli import build_parser as c2ftp_parser
    from c2ftp_runtime.cli import build_parser as runtime_parser
    for prog, build in (("c2ftp", c2ftp_parser), ("c2ftp-runtime", runtime_parser)):
        for name, sub in _subcommands(build()):
            for a in sub._actions:
                if a.option_strings and a.nargs != 0 and a.dest != "help" and a.option_strings[0] not in OUTPUTS:
                    yield pytest.param(prog, name, a.option_strings[0], id=f"{prog}-{name}-{a.option_strings[0]}")


@pytest.mark.parametrize("prog,name,option", list(_cases()))
def test_a_bad_value_ends_in_one_line(prog, name, option, tmp_path, capsys):
    from c2ftp import cli as c2ftp_cli
    from c2ftp_runtime import cli as runtime_cli
    mod = c2ftp_cli if prog == "c2ftp" else runtime_cli
    sub = dict(_subcommands(mod.build_parser()))[name]
    missing = str(tmp_path / "missing" / "x.npz")
    action = next(a for a in sub._actions if option in a.option_strings)
    argv = _base_argv(name, sub, missing)
    if option in argv:  # a required option: replace its value
        i = argv.index(option)
        argv[i + 1] = _bad_value(action, missing)
    else:
        argv += [option, _bad_value(action, missing)]
    try:
        code = mod.main(argv)
    except SystemExit as e:  # argparse refusals and MissingExtra
        code = e.code if isinstance(e.code, int) else 1
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip() and "it/s]" not in ln and "%|" not in ln]
    assert code != 0, (argv, err)
    assert "Traceback" not in err
    assert len(lines) == 1, (argv, lines)


@pytest.mark.parametrize("prog,argv", [
    ("c2ftp", ["bench", "--json", "{out}/b.json", "--inputs", "{bad}"]),
    ("c2ftp", ["export", "--checkpoint", "{edge}", "--out", "{out}/bundle", "--check", "--data", "{bad}"]),
    ("c2ftp-runtime", ["bench", "--targets", "1", "--calls", "1", "--inputs", "{bad}"]),
    ("c2ftp-runtime", ["predict", "--input", "{bad}", "--out", "{out}/p.json"])])
def test_a_file_that_is_not_an_npz_ends_in_one_line_and_writes_nothing(prog, argv, tmp_path, capsys):
    """An existing file that is no .npz (text under an .npz name): one line naming it, nothing
    written (np.load's ValueError once escaped `bench` and `export --check` as a traceback, and
    export had already written the bundle)."""
    from c2ftp import cli as c2ftp_cli
    from c2ftp_runtime import cli as runtime_cli
    bad = tmp_path / "samples.npz"
    bad.write_text("vehicle_id,t_s\n")
    out = tmp_path / "out"
    edge = Path(__file__).resolve().parents[1] / "models" / "edge"  # the committed edge run
    argv = [a.format(bad=bad, out=out, edge=edge) for a in argv]
    code = (c2ftp_cli if prog == "c2ftp" else runtime_cli).main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and "Traceback" not in err and len(lines) == 1, lines
    assert f"{bad}: not a readable .npz (" in lines[0] and not out.exists()
