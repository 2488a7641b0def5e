#!/usr/bin/python3
"""The walk of a study config: how far a StudyConfig travels from basin::run_study.

Starts at `basin::run_study(const StudyConfig&, const RunnerOptions&)` (engine/study/runner.cpp)
and follows the study config, depth first, through every static call site that passes it on:
an argument whose type carries the config (StudyConfig itself, or a type holding one: StudyPlan
with its .config/.base, RunContext with its plan, an optional/vector of them; by value,
reference or pointer), or the implicit/explicit object of a member function of such a type.
Each callee is expanded once; a later call of an expanded function is still a move, not
expanded again. Calls through a virtual function go to its own definition (if any) and every
override defined in the repository; calls through a function-typed parameter (RowExecutor) go
to the function(s) the expanding call site passed for it. Lambda bodies are the call sites of
the function they are written in.

  move:   one call site → one callee definition
  stay:   a move into a function defined in another file than the caller
  room:   a distinct file visited (the start's file included)
  return: the move back from a callee file to the caller's file (one per stay)
  climb:  a return from a lower layer to a higher one (layer rank from CMakeLists.txt's
          basin_layer(... DEPS ...) graph: 0 without deps, else 1 + the highest dep's rank)

Run with Debian's python (the libclang bindings, apt package python3-clang-14):
  /usr/bin/python3 scripts/config_walk.py [--max-climbs C] [--max-stays S] [--json] [--top N]
  /usr/bin/python3 scripts/config_walk.py --self-test
Exit: 0; 1 over a limit (or a failed self-test); 2 bad usage or no start function; 77 no
clang.cindex.
"""

import argparse
import glob
import json
import multiprocessing
import os
import re
import sys
from collections import Counter, defaultdict

LIBCLANG = "/usr/lib/llvm-14/lib/libclang.so.1"
ROOT_NAME = "run_study"
CONFIG_RECORD = "StudyConfig"

# ---- Layers (CMakeLists.txt) ------------------------------------------------------------------


def read_layers(src):
    """{layer: [deps]}, {analysis file stem: layer}, {source relpath: [extra flags]}."""
    text = open(os.path.join(src, "CMakeLists.txt"), encoding="utf-8").read()
    deps, analysis = {}, {}
    for m in re.finditer(r"^basin_layer\((\w+)([^)]*)\)", text, re.M):
        name, body = m.group(1), m.group(2).split()
        deps[name] = []
        section = None
        for tok in body:
            if tok in ("SOURCES", "FILES", "DEPS", "LIBS"):
                section = tok
            elif section == "DEPS":
                deps[name].append(tok)
            elif section in ("SOURCES", "FILES") and "analysis/" in tok or section == "FILES":
                stem = os.path.splitext(os.path.basename(tok))[0]
                analysis[stem] = name
    flags = {}
    for m in re.finditer(r'set_source_files_properties\(\$\{CMAKE_SOURCE_DIR\}/(\S+)\s+'
                         r'PROPERTIES\s+COMPILE_OPTIONS\s+"([^"]*)"', text):
        flags[m.group(1)] = [f for f in m.group(2).split(";") if f and not f.startswith("-W")]
    return deps, analysis, flags


def layer_ranks(deps):
    rank = {}

    def r(name, seen=()):
        if name in rank:
            return rank[name]
        if name in seen:
            raise SystemExit(f"config_walk: layer cycle through {name}")
        ds = [d for d in deps.get(name, []) if d in deps]
        rank[name] = 0 if not ds else 1 + max(r(d, seen + (name,)) for d in ds)
        return rank[name]

    for n in deps:
        r(n)
    return rank


def file_layer(rel, analysis):
    parts = rel.split("/")
    if parts[0] == "engine" and len(parts) > 2:
        return parts[1]
    if parts[0] == "analysis" and len(parts) == 2:
        return analysis.get(os.path.splitext(parts[1])[0])
    return None


def short(rel):
    return rel[len("engine/"):] if rel.startswith("engine/") else rel


# ---- Extraction (one translation unit per worker task) ----------------------------------------

_ci = None
_index = None
_src = None
_seen_funcs = set()  # per worker process: a header's functions are read from its first TU
_seen_records = set()


