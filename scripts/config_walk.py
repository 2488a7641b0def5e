#!/usr/bin/python3
"""The walk of a study config: how far a StudyConfig travels from basin::run_study.

Starts at `basin::run_study(const StudyConfig&, const RunnerOptions&)` (engine/study/runner.cpp)
and follows the study config, depth first, through every static call site that passes it on:
an argument whose type carries the config (StudyConfig itself, or a type holding one: StudyPlan
with its .config/.base, RunContext with its plan, an optional/vector of them; by value,
reference or pointer), or the implicit/explicit object of a member function of such a type.
Each callee is expanded once; a later call of an expanded function is still a move, not
expanded again. Where a call goes:
  - a named function or method: its definition in the repository (implicit and defaulted
    members, and functions outside the repository, are no moves);
  - a virtual method: its own definition (if any) and every override in the repository;
  - through a function-typed parameter (RowExecutor): the function(s) the call site that
    expanded the caller passed for it;
  - through a std::function data member (KeyDecl::write): every lambda or function the
    repository stores into that member (`x.member = ...`), each a function of its own;
  - through any other variable: unresolved (listed, not counted).
Lambda bodies are otherwise call sites of the function they are written in. Calls are taken
in evaluation order (a call's operands before it).

  move:   one call site → one callee definition
  stay:   a move into a function defined in another file than the caller; the targets of one
          dispatch (virtual call, std::function member) in one file are one stay
  room:   a distinct file visited (the start's file included)
  return: the move back from a callee file to the caller's file (one per stay)
  climb:  a return from a lower layer to a higher one (layer rank from CMakeLists.txt's
          basin_layer(... DEPS ...) graph: 0 without deps, else 1 + the highest dep's rank)

Sources: engine/**/*.cpp and analysis/*.cpp (not study/mpi_runner.cpp: BASIN_HAVE_MPI=0),
parsed with libclang two at a time, only those the walk can need (see extract(); --all-sources
parses every one, the same walk, slower). Nothing is cached.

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


_rel_memo = {}


def _rel(cursor):
    """The repository-relative path of the file a cursor is in, or None outside the repository
    (system and library headers: their cursors are never looked into)."""
    f = cursor.location.file
    if f is None:
        return None
    name = f.name
    if name not in _rel_memo:
        p = os.path.realpath(name)
        _rel_memo[name] = os.path.relpath(p, _src) if p.startswith(_src + os.sep) else None
    return _rel_memo[name]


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
    if tmpl is not None and tmpl.kind in _func_kinds(CK):
        ref = tmpl
    return ref.get_usr()


def _func_kinds(CK):
    return (CK.FUNCTION_DECL, CK.CXX_METHOD, CK.CONSTRUCTOR, CK.DESTRUCTOR,
            CK.CONVERSION_FUNCTION, CK.FUNCTION_TEMPLATE)


def _func_refs(c):
    """Repo functions named, not called, inside an expression (outside lambdas): what it
    passes or stores as a function. [(usr, spelling)]"""
    CK = _ci.CursorKind
    out = []
    stack = [c]
    while stack:
        x = stack.pop()
        if x.kind == CK.LAMBDA_EXPR:
            continue
        kids = list(x.get_children())
        if x.kind == CK.CALL_EXPR and kids and x.referenced is not None:
            head = _strip(kids[0])
            if head.kind == CK.DECL_REF_EXPR and head.referenced == x.referenced:
                kids = kids[1:]  # the function called, not passed
        if x.kind == CK.DECL_REF_EXPR:
            r = x.referenced
            if r is not None and r.kind in _func_kinds(CK) and _rel(r):
                out.append((_callee_usr(r), r.spelling))
        stack.extend(kids)
    return out


def _lambdas(c):
    """The lambdas of an expression (not those nested in another lambda's body)."""
    CK = _ci.CursorKind
    out, stack = [], [c]
    while stack:
        x = stack.pop()
        if x.kind == CK.LAMBDA_EXPR:
            out.append(x)
            continue
        stack.extend(x.get_children())
    return out


def _lambda_id(x):
    return f"lambda:{_rel(x)}:{x.location.line}:{x.location.column}"


def _repo_field(x):
    """The USR and name of the repository data member an expression names, or None."""
    CK = _ci.CursorKind
    x = _strip(x)
    if x.kind != CK.MEMBER_REF_EXPR:
        return None
    r = x.referenced
    if r is None or r.kind != CK.FIELD_DECL or _rel(r) is None:
        return None
    return r.get_usr(), _qualname(r)


def _store(lhs, rhs, ctx):
    """`obj.field = rhs` with a repository field: the lambdas and functions rhs puts there."""
    f = _repo_field(lhs)
    if f is None:
        return
    targets = [u for u, _ in _func_refs(rhs)]
    for lam in _lambdas(rhs):
        targets.append(_lambda_id(lam))
        _lambda(lam, ctx)
    if targets:
        ctx["out"]["stores"].setdefault(f[0], {"name": f[1], "targets": []})
        ctx["out"]["stores"][f[0]]["targets"] += targets


def _assignment(x, ctx):
    """x is `a = b` (a built-in or a dependent assignment, or an operator= call)."""
    CK = _ci.CursorKind
    ch = list(x.get_children())
    if x.kind == CK.CALL_EXPR:
        if x.spelling != "operator=" or len(ch) < 2:
            return
        _store(ch[0], ch[-1], ctx)
        return
    if len(ch) != 2 or _repo_field(ch[0]) is None:
        return
    n = len(list(ch[0].get_tokens()))
    toks = list(x.get_tokens())
    if len(toks) > n and toks[n].spelling == "=":
        _store(ch[0], ch[1], ctx)


def _analyze_call(call, params, this_class):
    CK = _ci.CursorKind
    ref = call.referenced
    children = [_strip(ch) for ch in call.get_children()]
    rec = {"line": call.location.line, "col": call.location.column, "carrier_types": [],
           "callee": None, "virtual": False, "param": None, "field": None, "indirect": None,
           "arg_funcs": {}}
    is_repo_callee = ref is not None and ref.kind in _func_kinds(CK) and _rel(ref) is not None
    if is_repo_callee and ref.kind in (CK.CONSTRUCTOR, CK.CXX_METHOD) and ref.is_default_method():
        return None  # an implicit or defaulted member (a copy, a move): no code of the repository
    types = []
    member = None
    if is_repo_callee and ref.kind in (CK.CXX_METHOD, CK.CONVERSION_FUNCTION, CK.FUNCTION_TEMPLATE) \
            and children and children[0].kind == CK.MEMBER_REF_EXPR \
            and children[0].referenced is not None \
            and children[0].referenced.kind in _func_kinds(CK):
        member = children[0]
        obj = [_strip(x) for x in member.get_children()]
        if obj:
            types.append(_type_records(obj[0].type))
        elif this_class and not ref.is_static_method():
            types.append({this_class})  # implicit this
    for a in call.get_arguments():
        types.append(_type_records(a.type))
    # Operator calls: the operands are the children (a member operator's object among them).
    if ref is not None and ref.spelling.startswith("operator"):
        for ch in children:
            types.append(_type_records(ch.type))
    rec["carrier_types"] = sorted(set().union(*types)) if types else []
    if is_repo_callee:
        rec["callee"] = _callee_usr(ref)
        rec["callee_name"] = ref.spelling
        if ref.kind == CK.CXX_METHOD:
            rec["callee_class"] = ref.semantic_parent.spelling
        if ref.kind == CK.CXX_METHOD and ref.is_virtual_method():
            qualified = member is not None and any(
                t.spelling == "::" for t in member.get_tokens())
            rec["virtual"] = not qualified
        for i, a in enumerate(call.get_arguments()):
            fs = _func_refs(a)
            if fs:
                rec["arg_funcs"][i] = [u for u, _ in fs]
                rec.setdefault("arg_func_names", {}).update(dict(fs))
        return rec
    # Not a repository function: a call through a function object (std::function, a pointer,
    # a lambda or a template parameter), or an outside function (dropped).
    if ref is not None and ref.kind in _func_kinds(CK) and ref.spelling != "operator()":
        return None
    if not children:
        return None
    head = children[0]
    f = _repo_field(head)
    if f is not None:
        rec["field"], rec["indirect"] = f
        rec["field_name"] = head.referenced.spelling
        return rec
    if head.kind == CK.DECL_REF_EXPR and head.referenced is not None and \
            head.referenced.kind in (CK.PARM_DECL, CK.VAR_DECL):
        r = head.referenced
        key = (r.location.line, r.location.column)
        if r.kind == CK.PARM_DECL and key in params:
            rec["param"] = params[key]
        rec["indirect"] = r.spelling
        return rec
    return None


def _calls(kids, params, this_class, ctx):
    """The call sites under kids, in evaluation order (a call after its operands)."""
    CK = _ci.CursorKind
    calls = []

    def visit(x):
        for ch in x.get_children():
            visit(ch)
        if x.kind == CK.CALL_EXPR:
            r = _analyze_call(x, params, this_class)
            if r is not None:
                calls.append(r)
            _assignment(x, ctx)
        elif x.kind in (CK.BINARY_OPERATOR, CK.UNEXPOSED_EXPR):
            _assignment(x, ctx)

    for k in kids:
        visit(k)
    return calls


def _lambda(lam, ctx):
    """A lambda stored into a repository field: a function of its own (its body's calls)."""
    CK = _ci.CursorKind
    lid = _lambda_id(lam)
    if lid in _seen_funcs:
        return
    _seen_funcs.add(lid)
    kids = list(lam.get_children())
    args = [k for k in kids if k.kind == CK.PARM_DECL]
    params = {(p.location.line, p.location.column): i for i, p in enumerate(args)}
    body = [k for k in kids if k.kind == CK.COMPOUND_STMT]
    ctx["out"]["functions"][lid] = {
        "usr": lid, "name": f"{ctx['name']}::lambda@{lam.location.line}", "display": None,
        "file": _rel(lam), "line": lam.location.line,
        "calls": _calls(body, params, ctx["this_class"], ctx),
        "param_types": [sorted(_type_records(p.type)) for p in args], "overrides": [],
    }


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
            and c.kind in (CK.CXX_METHOD, CK.FUNCTION_TEMPLATE, CK.CONVERSION_FUNCTION) \
            and not c.is_static_method():
        this_class = parent.get_usr()
    ctx = {"out": out, "name": _qualname(c), "this_class": this_class}
    out["functions"][usr] = {
        "usr": usr, "name": _qualname(c), "display": c.displayname, "file": _rel(c),
        "line": c.location.line, "calls": _calls(kids, params, this_class, ctx),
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
    if k in _func_kinds(CK):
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
           "stores": {}, "errors": []}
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


_INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)


