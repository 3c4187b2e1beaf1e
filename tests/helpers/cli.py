"""The command line run in-process with typer's CliRunner, shaped like a finished subprocess
(returncode, stdout, stderr) so a case reads the same either way."""

from __future__ import annotations

from dataclasses import dataclass

from typer.testing import CliRunner

from usdrender.cli import app


@dataclass
class Ran:
    returncode: int
    stdout: str
    stderr: str


def invoke(*args: object, env: dict[str, str] | None = None) -> Ran:
    result = CliRunner().invoke(app, [str(a) for a in args], env=env)
    return Ran(result.exit_code, result.stdout, result.stderr)
