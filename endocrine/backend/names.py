"""Safe names and safe text in generated code (docs/language.md, "Names in generated code").

Python and JAX (the Numba and JAX targets): every name from a model appears only behind a
prefix per kind, ``<prefix>_<name>`` (``p_`` parameter, ``x_`` input, ``hp_`` / ``h_`` / ``th_``
hormone at the previous tick / this tick / this tick's family array, ``l_`` / ``tl_`` derived
value, ``m0_`` / ``m1_`` memory before / after the tick, ``dn_`` memory updated, ``r?_`` rows,
``K_`` family size); loop variables are ``k<n>_<name>`` and temporaries ``_<stem><n>``. Prefixes
are lower-case letters and digits, so the first ``_`` ends them and no two kinds collide;
nothing can be a keyword or a module-level name of the kernel.

C and C++: struct members and the model's prefix are the model's names unless the name is
*reserved*, then ``u<k>_<name without its k leading underscores>``: ``static`` becomes
``u0_static``, ``_x`` becomes ``u1_x``. Reserved: C99 and C++ keywords (and C++'s alternative
tokens), names starting with ``_``, names in upper case only (macro style: ``INFINITY``,
``NULL``, ``M_PI``), names ending in ``_t``, standard lower-case macros and types (``errno``,
``bool``, ``assert``...), and the names the header itself uses in a struct (``state``,
``seed``, ``unused``, ``fields``, ``distance``, ``bearing``, ``c<digits>``, ``prev_...``), and
names that look escaped (``u<digits>_...``). The mapping is one-to-one. Locals of the step
function carry a kind prefix as in Python. Macro parts (``<M>_STATE_<S>``, ``<M>_<F>_SIZE``) are
a name in upper case when it has no upper-case letter, else ``x_<name>`` as written.

Text (file names, docs, import paths) reaches generated code only as escaped comments
(:func:`py_comment`, :func:`c_comment`: printable ASCII, no line breaks, no ``*/``) or string
literals (``repr`` in Python, :func:`c_string` in C).
"""
from __future__ import annotations

import re

IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

C_KEYWORDS = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum", "extern",
    "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return", "short", "signed",
    "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void", "volatile", "while",
    "_Bool", "_Complex", "_Imaginary", "_Alignas", "_Alignof", "_Atomic", "_Generic", "_Noreturn",
    "_Static_assert", "_Thread_local"}
CPP_KEYWORDS = {
    "alignas", "alignof", "and", "and_eq", "asm", "bitand", "bitor", "bool", "catch", "char16_t", "char32_t",
    "char8_t", "class", "co_await", "co_return", "co_yield", "compl", "concept", "const_cast", "consteval",
    "constexpr", "constinit", "decltype", "delete", "dynamic_cast", "explicit", "export", "false", "friend",
    "mutable", "namespace", "new", "noexcept", "not", "not_eq", "nullptr", "operator", "or", "or_eq", "private",
    "protected", "public", "reinterpret_cast", "requires", "static_assert", "static_cast", "template", "this",
    "thread_local", "throw", "true", "try", "typeid", "typename", "using", "virtual", "wchar_t", "xor", "xor_eq",
    "final", "override", "import", "module"}
C_LIBRARY = {
    # lower-case macros and identifiers of the standard headers a host may include
    "errno", "math_errhandling", "assert", "offsetof", "stdin", "stdout", "stderr", "complex", "imaginary",
    "noreturn", "static_assert", "isnan", "isinf", "isfinite", "isnormal", "signbit", "fpclassify",
    "isgreater", "isgreaterequal", "isless", "islessequal", "islessgreater", "isunordered", "setjmp",
    "va_arg", "va_start", "va_end", "va_copy", "main", "std"}
C_OWN = {"state", "seed", "unused", "fields", "distance", "bearing"}
_RESERVED_FORM = re.compile(r"_|[A-Z0-9_]+\Z|.*_t\Z|c[0-9]+\Z|prev_|u[0-9]+_")


def check_ident(name: str) -> str:
    if not IDENT.match(name):
        raise ValueError(f"not an identifier: {name!r}")
    return name


def py(prefix: str, name: str) -> str:
    """A model name as a Python local: ``<prefix>_<name>``."""
    return f"{prefix}_{check_ident(name)}"


def c_reserved(name: str) -> bool:
    return (name in C_KEYWORDS or name in CPP_KEYWORDS or name in C_LIBRARY or name in C_OWN
            or bool(_RESERVED_FORM.match(name)))


def cname(name: str) -> str:
    """A model name as a C/C++ identifier (struct members, the model's prefix): one-to-one."""
    check_ident(name)
    if not c_reserved(name):
        return name
    rest = name.lstrip("_")
    return f"u{len(name) - len(rest)}_{rest}"


def c_macro_part(name: str) -> str:
    """A name inside an upper-case macro (one-to-one)."""
    check_ident(name)
    return name.upper() if not any(c.isupper() for c in name) else f"x_{name}"


def _ascii(text: str) -> str:
    text = str(text)
    if text.isascii() and text.isprintable():       # (printable ASCII: 32..126) as it is
        return text
    out = []
    for c in str(text):
        o = ord(c)
        if 32 <= o < 127:
            out.append(c)
        elif c == "\n":
            out.append("\\n")
        elif c == "\t":
            out.append("\\t")
        else:
            out.append(f"\\x{o:02x}" if o < 256 else f"\\u{o:04x}" if o < 0x10000 else f"\\U{o:08x}")
    return "".join(out)


def py_comment(text: str) -> str:
    """Text for a Python ``#`` comment: printable ASCII on one line."""
    return _ascii(text)


def c_comment(text: str) -> str:
    """Text for a C ``/* */`` comment: printable ASCII on one line, no ``*/``, ``/*`` or trigraphs."""
    t = _ascii(text)
    while "*/" in t or "/*" in t or "??" in t:
        t = t.replace("*/", "* /").replace("/*", "/ *").replace("??", "?-?")
    return t


def c_string(text: str) -> str:
    """A C string literal: printable ASCII, quotes, backslashes and ``?`` (trigraphs) escaped."""
    t = "".join(c if 32 <= ord(c) < 127 else "?" for c in str(text))
    return '"' + t.replace("\\", "\\\\").replace('"', '\\"').replace("?", "\\?") + '"'