class Includes:
    """The repository files each source includes, directly or not (#include "..." resolved as
    the compiler does: beside the file, then engine/, then the repository root)."""

    def __init__(self, src):
        self.src = src
        self.memo = {}
        self.text = {}

    def read(self, f):
        if f not in self.text:
            try:
                self.text[f] = open(f, encoding="utf-8", errors="replace").read()
            except OSError:
                self.text[f] = ""
        return self.text[f]

    def closure(self, f):
        if f in self.memo:
            return self.memo[f]
        self.memo[f] = out = {f}
        for kind, name in _INCLUDE.findall(self.read(f)):
            if kind != '"':
                continue
            for base in (os.path.dirname(f), os.path.join(self.src, "engine"), self.src):
                p = os.path.normpath(os.path.join(base, name))
                if os.path.isfile(p):
                    out |= self.closure(p)
                    break
        return out

    def weight(self, f):
        """A guess at the parse cost: the outside headers the closure includes."""
        return len({n for x in self.closure(f) for k, n in _INCLUDE.findall(self.read(x))
                    if k == "<"})


def _merge(graph, r):
    for usr, f in r["functions"].items():
        graph["functions"].setdefault(usr, f)
    for usr, rec in r["records"].items():
        graph["records"].setdefault(usr, rec)
    for usr, ov in r["virtuals"].items():
        graph["virtuals"].setdefault(usr, ov)
    for usr, st in r["stores"].items():
        g = graph["stores"].setdefault(usr, {"name": st["name"], "targets": []})
        g["targets"] = sorted(set(g["targets"]) | set(st["targets"]))
    graph["errors"] += [f"{r['file']}: {e}" for e in r["errors"]]


