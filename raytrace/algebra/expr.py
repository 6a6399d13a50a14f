"""A small, safe parser for polynomial equations in x, y, z.

Grammar (whitespace is ignored; ``**`` is a synonym of ``^``; juxtaposition multiplies)::

    equation := sum [ '=' sum ]
    sum      := ['+'|'-'] product { ('+'|'-') product }
    product  := power { ['*'|'/'] power }          # '/' only by a non-zero constant
    power    := atom [ '^' exponent ]              # exponent: a constant non-negative integer
    atom     := number | 'x' | 'y' | 'z' | '(' sum ')' | ('+'|'-') atom
    number   := digits ['.' digits] [('e'|'E') ['+'|'-'] digits]

Numbers are read exactly (``0.1`` is 1/10). Nothing is ever evaluated as Python: the text is
tokenized and parsed here, and arithmetic happens on exact FLINT polynomials. Every size that
could make the process hang or run out of memory (text length, nesting, literal length, degree,
coefficient size) is checked *before* the work is done.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

from .. import config
from .poly import Polynomial, constant, gens


class ExpressionError(ValueError):
    """An equation that is not a valid polynomial; ``column`` is 1-based (None: whole text)."""

    def __init__(self, message: str, column: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.column = column

    def __str__(self) -> str:
        if self.column is None:
            return self.message
        return f"{self.message} at column {self.column}"


@dataclass(frozen=True)
class _Token:
    kind: str  # 'num', 'var', 'op', 'end'
    text: str
    column: int


# ASCII digits only: \d alone would read "1\u0663" (an Arabic-Indic 3) as 13
_NUMBER = re.compile(r"(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?", re.ASCII)
_OPERATORS = ("**", "+", "-", "*", "/", "^", "(", ")", "=")


def _tokenize(text: str, variables: str = "xyz") -> list[_Token]:
    tokens: list[_Token] = []
    i = 0
    n = len(text)
    while i < n:
        ch = text[i]
        if ch in " \t\r\n":
            i += 1
            continue
        column = i + 1
        m = _NUMBER.match(text, i)
        if m and ch.isascii():
            literal = m.group(0)
            if len(literal) > config.MAX_NUMBER_DIGITS:
                raise ExpressionError(
                    f"number literal of {len(literal)} characters is too long "
                    f"(at most {config.MAX_NUMBER_DIGITS})", column)
            tokens.append(_Token("num", literal, column))
            i = m.end()
            continue
        if ch in variables:
            tokens.append(_Token("var", ch, column))
            i += 1
            continue
        op = next((o for o in _OPERATORS if text.startswith(o, i)), None)
        if op is not None:
            tokens.append(_Token("op", op if op != "**" else "^", column))
            i += len(op)
            continue
        if ch.isalpha() or ch == "_":
            m = re.compile(r"\w+").match(text, i)  # (only to name the word in the error)
            word = m.group(0) if m else ch
            raise ExpressionError(
                f"unknown name {word!r}; an equation may use only "
                f"{', '.join(variables)}, numbers and + - * / ^ ( ) =", column)
        shown = repr(ch) if ch.isprintable() else f"U+{ord(ch):04X}"
        raise ExpressionError(f"unexpected character {shown}", column)
    tokens.append(_Token("end", "", n + 1))
    return tokens


def parse_number(literal: str, column: int | None = None) -> Fraction:
    """The exact value of an ASCII decimal literal such as ``1.5e-3``; its exponent is checked
    before 10**exponent is built."""
    mantissa, _, exponent = literal.lower().partition("e")
    if len(exponent) > 12:
        raise ExpressionError(f"number {literal[:20]!r}... is out of range (decimal exponent "
                              f"at most {config.MAX_DECIMAL_EXPONENT})", column)
    if exponent and abs(int(exponent)) > config.MAX_DECIMAL_EXPONENT:
        raise ExpressionError(
            f"number {literal!r} is out of range (decimal exponent at most "
            f"{config.MAX_DECIMAL_EXPONENT})", column)
    if mantissa.endswith("."):
        mantissa += "0"
    if mantissa.startswith("."):
        mantissa = "0" + mantissa
    value = Fraction(mantissa)
    if exponent:
        value *= Fraction(10) ** int(exponent)
    return value


def coefficient_bits(poly: Polynomial) -> int:
    """The largest size, in bits, of a numerator or denominator of ``poly``'s coefficients."""
    return max((max(int(c.p).bit_length(), int(c.q).bit_length()) for c in poly.coeffs()),
               default=0)


