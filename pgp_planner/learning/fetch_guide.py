"""The network guide on the fetching domain: proposed 8-D tokens become real FetchActions.

A token [kind, x, y, z, nx, ny, nz, dyaw] is decoded against the simulation's particle,
projected onto what the random sampler could have drawn (the CVAE's continuous tokens
rarely land exactly on a face the cup fits or a free release pose: 95% of them fell back
to the random sampler when taken literally, docs/fetch_learning.md):
- kind < 0.5: PICK of the object whose top face lies nearest the proposed contact, at the
  point nearest the proposal where the cup fits that face (the proposal itself first,
  then a grid over the face);
- otherwise PLACE of the held object at the proposed (x, y), or the nearest of rings of
  points around it where the released object is clear, on the surface below, with yaw
  change dyaw, if (x, y) lies in the sampler's regions (the goal square, the shelf area).
The domain's samplers then add IK and a motion plan for at most TokenProjection.motions
candidates; when none has one the guide falls back to the random sampler (and counts
it); the realiser counts why.

Or the other way round (readings "candidates" and "q_candidates", CandidateChooser): the
random sampler's own contact / release tests draw K candidates that the robot can use,
the policy ranks them by its likelihood (or the value by Q~(h, a)), and the best with a
motion is proposed, or ("sampled_" readings) one drawn by softmax of the scores, which
keeps the sampler's spread (on the 64 test scenes the drawn reading fetched 40/64, the
argmax 10/64, docs/fetch_learning.md); the networks and their losses are unchanged, only
where they are read.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgp_fetch.config import FetchConfig
from pgp_fetch.domain import FetchDomain
from pgp_fetch.sampling import (
    contact_on_top,
    goal_half_extent,
    in_place_regions,
    pick_contacts,
    place_releases,
    realise_pick,
    realise_place,
    realise_release,
)
from pgp_fetch.types import FetchAction, FetchState, ObjectPose, pick_token, place_token
from pgp_planner.learning.checkpoint import load_checkpoint
from pgp_planner.learning.fetch_data import candidates_batch, history_batch
from pgp_planner.learning.guide import NetworkGuide, Scorer
from pgp_planner.learning.models import PolicyNetwork, ValueNetwork
from pgp_planner.learning.pipeline import POLICY_FILE, VALUE_FILE
from pgp_planner.planner_config import PROPOSAL_READINGS
from pgp_planner.pomcpow.hooks import ActionProposal, RandomProposal
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import SearchTree
from pgp_world.fixtures import in_goal_square, support_height


@dataclass(frozen=True)
class TokenProjection:
    """How far a token is moved onto a realisable action."""

    face_grid: int = 7
    """Points per side of the grid over the PICKed object's top face (within +-0.45 of
    its size about the centre), tried nearest the proposal first."""
    place_step: float = 0.02
    """Spacing (m) of the rings of release centres around the projected PLACE ..."""
    place_rings: int = 3
    """... and how many rings (8 centres on ring k)."""
    motions: int = 3
    """Candidates that pass the cheap tests whose IK and motion are tried, at most."""
    enabled: bool = False
    """True moves tokens as above; False (the default) takes them literally (the proposal
    itself, nothing moved). Projected, the shipped unknown-class policy's proposals were
    realised far more often and the search fetched far less often: 4 of 16 validation
    scenes against 10 of 16 literally (docs/fetch_learning.md, "Proposals the robot can
    use"): the proposals are poor, and literally the random sampler makes nearly all of
    them."""


class FetchTokenRealiser:
    """Callable token -> FetchAction | None for NetworkGuide.realise."""

    def __init__(self, domain: FetchDomain, projection: TokenProjection | None = None
                 ) -> None:
        self.domain = domain
        self.projection = projection or TokenProjection()
        self.rejections: Counter[str] = Counter()
        """Why tokens were rejected: wrong_kind, off_face (no point of the face fits the
        cup), no_motion (pick), off_support, no_clear_place (projected: no clear centre
        near it), no_place (no clear release with a motion)."""
        self.projected: Counter[str] = Counter()
        """Realised tokens that had to be moved: pick, place."""

    def __call__(self, token: np.ndarray, state: FetchState,
                 rng: FastRng) -> FetchAction | None:
        domain = self.domain
        domain.show(state)
        seed = int(rng.random() * 2**31)
        pick = token[0] < 0.5
        if pick == (state.held >= 0):
            self.rejections["wrong_kind"] += 1
            return None
        return self._pick(token, state, seed) if pick else self._place(token, state, seed)

    def _pick(self, token: np.ndarray, state: FetchState, seed: int) -> FetchAction | None:
        """PICK of the object nearest the proposed contact, at the point nearest it where
        the cup fits the top face."""
        d = self.domain
        point = token[1:4]
        tops = [(i, o.position + np.array([0.0, 0.0, o.size[2] / 2]))
                for i, o in enumerate(state.objects) if i != state.held]
        index, top = min(tops, key=lambda item: float(np.linalg.norm(item[1] - point)))
        tries = 0
        for k, xy in enumerate(self._face_points(state.objects[index], point[:2])):
            contact = contact_on_top(d.world, index, xy, float(top[2]), d.config)
            if contact is None:
                continue
            action = realise_pick(d.world, d.planner, state, index, *contact, d.config, seed)
            if action is not None:
                self.projected["pick"] += k > 0
                return action
            tries += 1
            if tries >= self.projection.motions:
                self.rejections["no_motion"] += 1
                return None
        self.rejections["off_face" if tries == 0 else "no_motion"] += 1
        return None

    def _face_points(self, pose: ObjectPose, xy: np.ndarray) -> list[np.ndarray]:
        """The proposed xy, then a grid over the object's top face, nearest xy first."""
        if not self.projection.enabled:
            return [np.asarray(xy, dtype=float)]
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        axis = np.linspace(-0.45, 0.45, self.projection.face_grid)
        local = np.array([(fx * pose.size[0], fy * pose.size[1]) for fx in axis for fy in axis])
        grid = pose.position[:2] + local @ np.array([[c, s], [-s, c]])
        order = np.argsort(np.linalg.norm(grid - xy, axis=1), kind="stable")
        return [np.asarray(xy, dtype=float), *grid[order]]

    def _place(self, token: np.ndarray, state: FetchState, seed: int) -> FetchAction | None:
        """PLACE of the held object at the proposed (x, y), or the nearest clear centre
        around it, on the surface below, if (x, y) lies in the sampler's regions. One
        between them (the CVAE, trained on both, also proposes beside the goal table,
        where the object would fall) is rejected, not moved to the nearest border:
        projected there, every such PLACE landed on one spot at the shelf's front edge,
        and on validation demo seeds 103 and 106 the robot picked and placed one object
        there until the horizon."""
        d = self.domain
        height = float(state.objects[state.held].size[2])
        dyaw = math.remainder(float(token[7]), 2 * math.pi)
        centre = np.array(token[1:3], dtype=float)
        if not in_place_regions(*centre, d.config):
            self.rejections["off_support"] += 1
            return None
        if not self.projection.enabled:  # the token as it is: one release test, in here
            position = place_position(float(centre[0]), float(centre[1]), height, d.config)
            action = realise_place(d.world, d.planner, state, position, dyaw, d.config, seed)
            if action is None:
                self.rejections["no_place"] += 1
            return action
        tries, clear = 0, 0
        for k, xy in enumerate(self._place_points(centre)):
            position = place_position(float(xy[0]), float(xy[1]), height, d.config)
            release = d.release_pose(state, position, dyaw)
            if release is None:
                continue
            clear += 1
            action = realise_release(d.world, d.planner, state, position, dyaw, release,
                                     d.config, seed)
            if action is not None:
                self.projected["place"] += k > 0
                return action
            tries += 1
            if tries >= self.projection.motions:
                break
        self.rejections["no_place" if clear else "no_clear_place"] += 1
        return None

    def _place_points(self, centre: np.ndarray) -> list[np.ndarray]:
        """centre, then rings of centres around it in the same region, nearest first."""
        config, step = self.domain.config, self.projection.place_step
        in_goal = in_goal_square(centre, goal_half_extent(config))
        points = [centre]
        for k in range(1, self.projection.place_rings + 1):
            for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1),
                           (-1, -1)):
                xy = centre + k * step * np.array([dx, dy])
                if in_place_regions(*xy, config) and \
                        in_goal_square(xy, goal_half_extent(config)) == in_goal:
                    points.append(xy)
        return points