def extract(src, jobs, everything=False):
    """Parses the sources the walk needs, round by round: first those that name the start
    function; then, after each round's walk, those that can define what the walk reached but
    has no definition of yet: a called function (a source whose text names it followed by
    `(`), the overrides of a virtual one called (a source naming the method whose includes
    name its class), and the functions stored into a data member called through
    (`.member =` in a source or what it includes). Functions defined in headers come with any
    source that includes them. With `everything`, every source in one round (the same walk,
    slower: the cross-check of this search)."""
    deps, analysis, per_file = read_layers(src)
    graph = {"functions": {}, "records": {}, "virtuals": {}, "stores": {}, "errors": [],
             "layers": deps, "analysis": analysis}
    inc = Includes(src)
    pending = {f: args for f, args in sources(src, per_file)}
    parsed = []
    searched = set()
    rounds = 0

    def own(f, pat):
        return re.search(pat, inc.read(f)) is not None

    def anywhere(f, pat):
        return any(re.search(pat, inc.read(x)) for x in inc.closure(f))

    def wanted(needs):
        out = set()
        for kind, name, cls in needs:
            if (kind, name, cls) in searched:
                continue
            searched.add((kind, name, cls))
            n = re.escape(name)
            if kind == "function":
                hits = {f for f in pending if own(f, rf"\b{n}\s*\(")}
                out |= hits or {f for f in pending if anywhere(f, rf"\b{n}\b")}
            elif kind == "override":
                c = re.escape(cls)
                out |= {f for f in pending if own(f, rf"\b{n}\s*\(") and anywhere(f, rf"\b{c}\b")}
            elif kind == "field":
                out |= {f for f in pending if anywhere(f, rf"(\.|->)\s*{n}\s*=(?!=)")}
        return out

    with multiprocessing.get_context("fork").Pool(jobs, initializer=_init_worker,
                                                   initargs=(src,)) as pool:
        batch = set(pending) if everything else wanted([("function", ROOT_NAME, None)])
        while batch:
            rounds += 1
            order = sorted(batch, key=lambda f: (-inc.weight(f), f))  # the slowest first
            for r in pool.imap_unordered(parse_tu, [(f, pending[f]) for f in order]):
                _merge(graph, r)
            for f in batch:
                del pending[f]
            parsed += batch
            label_functions(graph["functions"])
            carriers = carrier_records(graph["records"], {CONFIG_RECORD})
            root = find_root(graph, carriers)
            needs = [("function", ROOT_NAME, None)] if root is None else \
                walk(graph, root, carriers)["needs"]
            batch = wanted(needs)
    graph["parsed"] = sorted(os.path.relpath(f, src) for f in parsed)
    graph["not_parsed"] = sorted(os.path.relpath(f, src) for f in pending)
    graph["rounds"] = rounds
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


