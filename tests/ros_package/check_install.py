"""The install tree of the ament package and its launch files, checked without a ROS
installation.

Usage: check_install.py REPO INSTALL_BASE

- The tree is what `ros2 run` and `ros2 launch` look for: `lib/ins_health/ins_health`
  (and the command-line tool `ins-health`) executable; `share/ins_health/package.xml`,
  `config/` and `launch/` equal to this checkout's; the package in the ament index; the
  environment hooks colcon writes (`share/ins_health/package.sh`).

- Every XML launch file parses; every `$(var X)` it uses is an argument it declares
  (or a `<let>`); every `$(find-pkg-share P)/path` and `<include file>` of this package
  is a file of the install tree; every `<node pkg exec>` of this package is an
  executable of the install tree, and every other package it names is an exec_depend
  of package.xml.
- Every Python launch file compiles; the arguments it declares (name, default,
  description, in order) and the nodes it starts (package, executable, name) are its
  XML twin's.
Exit status 0 when every check passed.
"""

from __future__ import annotations

import ast
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))
from harness import check, result  # noqa: E402

PKG = "ins_health"


def exec_depends(package_xml: Path) -> set[str]:
    return {e.text.strip() for e in ET.parse(package_xml).getroot().iter("exec_depend") if e.text}


SUBST = re.compile(r"\$\((find-pkg-share|var) ([A-Za-z0-9_]+)\)")


def share_path(value: str, install: Path) -> Path | None:
    """`$(find-pkg-share ins_health)/x/y` as a path of the install tree."""
    m = re.fullmatch(r"\$\(find-pkg-share " + PKG + r"\)/(.+)", value)
    return install / PKG / "share" / PKG / m.group(1) if m else None


def xml_launch(path: Path, install: Path, deps: set[str], seen=None) -> dict:
    """Arguments (name, default, description) and nodes (pkg, exec, name) of an XML
    launch file, its includes' nodes with them; checks as the module says."""
    root = ET.parse(path).getroot()
    check(root.tag == "launch", f"{path.name}: a <launch> document")
    args = [(a.get("name"), a.get("default"), a.get("description")) for a in root.iter("arg")]
    names = {a[0] for a in args} | {e.get("name") for e in root.iter("let")}
    nodes = []
    for el in root.iter():
        for key, value in el.attrib.items():
            for kind, what in SUBST.findall(value):
                if kind == "var":
                    check(what in names, f"{path.name}: <{el.tag} {key}> uses $(var {what}), declared")
                elif what != PKG:
                    check(what in deps, f"{path.name}: package {what} is an exec_depend")
            target = share_path(value, install)
            if target is not None:
                check(target.is_file(), f"{path.name}: {value} is in the install tree")
        if el.tag == "node":
            pkg, exe = el.get("pkg"), el.get("exec")
            nodes.append((pkg, exe, el.get("name")))
            if pkg == PKG:
                binary = install / PKG / "lib" / PKG / exe
                check(binary.is_file() and os.access(binary, os.X_OK), f"{path.name}: executable {pkg}/{exe} installed")
            else:
                check(pkg in deps, f"{path.name}: node package {pkg} is an exec_depend")
        if el.tag == "include":
            target = share_path(el.get("file", ""), install)
            if target is not None and target.is_file():
                nodes += xml_launch(target, install, deps)["nodes"]
    return {"args": args, "nodes": nodes}