def _load_clang():
    import clang.cindex as ci  # noqa: PLC0415

    if not ci.Config.loaded:
        if os.path.exists(LIBCLANG):
            ci.Config.set_library_file(LIBCLANG)
    return ci


def _init_worker(src):
    global _ci, _index, _src
    _ci = _load_clang()
    _index = _ci.Index.create()
    _src = src
    from ctypes import POINTER, c_uint  # noqa: PLC0415

    lib = _ci.conf.lib
    lib.clang_getOverriddenCursors.argtypes = [_ci.Cursor, POINTER(POINTER(_ci.Cursor)),
                                               POINTER(c_uint)]
    lib.clang_getOverriddenCursors.restype = None
    lib.clang_disposeOverriddenCursors.argtypes = [POINTER(_ci.Cursor)]
    lib.clang_disposeOverriddenCursors.restype = None


def _rel(cursor):
    f = cursor.location.file
    if f is None:
        return None
    p = os.path.realpath(f.name)
    if not p.startswith(_src + os.sep):
        return None
    return os.path.relpath(p, _src)


def _overridden(c):
    from ctypes import POINTER, byref, c_uint  # noqa: PLC0415

    ptr = POINTER(_ci.Cursor)()
    n = c_uint(0)
    _ci.conf.lib.clang_getOverriddenCursors(c, byref(ptr), byref(n))
    out = [ptr[i].get_usr() for i in range(n.value)]
    if n.value:
        _ci.conf.lib.clang_disposeOverriddenCursors(ptr)
    return out


def _type_records(t, depth=0):
    """USRs of the record types a type is or holds as template arguments (refs/pointers off)."""
    K = _ci.TypeKind
    out = set()
    if depth > 4:
        return out
    t = t.get_canonical()
    while t.kind in (K.POINTER, K.LVALUEREFERENCE, K.RVALUEREFERENCE):
        t = t.get_pointee().get_canonical()
    if t.kind in (K.CONSTANTARRAY, K.INCOMPLETEARRAY):
        t = t.element_type.get_canonical()
    d = t.get_declaration()
    if d.kind != _ci.CursorKind.NO_DECL_FOUND:
        usr = d.get_usr()
        if usr:
            out.add(usr)
    n = t.get_num_template_arguments()
    for i in range(max(n, 0)):
        a = t.get_template_argument_type(i)
        if a.kind != K.INVALID:
            out |= _type_records(a, depth + 1)
    return out


def _strip(c):
    CK = _ci.CursorKind
    while c.kind == CK.UNEXPOSED_EXPR or c.kind == CK.PAREN_EXPR:
        ch = list(c.get_children())
        if len(ch) != 1:
            break
        c = ch[0]
    return c


def _qualname(c):
    CK = _ci.CursorKind
    parts = [c.spelling]
    p = c.semantic_parent
    while p is not None and p.kind != CK.TRANSLATION_UNIT:
        if p.kind in (CK.STRUCT_DECL, CK.CLASS_DECL, CK.CLASS_TEMPLATE, CK.UNION_DECL,
                      CK.CLASS_TEMPLATE_PARTIAL_SPECIALIZATION):
            parts.append(p.spelling or "(anonymous)")
        elif p.kind == CK.NAMESPACE and p.spelling not in ("basin", ""):
            parts.append(p.spelling)
        p = p.semantic_parent
    return "::".join(reversed(parts))


def _callee_usr(ref):
    CK = _ci.CursorKind
    tmpl = _ci.conf.lib.clang_getSpecializedCursorTemplate(ref)
    if tmpl is not None and tmpl.kind in FUNC_KINDS_NAMES(CK):
        ref = tmpl
    return ref.get_usr()


def FUNC_KINDS_NAMES(CK):  # noqa: N802
    return (CK.FUNCTION_DECL, CK.CXX_METHOD, CK.CONSTRUCTOR, CK.DESTRUCTOR,
            CK.CONVERSION_FUNCTION, CK.FUNCTION_TEMPLATE)


