"""Every public name has a docstring with an example.

Public names: ``planarm.__all__`` and the ``__all__`` of every module of the API
reference (:data:`planarm.cli.docs.API_MODULES`). Every public function and class has
a docstring; each has an example (a ``>>>`` doctest, which ``--doctest-modules``
runs) unless it is in :data:`KNOWN_WITHOUT_EXAMPLE`, the names that had none when
this test was written. That list may only shrink: a name in it that gains an example
fails the test until it is removed from the list.
"""

from __future__ import annotations

import importlib
import inspect
import sys

from planarm.cli.docs import API_MODULES

#: public functions and classes without an example, by the module defining them
KNOWN_WITHOUT_EXAMPLE = frozenset("""
""".split())


def public_callables():
    """(name where it is defined, public name, object) for every public callable."""
    out = {}
    for modname in API_MODULES:
        mod = importlib.import_module(modname)
        for n in getattr(mod, "__all__", []):
            obj = getattr(mod, n)
            if isinstance(obj, type(sys)) or not callable(obj):
                continue
            where = getattr(obj, "__module__", "") or ""
            key = (f"{where}.{obj.__qualname__}"
                   if where.startswith("planarm") and hasattr(obj, "__qualname__")
                   else f"{modname}.{n}")
            out.setdefault(key, (f"{modname}.{n}", obj))
    return out


def test_every_public_name_has_a_docstring():
    missing = sorted(public for public, obj in public_callables().values()
                     if not (inspect.getdoc(obj) or "").strip())
    assert missing == []


def test_every_public_name_has_an_example_or_is_known_to_lack_one():
    without = {key for key, (_, obj) in public_callables().items()
               if ">>>" not in (inspect.getdoc(obj) or "")}
    new = sorted(without - KNOWN_WITHOUT_EXAMPLE)
    assert new == [], f"public names without an example (add one): {new}"
    fixed = sorted(KNOWN_WITHOUT_EXAMPLE - without)
    assert fixed == [], f"these have an example now: remove them from the list: {fixed}"


def test_the_public_modules_all_exist_and_list_only_real_names():
    for modname in API_MODULES:
        mod = importlib.import_module(modname)
        assert hasattr(mod, "__all__"), modname
        for n in mod.__all__:
            assert hasattr(mod, n), f"{modname}.__all__ names {n!r}, which it lacks"
