"""A domain's binding, read from its ``binding.toml``: which PDDL objects are scene objects,
regions, tables, containers or fixtures; which predicates are geometric and by which test; which
motion primitive each action schema becomes. The schema is documented in ``docs/domains.md``.

Every error names the file and the field and what would be valid (:class:`DomainError`, exit 3).
A :class:`Binding` is plain data (it pickles into worker processes); the Python functions it names
(``"module:function"``) are imported when first used.

The modules: the binding as values (:mod:`~kinotamp.domains.binding.values`: :class:`Binding`,
:class:`PredicateBinding`, :class:`ActionBinding`), reading ``binding.toml``
(:mod:`~kinotamp.domains.binding.reading`: :func:`read_binding`), the geometric tests
(:mod:`~kinotamp.domains.binding.geometric`: :data:`TESTS`), the motion primitive of an action
(:mod:`~kinotamp.domains.binding.primitives`) and the Python functions a binding names
(:mod:`~kinotamp.domains.binding.functions`: :func:`resolve`).
"""

from kinotamp.domains.binding.functions import resolve
from kinotamp.domains.binding.geometric import TEST_OPTIONS as TEST_OPTIONS
from kinotamp.domains.binding.geometric import TESTS
from kinotamp.domains.binding.reading import ACTION_KEYS as ACTION_KEYS
from kinotamp.domains.binding.reading import DOMAIN_KEYS as DOMAIN_KEYS
from kinotamp.domains.binding.reading import HOOKS as HOOKS
from kinotamp.domains.binding.reading import read_binding
from kinotamp.domains.binding.values import (
    BINDING_FILE,
    GRASPS,
    PRIMITIVES,
    ActionBinding,
    Binding,
    PredicateBinding,
)
from kinotamp.domains.binding.values import KINDS as KINDS
from kinotamp.domains.binding.values import PACKS as PACKS

# __all__ is the one the single module this package was had; the other constants it defined are
# re-exported too (the ``as`` above).
__all__ = [
    "TESTS",
    "PRIMITIVES",
    "GRASPS",
    "PredicateBinding",
    "ActionBinding",
    "Binding",
    "read_binding",
    "resolve",
    "BINDING_FILE",
]