def _func_refs(c):
    """Repo functions named (not called) inside an argument expression, outside lambdas."""
    CK = _ci.CursorKind
    out = []
    stack = [c]
    while stack:
        x = stack.pop()
        if x.kind == CK.LAMBDA_EXPR:
            continue
        if x.kind == CK.DECL_REF_EXPR:
            r = x.referenced
            if r is not None and r.kind in FUNC_KINDS_NAMES(CK) and _rel(r):
                out.append(_callee_usr(r))
        stack.extend(x.get_children())
    return out


def _analyze_call(call, fn, params, this_class):
    CK = _ci.CursorKind
    ref = call.referenced
    children = [_strip(ch) for ch in call.get_children()]
    rec = {"line": call.location.line, "carrier_types": [], "callee": None, "virtual": False,
           "param": None, "arg_funcs": {}}
    types = []
    member = None
    if children and children[0].kind == CK.MEMBER_REF_EXPR:
        member = children[0]
    if member is not None:
        obj = [_strip(x) for x in member.get_children()]
        if obj:
            types.append(_type_records(obj[0].type))
        elif this_class:
            types.append({this_class})
    for a in call.get_arguments():
        types.append(_type_records(a.type))
    # Operator calls: the operands are the children after the callee.
    if ref is not None and ref.spelling.startswith("operator"):
        for ch in children:
            if ch.kind != CK.MEMBER_REF_EXPR:
                types.append(_type_records(ch.type))
    rec["carrier_types"] = sorted(set().union(*types)) if types else []
    if ref is not None and ref.kind in FUNC_KINDS_NAMES(CK) and _rel(ref) is not None:
        rec["callee"] = _callee_usr(ref)
        if ref.kind == CK.CXX_METHOD and ref.is_virtual_method():
            qualified = member is not None and any(
                t.spelling == "::" for t in member.get_tokens())
            rec["virtual"] = not qualified
        for i, a in enumerate(call.get_arguments()):
            fs = _func_refs(a)
            if fs:
                rec["arg_funcs"][i] = fs
    else:
        # A call through a function-typed parameter (std::function, pointer, reference).
        for ch in children:
            if ch.kind == CK.DECL_REF_EXPR and ch.referenced is not None and \
                    ch.referenced.kind == CK.PARM_DECL:
                key = (ch.referenced.location.line, ch.referenced.location.column)
                if key in params:
                    rec["param"] = params[key]
                    rec["param_name"] = ch.referenced.spelling
                    break
        if rec["param"] is None:
            return None
    return rec


def _function(c, out):
    CK = _ci.CursorKind
    usr = c.get_usr()
    if not usr or usr in _seen_funcs:
        return
    _seen_funcs.add(usr)
    kids = list(c.get_children())
    if c.kind in (CK.CXX_METHOD, CK.CONSTRUCTOR) and c.is_default_method():
        return
    if not any(k.kind == CK.COMPOUND_STMT for k in kids):
        return
    args = list(c.get_arguments())
    params = {(p.location.line, p.location.column): i for i, p in enumerate(args)}
    parent = c.semantic_parent
    this_class = None
    if parent is not None and parent.kind in (CK.STRUCT_DECL, CK.CLASS_DECL, CK.CLASS_TEMPLATE) \
            and c.kind in (CK.CXX_METHOD, CK.FUNCTION_TEMPLATE) and not c.is_static_method():
        this_class = parent.get_usr()
    calls = []
    stack = list(reversed(kids))
    while stack:
        x = stack.pop()
        if x.kind == CK.CALL_EXPR:
            r = _analyze_call(x, c, params, this_class)
            if r is not None:
                calls.append(r)
        stack.extend(reversed(list(x.get_children())))
    calls.sort(key=lambda r: r["line"])  # source order (stable: nested calls after outer)
    out["functions"][usr] = {
        "usr": usr, "name": _qualname(c), "display": c.displayname, "file": _rel(c),
        "line": c.location.line, "calls": calls,
        "param_types": [sorted(_type_records(p.type)) for p in args],
        "overrides": _overridden(c) if c.kind == CK.CXX_METHOD and c.is_virtual_method() else [],
    }


