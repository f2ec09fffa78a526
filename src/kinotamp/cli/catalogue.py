"""``kinotamp domains`` and ``kinotamp robots``: what kinotamp can solve by name and the robots a
scene can name, one line each."""

from __future__ import annotations

import argparse

from kinotamp.cli.common import ExitCode, subcommand

__all__ = ["add_domains", "add_robots"]


def add_domains(sub: argparse._SubParsersAction) -> None:
    """``kinotamp domains``."""
    subcommand(
        sub,
        "domains",
        _cmd_domains,
        help="list the available domains: NAME  ROBOT  summary",
        description="One line per domain kinotamp can solve by name: the shipped ones and those installed "
        "packages add (entry point group kinotamp.domains). A domain of your own is a folder with "
        "domain.pddl and binding.toml: kinotamp solve --domain-dir DIR.",
        epilog="example:\n  kinotamp domains\n\n",
    )


def add_robots(sub: argparse._SubParsersAction) -> None:
    """``kinotamp robots``."""
    subcommand(
        sub,
        "robots",
        _cmd_robots,
        help="list the robots a scene can name",
        description="One line per robot, shipped or installed (entry-point group kinotamp.robots): "
        "NAME  SOURCE  summary. A scene's robot may also be the path of a robot file (.toml).",
        epilog="example:\n  kinotamp robots\n\n",
    )


def _cmd_domains(args: argparse.Namespace) -> int:
    from kinotamp.domains import catalogue

    rows = [
        (n, s.robot, s.summary + ("" if s.origin == "shipped" else f" [{s.origin}]"))
        for n, s in sorted(catalogue().items())
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for name, robot, summary in rows:
        print(f"{name:<{w0}}  {robot:<{w1}}  {summary}")
    return ExitCode.OK


def _cmd_robots(args: argparse.Namespace) -> int:
    from kinotamp.world.robot_registry import robot_catalogue

    entries = robot_catalogue()
    wn = max(len(e.name) for e in entries)
    ws = max(len(e.source) for e in entries)
    for e in entries:
        print(f"{e.name:<{wn}}  {e.source:<{ws}}  {e.summary}")
    return ExitCode.OK
