"""``sb3-jsrl --help`` and ``--version`` answer without importing torch or SB3 (2.5 s before 0.2.0); the help offers
only the spec forms the code accepts without a deprecation."""

import subprocess
import sys

import pytest

from sb3_jsrl.cli import main
from sb3_jsrl.common.version import __version__

HEAVY = ("torch", "stable_baselines3", "sb3_contrib", "ray", "minari", "matplotlib")


def test_the_parser_and_the_package_import_no_torch_nor_sb3():
    # In a fresh interpreter: this one has imported torch already.
    probe = (
        "import sys, sb3_jsrl, sb3_jsrl.cli; sb3_jsrl.cli.build_parser(); "
        f"print([name for name in {HEAVY!r} if name in sys.modules])"
    )
    completed = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert completed.stdout.strip() == "[]"


def test_the_lazy_names_resolve_and_guides_are_registered():
    import sb3_jsrl

    assert "JSRLCallback" in dir(sb3_jsrl)
    assert sb3_jsrl.JSRLCallback is sb3_jsrl.common.callbacks.JSRLCallback
    assert type(sb3_jsrl.load_guide("mountain_car")).__name__ == "MountainCarEnergyGuide"
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        sb3_jsrl.not_a_name  # noqa: B018


def test_version_and_collect_help(capsys: pytest.CaptureFixture[str]):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"sb3-jsrl {__version__}"
    with pytest.raises(SystemExit):
        main(["collect", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "bc:path/to/guide.pt" in help_text
    assert "| path/to/guide.pt" not in help_text