def _record(c, out):
    CK = _ci.CursorKind
    usr = c.get_usr()
    if usr in _seen_records:
        return
    _seen_records.add(usr)
    holds = set()
    for ch in c.get_children():
        if ch.kind in (CK.FIELD_DECL, CK.CXX_BASE_SPECIFIER):
            holds |= _type_records(ch.type)
    out["records"][usr] = {"name": _qualname(c), "file": _rel(c), "holds": sorted(holds)}


def _visit(c, out):
    CK = _ci.CursorKind
    k = c.kind
    if k in FUNC_KINDS_NAMES(CK):
        if c.is_definition():
            _function(c, out)
        elif k == CK.CXX_METHOD and c.is_virtual_method():
            usr = c.get_usr()
            out["virtuals"].setdefault(usr, _overridden(c))
        return
    if k in (CK.STRUCT_DECL, CK.CLASS_DECL, CK.CLASS_TEMPLATE) and c.is_definition():
        _record(c, out)
    if k in (CK.NAMESPACE, CK.LINKAGE_SPEC, CK.UNEXPOSED_DECL, CK.STRUCT_DECL, CK.CLASS_DECL,
             CK.CLASS_TEMPLATE):
        for ch in c.get_children():
            if _rel(ch) is not None:
                _visit(ch, out)


def parse_tu(job):
    path, args = job
    out = {"file": os.path.relpath(path, _src), "functions": {}, "records": {}, "virtuals": {},
           "errors": []}
    tu = _index.parse(path, args=args)
    for d in tu.diagnostics:
        if d.severity >= _ci.Diagnostic.Error:
            out["errors"].append(str(d))
    for c in tu.cursor.get_children():
        if _rel(c) is not None:
            _visit(c, out)
    return out


def compile_args(src):
    args = ["-x", "c++", "-std=c++20", "-I" + os.path.join(src, "engine"), "-I" + src,
            "-I" + os.path.join(src, "analysis"), '-DBASIN_VERSION="x"', "-DBASIN_HAVE_MPI=0",
            f'-DBASIN_SOURCE_DIR="{src}"', "-DFMT_SHARED"]
    for d in ("/usr/include/eigen3", "/usr/include/hdf5/serial"):
        if os.path.isdir(d):
            args += ["-isystem", d]
    return args


def sources(src, per_file):
    files = sorted(glob.glob(os.path.join(src, "engine", "**", "*.cpp"), recursive=True))
    files += sorted(glob.glob(os.path.join(src, "analysis", "*.cpp")))
    # Built only with BASIN_MPI (CMakeLists.txt); this walk is of the BASIN_HAVE_MPI=0 engine.
    files = [f for f in files if not f.endswith(os.path.join("study", "mpi_runner.cpp"))]
    base = compile_args(src)
    return [(f, base + per_file.get(os.path.relpath(f, src), [])) for f in files]


def extract(src, jobs):
    deps, analysis, per_file = read_layers(src)
    graph = {"functions": {}, "records": {}, "virtuals": {}, "errors": []}
    tasks = sources(src, per_file)
    with multiprocessing.get_context("fork").Pool(jobs, initializer=_init_worker,
                                                   initargs=(src,)) as pool:
        for r in pool.imap_unordered(parse_tu, tasks):
            for usr, f in r["functions"].items():
                graph["functions"].setdefault(usr, f)
            for usr, rec in r["records"].items():
                graph["records"].setdefault(usr, rec)
            for usr, ov in r["virtuals"].items():
                graph["virtuals"].setdefault(usr, ov)
            graph["errors"] += [f"{r['file']}: {e}" for e in r["errors"]]
    graph["layers"] = deps
    graph["analysis"] = analysis
    graph["n_sources"] = len(tasks)
    return graph


# ---- The walk (independent of clang: --self-test drives it with a synthetic graph) -----------


def carrier_records(records, seed_names):
    carriers = {u for u, r in records.items() if r["name"] in seed_names}
    changed = True
    while changed:
        changed = False
        for u, r in records.items():
            if u not in carriers and carriers.intersection(r["holds"]):
                carriers.add(u)
                changed = True
    return carriers


