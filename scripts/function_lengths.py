#!/usr/bin/env python3
"""Lengths of the C++ functions in a source tree; lists those longer than a limit.

    scripts/function_lengths.py [--limit N] [--list] PATH...

PATH is a directory (its *.cpp, *.hpp, *.h, *.cc files, recursively) or a file. Every function
longer than N lines (default 100) is printed as `LENGTH FILE:LINE NAME`, longest first, and the
exit status is 1 if there is any, 0 if none (2 for a usage error or an unreadable file). With
--list every function is printed, whatever its length; the exit status is the same.

A function's length runs from the first line of its declaration (its `template <...>` line, if
any; the comments above it are not counted) to the line of its closing brace, blank and comment
lines included. Functions are free functions, member functions defined in a class body or out
of it, templates, operators (`operator()` included), constructors with their initialiser lists
and destructors. A lambda, a local class or anything else inside a function body is part of
that function. Classes, structs, unions, enums and namespaces are scopes, not functions; the
braces of a variable's initialiser at namespace or class scope (a table, a lambda assigned to a
variable) are not a function either.

The parser is made for clang-formatted code without preprocessor tricks: it drops comments,
string and character literals (raw strings included) and preprocessor lines, then follows the
braces, deciding at each `{` at namespace or class scope what the declaration before it is.
Standard library only (runs under /usr/bin/python3).
"""

import argparse
import os
import re
import sys

SUFFIXES = (".cpp", ".hpp", ".h", ".cc", ".cxx", ".hh")

# Tokens: identifiers, pp-numbers (digit separators included), then punctuators, longest first.
TOKEN = re.compile(
    r"""
    (?P<ident>[A-Za-z_]\w*)
  | (?P<number>\.?\d(?:[eEpP][+-]|[\w.]|'(?=\w))*)
  | (?P<punct><=>|<<=|>>=|->\*|\.\.\.|::|->|\+\+|--|<<|>>|<=|>=|==|!=|&&|\|\||[-+*/%&|^!=]=|\S)
    """,
    re.VERBOSE,
)

# Words that may stand before a `(` without naming a function.
NOT_A_NAME = {
    "alignas", "alignof", "decltype", "sizeof", "noexcept", "requires", "static_assert",
    "throw", "__attribute__", "__declspec", "if", "for", "while", "switch", "return", "typeid",
    "co_await", "co_return", "co_yield", "explicit",
}

# What may follow a function's parameter list before its body.
QUALIFIERS = {"const", "volatile", "&", "&&", "override", "final", "try"}

CLASS_KEYS = {"class", "struct", "union"}
ACCESS = {"public", "private", "protected"}


class Token:
    __slots__ = ("text", "line")

    def __init__(self, text, line):
        self.text = text
        self.line = line

    def __repr__(self):
        return f"{self.text}@{self.line}"


class Function:
    __slots__ = ("path", "first", "last", "name")

    def __init__(self, path, first, last, name):
        self.path = path
        self.first = first
        self.last = last
        self.name = name

    @property
    def length(self):
        return self.last - self.first + 1


# ---------------------------------------------------------------------------------------------
# Lexing


def strip_source(text):
    """The text with comments, literals and preprocessor lines blanked, newlines kept.

    A string literal becomes `""` and a character literal `''`, so the tokens around them stay
    apart; everything else that is dropped becomes spaces.
    """
    out = []
    i, n = 0, len(text)
    line_start = True  # only blanks since the last newline: a `#` here starts a directive
    while i < n:
        c = text[i]
        if c == "\n":
            out.append(c)
            line_start = True
            i += 1
            continue
        if line_start and c == "#":
            # A preprocessor directive, with its continuation lines (and comments in it).
            j = i
            while j < n and text[j] != "\n":
                if text.startswith("/*", j):
                    end = text.find("*/", j + 2)
                    j = n if end < 0 else end + 2
                elif text[j] == "\\" and j + 1 < n and text[j + 1] == "\n":
                    j += 2
                else:
                    j += 1
            out.append(blank(text[i:j]))
            i = j
            continue
        if c not in " \t\r\f\v":
            line_start = False
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(blank(text[i:j]))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(blank(text[i:j]))
            i = j
        elif c == '"' or (c == "'" and not (i > 0 and is_digit_separator(text, i))):
            raw = raw_string_at(text, i)
            if raw is not None:
                j = raw
            else:
                j = i + 1
                while j < n and text[j] != c and text[j] != "\n":
                    j += 2 if text[j] == "\\" else 1
                j = min(j + 1, n)
            out.append(c + c + blank(text[i + 2 : j]) if j - i >= 2 else blank(text[i:j]))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def blank(s):
    """Spaces in place of s, newlines kept."""
    return re.sub(r"[^\n]", " ", s)