@dataclass(frozen=True)
class CandidateChoice:
    """How many sampler candidates the networks choose among."""

    candidates: int = 8
    """Candidates drawn per proposal, each by a fresh run of the sampler's contact /
    release tests (pick_contacts, place_releases), so they follow the random sampler's
    distribution before IK and motion."""
    motions: int = 3
    """Candidates whose IK and motion are tried, best scored first, before falling back."""
    score_yaw: bool = True
    """False: PLACE candidates are scored with one common yaw change (0), so they are
    ranked by where they release, not by how far they turn the object (the CVAE's density
    over raw tokens is dominated by the uniform +-pi yaw); the chosen PLACE keeps its
    sampled yaw."""
    places: bool = True
    """False: only PICKs are chosen; a PLACE proposal falls back to the random sampler
    (counted: place_left_to_sampler)."""
    temperature: float | None = None
    """None: the best-scored candidates are tried first (argmax); else they are tried in
    an order drawn with probabilities softmax(score / temperature), without replacement
    (sampling-importance-resampling of the sampler's candidates, as the preference
    policy's targets weight them), so a node's proposals keep the sampler's spread."""


class CandidateChooser:
    """NetworkGuide.choose on the fetching domain: the best of K feasible sampler
    candidates under the guide's scorer (the policy's ELBO, or Q~). Every proposal is of
    the particle's kind (PICK with a free cup, else PLACE) and passes the sampler's face /
    clearance tests, so a fallback means only that no candidate had an IK and motion (or
    the tests found none). The best of K samples the sampler's distribution tilted toward
    the networks; with the shipped networks that tilt fetched far less than the literal
    reading (docs/fetch_learning.md, "Proposals chosen among the sampler's candidates")."""

    def __init__(self, domain: FetchDomain, choice: CandidateChoice | None = None) -> None:
        self.domain = domain
        self.choice = choice or CandidateChoice()
        self.rejections: Counter[str] = Counter()
        """Why a proposal fell back: no_candidate (the tests found none), no_motion."""

    def __call__(self, score: Scorer, state: FetchState, rng: FastRng
                 ) -> FetchAction | None:
        d = self.domain
        d.show(state)
        pick = state.held < 0
        if not pick and not self.choice.places:
            self.rejections["place_left_to_sampler"] += 1
            return None
        drawn = [self._draw(state, rng, pick) for _ in range(self.choice.candidates)]
        drawn = [c for c in drawn if c is not None]
        if not drawn:
            self.rejections["no_candidate"] += 1
            return None
        scores = score(np.stack([
            pick_token(*c[1:]) if pick else
            place_token(c[0], c[1] if self.choice.score_yaw else 0.0) for c in drawn]))
        for k in self._order(np.asarray(scores, dtype=np.float64), rng):
            seed = int(rng.random() * 2**31)
            if pick:
                index, point, normal = drawn[k]
                action = realise_pick(d.world, d.planner, state, index, point, normal,
                                      d.config, seed)
            else:
                action = realise_release(d.world, d.planner, state, *drawn[k], d.config,
                                         seed)
            if action is not None:
                return action
        self.rejections["no_motion"] += 1
        return None

    def _order(self, scores: np.ndarray, rng: FastRng) -> np.ndarray:
        """The candidates whose motions are tried, in order (at most choice.motions)."""
        if self.choice.temperature is None:
            return np.argsort(-scores, kind="stable")[:self.choice.motions]
        # Gumbel-top-k: an ordering drawn by softmax(score / T) without replacement
        uniform = np.array([rng.random() for _ in scores])
        gumbel = -np.log(-np.log(np.clip(uniform, 1e-12, 1.0 - 1e-12)))
        keys = scores / self.choice.temperature + gumbel
        return np.argsort(-keys, kind="stable")[:self.choice.motions]

    def _draw(self, state: FetchState, rng: FastRng, pick: bool) -> tuple | None:
        """One candidate by a fresh run of the sampler's tests (None: none passed)."""
        d = self.domain
        tests = (pick_contacts(d.world, state, rng, d.config) if pick
                 else place_releases(d.world, state, rng, d.config))
        return next(tests, None)