def override_map(functions, virtuals):
    """{virtual method usr: every override usr, transitively}."""
    direct = defaultdict(set)
    for u, f in functions.items():
        for base in f.get("overrides", []):
            direct[base].add(u)
    for u, bases in virtuals.items():
        for base in bases:
            direct[base].add(u)
    full = {}

    def close(u, seen):
        out = set()
        for d in direct.get(u, ()):
            if d not in seen:
                seen.add(d)
                out.add(d)
                out |= close(d, seen)
        return out

    for u in list(direct):
        full[u] = close(u, set())
    return full


def walk(graph, root_usr, carriers):
    functions = graph["functions"]
    ranks = layer_ranks(graph["layers"])
    analysis = graph.get("analysis", {})
    overrides = override_map(functions, graph.get("virtuals", {}))

    def layer(rel):
        return file_layer(rel, analysis)

    expanded = set()
    unresolved = []
    counts = Counter()
    root = functions[root_usr]
    rooms = {root["file"]}

    def node_of(f):
        return {"file": f["file"], "function": f["label"], "line": f["line"], "moves": []}

    def expand(usr, bindings, node):
        expanded.add(usr)
        f = functions[usr]
        for call in f["calls"]:
            if not carriers.intersection(call["carrier_types"]):
                continue
            via = None
            if call.get("param") is not None:
                targets = bindings.get(call["param"], [])
                via = "param " + call.get("param_name", str(call["param"]))
                if not targets:
                    unresolved.append(f"{f['file']}:{call['line']} {f['label']} calls through "
                                      f"{via}, bound to no function")
            else:
                c = call["callee"]
                targets = []
                if c in functions:
                    targets.append(c)
                if call.get("virtual"):
                    targets += sorted((o for o in overrides.get(c, ()) if o in functions),
                                      key=lambda u: (functions[u]["file"], functions[u]["line"]))
                    via = "virtual"
            for t in targets:
                g = functions[t]
                stay = g["file"] != f["file"]
                lc, lg = layer(f["file"]), layer(g["file"])
                climb = stay and lc in ranks and lg in ranks and ranks[lg] < ranks[lc]
                seen = t in expanded
                m = node_of(g)
                m.update({"from_file": f["file"], "from_function": f["label"],
                          "call_line": call["line"], "stay": stay, "climb": climb,
                          "seen": seen, "via": via, "from_layer": lc, "to_layer": lg})
                node["moves"].append(m)
                counts["moves"] += 1
                if stay:
                    counts["stays"] += 1
                    counts["returns"] += 1
                    rooms.add(g["file"])
                if climb:
                    counts["climbs"] += 1
                if not seen:
                    child = {}
                    for i, fs in call.get("arg_funcs", {}).items():
                        child[int(i)] = [u for u in fs if u in functions]
                    expand(t, child, m)

    tree = node_of(root)
    expand(root_usr, {}, tree)
    result = {"root": tree, "stays": counts["stays"], "rooms": len(rooms),
              "climbs": counts["climbs"], "returns": counts["returns"], "moves": counts["moves"],
              "room_files": sorted(rooms), "unresolved": unresolved,
              "layer_ranks": ranks}
    return result


def label_functions(functions):
    by_name = defaultdict(set)
    for u, f in functions.items():
        by_name[f["name"]].add(u)
    for u, f in functions.items():
        if len(by_name[f["name"]]) > 1 and f.get("display"):
            prefix = f["name"].rsplit("::", 1)[0] + "::" if "::" in f["name"] else ""
            f["label"] = prefix + f["display"]
        else:
            f["label"] = f["name"]


def find_root(graph, carriers):
    config = {u for u, r in graph["records"].items() if r["name"] == CONFIG_RECORD}
    hits = [u for u, f in graph["functions"].items()
            if f["name"] == ROOT_NAME and len(f["param_types"]) == 2
            and config.intersection(f["param_types"][0])
            and any(graph["records"].get(x, {}).get("name") == "RunnerOptions"
                    for x in f["param_types"][1])]
    return hits[0] if len(hits) == 1 else None


