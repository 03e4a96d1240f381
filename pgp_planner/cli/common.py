"""Arguments shared by the CLIs: the search options."""

from __future__ import annotations

import argparse

from pgp_planner.pomcpow.options import POMCPOWOptions


def add_search_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags for the POMCPOW options (defaults: the paper's light-dark unguided setting)."""
    d = POMCPOWOptions()
    group = parser.add_argument_group("search")
    group.add_argument("--simulations", type=int, default=d.num_simulations)
    group.add_argument("--ucb", type=float, default=d.exploration, help="UCB constant c")
    group.add_argument("--widening", type=float, nargs=4, metavar=("KA", "AA", "KO", "AO"),
                       default=[d.k_action, d.alpha_action, d.k_observation,
                                d.alpha_observation])
    group.add_argument("--max-depth", type=int, default=d.max_depth)
    group.add_argument("--discount", type=float, default=d.discount)


def search_options(args: argparse.Namespace) -> POMCPOWOptions:
    """The options the flags describe."""
    k_a, alpha_a, k_o, alpha_o = args.widening
    return POMCPOWOptions(num_simulations=args.simulations, exploration=args.ucb,
                          k_action=k_a, alpha_action=alpha_a, k_observation=k_o,
                          alpha_observation=alpha_o, max_depth=args.max_depth,
                          discount=args.discount)