def walk(graph, root_usr, carriers, strict=False):
    functions = graph["functions"]
    # The carriers' own interface: the functions defined in the header that defines a carrier
    # (StudyConfig's model/config.hpp, StudyPlan's study/plan.hpp). A call of one reads the
    # config, it does not take it anywhere: no move (unless strict).
    records = graph.get("records", {})
    interface = set() if strict else {records[u]["file"] for u in carriers
                                      if records.get(u, {}).get("file", "").endswith(".hpp")}
    ranks = layer_ranks(graph["layers"])
    analysis = graph.get("analysis", {})
    overrides = override_map(functions, graph.get("virtuals", {}))
    stores = graph.get("stores", {})

    def layer(rel):
        return file_layer(rel, analysis)

    expanded = set()
    unresolved = []
    needs = set()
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
            if call.get("param") is not None or call.get("indirect"):
                targets = []
                if call.get("field"):
                    via = "stored in " + call["indirect"]
                    needs.add(("field", call.get("field_name", call["indirect"]), None))
                    targets = sorted((u for u in stores.get(call["field"], {}).get("targets", [])
                                      if u in functions),
                                     key=lambda u: (functions[u]["file"], functions[u]["line"]))
                elif call.get("param") is not None:
                    via = "param " + call["indirect"]
                    targets = bindings.get(call["param"], [])
                if not targets:
                    what = via or "variable " + call["indirect"]
                    unresolved.append(f"{f['file']}:{call['line']} {f['label']} calls through "
                                      f"{what}, bound to no function of the repository")
            else:
                c = call["callee"]
                targets = []
                if c in functions:
                    targets.append(c)
                elif call.get("callee_name"):
                    needs.add(("function", call["callee_name"], None))
                if call.get("virtual"):
                    needs.add(("override", call.get("callee_name", ""), call.get("callee_class")))
                    targets += sorted((o for o in overrides.get(c, ()) if o in functions),
                                      key=lambda u: (functions[u]["file"], functions[u]["line"]))
                    via = "virtual"
            entered = set()  # files this call site has moved the config into (a dispatch)
            for t in targets:
                g = functions[t]
                if g["file"] in interface and g["file"] != f["file"]:
                    counts["reads"] += 1
                    continue
                # A dispatch (a virtual call, a std::function member) to several targets in one
                # file is one move of the config into that file: one stay.
                again = via in ("virtual",) or (via or "").startswith("stored in")
                again = again and g["file"] in entered
                entered.add(g["file"])
                stay = g["file"] != f["file"] and not again
                lc, lg = layer(f["file"]), layer(g["file"])
                climb = stay and lc in ranks and lg in ranks and ranks[lg] < ranks[lc]
                seen = t in expanded
                m = node_of(g)
                m.update({"from_file": f["file"], "from_function": f["label"],
                          "call_line": call["line"], "stay": stay, "climb": climb,
                          "seen": seen, "via": via, "from_layer": lc, "to_layer": lg,
                          "same_dispatch": again})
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
                        for u in fs:
                            if u not in functions:
                                needs.add(("function", call["arg_func_names"][u], None))
                    expand(t, child, m)

    tree = node_of(root)
    expand(root_usr, {}, tree)
    result = {"root": tree, "stays": counts["stays"], "rooms": len(rooms), "reads": counts["reads"],
              "interface": sorted(interface),
              "climbs": counts["climbs"], "returns": counts["returns"], "moves": counts["moves"],
              "room_files": sorted(rooms), "unresolved": unresolved, "needs": sorted(needs, key=str),
              "layer_ranks": ranks}
    return result


