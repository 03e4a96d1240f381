"""Shared fixtures: a private ROS domain per test module and the client context."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from pgp_launch.environment import DomainLease, lease_domain_id
from tests.ros_harness import RosClient, configure_test_process


def pytest_configure(config: pytest.Config) -> None:
    configure_test_process(Path(config.rootpath) / ".pytest_cache" / "ros_log")


@pytest.fixture(scope="module")
def domain() -> Iterator[DomainLease]:
    """A ROS_DOMAIN_ID no other test run uses."""
    with lease_domain_id() as lease:
        yield lease


@pytest.fixture(scope="module")
def ros_client(domain: DomainLease) -> Iterator[RosClient]:
    client = RosClient(domain.domain_id)
    yield client
    client.close()
