"""Running ``cargo-prm`` in-process from tests."""

from cargo_prm.cli import main


def run(capsys, *argv):
    """Exit code (argparse usage errors included), stdout and stderr of one command."""
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line(err):
    """The single non-empty line of ``err`` (asserting there is exactly one, no traceback)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]