def is_digit_separator(text, i):
    """Whether the `'` at i separates the digits of a number (1'000'000)."""
    j = i - 1
    while j >= 0 and (text[j].isalnum() or text[j] in "_.'"):
        j -= 1
    word = text[j + 1 : i]
    return bool(word) and word[0].isdigit() and i + 1 < len(text) and text[i + 1].isalnum()


def raw_string_at(text, i):
    """The end of the raw string literal whose quote is at i, or None if it is not one."""
    m = re.search(r"(?:u8|[uUL])?R$", text[max(0, i - 3) : i])
    if not m or text[i] != '"':
        return None
    k = i - len(m.group(0)) - 1
    if k >= 0 and (text[k].isalnum() or text[k] == "_"):
        return None  # an identifier ending in R, not a prefix
    open_paren = text.find("(", i)
    if open_paren < 0:
        return None
    delim = text[i + 1 : open_paren]
    end = text.find(")" + delim + '"', open_paren)
    return len(text) if end < 0 else end + len(delim) + 2


def tokenize(text):
    tokens = []
    for line_no, line in enumerate(strip_source(text).split("\n"), start=1):
        for m in TOKEN.finditer(line):
            tokens.append(Token(m.group(0), line_no))
    return tokens


# ---------------------------------------------------------------------------------------------
# Parsing


class Parser:
    """Walks the tokens of one file, scope by scope, and collects its functions."""

    def __init__(self, path, tokens):
        self.path = path
        self.tokens = tokens
        self.i = 0
        self.functions = []

    def parse(self):
        self.scope([])
        return self.functions

    def scope(self, classes):
        """Reads declarations up to the `}` closing this scope (or the end of the file).

        `classes` names the enclosing classes, for the functions' names.
        """
        head = []
        while self.i < len(self.tokens):
            tok = self.tokens[self.i]
            self.i += 1
            t = tok.text
            if t == "}":
                return
            if t == ";":
                head = []
            elif t == ":" and len(head) == 1 and head[0].text in ACCESS:
                head = []  # `public:` and friends
            elif t == "{":
                if not self.open_brace(head, tok, classes):
                    head = []
            else:
                head.append(tok)

    def open_brace(self, head, brace, classes):
        """Decides what the `{` after `head` opens and reads it.

        A brace that only belongs to the declaration (a member initialiser of a constructor, a
        variable's initialiser) is skipped and left in `head` as one `{}` token; then the
        result is True (the declaration goes on), else False.
        """
        kind = classify(head)
        if kind == "namespace":
            self.scope(classes)
        elif kind == "class":
            self.scope(classes + [class_name(head)])
        elif kind == "function":
            end = self.skip_braces()
            first = head[0].line if head else brace.line
            name = "::".join(classes + [function_name(head)])
            self.functions.append(Function(self.path, first, end, name))
        else:  # an initialiser, a member initialiser, an enum's body: braces of data
            self.skip_braces()
            head.append(Token("{}", brace.line))
            return True
        return False

    def skip_braces(self):
        """Skips to the `}` matching an opened `{`; returns its line."""
        depth = 1
        while self.i < len(self.tokens):
            tok = self.tokens[self.i]
            self.i += 1
            if tok.text == "{":
                depth += 1
            elif tok.text == "}":
                depth -= 1
                if depth == 0:
                    return tok.line
        return self.tokens[-1].line if self.tokens else 0


