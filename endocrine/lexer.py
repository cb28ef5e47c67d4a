"""A Pygments lexer for .endo models, registered as the ``endo`` plugin.

>>> from pygments.lexers import get_lexer_by_name
>>> get_lexer_by_name("endo").name
'endo'
"""
from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import Comment, Keyword, Name, Number, Operator, Punctuation, String, Text, Whitespace

from .resolve import FUNCTIONS


class EndoLexer(RegexLexer):
    name = "endo"
    aliases = ["endo", "endocrine"]
    filenames = ["*.endo"]
    mimetypes = ["text/x-endo"]

    tokens = {
        "root": [
            (r"\s+", Whitespace),
            (r"#.*$", Comment.Single),
            (r'"([^"\\\n]|\\.)*"', String.Double),
            (r"(model|hormone|family|memory|emit|output|input|let|param)(\s+)([A-Za-z_]\w*)",
             bygroups(Keyword.Declaration, Whitespace, Name.Variable)),
            (words(("import", "host", "states", "initial", "override", "from"), suffix=r"\b"), Keyword.Namespace),
            (words(("base", "decay", "stimulus", "inhibitor", "init", "every", "on", "enter"), suffix=r"\b"),
             Keyword),
            (words(("when", "unless", "if", "then", "else", "for", "in", "where", "and", "or", "not"),
                   suffix=r"\b"), Keyword.Reserved),
            (words(("true", "false"), suffix=r"\b"), Keyword.Constant),
            (words(("received",), suffix=r"\b"), Name.Builtin.Pseudo),
            (words(tuple(FUNCTIONS), suffix=r"\b(?=\s*\()"), Name.Builtin),
            (r"[0-9]+(\.[0-9]+)?([eE][+-]?[0-9]+)?", Number),
            (r"->|\.\.|<=|>=|==|!=|\*\*|[-+*/<>=]", Operator),
            (r"[{}()\[\],:.]", Punctuation),
            (r"[A-Za-z_]\w*", Name),
            (r".", Text),
        ]
    }