def print_tree(result):
    lines = []
    r = result["root"]
    lines.append(f"{short(r['file'])}:{r['function']}")

    def rec(node, depth):
        for m in node["moves"]:
            tag = "stay" if m["stay"] else "same-file"
            extra = []
            if m["via"]:
                extra.append(f"({m['via']})")
            if m["seen"]:
                extra.append("(seen)")
            if m["climb"]:
                extra.append(f"↑ climb {m['to_layer']} → {m['from_layer']}")
            lines.append(f"{'  ' * depth}{short(m['from_file'])}:{m['from_function']} → "
                         f"{short(m['file'])}:{m['function']}  [{tag}]"
                         + ("  " + " ".join(extra) if extra else ""))
            rec(m, depth + 1)

    rec(r, 1)
    return lines


def offenders(result, top):
    """Per call site: the stays and climbs of its move and everything below it."""
    rows = []

    def rec(node):
        s = c = 0
        for m in node["moves"]:
            ms, mc = rec(m)
            ms += 1 if m["stay"] else 0
            mc += 1 if m["climb"] else 0
            rows.append((ms, mc, f"{short(m['from_file'])}:{m['from_function']} → "
                                 f"{short(m['file'])}:{m['function']}"))
            s += ms
            c += mc
        return s, c

    rec(result["root"])
    rows.sort(key=lambda r: (-r[0], -r[1], r[2]))
    return rows[:top]


def summary(result):
    return (f"walk: {result['stays']} stays in {result['rooms']} rooms, {result['climbs']} climbs, "
            f"{result['returns']} returns")


# ---- Self-test: the counting rules on a planted call graph ------------------------------------


def self_test():
    layers = {"model": [], "sampling": ["model"], "perturb": ["sampling"],
              "study": ["perturb"]}
    C = "c:StudyConfig"

    def fn(usr, file, calls=(), overrides=()):
        return usr, {"usr": usr, "name": usr, "display": usr, "file": file, "line": 1,
                     "calls": list(calls), "param_types": [[C]], "overrides": list(overrides)}

    def call(callee, carrier=True, virtual=False, param=None, arg_funcs=None):
        return {"line": 1, "callee": callee, "virtual": virtual, "param": param,
                "carrier_types": [C] if carrier else ["c:Other"], "arg_funcs": arg_funcs or {}}

    funcs = dict([
        # study/a.cpp:root → same-file helper, → study/b.cpp:plan (a stay, same layer),
        # → model/c.cpp:g (a climb), → g again (seen: a move, a stay, a climb, no expansion),
        # → a call without the config (ignored), → exec(fp=kernel) through a parameter.
        fn("root", "engine/study/a.cpp", [call("helper"), call("plan"), call("g"), call("g"),
                                          call("unrelated", carrier=False),
                                          call("exec", arg_funcs={1: ["kernel"]})]),
        fn("helper", "engine/study/a.cpp", [call("PK::make", virtual=True)]),
        fn("plan", "engine/study/b.cpp", [call("g"), call("plan")]),  # g seen? no: first here
        fn("g", "engine/model/c.cpp", [call("g2")]),
        fn("g2", "engine/model/c2.hpp"),
        fn("unrelated", "engine/model/u.cpp"),
        # The virtual: no base definition, two overrides in perturb/ (two climbs back into
        # study/a.cpp), one of which calls model/c.cpp:g (seen).
        fn("K1::make", "engine/perturb/k1.cpp", [call("g")], overrides=["PK::make"]),
        fn("K2::make", "engine/perturb/k2.cpp", overrides=["PK::make"]),
        fn("exec", "engine/study/a.cpp", [call(None, param=1)]),
        fn("kernel", "engine/sampling/kern.cpp", [call("g")]),
    ])
    graph = {"functions": funcs, "records": {C: {"name": CONFIG_RECORD, "holds": []}},
             "virtuals": {"PK::make": []}, "layers": layers, "analysis": {}}
    label_functions(funcs)
    res = walk(graph, "root", carrier_records(graph["records"], {CONFIG_RECORD}))
    # Moves, depth first (8 climbs; rooms: a, k1, c, c2, k2, b, kern; u.cpp is never entered):
    #  root→helper (same-file); helper→K1::make (stay, climb perturb→study);
    #    K1::make→g (stay, climb model→perturb); g→g2 (stay, model→model: no climb);
    #  helper→K2::make (stay, climb); root→plan (stay, study→study: no climb);
    #    plan→g (seen; stay, climb model→study); plan→plan (same-file, seen);
    #  root→g (seen; stay, climb) ×2; root→exec (same-file); exec→kernel (stay, climb
    #  sampling→study); kernel→g (seen; stay, climb model→sampling).
    want = {"moves": 13, "stays": 10, "climbs": 8, "returns": 10, "rooms": 7}
    got = {k: res[k] for k in want}
    lines = print_tree(res)
    print("\n".join(lines))
    print(summary(res))
    ok = got == want and not res["unresolved"]
    # The limits: over by one fails, at the count passes.
    ok = ok and check_limits(res, want["climbs"], want["stays"]) == []
    ok = ok and len(check_limits(res, want["climbs"] - 1, want["stays"] - 1)) == 2
    print(f"self-test: {'ok' if ok else 'FAILED'}: got {got}, want {want}")
    return 0 if ok else 1


