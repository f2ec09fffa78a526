"""The ``kinotamp`` command line: the one place that prints and exits.

Exit codes (also in ``kinotamp --help`` and the README):

====  =====================================================================
0     success
1     internal error (a bug: please report it with the command line)
2     usage error (unknown option, missing argument)
3     bad input: a PDDL, scene or output path that cannot be used
4     the problem is unsolvable (the planner proved it has no plan)
5     out of time before a plan was found
6     the planner itself failed
7     the search ended without a solution before its time limit (every node
      was tried as often as allowed)
8     the plan failed its replay: re-executed open loop in a fresh simulated
      world it touched something, slipped, knocked an object or missed the goal
130   stopped by SIGINT (Ctrl-C); ``solve`` keeps the search so far in its folder
143   stopped by SIGTERM; likewise
====  =====================================================================

``kinotamp solve`` checks its output folder before any work, writes into a staging folder beside
it and moves the whole run into place at the end (:mod:`kinotamp.run.folder`); during the search
it checkpoints ``tree.json`` and ``stats.json`` there, and a run stopped by a signal is written
out with the status ``interrupted``.

One module per command or group of commands: :mod:`~kinotamp.cli.problem` (generate, graph,
scene), :mod:`~kinotamp.cli.solve`, :mod:`~kinotamp.cli.replay`, :mod:`~kinotamp.cli.bench`,
:mod:`~kinotamp.cli.report` (report, render-plan, rerun), :mod:`~kinotamp.cli.catalogue` (domains,
robots); what they share in :mod:`~kinotamp.cli.common` and :mod:`~kinotamp.cli.signals`; the
parser and :func:`main` in :mod:`~kinotamp.cli.dispatch`.
"""

from kinotamp.cli.common import ExitCode
from kinotamp.cli.dispatch import EXAMPLES as EXAMPLES
from kinotamp.cli.dispatch import build_parser as build_parser
from kinotamp.cli.dispatch import entry as entry
from kinotamp.cli.dispatch import main

# __all__ is the one the single module this package was had; build_parser, entry (the console
# script) and EXAMPLES are re-exported too (the ``as`` above).
__all__ = ["ExitCode", "main"]
