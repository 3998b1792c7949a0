"""A declared field's balance written as one equation, read into its parts.

    "dt(c) + div(c*v) = div(D*grad(c)) + k*(J - 1) - r*c"

is the balance s dc/dt + div(c v) = div(Gamma grad c) + q of docs/model.md
section 12 in the style of py-pde and Dedalus.  The text is read with
:func:`ast.parse` (never eval) as ``left = right``, each side a sum of terms:

* ``dt(c)``: the storage term, on the left with coefficient 1 (required: every
  declared field has it; a steady scene drops it);
* ``div(c*v)`` (or ``div(v*c)``): the convection with the flow's face fluxes,
  on the left with coefficient 1 (absent: ``transport = false``);
* ``div(Gamma*grad(c))``, ``div(grad(c)*Gamma)`` or ``div(grad(c))``: diffusion
  with the diffusivity Gamma (an expression), on the right with a plus sign
  (several add up);
* any other term: part of the source q (moved to the right with its sign).

Anything else that names ``dt``, ``div``, ``grad`` or ``v`` (a coefficient on
``dt(c)``, ``grad`` outside ``div``, the divergence of another field,
anti-diffusion) is refused by name.  The source and the diffusivity come out
as expression texts for the law parser, which checks their names.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass

from fipymodel.parameter import ParameterError

__all__ = ["EquationParts", "OPERATORS", "parse_equation"]

#: the operator names an equation may use, and the velocity
OPERATORS = ("dt", "div", "grad", "v")


@dataclass(frozen=True)
class EquationParts:
    """What an equation says, in the keys of a field's table."""

    source: str
    diffusivity: str | None
    transport: bool


def _split(text: str, what: str) -> tuple[str, str]:
    """The two sides of ``left = right`` (exactly one ``=`` that is not ``==``, ``<=``, ...)."""
    positions = [m.start() for m in re.finditer(r"(?<![=<>!])=(?!=)", text)]
    if len(positions) != 1:
        raise ParameterError(f"{what} {text!r} must have the form 'left = right' with one "
                             f"'=' (found {len(positions)})")
    i = positions[0]
    return text[:i], text[i + 1:]


def _terms(side: str, what: str) -> list[tuple[int, ast.AST, str]]:
    """``(sign, node, source text)`` of each term of a sum."""
    try:
        tree = ast.parse(side.strip(), mode="eval")
    except SyntaxError as exc:
        raise ParameterError(f"{what}: cannot read {side.strip()!r} ({exc.msg})") from None
    text = side.strip()
    out, stack = [], [(1, tree.body)]
    while stack:
        sign, node = stack.pop()
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
            stack.append((sign if isinstance(node.op, ast.Add) else -sign, node.right))
            stack.append((sign, node.left))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            stack.append((-sign if isinstance(node.op, ast.USub) else sign, node.operand))
        else:
            out.append((sign, node, ast.get_source_segment(text, node) or ""))
    return out


def _call(node: ast.AST, name: str) -> ast.AST | None:
    """The one argument of ``name(argument)``, or None."""
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == name
            and len(node.args) == 1 and not node.keywords):
        return node.args[0]
    return None


def _is_name(node: ast.AST, name: str) -> bool:
    return isinstance(node, ast.Name) and node.id == name


def _product_of(node: ast.AST, a: str, b: str) -> bool:
    """Whether ``node`` is ``a*b`` or ``b*a``."""
    return (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult)
            and sorted(getattr(n, "id", "") for n in (node.left, node.right)) == sorted((a, b)))


def _operators_in(node: ast.AST) -> list[str]:
    return sorted({n.id for n in ast.walk(node) if isinstance(n, ast.Name) and n.id in OPERATORS})


def _diffusivity(argument: ast.AST, field: str, text: str) -> str | None:
    """Gamma of ``div(Gamma*grad(c))``, "1" of ``div(grad(c))``, None if not that form."""
    inner = _call(argument, "grad")
    if inner is not None:
        return "1" if _is_name(inner, field) else None
    if isinstance(argument, ast.BinOp) and isinstance(argument.op, ast.Mult):
        for grad, gamma in ((argument.right, argument.left), (argument.left, argument.right)):
            inner = _call(grad, "grad")
            if inner is not None and _is_name(inner, field) and not _operators_in(gamma):
                return ast.get_source_segment(text, gamma)
    return None


def parse_equation(text: str, field: str) -> EquationParts:
    """The source, diffusivity and transport of the balance of ``field`` written as ``text``."""
    what = f"field {field!r}: equation"
    if not isinstance(text, str) or not text.strip():
        raise ParameterError(f"{what}={text!r} must be a text 'dt({field}) + ... = ...'")
    sides = _split(text, what)
    storage, convection, gammas, source = 0, 0, [], []
    for on_left, side in zip((True, False), sides):
        side_text = side.strip()
        for sign, node, segment in _terms(side, what):
            right_sign = -sign if on_left else sign        # the term's sign on the right
            stored = _call(node, "dt")
            if stored is not None and _is_name(stored, field):
                if right_sign != -1:
                    raise ParameterError(f"{what}: dt({field}) must stand on the left with "
                                         f"coefficient 1 (it is the storage term)")
                storage += 1
                continue
            argument = _call(node, "div")
            if argument is not None:
                if _product_of(argument, field, "v"):
                    if right_sign != -1:
                        raise ParameterError(f"{what}: div({field}*v) must stand on the left "
                                             "with coefficient 1 (the convection term)")
                    convection += 1
                    continue
                gamma = _diffusivity(argument, field, side_text)
                if gamma is not None:
                    if right_sign != 1:
                        raise ParameterError(f"{what}: {segment!r} is anti-diffusion; a "
                                             f"diffusion term is +div(Gamma*grad({field})) on "
                                             "the right (Gamma >= 0)")
                    gammas.append(gamma)
                    continue
                raise ParameterError(f"{what}: {segment!r} is not a term a declared balance "
                                     f"has; div takes {field}*v (convection) or "
                                     f"Gamma*grad({field}) (diffusion)")
            used = _operators_in(node)
            if used:
                raise ParameterError(f"{what}: the term {segment!r} uses {', '.join(used)} "
                                     f"outside the forms dt({field}), div({field}*v) and "
                                     f"div(Gamma*grad({field})); write it in one of them "
                                     "(a coefficient on dt or div is not supported)")
            source.append(("- " if right_sign < 0 else "+ ") + f"({segment})")
    if storage != 1 or convection > 1:
        problem = (f"has no dt({field}) term: every declared field has its storage term "
                   f"on the left (a steady scene drops it); write 'dt({field}) + ...'"
                   if storage == 0 else "repeats a term: dt and div(c*v) appear once each")
        raise ParameterError(f"{what} {text!r} {problem}")
    body = " ".join(source).lstrip("+ ") if source else "0"
    return EquationParts(source=body, transport=convection == 1,
                         diffusivity=" + ".join(f"({g})" for g in gammas) if gammas else None)