def check_limits(res, max_climbs, max_stays):
    over = []
    if max_climbs is not None and res["climbs"] > max_climbs:
        over.append(f"config_walk: {res['climbs']} climbs exceed --max-climbs {max_climbs}")
    if max_stays is not None and res["stays"] > max_stays:
        over.append(f"config_walk: {res['stays']} stays exceed --max-stays {max_stays}")
    return over


# ---- Main -------------------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    here = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
    ap.add_argument("--source-dir", default=os.environ.get("BASIN_SOURCE_DIR", here),
                    help="the repository (default: $BASIN_SOURCE_DIR, else this script's)")
    ap.add_argument("--max-climbs", type=int)
    ap.add_argument("--max-stays", type=int)
    ap.add_argument("--json", action="store_true", help="the tree and the counts as JSON")
    ap.add_argument("--top", type=int, default=0, metavar="N",
                    help="also list the N call sites whose subtrees hold the most stays")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--self-test", action="store_true",
                    help="check the counting rules on a planted call graph (no clang needed)")
    a = ap.parse_args()

    if a.self_test:
        return self_test()
    try:
        _load_clang().Index.create()
    except Exception as e:  # noqa: BLE001 (ImportError, LibclangError, OSError)
        print(f"config_walk: cannot use clang.cindex ({e}); install python3-clang-14 and run "
              "with /usr/bin/python3", file=sys.stderr)
        return 77

    src = os.path.realpath(a.source_dir)
    graph = extract(src, a.jobs)
    for e in graph["errors"][:20]:
        print(f"config_walk: warning: {e}", file=sys.stderr)
    if len(graph["errors"]) > 20:
        print(f"config_walk: warning: {len(graph['errors']) - 20} more errors", file=sys.stderr)
    label_functions(graph["functions"])
    carriers = carrier_records(graph["records"], {CONFIG_RECORD})
    root = find_root(graph, carriers)
    if root is None:
        print(f"config_walk: no unique definition of {ROOT_NAME}(const {CONFIG_RECORD}&, "
              f"const RunnerOptions&) under {src}", file=sys.stderr)
        return 2
    res = walk(graph, root, carriers)
    res["carriers"] = sorted(graph["records"][u]["name"] for u in carriers)
    res["parse_errors"] = len(graph["errors"])
    res["sources"] = graph["n_sources"]
    over = check_limits(res, a.max_climbs, a.max_stays)
    if a.json:
        res["summary"] = summary(res)
        res["over_limits"] = over
        if a.top:
            res["top"] = [{"stays": s, "climbs": c, "move": m} for s, c, m in offenders(res, a.top)]
        json.dump(res, sys.stdout, indent=1, ensure_ascii=False)
        print()
    else:
        print("\n".join(print_tree(res)))
        for u in res["unresolved"]:
            print(f"unresolved: {u}")
        if a.top:
            print(f"top {a.top} call sites by stays (and climbs) in their subtrees:")
            for s, c, m in offenders(res, a.top):
                print(f"  {s:3d} stays {c:3d} climbs  {m}")
        print(f"carriers: {', '.join(res['carriers'])}")
        print(summary(res))
    for o in over:
        print(o, file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
