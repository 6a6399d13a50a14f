"""A small, safe parser for numeric functions of one parameter, e.g. ``"sin(pi s) - 1"``.

For paths of swept surfaces, which need more than polynomials. Grammar (as the equation
parser, plus functions and the constant pi)::

    sum     := ['+'|'-'] product { ('+'|'-') product }
    product := power { ['*'|'/'] power }           # juxtaposition multiplies
    power   := atom [ '^' power ]
    atom    := number | 's' | 'pi' | name '(' sum ')' | '(' sum ')' | ('+'|'-') atom
    name    := sin | cos | tan | exp | log | sqrt | abs

The text is tokenized and parsed here into a tree of numpy operations; nothing is evaluated as
Python. Length and nesting are checked first.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np

from .. import config
from .expr import ExpressionError

_FUNCTIONS: dict[str, Callable] = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp,
                                   "log": np.log, "sqrt": np.sqrt, "abs": np.abs}
_TOKEN = re.compile(r"\s*(?:(?P<num>(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?)|(?P<name>[A-Za-z_]\w*)"
                    r"|(?P<op>\*\*|[-+*/^()]))", re.ASCII)  # (\d alone: any script's digits)

Fn = Callable[[np.ndarray], np.ndarray]


class _Parser:
    def __init__(self, text: str, variable: str) -> None:
        self.tokens: list[tuple[str, str, int]] = []
        i = 0
        while i < len(text):
            if text[i].isspace():
                i += 1
                continue
            m = _TOKEN.match(text, i)
            if not m or m.end() == i:
                shown = repr(text[i]) if text[i].isprintable() else f"U+{ord(text[i]):04X}"
                raise ExpressionError(f"unexpected character {shown}", i + 1)
            kind = m.lastgroup
            value = m.group(kind)
            if kind == "num" and len(value) > config.MAX_NUMBER_DIGITS:
                raise ExpressionError("number literal too long", i + 1)
            self.tokens.append((kind, "^" if value == "**" else value, m.start(kind) + 1))
            i = m.end()
        self.tokens.append(("end", "", len(text) + 1))
        self.pos = 0
        self.depth = 0
        self.variable = variable

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.pos]

    def take(self) -> tuple[str, str, int]:
        tok = self.tokens[self.pos]
        self.pos += 1
        return tok

    def enter(self, column: int) -> None:
        self.depth += 1
        if self.depth > config.MAX_NESTING:
            raise ExpressionError(f"nested more than {config.MAX_NESTING} deep", column)

    def unexpected(self) -> ExpressionError:
        kind, value, column = self.peek()
        if kind == "end":
            return ExpressionError("the expression ends too early", column)
        return ExpressionError(f"unexpected {value!r}", column)

    def sum(self) -> Fn:
        sign = 1.0
        if self.peek()[1] in "+-" and self.peek()[0] == "op":
            sign = -1.0 if self.take()[1] == "-" else 1.0
        first = self.product()
        terms = [(sign, first)]
        while self.peek()[0] == "op" and self.peek()[1] in "+-":
            s = -1.0 if self.take()[1] == "-" else 1.0
            terms.append((s, self.product()))
        if len(terms) == 1 and sign == 1.0:
            return first
        return lambda x, t=tuple(terms): sum(s * f(x) for s, f in t)

    def product(self) -> Fn:
        f = self.power()
        while True:
            kind, value, _ = self.peek()
            if kind == "op" and value in "*/":
                self.take()
                g = self.power()
                f = (lambda x, a=f, b=g: a(x) * b(x)) if value == "*" else \
                    (lambda x, a=f, b=g: a(x) / b(x))
            elif kind in ("num", "name") or (kind == "op" and value == "("):
                g = self.power()
                f = lambda x, a=f, b=g: a(x) * b(x)  # noqa: E731
            else:
                return f

    def power(self) -> Fn:
        base = self.atom()
        if self.peek()[0] == "op" and self.peek()[1] == "^":
            _, _, column = self.take()
            self.enter(column)
            exponent = self.power()
            self.depth -= 1
            return lambda x, a=base, b=exponent: np.power(a(x), b(x))
        return base

    def atom(self) -> Fn:
        kind, value, column = self.peek()
        if kind == "num":
            self.take()
            c = float(value)
            return lambda x, c=c: np.full_like(x, c)
        if kind == "name":
            self.take()
            if value == self.variable:
                return lambda x: x
            if value == "pi":
                return lambda x: np.full_like(x, math.pi)
            if value in _FUNCTIONS:
                if self.peek()[1] != "(":
                    raise ExpressionError(f"{value} needs an argument in parentheses", column)
                self.take()
                self.enter(column)
                inner = self.sum()
                if self.peek()[1] != ")":
                    raise self.unexpected()
                self.take()
                self.depth -= 1
                fn = _FUNCTIONS[value]
                return lambda x, f=fn, g=inner: f(g(x))
            raise ExpressionError(f"unknown name {value!r}; use {self.variable}, pi, numbers, "
                                  f"+ - * / ^ ( ) and {', '.join(_FUNCTIONS)}", column)
        if kind == "op" and value == "(":
            self.take()
            self.enter(column)
            inner = self.sum()
            if self.peek()[1] != ")":
                if self.peek()[0] == "end":
                    raise ExpressionError("'(' is never closed", column)
                raise self.unexpected()
            self.take()
            self.depth -= 1
            return inner
        if kind == "op" and value in "+-":
            self.take()
            self.enter(column)
            inner = self.power()
            self.depth -= 1
            return inner if value == "+" else (lambda x, g=inner: -g(x))
        raise self.unexpected()


def parse_function(text: str, variable: str = "s") -> Fn:
    """Parse ``text`` into a vectorized function of ``variable`` (raises ExpressionError)."""
    if not isinstance(text, str):
        raise ExpressionError("an expression must be a string")
    if len(text) > config.MAX_EQUATION_LENGTH:
        raise ExpressionError("the expression is too long")
    if not text.strip():
        raise ExpressionError("the expression is empty")
    parser = _Parser(text, variable)
    fn = parser.sum()
    if parser.peek()[0] != "end":
        raise parser.unexpected()
    return fn