class GoalPlaceFirst:
    """An ActionProposal: the first action proposed at a belief node whose particle holds
    a target is a PLACE in the goal region (the domain's sampler); every other proposal is
    the inner one's, so the search always weighs the action that ends the task, which a
    policy trained on few trees can leave out altogether (docs/fetch_learning.md)."""

    def __init__(self, domain: FetchDomain, inner: ActionProposal) -> None:
        self.domain, self.inner = domain, inner

    def propose(self, tree: SearchTree, belief_node: int, state: FetchState,
                rng: FastRng) -> FetchAction | None:
        if not tree.b_children[belief_node] and state.held >= 0 \
                and state.objects[state.held].is_target:
            action = self.domain.sample_goal_place(state, rng)
            if action is not None:
                return action
        return self.inner.propose(tree, belief_node, state, rng)


def place_position(x: float, y: float, height: float, config: FetchConfig) -> np.ndarray:
    """Centre of an object of this height released at (x, y) on the surface below it:
    the goal top inside the goal square, else the shelf."""
    return np.array([x, y, support_height(x, y) + height / 2 + config.place_drop])


def load_fetch_networks(model_dir: Path) -> tuple[ValueNetwork, PolicyNetwork]:
    """value.pt and policy.pt of one trained fetching method."""
    value, _ = load_checkpoint(Path(model_dir) / VALUE_FILE)
    policy, _ = load_checkpoint(Path(model_dir) / POLICY_FILE)
    if not isinstance(value, ValueNetwork) or not isinstance(policy, PolicyNetwork):
        raise ValueError(f"{model_dir}: expected a value and a policy checkpoint")
    if value.config.encoder.observation_encoder != "image":
        raise ValueError(f"{model_dir}: not a fetching (image-encoder) model")
    return value, policy