def py_value(node: ast.AST, env: dict) -> str | None:
    """A default value of a Python launch file as the XML writes it."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.Name) and node.id in env:
        return py_value(env[node.id], env)
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "FindPackageShare":
        return f"$(find-pkg-share {node.args[0].value})"
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "PathJoinSubstitution":
        parts = [py_value(p, env) for p in node.args[0].elts]
        return None if None in parts else "/".join(parts)
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "LaunchConfiguration":
        return f"$(var {node.args[0].value})"
    return None


def py_launch(path: Path, twins: dict[str, Path]) -> dict:
    """Arguments and nodes a Python launch file declares (read as Python source: the
    launch packages are not here). `*single.arguments()` and `single.node()` are those of
    ins_health.launch.py, which the aggregated file loads."""
    tree = ast.parse(path.read_text(), str(path))
    funcs = {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}
    env = {}
    for f in funcs.values():
        for st in ast.walk(f):
            if isinstance(st, ast.Assign) and len(st.targets) == 1 and isinstance(st.targets[0], ast.Name):
                env[st.targets[0].id] = st.value
    args, nodes = [], []

    def collect(expr):
        # In source order (ast.walk is breadth first).
        calls = sorted((n for n in ast.walk(expr) if isinstance(n, ast.Call)), key=lambda n: (n.lineno, n.col_offset))
        for call in calls:
            fn = call.func
            if isinstance(fn, ast.Attribute) and isinstance(fn.value, ast.Name) and fn.value.id == "single":
                other = py_launch(twins["single"], twins)
                if fn.attr == "arguments":
                    args.extend(other["args"])
                elif fn.attr == "node":
                    nodes.extend(other["nodes"])
            elif getattr(fn, "id", None) in funcs and fn.id != "generate_launch_description":
                collect(funcs[fn.id])
            elif getattr(fn, "id", None) == "DeclareLaunchArgument":
                kw = {k.arg: k.value for k in call.keywords}
                args.append((call.args[0].value, py_value(kw.get("default_value"), env) if "default_value" in kw else None,
                             py_value(kw["description"], env) if "description" in kw else None))
            elif getattr(fn, "id", None) == "Node":
                kw = {k.arg: k.value for k in call.keywords}
                nodes.append((py_value(kw["package"], env), py_value(kw["executable"], env), py_value(kw["name"], env)))

    gen = funcs.get("generate_launch_description")
    check(gen is not None, f"{path.name}: defines generate_launch_description")
    if gen is not None:
        collect(gen)
    return {"args": args, "nodes": nodes}


def check_tree(repo: Path, install: Path) -> None:
    prefix = install / PKG
    for exe in ("ins_health", "ins-health"):
        p = prefix / "lib" / PKG / exe
        check(p.is_file() and os.access(p, os.X_OK), f"lib/{PKG}/{exe} executable")
    share = prefix / "share" / PKG
    check((share / "package.xml").read_bytes() == (repo / "package.xml").read_bytes(), "share/ins_health/package.xml")
    for d in ("config", "launch"):
        files = sorted(p.relative_to(repo) for p in (repo / d).rglob("*") if p.is_file())
        differ = [str(f) for f in files if not (share / f).is_file() or (share / f).read_bytes() != (repo / f).read_bytes()]
        check(bool(files) and not differ, f"share/ins_health/{d}/: {len(files)} files as in the checkout (differ: {differ[:3]})")
    check((prefix / "share" / "ament_index" / "resource_index" / "packages" / PKG).is_file(), "in the ament index (packages)")
    check((share / "package.sh").is_file() and (install / "setup.sh").is_file(), "colcon's environment hooks")


def main() -> int:
    repo, install = Path(sys.argv[1]).resolve(), Path(sys.argv[2]).resolve()
    check_tree(repo, install)
    deps = exec_depends(repo / "package.xml")
    launch = repo / "launch"
    xmls = sorted(launch.glob("*.launch.xml"))
    check(len(xmls) >= 2, f"launch/: {len(xmls)} XML launch files")
    for x in xmls:
        installed = install / PKG / "share" / PKG / "launch" / x.name
        check(installed.is_file() and installed.read_bytes() == x.read_bytes(), f"{x.name} installed as it is")
        want = xml_launch(installed, install, deps)
        required = {"params_file", "namespace", "node_name", "use_sim_time", "log_level"}
        check(required <= {a[0] for a in want["args"]}, f"{x.name}: declares {sorted(required)}")
        py = x.with_name(x.name.replace(".launch.xml", ".launch.py"))
        check(py.is_file(), f"{x.name}: its Python twin {py.name}")
        if not py.is_file():
            continue
        try:
            compile(py.read_text(), str(py), "exec")
            check(True, f"{py.name} compiles")
        except SyntaxError as e:
            check(False, f"{py.name} compiles: {e}")
            continue
        got = py_launch(py, {"single": launch / "ins_health.launch.py"})
        check(got["args"] == want["args"], f"{py.name}: arguments equal the XML's {[a[0] for a in want['args']]}"
              + ("" if got["args"] == want["args"] else f"\n  py  {got['args']}\n  xml {want['args']}"))
        # The XML's node names are $(var node_name); the Python's LaunchConfiguration.
        same = sorted(got["nodes"]) == sorted(want["nodes"])
        check(same, f"{py.name}: nodes equal the XML's {want['nodes']}" + ("" if same else f"\n  py  {got['nodes']}"))
        for a in want["args"]:
            check(bool(a[2]), f"{x.name}: argument {a[0]} has a description")
    return result()


if __name__ == "__main__":
    sys.exit(main())
