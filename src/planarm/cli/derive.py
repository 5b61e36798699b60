"""``planarm derive``: M, C and G derived symbolically (Euler-Lagrange, SymPy), for
``--links N`` links or, with ``--arm FILE``, for as many links as that arm has."""

from __future__ import annotations

import argparse
import json

from ._common import AddCommand, UsageError, arm_of


#: The most links ``planarm derive`` takes: SymPy's time about doubles or triples with
#: each link (7 links take tens of seconds), and beyond this the command would seem to hang.
#: :func:`planarm.symbolic.derive` itself has no bound.
MAX_LINKS = 8


def register(add: AddCommand) -> None:
    sp = add("derive", cmd_derive, "derive M, C, G symbolically (Euler-Lagrange, SymPy)")
    sp.add_argument("--links", type=int, default=None,
                    help=f"number of links, 1-{MAX_LINKS} (default 3, or the --arm file's)")
    sp.add_argument("--latex", action="store_true", help="print LaTeX")


def cmd_derive(args: argparse.Namespace) -> None:
    from .. import symbolic

    if args.links is not None and args.links < 1:
        raise UsageError(f"--links: expected an integer >= 1, got {args.links}")
    if args.arm:  # the symbols do not depend on the values; the number of links does
        n = arm_of(args).n
        if args.links is not None and args.links != n:
            raise UsageError(f"--links {args.links}: {args.arm} has {n} links")
        args.links = n
    elif args.links is None:
        args.links = 3
    if args.links > MAX_LINKS:
        given = f"--arm {args.arm} ({args.links} links)" if args.arm else f"--links {args.links}"
        raise UsageError(
            f"{given}: the command line derives at most {MAX_LINKS} links "
            "(the derivation's time grows two- to threefold with each link; "
            "planarm dynamics evaluates M, C and G numerically for any number)")
    d = symbolic.derive(args.links)
    if args.json:
        print(json.dumps({"links": args.links, "M": [[str(e) for e in row] for row in d.M.tolist()],
                          "C": [[str(e) for e in row] for row in d.C.tolist()],
                          "G": [str(e) for e in d.G]}))
    elif args.latex:
        print(symbolic.to_latex(d))
    else:
        print(d.pretty())