def label_functions(functions):
    by_name = defaultdict(set)
    for u, f in functions.items():
        by_name[f["name"]].add(u)
    for u, f in functions.items():
        if len(by_name[f["name"]]) > 1 and f.get("display"):
            prefix = f["name"].rsplit("::", 1)[0] + "::" if "::" in f["name"] else ""
            f["label"] = prefix + f["display"].replace("basin::", "")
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
            tag = ("stay" if m["stay"] else "same dispatch" if m.get("same_dispatch")
                   else "same-file")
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
    """The functions that make the most stays (and climbs) by their own calls, and the
    functions entered by the most stays: [(stays, climbs, what)] each, most first."""
    out_of, into = Counter(), Counter()
    climbs_out, climbs_in = Counter(), Counter()

    def rec(node):
        for m in node["moves"]:
            if m["stay"]:
                src = f"{short(m['from_file'])}:{m['from_function']}"
                dst = f"{short(m['file'])}:{m['function']}"
                out_of[src] += 1
                into[dst] += 1
                climbs_out[src] += m["climb"]
                climbs_in[dst] += m["climb"]
            rec(m)

    rec(result["root"])

    def rank(c, cl):
        rows = [(n, cl[k], k) for k, n in c.items()]
        rows.sort(key=lambda r: (-r[0], -r[1], r[2]))
        return rows[:top]

    return rank(out_of, climbs_out), rank(into, climbs_in)


