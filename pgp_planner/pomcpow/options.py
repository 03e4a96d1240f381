"""The one options record of the POMCPOW search."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class POMCPOWOptions:
    """Every knob of the search; defaults are the paper's light-dark unguided setting."""

    num_simulations: int = 100
    """Simulations per planning call (the budget n)."""
    k_action: float = 0.5
    """Action widening: a new action child while |C(h)| <= k_action * N(h) ** alpha_action."""
    alpha_action: float = 0.5
    k_observation: float = 0.5
    """Observation widening: a new observation while |C(ha)| <= k_obs * N(ha) ** alpha_obs."""
    alpha_observation: float = 0.5
    exploration: float = 50.0
    """UCB1 constant c in Q(ha) + c * sqrt(log N(h) / N(ha))."""
    max_depth: int = 30
    """Actions per simulation (tree part plus rollout); a simulation at this depth returns 0."""
    discount: float = 1.0
    """gamma; 1 suits the paper's finite-horizon episodes, whose score is the plain sum."""
    deadline_s: float | None = None
    """Wall-time budget in seconds; None means the simulation budget alone."""
    check_every: int = 8
    """Simulations between two checks of the deadline and the stop predicate."""
    wave_size: int = 1
    """Simulations descended before their leaves are evaluated in one batch. 1 is exact
    sequential POMCPOW; more lets a network score many leaves per call."""
    virtual_loss: float = 1.0
    """Return assumed for a visit whose leaf is still pending (wave_size > 1), so the
    simulations of one wave spread over the tree; replaced by the real return on backup."""
    seed: int = 0
    """Seed of the search's random stream; the same seed gives the same tree."""
    final_selection: str = "q"
    """The action a call returns: "q", the paper's argmax Q(b, a) over visited root
    children; or "visits", the most visited (ties by Q), robust where the budget is
    small: a child seen once was scored only in the particle it was sampled from."""

    root_proposal_tries: int = 8
    """Proposals (each from a particle drawn anew) before a root without actions gives
    up: one particle may admit no action at all (a fresh particle whose held object has
    no clear release pose), while others do."""

    proposal_particle: str = "simulated"
    """The state a new action is proposed from: "simulated", the particle the simulation
    carries (the usual POMCPOW); or "independent", another particle drawn from the same
    belief node. A state-dependent proposal (fetching: PICK contacts on that particle's
    objects) scores a new action first in the one particle it was made for, where it
    always works; an independent draw makes that first visit an unbiased sample of
    Q(b, a), so a blind grasp at a guessed pose does not look like a sure success."""

    def __post_init__(self) -> None:
        if self.proposal_particle not in ("simulated", "independent"):
            raise ValueError(f"proposal_particle must be 'simulated' or 'independent', got "
                             f"{self.proposal_particle!r}")
        if self.check_every < 1 or self.wave_size < 1 or self.root_proposal_tries < 1:
            raise ValueError("check_every, wave_size and root_proposal_tries must be >= 1")
        if not 0.0 < self.discount <= 1.0:
            raise ValueError("discount must be in (0, 1]")
        if self.final_selection not in ("q", "visits"):
            raise ValueError(f"final_selection must be 'q' or 'visits', got "
                             f"{self.final_selection!r}")
        if min(self.k_action, self.k_observation) <= 0.0:
            raise ValueError("widening constants k must be positive")
