"""Type stubs and docstrings of the skyreg package (docs/python.md, "Types and docstrings").

The stubs (python/skyreg/*.pyi, first made by mypy's stubgen, kept by hand) are checked
against the modules as they are at run time, so they cannot drift: every public name of each
module is in its stub and every name of a stub is in its module; every function's and method's
parameter names are those of the stub (the code object's for Python, the signature pybind11
writes into the docstring for the extension); each class has the same public members. py.typed
marks the package as typed (PEP 561). Every public name (skyreg.__all__, skyreg.sky.__all__,
skyreg.batch.__all__, and the methods and properties of those classes) has a numpydoc
docstring: a summary, a "Parameters" section when it takes any, a "Returns" section for
functions and methods.
"""

import ast
import inspect
import os
import re
import types

import pytest

import skyreg

PACKAGE = os.path.dirname(skyreg.__file__)
MODULES = ["skyreg", "skyreg._skyreg", "skyreg._results", "skyreg.batch", "skyreg.catalog",
           "skyreg.detection", "skyreg.night", "skyreg.sky", "skyreg.solving"]


def module(name):
    return __import__(name, fromlist=["_"])


def stub_path(name):
    leaf = "__init__" if name == "skyreg" else name.split(".")[-1]
    return os.path.join(PACKAGE, leaf + ".pyi")


def stub_tree(name):
    with open(stub_path(name), encoding="utf-8") as f:
        return ast.parse(f.read())


def body_names(body):
    """{name: node} of what a module or class body in a stub defines or re-exports."""
    names = {}
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    names[t.id] = node
        elif isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if alias.asname is not None and alias.asname == alias.name:  # a re-export
                    names[alias.name] = node
    return {n: v for n, v in names.items() if not n.startswith("_")}


def runtime_names(mod):
    if hasattr(mod, "__all__"):  # the module says what it exports (stubgen honours it)
        return set(mod.__all__)
    out = set()
    for n in dir(mod):
        if n.startswith("_"):
            continue
        v = getattr(mod, n)
        if isinstance(v, types.ModuleType) and not v.__name__.startswith("skyreg."):
            continue  # os, json, numpy as np: imports, not the module's names
        out.add(n)
    return out


def stub_params(node):
    a = node.args
    names = [x.arg for x in a.posonlyargs + a.args]
    if a.vararg:
        names.append("*" + a.vararg.arg)
    names += [x.arg for x in a.kwonlyargs]
    if a.kwarg:
        names.append("**" + a.kwarg.arg)
    return names


def split_top_level(text):
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    if cur.strip():
        parts.append(cur)
    return [p.strip() for p in parts]


def runtime_params(func):
    """Parameter names as the stub spells them, or None when they cannot be read."""
    code = getattr(func, "__code__", None)
    if code is not None:  # a Python function: the code object (not a __signature__ made up)
        n = code.co_argcount + code.co_kwonlyargcount
        names = list(code.co_varnames[:code.co_argcount])
        i = n
        if code.co_flags & inspect.CO_VARARGS:
            names.append("*" + code.co_varnames[i])
            i += 1
        names += list(code.co_varnames[code.co_argcount:n])
        if code.co_flags & inspect.CO_VARKEYWORDS:
            names.append("**" + code.co_varnames[i])
        return names
    doc = (getattr(func, "__doc__", None) or "").lstrip()
    m = re.match(r"[A-Za-z_][A-Za-z_0-9]*\((.*?)\)( -> .*)?$", doc.splitlines()[0] if doc else "")
    if not m:
        return None  # overloaded or no pybind11 signature
    names = []
    for p in split_top_level(m.group(1)):
        names.append(re.match(r"(\*{0,2}[A-Za-z_][A-Za-z_0-9]*)", p).group(1))
    return names


def test_py_typed_and_a_stub_per_module():
    assert os.path.isfile(os.path.join(PACKAGE, "py.typed"))
    for name in MODULES:
        assert os.path.isfile(stub_path(name)), name


