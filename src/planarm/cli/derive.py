"""``planarm derive``: M, C and G derived symbolically (Euler-Lagrange, SymPy)."""

from __future__ import annotations

import json

from ._common import UsageError


def register(add) -> None:
    sp = add("derive", cmd_derive, "derive M, C, G symbolically (Euler-Lagrange, SymPy)")
    sp.add_argument("--links", type=int, default=3, help="number of links (default 3)")
    sp.add_argument("--latex", action="store_true", help="print LaTeX")


def cmd_derive(args) -> None:
    from .. import symbolic

    if args.links < 1:
        raise UsageError(f"--links: expected an integer >= 1, got {args.links}")
    d = symbolic.derive(args.links)
    if args.json:
        print(json.dumps({"links": args.links, "M": [[str(e) for e in row] for row in d.M.tolist()],
                          "C": [[str(e) for e in row] for row in d.C.tolist()],
                          "G": [str(e) for e in d.G]}))
    elif args.latex:
        print(symbolic.to_latex(d))
    else:
        print(d.pretty())