def summary(result):
    return (f"walk: {result['stays']} stays in {result['rooms']} rooms, {result['climbs']} climbs, "
            f"{result['returns']} returns"
            + (f" ({result['reads']} reads of the carriers' own headers not counted)"
               if result.get("reads") else ""))


# ---- Self-test: the counting rules on a planted call graph ------------------------------------


def self_test():
    layers = {"model": [], "sampling": ["model"], "perturb": ["sampling"], "io": ["perturb"],
              "study": ["io"]}
    C = "c:StudyConfig"

    def fn(usr, file, calls=(), overrides=()):
        return usr, {"usr": usr, "name": usr, "display": usr, "file": file, "line": 1,
                     "calls": list(calls), "param_types": [[C]], "overrides": list(overrides)}

    def call(callee, carrier=True, virtual=False, param=None, arg_funcs=None, field=None,
             var=None):
        return {"line": 1, "callee": callee, "virtual": virtual, "param": param,
                "field": field, "indirect": field or var or ("fp" if param is not None else None),
                "carrier_types": [C] if carrier else ["c:Other"], "arg_funcs": arg_funcs or {}}

    funcs = dict([
        # study/a.cpp:root → same-file helper, → study/b.cpp:plan (a stay, same layer),
        # → model/c.cpp:g (a climb), → g again (seen: a move, a stay, a climb, no expansion),
        # → a call without the config (ignored), → exec(fp=kernel) through a parameter,
        # → the two lambdas stored in Decl::write (io/s.cpp), → a call through a variable
        # bound to nothing known (unresolved: no move).
        fn("root", "engine/study/a.cpp", [call("helper"), call("plan"), call("g"), call("g"),
                                          call("unrelated", carrier=False),
                                          call("exec", arg_funcs={1: ["kernel"]}),
                                          call(None, field="Decl::write"),
                                          call(None, var="get")]),
        fn("helper", "engine/study/a.cpp", [call("PK::make", virtual=True)]),
        fn("plan", "engine/study/b.cpp", [call("g"), call("plan")]),
        fn("g", "engine/model/c.cpp", [call("g2")]),
        fn("g2", "engine/model/c2.hpp"),
        fn("unrelated", "engine/model/u.cpp"),
        # The virtual: no base definition, two overrides in perturb/ (two climbs back into
        # study/a.cpp), one of which calls model/c.cpp:g (seen).
        fn("K1::make", "engine/perturb/k1.cpp", [call("g")], overrides=["PK::make"]),
        fn("K2::make", "engine/perturb/k2.cpp", overrides=["PK::make"]),
        fn("exec", "engine/study/a.cpp", [call(None, param=1)]),
        fn("kernel", "engine/sampling/kern.cpp", [call("g")]),
        fn("lam1", "engine/io/s.cpp"),
        fn("lam2", "engine/io/s.cpp"),
    ])
    graph = {"functions": funcs, "records": {C: {"name": CONFIG_RECORD, "holds": []}},
             "virtuals": {"PK::make": []}, "layers": layers, "analysis": {},
             "stores": {"Decl::write": {"name": "Decl::write", "targets": ["lam1", "lam2"]}}}
    label_functions(funcs)
    res = walk(graph, "root", carrier_records(graph["records"], {CONFIG_RECORD}))
    # Moves, depth first (10 climbs; rooms: a, k1, c, c2, k2, b, kern, s; u.cpp is never
    # entered):
    #  root→helper (same-file); helper→K1::make (stay, climb perturb→study);
    #    K1::make→g (stay, climb model→perturb); g→g2 (stay, model→model: no climb);
    #  helper→K2::make (stay, climb); root→plan (stay, study→study: no climb);
    #    plan→g (seen; stay, climb model→study); plan→plan (same-file, seen);
    #  root→g (seen; stay, climb) ×2; root→exec (same-file); exec→kernel (stay, climb
    #  sampling→study); kernel→g (seen; stay, climb model→sampling);
    #  root→lam1, root→lam2 (one dispatch into one file: one stay, one climb io→study).
    want = {"moves": 15, "stays": 11, "climbs": 9, "returns": 11, "rooms": 8}
    got = {k: res[k] for k in want}
    lines = print_tree(res)
    print("\n".join(lines))
    for u in res["unresolved"]:
        print(f"unresolved: {u}")
    print(summary(res))
    ok = got == want and len(res["unresolved"]) == 1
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
    ap.add_argument("--strict", action="store_true",
                    help="count calls into the carriers' own headers (config.hpp, plan.hpp) as moves")
    ap.add_argument("--json", action="store_true", help="the tree and the counts as JSON")
    ap.add_argument("--top", type=int, default=0, metavar="N",
                    help="also list the N functions making the most stays, and the N entered "
                         "by the most")
    ap.add_argument("--jobs", type=int, default=2, help="parsing processes (default 2)")
    ap.add_argument("--all-sources", action="store_true",
                    help="parse every source, not only those the walk needs (a cross-check)")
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
    if not os.path.isfile(os.path.join(src, "CMakeLists.txt")):
        print(f"config_walk: {src} has no CMakeLists.txt (--source-dir: the repository)",
              file=sys.stderr)
        return 2
    graph = extract(src, a.jobs, everything=a.all_sources)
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
    res = walk(graph, root, carriers, strict=a.strict)
    res["carriers"] = sorted(graph["records"][u]["name"] for u in carriers)
    res["parse_errors"] = len(graph["errors"])
    res["rounds"] = graph["rounds"]
    res["parsed"] = graph["parsed"]
    res["not_parsed"] = graph["not_parsed"]
    over = check_limits(res, a.max_climbs, a.max_stays)
    if a.json:
        res["summary"] = summary(res)
        res["over_limits"] = over
        if a.top:
            by_caller, by_callee = offenders(res, a.top)
            res["top_callers"] = [{"stays": s, "climbs": c, "function": m} for s, c, m in by_caller]
            res["top_callees"] = [{"stays": s, "climbs": c, "function": m} for s, c, m in by_callee]
        json.dump(res, sys.stdout, indent=1, ensure_ascii=False)
        print()
    else:
        print("\n".join(print_tree(res)))
        for u in res["unresolved"]:
            print(f"unresolved: {u}")
        if a.top:
            by_caller, by_callee = offenders(res, a.top)
            print(f"top {a.top} callers (stays and climbs of their own calls):")
            for s, c, m in by_caller:
                print(f"  {s:3d} stays {c:3d} climbs  {m}")
            print(f"top {a.top} callees (stays and climbs into them):")
            for s, c, m in by_callee:
                print(f"  {s:3d} stays {c:3d} climbs  {m}")
        print(f"carriers: {', '.join(res['carriers'])}")
        print(summary(res))
    for o in over:
        print(o, file=sys.stderr)
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
