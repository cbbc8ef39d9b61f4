"""``hexaplan --help`` stays fast: the CLI imports no heavy module until a command needs it.

Timing belongs in ``benchmarks/bench_cli_startup.py``; this asserts the cause instead.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("numpy", "scipy", "pydantic", "fastapi", "trimesh", "planning")

PROBE = """
import contextlib, io, json, sys
import app.cli
after_import = sorted(m for m in {heavy!r} if m in sys.modules)
with contextlib.redirect_stdout(io.StringIO()) as out:
    code = app.cli.main(["--help"])
after_help = sorted(m for m in {heavy!r} if m in sys.modules)
print(json.dumps([after_import, after_help, code, "plan" in out.getvalue()]))
"""


def test_import_and_help_load_no_heavy_module() -> None:
    result = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY)],
        capture_output=True,
        text=True,
        check=True,
    )
    after_import, after_help, code, lists_plan = json.loads(result.stdout)
    assert after_import == [] and after_help == []
    assert code == 0 and lists_plan


def test_plan_help_loads_the_options_model_but_not_the_core() -> None:
    probe = (
        "import contextlib, io, json, sys, app.cli\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
        "    code = app.cli.main(['plan', '--help'])\n"
        "print(json.dumps([code, '--v-max-mm-s' in out.getvalue(), "
        "sorted(m for m in ('numpy', 'scipy', 'planning') if m in sys.modules)]))"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    )
    assert json.loads(result.stdout) == [0, True, []]