CANDIDATE_READINGS: dict[str, tuple[str, CandidateChoice]] = {
    "candidates": ("policy", CandidateChoice()),
    "position_candidates": ("policy", CandidateChoice(score_yaw=False)),
    "pick_candidates": ("policy", CandidateChoice(places=False)),
    "q_candidates": ("value", CandidateChoice()),
    "sampled_candidates": ("policy", CandidateChoice(temperature=1.0)),
    "sampled_q_candidates": ("value", CandidateChoice(temperature=1.0)),
}
"""The readings that choose among sampler candidates: (scorer, how they are chosen)."""


def fetch_guide(domain: FetchDomain, value: ValueNetwork, policy: PolicyNetwork | None,
                prior_fraction: float = 0.0, reading: str = "literal") -> NetworkGuide:
    """V~ at new leaves and the policy as the proposal (mixed with the domain's random
    sampler at prior_fraction), read as `reading` (one of PROPOSAL_READINGS) in domain's
    world."""
    if reading not in PROPOSAL_READINGS:
        raise ValueError(f"reading must be one of {PROPOSAL_READINGS}, not {reading!r}")
    choice = CANDIDATE_READINGS.get(reading)
    chooser = None if choice is None else CandidateChooser(domain, choice[1])
    realiser = (None if chooser is not None else
                FetchTokenRealiser(domain, TokenProjection(enabled=reading == "projected")))
    return NetworkGuide(value, policy, random_proposal=RandomProposal(domain),
                        batcher=history_batch, realise=realiser,
                        prior_fraction=prior_fraction, choose=chooser,
                        choose_by="policy" if choice is None else choice[0],
                        candidate_batcher=candidates_batch)


def proposal_rejections(guide: NetworkGuide) -> Counter[str]:
    """Why the guide's proposals fell back (its realiser's or chooser's counts)."""
    reader = guide.choose if guide.choose is not None else guide.realise
    return Counter(getattr(reader, "rejections", {}))