def without_prefix(head):
    """The head without its `template <...>` parameter lists and `[[attributes]]`."""
    out = []
    i = 0
    while i < len(head):
        t = head[i].text
        if t == "template" and i + 1 < len(head) and head[i + 1].text == "<":
            i = skip_angles(head, i + 1)
        elif t == "[" and i + 1 < len(head) and head[i + 1].text == "[":
            depth = 0
            while i < len(head):
                depth += {"[": 1, "]": -1}.get(head[i].text, 0)
                i += 1
                if depth == 0:
                    break
        else:
            out.append(head[i])
            i += 1
    return out


def skip_angles(head, i):
    """The index after the `>` that closes the `<` at i (parentheses may hold `<` and `>`)."""
    depth = 0
    parens = 0
    while i < len(head):
        t = head[i].text
        if t in "([":
            parens += 1
        elif t in ")]":
            parens -= 1
        elif parens == 0 and t == "<":
            depth += 1
        elif parens == 0 and t in (">", ">>"):
            depth -= len(t)
        i += 1
        if depth <= 0 and parens == 0:
            break
    return i


def collapse_operators(head):
    """Each operator function's name as one token: `operator()`, `operator==`, `operator bool`."""
    out = []
    i = 0
    while i < len(head):
        tok = head[i]
        if tok.text == "operator" and i + 1 < len(head):
            j = i + 1
            if head[j].text == "(" and j + 1 < len(head) and head[j + 1].text == ")":
                j += 2
            elif head[j].text == "[" and j + 1 < len(head) and head[j + 1].text == "]":
                j += 2
            else:
                while j < len(head) and head[j].text != "(":
                    j += 1
            out.append(Token(operator_name(head[i + 1 : j]), tok.line))
            i = j
        else:
            out.append(tok)
            i += 1
    return out


def operator_name(tokens):
    """`operator==`, `operator()`, or with a space for a conversion: `operator bool`."""
    words = [t.text for t in tokens]
    if words and re.match(r"\w", words[0]):
        return "operator " + " ".join(words)
    return "operator" + "".join(words)


def top_level(head):
    """(index, token) of the head's tokens outside (), [], <> and {} groups, with the index of
    the closing token of each group that opens there, as a dict."""
    closing = {}
    stack = []
    level = []
    pairs = {"(": ")", "[": "]", "<": ">"}
    for k, tok in enumerate(head):
        t = tok.text
        if t in pairs:
            if not stack:
                level.append(k)
            stack.append(k)
        elif t in (")", "]", ">", ">>") and stack:
            for _ in range(2 if t == ">>" and len(stack) > 1 else 1):
                opened = stack.pop()
                if not stack:
                    closing[opened] = k
        elif not stack:
            level.append(k)
    return level, closing


def classify(head):
    """What the `{` after `head` opens: 'namespace', 'class', 'function' or 'data'."""
    head = collapse_operators(without_prefix(head))
    if not head:
        return "data"  # a bare block or a braced initialiser
    words = [t.text for t in head]
    if words[0] in ("namespace", "inline") and "namespace" in words[:2]:
        return "namespace"
    if words[0] == "extern" and len(words) == 2 and words[1] == '""':
        return "namespace"  # extern "C" {
    if is_function_head(head):
        return "function"
    level, _ = top_level(head)
    top = [words[k] for k in level]
    if "=" in top:
        return "data"
    first = next((w for w in top if w not in ("typedef", "static", "constexpr", "inline")), "")
    if first in CLASS_KEYS:
        return "class"
    return "data"  # enum bodies, `Type name{...}`, lambdas at namespace scope


def parameter_list(head):
    """The index of the `(` of the parameter list when `head` declares a function whose body
    the next `{` opens, else None: a name, its parameter list, then only qualifiers, a trailing
    return type, a requires clause or a constructor's initialiser list (whose braces have
    already been folded into `{}` tokens). `head` has its operators collapsed."""
    level, closing = top_level(head)
    words = [t.text for t in head]
    if "=" in (words[k] for k in level):
        return None
    for k in level:
        if words[k] != "(" or k == 0 or k not in closing:
            continue
        before = words[k - 1]
        if not (is_name(before) or before == ">") or before in NOT_A_NAME:
            continue
        if valid_suffix(head, closing[k] + 1):
            return k
    return None


def is_function_head(head):
    return parameter_list(head) is not None


def is_name(word):
    return bool(re.match(r"[A-Za-z_~]", word)) and word not in CLASS_KEYS and word != "enum"


