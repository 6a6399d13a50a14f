"""Solid regions: a boolean tree of polynomial inequalities, parsed safely.

Grammar (words are case-sensitive; precedence low to high: or, xor, and, not)::

    condition  := xor { 'or' xor }
    xor        := conj { 'xor' conj }
    conj       := negation { 'and' negation }
    negation   := 'not' negation | '(' condition ')' | comparison
    comparison := polynomial ('<' | '<=' | '>' | '>=') polynomial

A parenthesis opens a boolean group when a comparison or a word sits anywhere inside it (a
polynomial holds neither, so ``((x < 1))`` is a group in a group); otherwise it belongs to the
polynomial (``(x-2)^2 + y^2 < 4``). Each side is read by
:func:`raytrace.algebra.parse_polynomial`; nothing is ever evaluated as Python. ``<`` and
``<=`` describe the same solid (the boundary has no volume), as do ``>`` and ``>=``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .. import config
from .expr import ExpressionError, parse_polynomial
from .poly import Polynomial

#: limits on the tree (the kernel evaluates it per ray segment with a fixed-size stack)
MAX_LEAVES = config.MAX_REGION_LEAVES
MAX_NODES = 64

WORDS = ("and", "or", "xor", "not")


@dataclass(frozen=True)
class Leaf:
    """``polynomial < 0`` (sign -1) or ``polynomial > 0`` (sign +1)."""

    polynomial: Polynomial
    sign: int
    text: str


@dataclass(frozen=True)
class Node:
    op: str  # "and", "or", "xor" (two children) or "not" (one)
    children: tuple


Condition = Leaf | Node

_TOKEN = re.compile(r"\s*(?:(?P<word>\b(?:and|or|xor|not)\b)|(?P<cmp><=|>=|<|>|==|=)"
                    r"|(?P<lp>\()|(?P<rp>\))|(?P<text>[^()<>=]+?(?=\b(?:and|or|xor|not)\b|[()<>=]|$)))")


@dataclass(frozen=True)
class _Tok:
    kind: str  # word, cmp, lp, rp, text, end
    text: str
    start: int  # 0-based offset in the condition text
    end: int


def _tokenize(text: str) -> list[_Tok]:
    tokens, i = [], 0
    while i < len(text):
        if text[i].isspace():
            i += 1
            continue
        m = _TOKEN.match(text, i)
        if not m or m.end() == i:
            raise ExpressionError(f"unexpected character {text[i]!r}", i + 1)
        kind = m.lastgroup
        start = m.start(kind)
        tokens.append(_Tok(kind, m.group(kind), start, m.end(kind)))
        i = m.end()
    tokens.append(_Tok("end", "", len(text), len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.toks = _tokenize(text)
        self.pos = 0
        self.leaves = 0
        self.nodes = 0
        self.depth = 0

    @property
    def tok(self) -> _Tok:
        return self.toks[self.pos]

    def _error(self, message: str, tok: _Tok | None = None) -> ExpressionError:
        return ExpressionError(message, (tok or self.tok).start + 1)

    def _node(self, op: str, children: tuple) -> Node:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise self._error(f"more than {MAX_NODES} boolean operators")
        return Node(op, children)

    def condition(self) -> Condition:
        node = self.xor()
        while self.tok.kind == "word" and self.tok.text == "or":
            self.pos += 1
            node = self._node("or", (node, self.xor()))
        return node

    def xor(self) -> Condition:
        node = self.conj()
        while self.tok.kind == "word" and self.tok.text == "xor":
            self.pos += 1
            node = self._node("xor", (node, self.conj()))
        return node

    def conj(self) -> Condition:
        node = self.negation()
        while self.tok.kind == "word" and self.tok.text == "and":
            self.pos += 1
            node = self._node("and", (node, self.negation()))
        return node

    def negation(self) -> Condition:
        t = self.tok
        self.depth += 1
        if self.depth > config.MAX_NESTING:
            raise self._error(f"condition nested more than {config.MAX_NESTING} levels deep")
        try:
            if t.kind == "word" and t.text == "not":
                self.pos += 1
                return self._node("not", (self.negation(),))
            if t.kind == "lp" and self._boolean_group():
                self.pos += 1
                inner = self.condition()
                if self.tok.kind != "rp":
                    raise self._error("expected ')' closing the group opened", t)
                self.pos += 1
                return inner
            return self.comparison()
        finally:
            self.depth -= 1

    def _boolean_group(self) -> bool:
        """Whether the '(' at pos holds a comparison or a word before it closes."""
        depth = 0
        for tok in self.toks[self.pos:]:
            if tok.kind == "lp":
                depth += 1
            elif tok.kind == "rp":
                depth -= 1
                if depth == 0:
                    return False
            elif tok.kind in ("word", "cmp"):
                return True
            elif tok.kind == "end":
                return False
        return False

    def _side(self) -> tuple[Polynomial, int, int]:
        """A polynomial: tokens up to a word, a comparison or an unmatched ')'."""
        first = self.tok
        depth = 0
        while True:
            t = self.tok
            if t.kind in ("word", "cmp", "end") or (t.kind == "rp" and depth == 0):
                break
            depth += {"lp": 1, "rp": -1}.get(t.kind, 0)
            self.pos += 1
        if self.tok is first:
            if first.kind == "end":
                raise self._error("expected an inequality such as x^2 + y^2 < 1")
            raise self._error(f"expected a polynomial before {first.text!r}")
        start, end = first.start, self.toks[self.pos - 1].end
        try:
            return parse_polynomial(self.text[start:end]), start, end
        except ExpressionError as exc:
            column = None if exc.column is None else start + exc.column
            raise ExpressionError(exc.message, column) from None

    def comparison(self) -> Leaf:
        lhs, start, _ = self._side()
        op = self.tok
        if op.kind != "cmp":
            raise self._error("expected <, <=, > or >= after the polynomial"
                              if op.kind != "end" else
                              "a polynomial alone is not a region: compare it, e.g. f < 0")
        if op.text in ("=", "=="):
            raise self._error("a region needs < or > (a solid); for the surface f = 0 use "
                              "type = \"algebraic\"", op)
        self.pos += 1
        rhs, _, end = self._side()
        if self.tok.kind == "cmp":
            raise self._error("chained comparisons are ambiguous; join them with 'and'")
        poly = lhs - rhs
        if poly.is_constant():
            raise self._error("this comparison does not involve x, y or z", op)
        self.leaves += 1
        if self.leaves > MAX_LEAVES:
            raise self._error(f"more than {MAX_LEAVES} inequalities")
        return Leaf(poly, -1 if op.text.startswith("<") else 1, self.text[start:end].strip())


def parse_condition(text: str) -> Condition:
    """Parse ``"(x^2+y^2-4)*((x-2)^2+y^2-4) < 0"`` or a boolean tree of such inequalities.

    Raises :class:`ExpressionError` with the 1-based column of the fault.
    """
    if not isinstance(text, str):
        raise ExpressionError("a region must be a string")
    if len(text) > config.MAX_EQUATION_LENGTH:
        raise ExpressionError(f"condition of {len(text)} characters is too long "
                              f"(at most {config.MAX_EQUATION_LENGTH})")
    if not text.strip():
        raise ExpressionError("the region is empty")
    parser = _Parser(text)
    tree = parser.condition()
    if parser.tok.kind != "end":
        t = parser.tok
        raise parser._error("unmatched ')'" if t.kind == "rp" else f"unexpected {t.text!r}")
    return tree


def leaves(tree: Condition) -> list[Leaf]:
    """The inequalities of ``tree`` left to right."""
    if isinstance(tree, Leaf):
        return [tree]
    return [leaf for child in tree.children for leaf in leaves(child)]


def format_condition(tree: Condition) -> str:
    """The tree written back with every group in parentheses (for ``raytrace info``)."""
    if isinstance(tree, Leaf):
        return f"({tree.polynomial}) {'<' if tree.sign < 0 else '>'} 0"
    if tree.op == "not":
        return f"not {format_condition(tree.children[0])}"
    a, b = (format_condition(c) for c in tree.children)
    return f"({a} {tree.op} {b})"
