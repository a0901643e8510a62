"""Every public name of the ``frametree`` package has a docstring (what ``help()`` shows), and
the type stubs (``frametree/_native.pyi``, what editors show) carry the same text.

The native module's docstrings are the pyo3 ``///`` comments of ``python/src``; a stub's
docstring is compared with the runtime one after ``inspect.cleandoc``.
"""

from __future__ import annotations

import ast
import inspect
import pathlib

import pytest

import frametree
import frametree._native as native

STUBS = pathlib.Path(__file__).resolve().parents[1] / "frametree" / "_native.pyi"


def _own_classes(cls: type) -> list[type]:
    """The class and its bases defined by frametree (not ``object``, ``Exception``...)."""
    return [k for k in cls.__mro__ if k.__module__.startswith("frametree")]


def _members(cls: type):
    """The public methods and properties of a class, its frametree bases' included."""
    seen = set()
    for klass in _own_classes(cls):
        for name, value in vars(klass).items():
            if name.startswith("_") or name in seen:
                continue
            seen.add(name)
            # Data attributes (an exception's ``limit = None``) are described by the class.
            if callable(value) or inspect.isdatadescriptor(value) or isinstance(value, staticmethod):
                yield name, getattr(cls, name)


def public_names():
    """``(dotted name, object)`` for every public name: the package's exports (``LookupError``
    too, which ``__all__`` leaves out) and their public methods and properties."""
    names = sorted(set(frametree.__all__) | {"LookupError"})
    for name in names:
        obj = getattr(frametree, name)
        yield name, obj
        if inspect.isclass(obj):
            for member, value in _members(obj):
                yield f"{name}.{member}", value


PUBLIC = list(public_names())


def test_the_walk_sees_the_package():
    names = {name for name, _ in PUBLIC}
    # A walk that found nothing would pass the docstring test without testing anything.
    assert {"Buffer", "Buffer.lookup", "Velocity.vx", "MessageFilter.poll", "Se2.identity"} <= names
    assert len(names) > 100


@pytest.mark.parametrize("name,obj", PUBLIC, ids=[name for name, _ in PUBLIC])
def test_every_public_name_has_a_docstring(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and doc.strip(), f"frametree.{name} has no docstring"


def _stub_docstrings():
    """``(dotted name, docstring or None)`` for every public class, function, method and
    property of the stubs."""
    tree = ast.parse(STUBS.read_text())

    def walk(nodes, prefix):
        for node in nodes:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.name.startswith("_"):
                    continue
                yield prefix + node.name, ast.get_docstring(node)
                if isinstance(node, ast.ClassDef):
                    yield from walk(node.body, f"{prefix}{node.name}.")

    return list(walk(tree.body, ""))


STUB_DOCS = _stub_docstrings()


def test_the_stubs_are_read():
    assert {"Buffer", "Buffer.lookup", "secs"} <= {name for name, _ in STUB_DOCS}


@pytest.mark.parametrize("name,stub_doc", STUB_DOCS, ids=[name for name, _ in STUB_DOCS])
def test_the_stubs_say_what_help_says(name, stub_doc):
    obj = native
    for part in name.split("."):
        obj = getattr(obj, part)
    runtime = inspect.getdoc(obj)
    assert stub_doc is not None, f"the stub of {name} has no docstring; help() says:\n{runtime}"
    assert stub_doc == runtime, f"the stub of {name} says:\n{stub_doc}\nhelp() says:\n{runtime}"