@pytest.mark.parametrize("name", MODULES)
def test_stub_names_and_signatures_match_the_module(name):
    mod = module(name)
    stub = body_names(stub_tree(name).body)
    assert set(stub) == runtime_names(mod), (
        f"{name}: only in the stub {sorted(set(stub) - runtime_names(mod))}, "
        f"only in the module {sorted(runtime_names(mod) - set(stub))}")
    checked = 0
    for n, node in stub.items():
        value = getattr(mod, n)
        if isinstance(node, ast.FunctionDef):
            want = runtime_params(value)
            if want is not None:
                assert stub_params(node) == want, f"{name}.{n}: stub {stub_params(node)}, module {want}"
                checked += 1
        elif isinstance(node, ast.ClassDef):
            members = body_names(node.body)
            own = {m for m in vars(value) if not m.startswith("_")}
            assert set(members) == own, (
                f"{name}.{n}: only in the stub {sorted(set(members) - own)}, "
                f"only in the class {sorted(own - set(members))}")
            for m, member in members.items():
                if isinstance(member, ast.FunctionDef) and not any(
                        isinstance(d, ast.Name) and d.id == "property" for d in member.decorator_list):
                    raw = vars(value)[m]
                    func = raw.__func__ if isinstance(raw, (staticmethod, classmethod)) else raw
                    want = runtime_params(func)
                    if want is not None:
                        got = stub_params(member)
                        if isinstance(raw, staticmethod) or not want or want[0] != "self":
                            got = [p for p in got if p != "self"]
                        assert got == want, f"{name}.{n}.{m}: stub {got}, module {want}"
                        checked += 1
    assert checked > 0 or name == "skyreg"


def public_objects():
    out = []
    for mod, names in ((skyreg, skyreg.__all__), (skyreg.sky, skyreg.sky.__all__),
                       (skyreg.batch, skyreg.batch.__all__)):
        for n in names:
            value = getattr(mod, n)
            if isinstance(value, (types.ModuleType, int)):
                continue  # sky, batch (listed themselves); the FLAG_* ints (documented in detect)
            out.append((f"{mod.__name__}.{n}", value))
            if inspect.isclass(value):
                for m, raw in vars(value).items():
                    if not m.startswith("_"):
                        out.append((f"{mod.__name__}.{n}.{m}", raw))
    return out


def has_section(doc, title):
    return re.search(r"^\s*" + title + r"\s*\n\s*-{3,}\s*$", doc, re.MULTILINE) is not None


def test_every_public_name_has_a_numpydoc_docstring():
    missing = []
    for qualname, raw in public_objects():
        value = raw.__func__ if isinstance(raw, (staticmethod, classmethod)) else raw
        doc = inspect.cleandoc(getattr(value, "__doc__", None) or "")
        if isinstance(value, property) or type(value).__name__ in ("property", "getset_descriptor"):
            if not doc:
                missing.append(qualname + ": no docstring")
            continue
        if not doc:
            missing.append(qualname + ": no docstring")
            continue
        if inspect.isclass(value):
            init = vars(value).get("__init__")
            if inspect.isfunction(init) and len(runtime_params(init)) > 1 and not has_section(doc, "Parameters"):
                missing.append(qualname + ": no Parameters section")
            continue
        if not callable(value):
            continue
        params = [p for p in (runtime_params(value) or []) if p not in ("self", "cls")]
        if params and not has_section(doc, "Parameters"):
            missing.append(qualname + ": no Parameters section")
        if not has_section(doc, "Returns"):
            missing.append(qualname + ": no Returns section")
    assert not missing, "\n".join(missing)


def test_the_checks_can_fail():
    # A stub that lost a parameter, a docstring without its sections.
    node = ast.parse("def solve(image, hints=None): ...").body[0]
    assert stub_params(node) != runtime_params(skyreg.solving.solve)
    assert not has_section("Solves one image.\n\nimage : the image", "Parameters")
    assert has_section(inspect.cleandoc(skyreg.solve.__doc__), "Parameters")
