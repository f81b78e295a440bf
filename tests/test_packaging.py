"""The built sdist and wheel install into a fresh venv and import there, with the version and the zoo yml files,
which jsrl-zoo finds in the installed package."""

import json
import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VERSION = (ROOT / "sb3_jsrl" / "version.txt").read_text().strip()
YML_FILES = sorted(path.name for path in (ROOT / "hyperparams").glob("*.yml"))
# Run in the venv: which sb3_jsrl was imported, its version, the yml files the package holds and the one jsrl-zoo
# picks for sac_jsrl (the installed copy, with no repository around it).
PROBE = (
    "import json, importlib.resources, sb3_jsrl; from sb3_jsrl.zoo import default_config; "
    "files = {p.name: p.read_text() for p in (importlib.resources.files('sb3_jsrl') / 'hyperparams').iterdir() "
    "if p.name.endswith('.yml')}; "
    "print(json.dumps({'file': sb3_jsrl.__file__, 'version': sb3_jsrl.__version__, 'yml': files, "
    "'zoo_config': str(default_config('sac_jsrl'))}))"
)


def run(command: list[str], cwd: Path) -> str:
    # No PYTHONPATH: the venv must import what was installed into it, not a source tree.
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"{command} failed:\n{result.stdout}\n{result.stderr}"
    return result.stdout


def dependency_venv(path: Path) -> Path:
    """
    A fresh venv that sees this environment's packages (torch, SB3, setuptools, wheel) without a download: its
    ``system_site_packages`` see only the base interpreter's, so when the tests run in a venv a ``.pth`` file adds
    that venv's site-packages too (a ``.pth`` file's lines are added as they are: the editable install of the
    source tree, itself a ``.pth`` file in them, is not followed).

    :param path: where to create the venv
    :return: the venv's python
    """
    venv.create(path, system_site_packages=True, with_pip=False)
    python = path / "bin" / "python"
    if sys.prefix != sys.base_prefix:
        inner = run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], path).strip()
        Path(inner, "outer_environment.pth").write_text("".join(f"{directory}\n" for directory in site.getsitepackages()))
    return python


@pytest.fixture(scope="module")
def dist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build from a copy of the source tree (the build writes egg-info and build/ where it runs)."""
    source = tmp_path_factory.mktemp("source") / "sb3-jsrl"
    ignore = shutil.ignore_patterns(".git", "__pycache__", "*.egg-info", "build", "dist", "_build", ".cache", "*_cache")
    shutil.copytree(ROOT, source, symlinks=True, ignore=ignore)
    out = tmp_path_factory.mktemp("dist")
    # --no-isolation: setuptools and wheel come from this environment, so nothing is downloaded.
    run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(source)], cwd=out)
    return out


@pytest.mark.slow
@pytest.mark.xdist_group("packaging")
@pytest.mark.parametrize("kind", ["wheel", "sdist"])
def test_the_built_distribution_installs_and_imports_in_a_fresh_venv(dist: Path, tmp_path: Path, kind: str):
    pattern = "*.whl" if kind == "wheel" else "*.tar.gz"
    (artefact,) = dist.glob(pattern)
    # setuptools before 69.3 (a fresh Python 3.11 venv has 65.5) names the sdist sb3-jsrl-X.Y.Z, later ones sb3_jsrl-.
    assert artefact.name.replace("sb3-jsrl", "sb3_jsrl").startswith(f"sb3_jsrl-{VERSION}")
    python = dependency_venv(tmp_path / "venv")
    # This environment's pip installs into the venv (--python), which saves bootstrapping pip there.
    install = ["install", "--no-deps", "--no-build-isolation", "--no-index", str(artefact)]
    run([sys.executable, "-m", "pip", "--python", str(python), *install], cwd=tmp_path)

    probe = json.loads(run([str(python), "-c", PROBE], cwd=tmp_path).strip().splitlines()[-1])
    assert Path(probe["file"]).is_relative_to(tmp_path / "venv"), f"imported {probe['file']}, not the installed copy"
    assert probe["version"] == VERSION
    assert YML_FILES and sorted(probe["yml"]) == YML_FILES
    for name, text in probe["yml"].items():
        assert text == (ROOT / "hyperparams" / name).read_text()
    assert Path(probe["zoo_config"]) == Path(probe["file"]).parent / "hyperparams" / "sac_jsrl.yml"


@pytest.mark.slow
@pytest.mark.xdist_group("packaging")
def test_twine_check_passes_on_the_built_sdist_and_wheel(dist: Path):
    # What PyPI checks on upload: the metadata, and the README as long description rendered as Markdown.
    artefacts = sorted(str(path) for path in dist.iterdir())
    assert len(artefacts) == 2, artefacts
    output = run([sys.executable, "-m", "twine", "check", "--strict", *artefacts], cwd=dist)
    assert output.count("PASSED") == 2, output
