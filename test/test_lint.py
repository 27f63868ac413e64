"""The linter: ruff with the project's configuration (pyproject.toml: ament's line length 99;
pycodestyle, pyflakes, isort and bugbear) finds nothing in the sources and the tests."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = Path(sys.executable).parent / 'ruff'
    result = subprocess.run([str(ruff), 'check', '--no-cache', 'src', 'test'], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
