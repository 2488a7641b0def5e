"""The Python package has no import circle (docs/ARCHITECTURE.md, "Layers"): the graph of its
modules' relative imports, at module level and inside functions alike, is acyclic (a planted
cycle is found by the same check), and every module imports on its own in a fresh interpreter.

Usage (ctest passes both): imports_test.py BASIN_EXE SCRATCH_DIR"""

import ast
import os
import subprocess
import sys

from pysupport import check, finish, setup

exe, scratch, src = setup()
pkg = os.path.join(src, "python", "basin")


def import_graph(directory):
    g = {}
    for f in sorted(os.listdir(directory)):
        if not f.endswith(".py"):
            continue
        deps = set()
        with open(os.path.join(directory, f), encoding="utf-8") as fh:
            tree = ast.parse(fh.read())
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom) and n.level == 1:
                if n.module:
                    deps.add(n.module.split(".")[0])
                else:
                    deps.update(a.name for a in n.names)
        g[f[:-3]] = deps - {f[:-3]}
    return g


def cycles(g):
    found, state = [], {}

    def visit(u, path):
        state[u] = 1
        for v in sorted(g.get(u, ())):
            if v not in g:
                continue
            if state.get(v) == 1:
                found.append(path[path.index(v):] + [v])
            elif v not in state:
                visit(v, path + [v])
        state[u] = 2

    for u in sorted(g):
        if u not in state:
            visit(u, [u])
    return found


g = import_graph(pkg)
check(len(g) >= 10, f"the package's modules found: {sorted(g)}")
c = cycles(g)
check(not c, f"no import circle: {c}")
planted = dict(g)
planted["journal"] = set(g["journal"]) | {"results"}  # results imports journal
check(cycles(planted), "a planted circle (journal -> results -> journal) is found")

# Each module on its own, in a fresh interpreter (an import order that only works because
# another module was imported first fails here).
env = dict(os.environ, PYTHONPATH=os.path.join(src, "python"), MPLBACKEND="Agg")
for mod in sorted(g):
    if mod == "__init__":
        continue
    p = subprocess.run([sys.executable, "-c", f"import basin.{mod}"], capture_output=True,
                       text=True, env=env, cwd=scratch)
    check(p.returncode == 0, f"import basin.{mod} on its own: {p.stderr[-300:]}")

finish()