def _check_bits(bits: int, column: int) -> None:
    if bits > config.MAX_COEFFICIENT_BITS:
        raise ExpressionError(
            f"coefficients would have about {bits} bits (at most "
            f"{config.MAX_COEFFICIENT_BITS}); use fewer or smaller constants", column)


def _constant_value(poly: Polynomial) -> Fraction | None:
    if not poly.is_constant():
        return None
    coeffs = list(poly.coeffs())
    if not coeffs:
        return Fraction(0)
    c = coeffs[0]
    return Fraction(int(c.p), int(c.q))


class _Parser:
    def __init__(self, text: str, variables: str = "xyz") -> None:
        self.tokens = _tokenize(text, variables)
        self.variables = variables
        self.pos = 0
        self.depth = 0
        self.x, self.y, self.z = gens()

    # -- token helpers -------------------------------------------------------------------
    @property
    def tok(self) -> _Token:
        return self.tokens[self.pos]

    def _is(self, op: str) -> bool:
        return self.tok.kind == "op" and self.tok.text == op

    def _advance(self) -> _Token:
        t = self.tokens[self.pos]
        self.pos += 1
        return t

    def _enter(self, column: int) -> None:
        self.depth += 1
        if self.depth > config.MAX_NESTING:
            raise ExpressionError(
                f"expression nested more than {config.MAX_NESTING} levels deep", column)

    def _unexpected(self) -> ExpressionError:
        t = self.tok
        if t.kind == "end":
            return ExpressionError("unexpected end of equation", t.column)
        return ExpressionError(f"unexpected {t.text!r}", t.column)

    # -- grammar ---------------------------------------------------------------------------
    def equation(self) -> Polynomial:
        lhs = self.sum()
        if self._is("="):
            self._advance()
            rhs = self.sum()
            lhs = lhs - rhs
        if self.tok.kind != "end":
            if self._is(")"):
                raise ExpressionError("unmatched ')'", self.tok.column)
            raise self._unexpected()
        return lhs

    def sum(self) -> Polynomial:
        result = self.product()
        while self._is("+") or self._is("-"):
            op = self._advance()
            rhs = self.product()
            result = result + rhs if op.text == "+" else result - rhs
            # a sum's coefficients grow by at most the addend's size: checking after is enough
            _check_bits(coefficient_bits(result), op.column)
        return result

    def _starts_atom(self) -> bool:
        t = self.tok
        return t.kind in ("num", "var") or (t.kind == "op" and t.text == "(")

    def product(self) -> Polynomial:
        result = self.power()
        while True:
            if self._is("*"):
                self._advance()
                rhs = self.power()
                result = self._multiply(result, rhs, self.tok.column)
            elif self._is("/"):
                op = self._advance()
                rhs = self.power()
                value = _constant_value(rhs)
                if value is None:
                    raise ExpressionError(
                        "division by a non-constant expression is not a polynomial", op.column)
                if value == 0:
                    raise ExpressionError("division by zero", op.column)
                result = self._multiply(result, constant(1 / value), op.column)
            elif self._starts_atom():  # implicit multiplication: 3x, xy, 2(x+1)
                column = self.tok.column
                rhs = self.power()
                result = self._multiply(result, rhs, column)
            else:
                return result

    def _multiply(self, a: Polynomial, b: Polynomial, column: int) -> Polynomial:
        """``a * b`` once its degree and coefficient size are known to be within limits."""
        degree = max(a.total_degree(), 0) + max(b.total_degree(), 0)
        if degree > config.MAX_DEGREE:
            raise ExpressionError(
                f"degree {degree} exceeds the supported maximum {config.MAX_DEGREE}", column)
        terms = min(len(a), len(b))  # (a product coefficient is a sum of at most this many)
        _check_bits(coefficient_bits(a) + coefficient_bits(b) + terms.bit_length(), column)
        return a * b

    def power(self) -> Polynomial:
        base = self.atom()
        if not self._is("^"):
            return base
        op = self._advance()
        exponent_column = self.tok.column
        exponent = self._exponent()
        degree = max(base.total_degree(), 0)
        if degree * exponent > config.MAX_DEGREE:
            raise ExpressionError(
                f"degree {degree * exponent} exceeds the supported maximum {config.MAX_DEGREE}",
                op.column)
        value = _constant_value(base)
        if value is None or value not in (0, 1, -1):
            # (a + b)^n: coefficients of n times a's size, times multinomials below terms^n
            terms = max(len(base), 1)
            bits = (coefficient_bits(base) + (terms - 1).bit_length()) * exponent
            if bits > config.MAX_COEFFICIENT_BITS:
                raise ExpressionError(
                    f"this power's coefficients would have about {bits} bits (at most "
                    f"{config.MAX_COEFFICIENT_BITS})", exponent_column)
        return base**exponent

    def _exponent(self) -> int:
        """A constant non-negative integer: a literal, or a parenthesized constant expression."""
        column = self.tok.column
        if self._is("-"):
            raise ExpressionError("negative exponents do not give a polynomial", column)
        if self.tok.kind == "num":
            value = parse_number(self._advance().text, column)
        elif self._is("("):
            value = _constant_value(self.atom())
            if value is None:
                raise ExpressionError("an exponent must be a constant", column)
        else:
            raise self._unexpected()
        if value.denominator != 1:
            raise ExpressionError("an exponent must be a whole number", column)
        if value < 0:
            raise ExpressionError("negative exponents do not give a polynomial", column)
        if self._is("^"):
            raise ExpressionError("write towers of powers with parentheses, e.g. x^(2^3)",
                                  self.tok.column)
        if value > 10**9:  # (so that the degree checks multiply small numbers)
            shown = str(int(value)) if value < 10**15 else "above 10^15"
            raise ExpressionError(f"the exponent {shown} is far beyond the supported degree "
                                  f"{config.MAX_DEGREE}", column)
        return int(value)

    def atom(self) -> Polynomial:
        t = self.tok
        if t.kind == "num":
            self._advance()
            return constant(parse_number(t.text, t.column))
        if t.kind == "var":
            self._advance()
            return (self.x, self.y, self.z)[self.variables.index(t.text)]
        if self._is("("):
            self._advance()
            self._enter(t.column)
            inner = self.sum()
            if not self._is(")"):
                if self.tok.kind == "end":
                    raise ExpressionError("'(' is never closed", t.column)
                raise self._unexpected()
            self._advance()
            self.depth -= 1
            return inner
        if self._is("-") or self._is("+"):
            self._advance()
            self._enter(t.column)
            inner = self.power()
            self.depth -= 1
            return -inner if t.text == "-" else inner
        raise self._unexpected()


def parse_polynomial(text: str, variables: str = "xyz") -> Polynomial:
    """Parse an equation such as ``"(x + 3)*(x^2 + y^2 + z^2 - 1)"`` or ``"x^2 + y^2 = 1"``.

    Returns the exact polynomial ``lhs - rhs``. Raises :class:`ExpressionError` (with the
    1-based column) on anything that is not a polynomial of degree at most
    ``config.MAX_DEGREE``. ``variables`` renames x, y, z (e.g. "st" for the parameters of a
    rational patch, which then become the polynomial's x and y).
    """
    if not isinstance(text, str):
        raise ExpressionError("an equation must be a string")
    if len(text) > config.MAX_EQUATION_LENGTH:
        raise ExpressionError(
            f"equation of {len(text)} characters is too long "
            f"(at most {config.MAX_EQUATION_LENGTH})")
    if not text.strip():
        raise ExpressionError("the equation is empty")
    return _Parser(text, variables).equation()