def valid_suffix(head, i):
    """Whether head[i:] is what may stand between a parameter list and the function body."""
    words = [t.text for t in head]
    while i < len(words):
        w = words[i]
        if w in QUALIFIERS:
            i += 1
        elif w in ("noexcept", "throw"):
            i += 1
            if i < len(words) and words[i] == "(":
                i = matching(words, i) + 1
        elif w == "[" and i + 1 < len(words) and words[i + 1] == "[":
            i = matching(words, i) + 1  # an attribute
        elif w in ("->", "requires"):
            return True  # a trailing return type or constraint: anything up to the body
        elif w == ":":
            return is_initializer_list(words[i + 1 :])
        else:
            return False
    return True


def is_initializer_list(words):
    """Whether words (after a constructor's `:`) are complete member initialisers, so that the
    next `{` is the body: `a_(x), b_{}`; a member name right at the end means the `{` is that
    member's braced initialiser instead."""
    if not words:
        return False
    return words[-1] in (")", "{}", "...")


def matching(words, i):
    """The index of the bracket closing the one at i."""
    opener = words[i]
    closer = {"(": ")", "[": "]", "<": ">", "{": "}"}[opener]
    depth = 0
    for k in range(i, len(words)):
        if words[k] == opener:
            depth += 1
        elif words[k] == closer:
            depth -= 1
            if depth == 0:
                return k
    return len(words)


def function_name(head):
    """The (qualified) name before a function head's parameter list."""
    head = collapse_operators(without_prefix(head))
    k = parameter_list(head)
    return "?" if k is None else qualified_name([t.text for t in head], k)


def qualified_name(words, k):
    """The name ending before words[k], with its `A::B<...>::` qualifiers."""
    j = k - 1
    parts = []
    while j >= 0:
        w = words[j]
        if w == ">":  # template arguments of a qualifier or of the name
            depth = 0
            while j >= 0:
                depth += {">": 1, ">>": 2, "<": -1}.get(words[j], 0)
                j -= 1
                if depth <= 0:
                    break
            continue
        if is_name(w) or w == "::" or w == "~":
            parts.append(w)
            j -= 1
            if w not in ("::", "~") and (j < 0 or words[j] not in ("::", "~")):
                break
        else:
            break
    return "".join(reversed(parts))


def class_name(head):
    words = [t.text for t in collapse_operators(without_prefix(head))]
    for k, w in enumerate(words):
        if w in CLASS_KEYS:
            rest = [x for x in words[k + 1 :] if x not in ("final", "alignas")]
            for x in rest:
                if re.match(r"[A-Za-z_]\w*$", x):
                    return x
                if x in (":", "{"):
                    break
            return "(anonymous)"
    return "?"


# ---------------------------------------------------------------------------------------------
# Command line


def source_files(paths):
    for p in paths:
        if os.path.isfile(p):
            yield p
        elif os.path.isdir(p):
            for d, dirs, files in os.walk(p):
                dirs.sort()
                for f in sorted(files):
                    if f.endswith(SUFFIXES):
                        yield os.path.join(d, f)
        else:
            raise FileNotFoundError(p)


def functions_in(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        return Parser(path, tokenize(f.read())).parse()


def main(argv):
    ap = argparse.ArgumentParser(
        description="Lists the C++ functions longer than a limit (in lines, signature to "
        "closing brace).")
    ap.add_argument("--limit", type=int, default=100, help="longest allowed length (100)")
    ap.add_argument("--list", action="store_true", help="print every function, not only the "
                    "long ones")
    ap.add_argument("paths", nargs="+", metavar="PATH", help="directories or files")
    args = ap.parse_args(argv)
    try:
        found = [fn for p in source_files(args.paths) for fn in functions_in(p)]
    except OSError as e:
        print(f"function_lengths: {e}", file=sys.stderr)
        return 2
    found.sort(key=lambda fn: (-fn.length, fn.path, fn.first))
    over = [fn for fn in found if fn.length > args.limit]
    try:
        for fn in found if args.list else over:
            print(f"{fn.length:4d} {fn.path}:{fn.first} {fn.name}")
        sys.stdout.flush()
    except BrokenPipeError:  # a reader such as `head` stopped early
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
