"""The object-fetching POMDP (SPEC section 4) on the PyBullet world model."""

from pgp_planner.domains.fetch.belief import BeliefGenerationError, FetchFilter, initial_belief
from pgp_planner.domains.fetch.config import FetchConfig
from pgp_planner.domains.fetch.domain import FetchDomain
from pgp_planner.domains.fetch.episode import (
    Environment,
    FetchEpisode,
    plan_fetch,
    run_fetch_episode,
)
from pgp_planner.domains.fetch.types import (
    ACTION_TOKEN_SIZE,
    PICK,
    PLACE,
    FetchAction,
    FetchObservation,
    FetchState,
    ObjectPose,
    action_token,
    image_from_vector,
    observation_vector,
)

__all__ = [
    "ACTION_TOKEN_SIZE",
    "PICK",
    "PLACE",
    "BeliefGenerationError",
    "Environment",
    "FetchAction",
    "FetchConfig",
    "FetchDomain",
    "FetchEpisode",
    "FetchFilter",
    "FetchObservation",
    "FetchState",
    "ObjectPose",
    "action_token",
    "image_from_vector",
    "initial_belief",
    "observation_vector",
    "plan_fetch",
    "run_fetch_episode",
]
